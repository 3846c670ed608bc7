//! Shared helpers of the GPU tests: renderer creation that fails loudly in CI, synthetic
//! scenes and golden-image comparison.
#![allow(dead_code)]

use std::path::PathBuf;

use resect::render::{
    Camera, DrawMode, Frame, RegionStyle, Renderer, RendererOptions, Scene, SurfaceMesh, Validation,
};

/// A renderer with the validation layer on, or `None` (after printing why) when this
/// machine has no Vulkan device. With `RESECT_REQUIRE_GPU=1` a missing device panics.
pub fn renderer() -> Option<Renderer> {
    renderer_with(RendererOptions::default())
}

/// [`renderer`] with `options` (validation and the device name are set here).
pub fn renderer_with(options: RendererOptions) -> Option<Renderer> {
    let options = RendererOptions {
        validation: Validation::Required,
        gpu_name: std::env::var("RESECT_GPU").ok(),
        ..options
    };
    match Renderer::new(options) {
        Ok(r) => Some(r),
        Err(e) => {
            if std::env::var("RESECT_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("RESECT_REQUIRE_GPU=1 but no usable Vulkan device: {e}");
            }
            eprintln!("SKIPPED: no usable Vulkan device ({e}); set RESECT_REQUIRE_GPU=1 to make this fail");
            None
        }
    }
}

/// The unpartitioned mesh the shipped sessions are recorded on (`SESSION_MESH`).
pub fn session_base() -> resect::partition::Partition {
    use resect::app::synth::SESSION_MESH;
    use resect::mesh::phantom::{generate, PhantomParams};
    let n: usize = SESSION_MESH.trim_start_matches("phantom:").parse().unwrap();
    let ph = generate(&PhantomParams { target_tets: n }).unwrap();
    resect::partition::Partition::new(ph.mesh, resect::geom::Tolerances::default()).unwrap()
}

/// Fails the test if the validation layer reported anything.
pub fn assert_validation_clean(renderer: &Renderer) {
    let report = renderer.validation_report();
    assert!(report.enabled, "tests run with the validation layer");
    assert_eq!(
        (report.errors, report.warnings),
        (0, 0),
        "validation messages: {:#?}",
        report.messages
    );
}

/// A display server started by a test (Xvfb, Weston), killed when the test ends.
pub struct Server(pub std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A 320×240 window with the validation layer required, as the window tests open it.
pub fn test_window(title: &str) -> resect::render::WindowOptions {
    resect::render::WindowOptions {
        title: title.into(),
        width: 320,
        height: 240,
        renderer: RendererOptions {
            validation: Validation::Required,
            ..Default::default()
        },
    }
}

/// Asks the window for a new inner size (the window tests resize at frame 20).
pub fn request_size(window: &resect::render::winit::window::Window, width: u32, height: u32) {
    let _ = window.request_inner_size(resect::render::winit::dpi::PhysicalSize::new(width, height));
}

/// Checks what both window tests expect of a run: `frames` presented, at least one
/// swapchain recreation (the resize) ending at `last_size`, no validation message.
pub fn assert_window_run(stats: &resect::render::WindowStats, frames: u64, last_size: (u32, u32)) {
    eprintln!("{stats:?}");
    assert_eq!(stats.frames, frames, "{stats:?}");
    assert!(
        stats.swapchains_created >= 2,
        "resize recreated the swapchain: {stats:?}"
    );
    assert_eq!(stats.last_size, last_size, "{stats:?}");
    assert_eq!(
        (stats.validation.errors, stats.validation.warnings),
        (0, 0),
        "{:#?}",
        stats.validation.messages
    );
}

/// An axis-aligned box as 12 triangles of one region (flat shaded).
pub fn cuboid(lo: [f32; 3], hi: [f32; 3], region: u32) -> SurfaceMesh {
    let mut m = resect::app::gizmo::cuboid(lo.into(), hi.into());
    m.tri_region = vec![region; m.indices.len() / 3];
    m
}

/// A UV sphere with smooth normals, of one region.
pub fn sphere(center: [f32; 3], radius: f32, region: u32) -> SurfaceMesh {
    let (rings, segments) = (16u32, 32u32);
    let mut mesh = SurfaceMesh::default();
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = [
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            ];
            mesh.positions.push([
                center[0] + radius * n[0],
                center[1] + radius * n[1],
                center[2] + radius * n[2],
            ]);
            mesh.normals.push(n);
        }
    }
    for r in 0..rings {
        for s in 0..segments {
            let a = r * (segments + 1) + s;
            let b = a + segments + 1;
            mesh.indices
                .extend_from_slice(&[a, b, a + 1, a + 1, b, b + 1]);
            mesh.tri_region.extend_from_slice(&[region, region]);
        }
    }
    mesh
}

pub const RED: [f32; 4] = [0.9, 0.2, 0.15, 1.0];
pub const BLUE: [f32; 4] = [0.2, 0.4, 0.9, 1.0];
pub const GREEN: [f32; 4] = [0.2, 0.85, 0.3, 1.0];

pub fn style(id: u32, color: [f32; 4], mode: DrawMode) -> RegionStyle {
    RegionStyle {
        id,
        color,
        mode,
        counts_as: None,
    }
}

/// Two boxes side by side: region 1 on the left, region 2 on the right.
pub fn side_by_side() -> Scene {
    let mut organ = cuboid([-1.1, -0.6, -0.5], [-0.1, 0.6, 0.5], 1);
    organ.append(&cuboid([0.1, -0.6, -0.5], [1.1, 0.6, 0.5], 2));
    let (lo, hi) = organ.bounds().unwrap();
    Scene {
        camera: Camera::fit_from(lo, hi, [0.4, 0.5, 1.0], [0.0, 1.0, 0.0]),
        organ,
        styles: vec![
            style(1, RED, DrawMode::Opaque),
            style(2, BLUE, DrawMode::Opaque),
        ],
        extra: vec![],
        xray: vec![],
        panel: None,
    }
}

/// A small box of region 1 in front of (nearer the camera than) a large box of region 2.
pub fn front_and_back() -> Scene {
    let mut organ = cuboid([-0.5, -0.5, 0.6], [0.5, 0.5, 1.2], 1);
    organ.append(&cuboid([-1.0, -1.0, -1.0], [1.0, 1.0, 0.0], 2));
    let (lo, hi) = organ.bounds().unwrap();
    Scene {
        camera: Camera::fit(lo, hi),
        organ,
        styles: vec![
            style(1, RED, DrawMode::Opaque),
            style(2, BLUE, DrawMode::Opaque),
        ],
        extra: vec![],
        xray: vec![],
        panel: None,
    }
}

/// Id value of the centre pixel.
pub fn center_id(frame: &Frame) -> u32 {
    frame.id(frame.width / 2, frame.height / 2)
}

pub fn center_pixel(frame: &Frame) -> [u8; 4] {
    frame.pixel(frame.width / 2, frame.height / 2)
}

/// Largest per-channel difference and the number of pixels differing by more than `tol`.
pub fn image_difference(a: &[u8], b: &[u8], tol: u8) -> (u8, usize) {
    assert_eq!(a.len(), b.len(), "images differ in size");
    let mut max = 0;
    let mut over = 0;
    for (pa, pb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        let d = pa
            .iter()
            .zip(pb)
            .map(|(x, y)| x.abs_diff(*y))
            .max()
            .unwrap_or(0);
        max = max.max(d);
        if d > tol {
            over += 1;
        }
    }
    (max, over)
}

/// Compares `frame` with `tests/golden/{name}.png`: every channel within 8 levels, except
/// at most 0.2 % of pixels (anti-aliased edges differ slightly between drivers).
/// `RESECT_BLESS=1` rewrites the golden instead.
pub fn check_golden(frame: &Frame, name: &str) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.png"));
    if std::env::var("RESECT_BLESS").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        frame.save_png(&path).unwrap();
        eprintln!("blessed {}", path.display());
        return;
    }
    let (w, h, golden) = resect::render::load_png_rgba(&path).unwrap_or_else(|e| {
        panic!("{e}; create it with RESECT_BLESS=1 cargo test --test <this test>")
    });
    assert_eq!(
        (w, h),
        (frame.width, frame.height),
        "golden {name} has another size"
    );
    let (max, over) = image_difference(&frame.rgba, &golden, 8);
    let allowed = (w * h) as usize / 500;
    if over > allowed {
        let actual = path.with_extension("actual.png");
        frame.save_png(&actual).unwrap();
        panic!(
            "{name}: {over} pixels differ by more than 8 (max {max}, allowed {allowed}); \
             actual image written to {}; re-bless with RESECT_BLESS=1 if the change is intended",
            actual.display()
        );
    }
}

/// The phantom (`target_tets`) cut at x = 0 through the app's scene builder, seen from
/// the −x side with the left lobe (the plane's inside) ghosted: the opaque, ghost (OIT)
/// and gizmo passes all draw. Returns the scene and the region ids (outside, inside).
pub fn cut_phantom_scene(target_tets: usize) -> (Scene, [u32; 2]) {
    use resect::app::scene::{build_scene, region_ids, View};
    use resect::mesh::phantom;
    let ph = phantom::generate(&phantom::PhantomParams { target_tets }).unwrap();
    let mut p =
        resect::partition::Partition::new(ph.mesh, resect::geom::Tolerances::default()).unwrap();
    p.apply(&resect::partition::Tool::Plane {
        point: [0.0; 3],
        normal: [1.0, 0.0, 0.0],
    })
    .unwrap();
    let ids = region_ids(&p);
    let bb = p.mesh.bounds();
    let f = |x: [f64; 3]| [x[0] as f32, x[1] as f32, x[2] as f32];
    let camera = Camera::fit_from(f(bb.min), f(bb.max), [-1.0, 0.2, 0.3], [0.0, 0.0, 1.0]);
    let view = View {
        ghosted: resect::partition::region::RegionSet::side(0, true),
        ..View::default()
    };
    (
        build_scene(&p, &view, &[], Some(camera)),
        [ids[&0], ids[&1]],
    )
}
