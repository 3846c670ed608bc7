//! `resect render` (a headless still) and the scene options it shares with `resect mirror`.

pub(super) use super::patterns::Patterns;
use super::{load_mesh, load_partition};
use anyhow::{bail, Context, Result};
use clap::Args;
use resect::app::cut_colors::CutColors;
use resect::app::legend::{legend_panel, legend_rows};
use resect::app::scene::{build_scene, region_ids, View, VESSEL_COLOR};
use resect::geom::{Tolerances, TriSurface};
use resect::partition::region::code_string;
use resect::partition::{Partition, Tool};
use resect::render::{self, Camera, RendererOptions, Scene, Validation};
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
    /// Hide regions matching a code pattern, one 0, 1 or x per operation (`1x`: inside
    /// op 0, either side of op 1). Tumours and vessels in them are hidden too; tool
    /// gizmos stay. Repeatable.
    #[arg(long)]
    pub hide: Vec<String>,
    /// Draw regions matching a code pattern translucent (with the tumours and vessels
    /// in them). Repeatable.
    #[arg(long)]
    pub ghost: Vec<String>,
    /// A surface drawn inside the organ as the phantom's vessels are (.stl, .obj, .ply,
    /// .gltf, .glb): each piece is shown, ghosted or hidden with the region it lies in.
    /// Repeatable (e.g. every file of assets/liver-spl/vessels).
    #[arg(long = "surface")]
    pub surfaces: Vec<PathBuf>,
    /// Size of the phantom when no mesh is given.
    #[arg(long, default_value_t = 100_000)]
    pub phantom_tets: usize,
    /// Vulkan device name substring (default: discrete, then integrated, then CPU).
    #[arg(long)]
    pub gpu: Option<String>,
    /// Camera as EX,EY,EZ,TX,TY,TZ[,UX,UY,UZ] (eye, target and up direction, mesh
    /// units; up defaults to +Y); near and far follow from the eye and what is drawn.
    /// Default (`render`): a three-quarter view that frames the organ (see --look-from).
    #[arg(long)]
    pub camera: Option<String>,
    #[command(flatten)]
    pub cut: CutColorArgs,
}

/// `--cut-colors NEAR,FAR` and `--no-cut-colors` (render, mirror, record, xr).
#[derive(Args, Debug, Clone)]
pub struct CutColorArgs {
    /// Colour the cut surface by its distance to the nearest tumour: red nearer than
    /// NEAR mm, yellow nearer than FAR mm, green beyond.
    #[arg(long, value_name = "NEAR,FAR", default_value = "5,10")]
    pub cut_colors: String,
    /// Draw the cut surface in its region's colour instead.
    #[arg(long)]
    pub no_cut_colors: bool,
}

impl CutColorArgs {
    /// The cut surface's colour bands, or `None` with --no-cut-colors.
    pub fn colors(&self) -> Result<Option<CutColors>> {
        if self.no_cut_colors {
            return Ok(None);
        }
        CutColors::parse(&self.cut_colors)
            .map(Some)
            .map_err(|e| anyhow::anyhow!("--cut-colors {e}"))
    }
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
    /// Look at the organ from direction DX,DY,DZ[,UX,UY,UZ] (from it towards the eye,
    /// and the up direction, default +Y), framing the whole organ in the image.
    /// Default: 35° right of and 25° above the front (+Z), +Y up.
    #[arg(long, conflicts_with = "camera")]
    pub look_from: Option<String>,
    /// No legend of region colours and volumes (drawn where the image is large
    /// enough for its text).
    #[arg(long)]
    pub no_legend: bool,
}

/// The `--hide` and `--ghost` patterns of `a`.
pub(super) fn visibility_patterns(a: &SceneArgs) -> [Patterns<'_>; 2] {
    super::patterns::hide_and_ghost(&a.hide, &a.ghost)
}

/// Eye, target and (optionally) up direction of `--camera EX,EY,EZ,TX,TY,TZ[,UX,UY,UZ]`.
type CameraSpec = ([f32; 3], [f32; 3], Option<[f32; 3]>);

/// The finite numbers of `value` (comma-separated), if there are `lengths[0]` or
/// `lengths[1]` of them.
fn parse_numbers(value: &str, lengths: [usize; 2]) -> Option<Vec<f32>> {
    let v: Vec<f32> = value
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .ok()?;
    (lengths.contains(&v.len()) && v.iter().all(|x| x.is_finite())).then_some(v)
}

/// Whether `up` is zero or along the view direction `forward`.
fn up_is_unusable(forward: glam::Vec3, up: [f32; 3]) -> bool {
    forward
        .normalize()
        .cross(glam::Vec3::from(up).normalize_or_zero())
        .length()
        < 1e-3
}

/// Parses `--camera`.
fn parse_camera(s: &str) -> Result<CameraSpec> {
    let v = parse_numbers(s, [6, 9]).ok_or_else(|| {
        anyhow::anyhow!(
            "--camera {s}: expected six numbers EX,EY,EZ,TX,TY,TZ (or nine, with UX,UY,UZ)"
        )
    })?;
    let (eye, target) = ([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
    if eye == target {
        bail!("--camera {s}: the eye and the target are the same point, so there is no view direction");
    }
    let up = (v.len() == 9).then(|| [v[6], v[7], v[8]]);
    if let Some(u) = up {
        if up_is_unusable(glam::Vec3::from(target) - glam::Vec3::from(eye), u) {
            bail!("--camera {s}: the up direction is zero or along the view direction");
        }
    }
    Ok((eye, target, up))
}

/// Parses `--look-from DX,DY,DZ[,UX,UY,UZ]`: the direction towards the eye and up.
fn parse_look_from(s: &str) -> Result<([f32; 3], [f32; 3])> {
    let v = parse_numbers(s, [3, 6]).ok_or_else(|| {
        anyhow::anyhow!("--look-from {s}: expected three numbers DX,DY,DZ (or six, with UX,UY,UZ)")
    })?;
    let direction = [v[0], v[1], v[2]];
    if glam::Vec3::from(direction).length() < 1e-6 {
        bail!("--look-from {s}: the direction is zero");
    }
    let up = if v.len() == 6 {
        [v[3], v[4], v[5]]
    } else {
        [0.0, 1.0, 0.0]
    };
    if up_is_unusable(glam::Vec3::from(direction), up) {
        bail!("--look-from {s}: the up direction is zero or along the view direction");
    }
    Ok((direction, up))
}

/// Whether a mesh file's region codes become the partition's first operations
/// (`render`) or are ignored with a warning (the interactive modes, whose plans
/// start from the whole mesh).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum StoredRegions {
    /// The file's codes are the regions; further `--op`s cut on top.
    Shown,
    /// The whole mesh.
    Ignored,
}

/// The mesh of `a` and its vessel surfaces: the phantom's, or none for a mesh file;
/// then the `--surface` files (read first: a bad one fails before a large mesh is
/// loaded). A mesh file's region codes are the partition's regions when `stored`
/// says so.
pub(super) fn load_scene_base(
    a: &SceneArgs,
    stored: StoredRegions,
) -> Result<(Partition, Vec<TriSurface>)> {
    let surfaces = a
        .surfaces
        .iter()
        .map(|p| resect::mesh::io::read_surface(p).context("--surface"))
        .collect::<Result<Vec<_>>>()?;
    let (part, mut vessels) = match (&a.mesh, stored) {
        (Some(p), StoredRegions::Shown) => {
            (load_partition(p, Tolerances::default())?.0, Vec::new())
        }
        (Some(p), StoredRegions::Ignored) => (
            Partition::new(load_mesh(p)?, Tolerances::default())?,
            Vec::new(),
        ),
        (None, StoredRegions::Shown | StoredRegions::Ignored) => {
            let ph = resect::mesh::phantom::generate(&resect::mesh::phantom::PhantomParams {
                target_tets: a.phantom_tets,
            })?;
            (Partition::new(ph.mesh, Tolerances::default())?, ph.vessels)
        }
    };
    vessels.extend(surfaces);
    Ok((part, vessels))
}

/// A surface drawn with the organ, with its colour (vessels).
type Extra = (TriSurface, [f32; 4]);

/// What `a` asks to cut and to show. The tools are checked before anything is
/// loaded, and so are the patterns when there is no mesh file; a mesh file may hold
/// region codes of its own, whose operations come first, so there the patterns are
/// checked once it is loaded.
struct Request {
    tools: Vec<Tool>,
}

impl Request {
    fn parse(a: &SceneArgs) -> Result<Request> {
        let tools = Tool::parse_all(&a.ops)?;
        a.cut.colors()?;
        if a.mesh.is_none() {
            view_of(a, tools.len())?;
        }
        Ok(Request { tools })
    }

    /// Loads the mesh (with its stored regions) and cuts it; returns it with its
    /// extra surfaces and the view. A pattern that matches no region is an error
    /// (the picture would not show what was asked).
    fn prepare(&self, a: &SceneArgs) -> Result<(Partition, Vec<Extra>, View)> {
        let (mut part, vessels) = load_scene_base(a, StoredRegions::Shown)?;
        for t in &self.tools {
            part.apply(t)?;
        }
        let ops = part.ops.len();
        let view = view_of(a, ops)?;
        let codes: Vec<u64> = region_ids(&part).into_keys().collect();
        let unmatched: Vec<String> = visibility_patterns(a)
            .iter()
            .flat_map(|p| p.unmatched(&codes, ops))
            .collect();
        if !unmatched.is_empty() {
            bail!("{}", unmatched.join("; "));
        }
        let extras = vessels.into_iter().map(|s| (s, VESSEL_COLOR)).collect();
        Ok((part, extras, view))
    }
}

/// The view `a`'s `--hide` and `--ghost` patterns ask for, over `ops` operations.
fn view_of(a: &SceneArgs, ops: usize) -> Result<View> {
    let [hide, ghost] = visibility_patterns(a);
    Ok(View {
        hidden: hide.parse(ops)?,
        ghosted: ghost.parse(ops)?,
        cut_colors: a.cut.colors()?,
        ..View::default()
    })
}

/// The camera of the picture: `--camera`'s eye and target with near and far planes
/// around what is drawn, or one that frames the organ (all its vertices, whatever is
/// hidden) and the `extras` (vessels, which may leave it) in a `w`×`h` image from
/// `--look-from` or the three-quarter default.
fn picture_camera(
    a: &RenderArgs,
    (part, extras): (&Partition, &[Extra]),
    scene: &Scene,
    (w, h): (u32, u32),
) -> Result<Camera> {
    let f = |x: [f64; 3]| [x[0] as f32, x[1] as f32, x[2] as f32];
    let aspect = w as f32 / h as f32;
    let organ = || -> Vec<[f32; 3]> {
        let vessels = extras.iter().flat_map(|(s, _)| s.positions.iter());
        part.mesh
            .positions
            .iter()
            .chain(vessels)
            .map(|&p| f(p))
            .collect()
    };
    if let Some(spec) = &a.look_from {
        let (direction, up) = parse_look_from(spec)?;
        return Ok(Camera::frame(&organ(), direction, up, aspect));
    }
    let Some(spec) = &a.scene.camera else {
        return Ok(Camera::three_quarter(&organ(), aspect));
    };
    let (eye, target, up) = parse_camera(spec)?;
    let bb = part.mesh.bounds();
    let (lo, hi) = scene.bounds().unwrap_or((f(bb.min), f(bb.max)));
    let mut camera =
        Camera::looking_at(eye, target, lo, hi).with_context(|| format!("--camera {spec}"))?;
    if let Some(up) = up {
        camera.up = up;
    }
    Ok(camera)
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
    let (w, h) = super::parse_size("--size", &a.size)?;
    let request = Request::parse(&a.scene)?;
    if let Some(c) = &a.scene.camera {
        parse_camera(c)?;
    }
    if let Some(l) = &a.look_from {
        parse_look_from(l)?;
    }
    let mut r = render::Renderer::new(renderer_options(&a.scene.gpu))?;
    r.check_offscreen_size(w, h)
        .with_context(|| format!("--size {}", a.size))?;
    let (part, extras, view) = request.prepare(&a.scene)?;
    let mut scene = build_scene(&part, &view, &extras, None);
    scene.camera = picture_camera(&a, (&part, &extras), &scene, (w, h))?;
    if !a.no_legend {
        scene.panel = legend_panel(&legend_rows(&part, &view), (w, h));
    }
    let frame = r.render_offscreen(&scene, w, h)?;
    frame.save_png(&a.out)?;
    let counts = pixel_counts(&part, &frame);
    if let Some(p) = &a.ids {
        std::fs::write(
            p,
            serde_json::to_string_pretty(&serde_json::Value::Object(counts.clone()))?,
        )
        .with_context(|| p.display().to_string())?;
    }
    say!(
        "wrote {} ({}x{}, {})",
        a.out.display(),
        w,
        h,
        r.device_info().name
    );
    for (what, n) in &counts {
        let region = if what.starts_with(['0', '1']) {
            "region "
        } else {
            ""
        };
        say!("{region}{what}: {n} pixels");
    }
    Ok(ExitCode::SUCCESS)
}

/// Pixels per region (keyed by its code), plus `extra` (pixels where a tumour or a
/// vessel is in front) and `background`.
fn pixel_counts(
    part: &Partition,
    frame: &render::Frame,
) -> serde_json::Map<String, serde_json::Value> {
    let mut counts = serde_json::Map::new();
    for (code, id) in region_ids(part) {
        counts.insert(
            code_string(code, part.ops.len()),
            serde_json::json!(frame.region_pixels(id)),
        );
    }
    let histogram = frame.id_histogram();
    for (name, value) in [
        ("extra", render::ID_EXTRA),
        ("background", render::ID_BACKGROUND),
    ] {
        counts.insert(
            name.into(),
            serde_json::json!(histogram.get(&value).copied().unwrap_or(0)),
        );
    }
    counts
}
