//! Pictures show what was asked: cameras keep the organ inside their depth range and
//! field of view, parts inside hidden regions follow them, and a plane's gizmo lies
//! evenly on its own cut face. Checked with region-id pixel counts.

mod support;

use resect::app::scene::{build_scene, region_ids, View, GIZMO_COLOR};
use resect::geom::Tolerances;
use resect::mesh::phantom;
use resect::partition::region::RegionSet;
use resect::partition::{Partition, Tool};
use resect::render::{Camera, Frame, ID_BACKGROUND, ID_EXTRA};

fn phantom(ops: &[Tool]) -> Partition {
    let ph = phantom::generate(&phantom::PhantomParams {
        target_tets: 20_000,
    })
    .unwrap();
    let mut p = Partition::new(ph.mesh, Tolerances::default()).unwrap();
    for t in ops {
        p.apply(t).unwrap();
    }
    p
}

/// The plane x = 0; inside (bit 1) is x < 0.
fn plane_x() -> Tool {
    Tool::Plane {
        point: [0.0; 3],
        normal: [1.0, 0.0, 0.0],
    }
}

fn bounds(p: &Partition) -> ([f32; 3], [f32; 3]) {
    let bb = p.mesh.bounds();
    let f = |x: [f64; 3]| x.map(|c| c as f32);
    (f(bb.min), f(bb.max))
}

fn count(frame: &Frame, value: u32) -> usize {
    frame.id_histogram().get(&value).copied().unwrap_or(0)
}

/// Pixels of any organ region.
fn organ_pixels(frame: &Frame) -> usize {
    frame.ids.len() - count(frame, ID_BACKGROUND) - count(frame, ID_EXTRA)
}

#[test]
fn a_given_eye_far_away_or_close_sees_the_organ_unclipped() {
    let Some(mut r) = support::renderer() else {
        return;
    };
    let p = phantom(&[]);
    let (lo, hi) = bounds(&p);
    let centre = [0, 1, 2].map(|k| (lo[k] + hi[k]) / 2.0);
    let (w, h) = (200, 160);
    let view = View {
        gizmos: false,
        ..View::default()
    };
    let render = |r: &mut resect::render::Renderer, cam: Camera| {
        // No vessels: the tumours are the only extras, and they lie inside the organ,
        // so an unclipped organ hides them completely.
        let scene = build_scene(&p, &view, &[], Some(cam));
        r.render_offscreen(&scene, w, h).unwrap()
    };
    let at = |d: f32| [centre[0], centre[1], centre[2] + d];
    // 700 mm away: beyond the fitted camera's far plane, which drew nothing.
    let far = render(
        &mut r,
        Camera::looking_at(at(700.0), centre, lo, hi).unwrap(),
    );
    assert!(organ_pixels(&far) > 1000, "{:?}", far.id_histogram());
    assert_eq!(count(&far, ID_EXTRA), 0, "tumours are inside the organ");
    // 200 mm away: the fitted camera's near plane cut the front open and showed the
    // tumours inside.
    let close_cam = Camera::looking_at(at(200.0), centre, lo, hi).unwrap();
    let close = render(&mut r, close_cam);
    assert!(organ_pixels(&close) > organ_pixels(&far));
    assert_eq!(
        count(&close, ID_EXTRA),
        0,
        "the organ's front is not clipped"
    );
    let fitted = Camera::fit(lo, hi);
    let clipped = render(
        &mut r,
        Camera {
            near: fitted.near,
            far: fitted.far,
            ..close_cam
        },
    );
    assert!(
        count(&clipped, ID_EXTRA) > 0,
        "the old near plane opened the organ (this test would not see the bug otherwise)"
    );
    support::assert_validation_clean(&r);
}

/// Columns and rows between the first and the last organ-region pixel.
fn organ_extent(frame: &Frame) -> (u32, u32) {
    let (mut lo, mut hi) = ([u32::MAX; 2], [0u32; 2]);
    for y in 0..frame.height {
        for x in 0..frame.width {
            if ![ID_BACKGROUND, ID_EXTRA].contains(&frame.id(x, y)) {
                lo = [lo[0].min(x), lo[1].min(y)];
                hi = [hi[0].max(x), hi[1].max(y)];
            }
        }
    }
    (
        (hi[0] + 1).saturating_sub(lo[0]),
        (hi[1] + 1).saturating_sub(lo[1]),
    )
}

/// Whether any organ-region pixel touches the image's border.
fn touches_border(frame: &Frame) -> bool {
    let (w, h) = (frame.width, frame.height);
    let organ = |x: u32, y: u32| ![ID_BACKGROUND, ID_EXTRA].contains(&frame.id(x, y));
    (0..h).any(|y| organ(0, y) || organ(w - 1, y)) || (0..w).any(|x| organ(x, 0) || organ(x, h - 1))
}

#[test]
fn the_default_camera_fits_tall_and_wide_images() {
    let Some(mut r) = support::renderer() else {
        return;
    };
    let p = phantom(&[]);
    let (lo, hi) = bounds(&p);
    for (w, h) in [(120, 480), (480, 120), (200, 200)] {
        let cam = Camera::fit_aspect(lo, hi, w as f32 / h as f32);
        let frame = r
            .render_offscreen(&build_scene(&p, &View::default(), &[], Some(cam)), w, h)
            .unwrap();
        assert!(!touches_border(&frame), "{w}x{h}: the organ is cut off");
        // And it is not lost in the middle: it spans a third of the width or height.
        let (cols, rows) = organ_extent(&frame);
        assert!(
            3 * cols >= w || 3 * rows >= h,
            "{w}x{h}: {cols}x{rows} pixels"
        );
    }
    let vertical_only = Camera::fit(lo, hi);
    let frame = r
        .render_offscreen(
            &build_scene(&p, &View::default(), &[], Some(vertical_only)),
            120,
            480,
        )
        .unwrap();
    assert!(
        touches_border(&frame),
        "the vertical-only fit cut the organ off (this test would not see the bug otherwise)"
    );
    support::assert_validation_clean(&r);
}

/// The organ's vertices (what the default camera frames).
fn vertices(p: &Partition) -> Vec<[f32; 3]> {
    p.mesh
        .positions
        .iter()
        .map(|q| q.map(|c| c as f32))
        .collect()
}

/// Pixels of the regions on side `inside` of operation `k`.
fn side_pixels(p: &Partition, frame: &Frame, k: usize, inside: bool) -> usize {
    region_ids(p)
        .iter()
        .filter(|(&code, _)| (code >> k & 1 == 1) == inside)
        .map(|(_, &id)| frame.region_pixels(id))
        .sum()
}

#[test]
fn the_three_quarter_view_frames_the_organ_and_both_sides_of_each_cut() {
    let Some(mut r) = support::renderer() else {
        return;
    };
    // Three planes through the organ's centre, across x, y and z.
    let (lo, hi) = bounds(&phantom(&[]));
    let c = [0, 1, 2].map(|k| ((lo[k] + hi[k]) / 2.0) as f64);
    let ops: Vec<Tool> = (0..3)
        .map(|k| {
            let mut normal = [0.0; 3];
            normal[k] = 1.0;
            Tool::Plane { point: c, normal }
        })
        .collect();
    let p = phantom(&ops);
    let view = View {
        gizmos: false,
        ..View::default()
    };
    for (w, h) in [(320, 180), (150, 300)] {
        let cam = Camera::three_quarter(&vertices(&p), w as f32 / h as f32);
        let frame = r
            .render_offscreen(&build_scene(&p, &view, &[], Some(cam)), w, h)
            .unwrap();
        assert!(!touches_border(&frame), "{w}x{h}: the organ is cut off");
        let organ = organ_pixels(&frame);
        assert!(
            organ * 6 >= frame.ids.len(),
            "{w}x{h}: the organ covers only {organ} of {} pixels",
            frame.ids.len()
        );
        let (cols, rows) = organ_extent(&frame);
        assert!(
            cols * 10 >= w * 8 || rows * 10 >= h * 8,
            "{w}x{h}: the organ spans only {cols}x{rows} pixels"
        );
        for k in 0..3 {
            let (inside, outside) = (
                side_pixels(&p, &frame, k, true),
                side_pixels(&p, &frame, k, false),
            );
            assert!(
                inside > 0 && outside > 0,
                "{w}x{h}: op {k}: {inside} pixels inside, {outside} outside"
            );
            if k < 2 {
                // Cuts across the view are seen well from both sides.
                assert!(
                    inside * 20 > organ && outside * 20 > organ,
                    "{w}x{h}: op {k}: {inside} / {outside} of {organ}"
                );
            }
        }
    }
    // Straight on from the front, the z cut's back side is hidden (this test would
    // not see a view that is not oblique otherwise).
    let front = Camera::fit_aspect(lo, hi, 320.0 / 180.0);
    let frame = r
        .render_offscreen(&build_scene(&p, &view, &[], Some(front)), 320, 180)
        .unwrap();
    assert_eq!(side_pixels(&p, &frame, 2, true), 0);
    support::assert_validation_clean(&r);
}

#[test]
fn the_legend_shows_each_drawn_region_s_colour_and_nothing_else_changes() {
    use resect::app::legend::{legend_panel, legend_rect, legend_rows, swatch_rect};
    let Some(mut r) = support::renderer() else {
        return;
    };
    let p = phantom(&[plane_x()]);
    let view = View {
        ghosted: RegionSet::side(0, true),
        ..View::default()
    };
    let rows = legend_rows(&p, &view);
    assert_eq!(rows.len(), 2);
    let (w, h) = (640u32, 360u32);
    let cam = Camera::three_quarter(&vertices(&p), w as f32 / h as f32);
    let plain = build_scene(&p, &view, &[], Some(cam));
    let with_legend = resect::render::Scene {
        panel: legend_panel(&rows, (w, h)),
        ..plain.clone()
    };
    assert!(with_legend.panel.is_some(), "a legend fits on {w}x{h}");
    let (a, b) = (
        r.render_offscreen(&with_legend, w, h).unwrap(),
        r.render_offscreen(&plain, w, h).unwrap(),
    );
    assert_eq!((a.width, a.height), (w, h));
    assert_eq!(a.ids, b.ids, "the legend writes no region ids");
    let [x0, y0, x1, y1] = legend_rect(rows.len(), (w, h)).unwrap().map(|v| v as u32);
    let px = |f: &Frame, x: u32, y: u32| {
        let i = 4 * (y * w + x) as usize;
        [f.rgba[i], f.rgba[i + 1], f.rgba[i + 2]]
    };
    let mut changed_outside = 0;
    let mut bright_text = 0;
    for y in 0..h {
        for x in 0..w {
            let inside = (x0..x1).contains(&x) && (y0..y1).contains(&y);
            if !inside {
                changed_outside += usize::from(px(&a, x, y) != px(&b, x, y));
            } else if px(&a, x, y).iter().all(|&c| c > 150) {
                bright_text += 1;
            }
        }
    }
    assert_eq!(changed_outside, 0, "the legend stays in its rectangle");
    assert!(
        bright_text > 200,
        "the legend's text: {bright_text} bright pixels"
    );
    for (k, row) in rows.iter().enumerate() {
        let want = resect::interact::panel::srgb(row.color);
        let [sx0, sy0, sx1, sy1] = swatch_rect(k).map(|v| v as u32);
        let (mut hits, mut area) = (0, 0);
        for y in y0 + sy0..y0 + sy1 {
            for x in x0 + sx0..x0 + sx1 {
                area += 1;
                let got = px(&a, x, y);
                let near = got
                    .iter()
                    .zip([want.r(), want.g(), want.b()])
                    .all(|(g, w)| g.abs_diff(w) <= 2);
                hits += usize::from(near);
            }
        }
        assert!(
            hits * 10 >= area * 9,
            "row {} swatch: {hits} of {area} pixels in its colour {want:?}",
            row.code
        );
    }
    support::assert_validation_clean(&r);
}

#[test]
fn tumours_in_hidden_regions_are_not_drawn() {
    let Some(mut r) = support::renderer() else {
        return;
    };
    let p = phantom(&[plane_x()]);
    let vessels = phantom::generate(&phantom::PhantomParams {
        target_tets: 20_000,
    })
    .unwrap()
    .vessels;
    let extras: Vec<_> = vessels
        .into_iter()
        .map(|v| (v, resect::app::scene::VESSEL_COLOR))
        .collect();
    let (lo, hi) = bounds(&p);
    let cam = Camera::fit_from(lo, hi, [0.3, 0.4, 1.0], [0.0, 1.0, 0.0]);
    let mut frame = |view: View| {
        let scene = build_scene(&p, &view, &extras, Some(cam));
        r.render_offscreen(&scene, 240, 180).unwrap()
    };
    let everything = |pattern: &str| RegionSet::parse_for_ops(pattern, 1).unwrap();
    // Everything hidden: nothing at all in the id buffer (gizmos never write it).
    let hidden = frame(View {
        hidden: everything("x"),
        ..View::default()
    });
    assert_eq!(
        count(&hidden, ID_BACKGROUND),
        240 * 180,
        "{:?}",
        hidden.id_histogram()
    );
    // Everything ghosted: tumours and vessels are ghosted too, so none occludes.
    let ghosted = frame(View {
        ghosted: everything("x"),
        ..View::default()
    });
    assert_eq!(count(&ghosted, ID_BACKGROUND), 240 * 180);
    // One side hidden: the tumours and vessels on the other side still show through
    // the cut, fewer than with the organ hidden but none in the hidden region.
    let one_side = frame(View {
        hidden: everything("1"),
        ..View::default()
    });
    let ids = region_ids(&p);
    assert_eq!(one_side.region_pixels(ids[&1]), 0);
    assert!(one_side.region_pixels(ids[&0]) > 1000);
    let tumours_only = |hidden: &str| {
        let scene = build_scene(
            &p,
            &View {
                hidden: everything(hidden),
                ..View::default()
            },
            &[],
            Some(cam),
        );
        scene
            .extra
            .iter()
            .filter(|(_, c)| *c != GIZMO_COLOR)
            .map(|(m, _)| m.triangle_count())
            .sum::<usize>()
    };
    let (left, right, none) = (tumours_only("0"), tumours_only("1"), tumours_only("x"));
    assert!(left > 0 && right > 0 && none == 0, "{left} {right} {none}");
}

/// Among the pixels where `mask` is set, those whose colour differs (by more than
/// `tol` in a channel) between two renders, and how many there are.
fn tinted(a: &Frame, b: &Frame, mask: &[bool], tol: u8) -> (usize, usize) {
    let mut region = 0;
    let mut changed = 0;
    for i in (0..a.ids.len()).filter(|&i| mask[i]) {
        region += 1;
        let (p, q) = (&a.rgba[4 * i..4 * i + 3], &b.rgba[4 * i..4 * i + 3]);
        changed += usize::from(p.iter().zip(q).any(|(x, y)| x.abs_diff(*y) > tol));
    }
    (changed, region)
}

/// The scene with only the organ's triangles in the plane x = 0: the cut face.
fn cut_face_only(mut scene: resect::render::Scene) -> resect::render::Scene {
    let organ = &mut scene.organ;
    let on_plane = |v: u32| organ.positions[v as usize][0].abs() < 1e-4;
    let (mut indices, mut regions) = (Vec::new(), Vec::new());
    for (t, tri) in organ.indices.chunks_exact(3).enumerate() {
        if tri.iter().all(|&v| on_plane(v)) {
            indices.extend_from_slice(tri);
            regions.push(organ.tri_region[t]);
        }
    }
    (organ.indices, organ.tri_region) = (indices, regions);
    scene
}

#[test]
fn a_plane_gizmo_lies_evenly_on_its_own_cut_face() {
    let Some(mut r) = support::renderer() else {
        return;
    };
    let p = phantom(&[plane_x()]);
    let ids = region_ids(&p);
    let outside = resect::render::encode_region_id(ids[&0]);
    let (lo, hi) = bounds(&p);
    // The inside (x < 0) hidden; look at the outside part's cut face from −x,
    // head-on and at a slant. Only the cut face counts: seen at a slant, the rest of
    // the outside part's surface lies beyond the organ's box as seen from the eye,
    // where the clipped gizmo rightly does not reach.
    for dir in [[-1.0, 0.05, 0.05], [-1.0, 0.5, 0.6]] {
        let cam = Camera::fit_from(lo, hi, dir, [0.0, 0.0, 1.0]);
        let scene = |gizmos: bool| {
            let view = View {
                hidden: RegionSet::side(0, true),
                tumours: false,
                gizmos,
                ..View::default()
            };
            build_scene(&p, &view, &[], Some(cam))
        };
        let mut frame = |scene| r.render_offscreen(&scene, 320, 240).unwrap();
        let (with, without) = (frame(scene(true)), frame(scene(false)));
        // Nothing lies in front of the cut face (the inside is hidden, tumours are
        // off, gizmos write no ids), so its pixels here are the same in `without`.
        let face = frame(cut_face_only(scene(false)));
        let mask: Vec<bool> = face.ids.iter().map(|&v| v == outside).collect();
        let (changed, region) = tinted(&with, &without, &mask, 4);
        assert!(
            region > 2500,
            "{dir:?}: the cut face is in view ({region} pixels)"
        );
        assert!(
            changed * 1000 >= region * 995,
            "{dir:?}: the gizmo tints only {changed} of {region} pixels of its cut face (z-fighting)"
        );
        // The gizmo is clipped to the organ's box: the background beyond it, such as
        // the image's corners, is not tinted.
        let background: Vec<bool> = without.ids.iter().map(|&v| v == ID_BACKGROUND).collect();
        let (tinted_bg, bg) = tinted(&with, &without, &background, 4);
        assert!(
            tinted_bg * 4 < bg,
            "{dir:?}: the gizmo tints {tinted_bg} of {bg} background pixels"
        );
        let (w, h) = (with.width as usize, with.height as usize);
        let corners = [0, w - 1, (h - 1) * w, h * w - 1];
        let corner_mask: Vec<bool> = (0..w * h).map(|i| corners.contains(&i)).collect();
        assert_eq!(tinted(&with, &without, &corner_mask, 4).0, 0, "{dir:?}");
    }
    support::assert_validation_clean(&r);
}

#[test]
fn the_client_hides_the_tumour_of_a_hidden_region() {
    use resect::app::client::{Client, ClientOptions};
    use resect::app::replay::{replay, ReplayOptions};
    use resect::app::scene::TUMOUR_COLOR;
    use resect::interact::pose_file::{PoseFile, PoseFileSource};
    use resect::interact::InputFrame;
    // Figure 1: a plane cut, one side hidden, a sphere around the big tumour,
    // partitioned and hidden. Replayed without drawing; the last scene is checked.
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sessions/figure1.poses");
    let file = PoseFile::read(&path).unwrap();
    let n: usize = resect::app::synth::SESSION_MESH
        .trim_start_matches("phantom:")
        .parse()
        .unwrap();
    let ph = phantom::generate(&phantom::PhantomParams { target_tets: n }).unwrap();
    let base = Partition::new(ph.mesh, Tolerances::default()).unwrap();
    let mut client = Client::new(base, ClientOptions::default());
    let mut source = PoseFileSource::new(file);
    replay(&mut client, &mut source, None, &ReplayOptions::default()).unwrap();
    let Tool::Sphere { center, radius } = client.plan().ops[1].tool.clone() else {
        panic!("figure 1's second operation is a sphere");
    };
    assert!(client
        .regions()
        .iter()
        .any(|r| r.visibility == resect::plan::Visibility::Hidden));
    let out = client.frame(
        &InputFrame {
            t: 1e6,
            ..InputFrame::default()
        },
        false,
    );
    let snapshot_tumour_tris: usize = client
        .snapshot()
        .tumours
        .iter()
        .map(|t| t.triangles.len())
        .sum();
    let mut drawn = 0;
    for (mesh, color) in &out.scene.extra {
        if color[..3] != TUMOUR_COLOR[..3] {
            continue;
        }
        for t in mesh.indices.chunks_exact(3) {
            drawn += 1;
            let c = [0, 1, 2].map(|a| {
                t.iter()
                    .map(|&v| mesh.positions[v as usize][a] as f64)
                    .sum::<f64>()
                    / 3.0
            });
            let d = (0..3)
                .map(|a| (c[a] - center[a]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(d > radius * 0.98, "a tumour triangle {d:.1} mm from the hidden sphere's centre (r = {radius:.1}) is drawn");
        }
    }
    assert!(
        drawn < snapshot_tumour_tris,
        "{drawn} of {snapshot_tumour_tris} tumour triangles drawn"
    );
}
