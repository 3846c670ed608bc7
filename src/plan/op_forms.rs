//! The `--op` forms of a plan's tools, for the files that name them (session
//! reports, a partitioned mesh's legend). Every form parses back
//! ([`Tool::parse`]) to a tool that cuts bit-identically: a bent grid has no
//! `grid:` form, and a surface tool's file may be gone, changed or never have
//! existed (the palette's generated sphere), so those tools' triangles are
//! written as OBJ beside the output, every coordinate in shortest round-trip
//! form, and named `surface:THAT.obj` (with the surface's placement).

use std::path::{Path, PathBuf};

use crate::mesh::io::IoError;
use crate::partition::tool::{SurfaceTool, Tool};

/// Where the OBJ files of tools without a reproducible form go: `dir/{stem}{name}.obj`.
#[derive(Clone, Debug)]
pub struct OpFiles {
    /// The output's folder.
    pub dir: PathBuf,
    /// Prefix of the file names (e.g. the output's stem and a dash).
    pub stem: String,
}

impl OpFiles {
    /// OBJ files beside `output` (a report, a mesh): `{its stem}-{name}.obj` in its folder.
    pub fn beside(output: &Path) -> OpFiles {
        let dir = output
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let stem = output
            .file_stem()
            .map_or("plan".into(), |s| s.to_string_lossy().into_owned());
        OpFiles {
            dir: dir.to_path_buf(),
            stem: format!("{stem}-"),
        }
    }

    /// The file for the tool called `name` (e.g. `op3`), absolute so that the form
    /// reads from any folder.
    pub fn path(&self, name: &str) -> PathBuf {
        let p = self.dir.join(format!("{}{name}.obj", self.stem));
        std::path::absolute(&p).unwrap_or(p)
    }
}

/// Whether the file a surface tool names still holds its triangles.
fn file_holds(t: &SurfaceTool) -> bool {
    crate::mesh::io::read_surface(Path::new(&t.path)).is_ok_and(|s| s == *t.source)
}

/// The `--op` form of `tool`, writing its OBJ as `files.path(name)` when its own
/// form would not give it back.
pub fn op_form(tool: &Tool, files: &OpFiles, name: &str) -> Result<String, IoError> {
    match tool {
        Tool::Plane { .. }
        | Tool::Sphere { .. }
        | Tool::Ellipsoid { .. }
        | Tool::Cylinder { .. } => Ok(tool.cli_string()),
        Tool::Grid(g) if g.is_flat() => Ok(tool.cli_string()),
        Tool::Grid(g) => {
            let path = files.path(name);
            g.write_obj(&path)?;
            Ok(format!("surface:{}", path.display()))
        }
        Tool::Surface(t) if file_holds(t) => Ok(tool.cli_string()),
        Tool::Surface(t) => {
            let path = files.path(name);
            crate::mesh::io::write_surface(&path, &t.source)?;
            let saved =
                SurfaceTool::new(path.display().to_string(), t.placement, (*t.source).clone());
            Ok(saved.cli_string())
        }
    }
}

/// The `--op` forms of `tools` in order, the k-th (from 1) named `op{k}`.
pub fn op_forms(tools: &[Tool], files: &OpFiles) -> Result<Vec<String>, IoError> {
    tools
        .iter()
        .enumerate()
        .map(|(k, t)| op_form(t, files, &format!("op{}", k + 1)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::TriSurface;
    use crate::partition::tool::{GridTool, Placement};

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("resect-op-forms-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn every_form_parses_back_to_the_same_triangles() {
        let dir = scratch("round-trip");
        let files = OpFiles {
            dir: dir.clone(),
            stem: "r-".into(),
        };
        let flat = GridTool::flat([1.0, 2.0, 3.0], [0.3, 1.0, 0.2], 40.0, 30.0, 7);
        let bent = flat.dragged(17, [0.1, 2.0 / 3.0, -1.0e-7], 11.0);
        let sphere = TriSurface::geodesic_sphere([0.5, 0.25, -3.0], 7.0 / 3.0, 3);
        let placed = Placement {
            translation: [1.0 / 3.0, 0.0, 2.0],
            rotation: [0.0, 0.6, 0.0, 0.8],
            scale: 1.1,
        };
        let generated = SurfaceTool::new("no/such/file.obj".into(), placed, sphere);
        let tools = [
            Tool::Sphere {
                center: [0.1, 0.2, 0.3],
                radius: 4.0,
            },
            Tool::Grid(flat.clone()),
            Tool::Grid(bent.clone()),
            Tool::Surface(generated.clone()),
        ];
        let forms = op_forms(&tools, &files).unwrap();
        assert!(forms[1].starts_with("grid:"), "{}", forms[1]);
        assert!(forms[2].starts_with("surface:"), "{}", forms[2]);
        assert!(forms[3].contains("r-op4.obj@"), "{}", forms[3]);
        let back = Tool::parse_all(&forms).unwrap();
        assert_eq!(back[0], tools[0]);
        assert_eq!(back[1], tools[1]);
        // The bent grid's triangles, coordinate for coordinate, with no placement.
        let s = back[2].surface().unwrap();
        assert_eq!(s.surface, bent.prepared().surface);
        match &back[3] {
            Tool::Surface(t) => {
                assert_eq!(t.placement, placed);
                assert_eq!(*t.source, *generated.source);
                // Its file now holds it: written once, named as it is from now on.
                assert_eq!(op_form(&back[3], &files, "again").unwrap(), forms[3]);
            }
            other => panic!("expected a surface, found {other:?}"),
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
