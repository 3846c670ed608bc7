//! `--tool-surface`: the surface the panel's Surface button places, shared by the
//! client commands (mirror, record, replay, xr).

use anyhow::{Context, Result};
use clap::Args;

use resect::partition::tool::{SurfaceTool, Tool};

/// `--tool-surface FILE[@TX,TY,TZ,QX,QY,QZ,QW,S]`.
#[derive(Args, Debug, Clone, Default)]
pub struct ToolSurfaceArgs {
    /// The surface the panel's Surface button places (.stl, .obj, .ply, .gltf, .glb),
    /// optionally placed as in `--op surface:…`; without it the button places a
    /// closed geodesic sphere (2,000 triangles) sized like the sphere tool.
    #[arg(long, value_name = "FILE")]
    pub tool_surface: Option<String>,
}

impl ToolSurfaceArgs {
    /// The option's value, else `fallback` (a pose file's header).
    pub fn spec<'a>(&'a self, fallback: Option<&'a str>) -> Option<&'a str> {
        self.tool_surface.as_deref().or(fallback)
    }

    /// The option as a pose file's header records it: the file's path absolute, so
    /// a replay finds it from any folder.
    pub fn for_header(&self) -> Option<String> {
        let spec = self.tool_surface.as_deref()?;
        let (path, placement) = match spec.rsplit_once('@') {
            Some((p, nums)) => (p, format!("@{nums}")),
            None => (spec, String::new()),
        };
        let abs = std::path::absolute(path).map_or(path.to_string(), |p| p.display().to_string());
        Some(format!("{abs}{placement}"))
    }

    /// Reads and checks the surface `spec` names (none: `None`).
    pub fn load(spec: Option<&str>) -> Result<Option<SurfaceTool>> {
        let Some(spec) = spec else {
            return Ok(None);
        };
        let whole = format!("surface:{spec}");
        let surface =
            SurfaceTool::parse(spec, &whole).with_context(|| format!("--tool-surface {spec}"))?;
        Tool::Surface(surface.clone())
            .check()
            .with_context(|| format!("--tool-surface {spec}"))?;
        Ok(Some(surface))
    }
}
