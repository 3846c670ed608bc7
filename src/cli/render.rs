//! `resect render` (a headless still) and the scene options it shares with `resect mirror`.

use super::load_mesh;
use anyhow::{bail, Context, Result};
use clap::Args;
use resect::app::scene::{build_scene, region_ids, View, VESSEL_COLOR};
use resect::geom::{Tolerances, TriSurface};
use resect::partition::region::{code_string, RegionSet};
use resect::partition::{Partition, Tool};
use resect::render::{self, Camera, RendererOptions, Validation};
use std::path::PathBuf;
use std::process::ExitCode;

/// What to load and cut, shared by `render` and `mirror`.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// Mesh file; omit to use the built-in phantom.
    pub mesh: Option<PathBuf>,
    /// Tools applied in order (see `resect partition --help`).
    #[arg(long = "op")]
    pub ops: Vec<String>,
    /// Hide regions matching a code pattern (`1x`: inside op 0, any side of op 1). Repeatable.
    #[arg(long)]
    pub hide: Vec<String>,
    /// Draw regions matching a code pattern translucent. Repeatable.
    #[arg(long)]
    pub ghost: Vec<String>,
    /// Size of the phantom when no mesh is given.
    #[arg(long, default_value_t = 100_000)]
    pub phantom_tets: usize,
    /// Vulkan device name substring (default: discrete, then integrated, then CPU).
    #[arg(long)]
    pub gpu: Option<String>,
    /// Camera as EX,EY,EZ,TX,TY,TZ (eye and target); default fits the organ.
    #[arg(long)]
    pub camera: Option<String>,
}

/// Arguments of `resect render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output PNG.
    #[arg(long, default_value = "render.png")]
    pub out: PathBuf,
    /// Also write the region-id buffer's pixel counts as JSON here.
    #[arg(long)]
    pub ids: Option<PathBuf>,
    /// Image size WxH.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
}

pub(super) fn parse_set(patterns: &[String]) -> Result<RegionSet> {
    let mut s = RegionSet::none();
    for p in patterns {
        s = s.union(&RegionSet::parse(p).map_err(anyhow::Error::msg)?);
    }
    Ok(s)
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("--size {s}: expected WxH, e.g. 1280x720"))?;
    let (w, h): (u32, u32) = (w.parse()?, h.parse()?);
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        bail!("--size {s}: width and height must be 1 to 16384");
    }
    Ok((w, h))
}

fn parse_camera(s: &str, base: Camera) -> Result<Camera> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()?;
    if v.len() != 6 || v.iter().any(|x| !x.is_finite()) {
        bail!("--camera {s}: expected six numbers EX,EY,EZ,TX,TY,TZ");
    }
    Ok(Camera {
        eye: [v[0], v[1], v[2]],
        target: [v[3], v[4], v[5]],
        ..base
    })
}

/// A partition, its view, extra surfaces with colours, and an optional camera.
type Prepared = (Partition, View, Vec<(TriSurface, [f32; 4])>, Option<Camera>);

/// The unpartitioned mesh of `a` and, for the phantom, its vessel surfaces.
pub(super) fn load_scene_base(a: &SceneArgs) -> Result<(Partition, Vec<TriSurface>)> {
    let (mesh, vessels) = match &a.mesh {
        Some(p) => (load_mesh(p)?, Vec::new()),
        None => {
            let ph = resect::mesh::phantom::generate(&resect::mesh::phantom::PhantomParams {
                target_tets: a.phantom_tets,
            })?;
            (ph.mesh, ph.vessels)
        }
    };
    Ok((Partition::new(mesh, Tolerances::default())?, vessels))
}

/// Loads, partitions and builds the first scene.
fn prepare(a: &SceneArgs) -> Result<Prepared> {
    let (mut part, vessels) = load_scene_base(a)?;
    let extras = vessels.into_iter().map(|s| (s, VESSEL_COLOR)).collect();
    for s in &a.ops {
        part.apply(&Tool::parse(s)?)?;
    }
    let view = View {
        hidden: parse_set(&a.hide)?,
        ghosted: parse_set(&a.ghost)?,
        ..View::default()
    };
    let camera = match &a.camera {
        Some(c) => {
            let bb = part.mesh.bounds();
            let f = |x: [f64; 3]| [x[0] as f32, x[1] as f32, x[2] as f32];
            Some(parse_camera(c, Camera::fit(f(bb.min), f(bb.max)))?)
        }
        None => None,
    };
    Ok((part, view, extras, camera))
}

pub(super) fn renderer_options(gpu: &Option<String>) -> RendererOptions {
    RendererOptions {
        gpu_name: gpu.clone(),
        validation: Validation::FromEnv,
        ..RendererOptions::default()
    }
}

/// `resect render`.
pub fn render_cmd(a: RenderArgs) -> Result<ExitCode> {
    let (w, h) = parse_size(&a.size)?;
    let (part, view, extras, camera) = prepare(&a.scene)?;
    let scene = build_scene(&part, &view, &extras, camera);
    let mut r = render::Renderer::new(renderer_options(&a.scene.gpu))?;
    let frame = r.render_offscreen(&scene, w, h)?;
    frame.save_png(&a.out)?;
    say!(
        "wrote {} ({}x{}, {})",
        a.out.display(),
        w,
        h,
        r.device_info().name
    );
    let ids = region_ids(&part);
    let mut counts = serde_json::Map::new();
    for (code, id) in &ids {
        counts.insert(
            code_string(*code, part.ops.len()),
            serde_json::json!(frame.region_pixels(*id)),
        );
    }
    for (code, n) in &counts {
        say!("region {code}: {n} pixels");
    }
    if let Some(p) = &a.ids {
        std::fs::write(
            p,
            serde_json::to_string_pretty(&serde_json::Value::Object(counts))?,
        )?;
    }
    Ok(ExitCode::SUCCESS)
}
