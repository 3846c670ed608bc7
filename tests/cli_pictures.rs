//! `resect render` and friends as a user runs them: option errors name the option and
//! what was expected, the pictures show what was asked (region-id pixel counts from
//! `--ids`), and a reader that closes the pipe early gets no panic.

mod support;
#[path = "support/xvfb.rs"]
mod xvfb;

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

const EXE: &str = env!("CARGO_BIN_EXE_resect");

/// A fresh directory for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("resect-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn resect(args: &[&str]) -> Output {
    Command::new(EXE).args(args).output().unwrap()
}

/// Asserts that the command failed with exit code 1 (not a panic's 101, not clap's
/// 2) and that stderr names every one of `needles`.
fn assert_fails_saying(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "expected '{n}' in: {stderr}");
    }
}

/// Whether the GPU tests run here (see `support::renderer`).
fn gpu() -> bool {
    support::renderer().is_some()
}

/// Three planes: x = 0 (inside x < 0), y = 0 and z = 0.
const THREE_OPS: [&str; 6] = [
    "--op",
    "plane:0,0,0,1,0,0",
    "--op",
    "plane:0,0,0,0,1,0",
    "--op",
    "plane:0,0,0,0,0,1",
];

#[test]
fn patterns_of_the_wrong_length_are_refused_before_any_work() {
    // These fail before the renderer starts, so they need no GPU.
    for (option, pattern, len) in [
        ("--hide", "1", "1 characters"),
        ("--hide", "1000", "4 characters"),
        ("--ghost", "xxxx1", "5 characters"),
        ("--hide", "", "0 characters"),
    ] {
        let mut args = vec!["render", "--phantom-tets", "5000"];
        args.extend(THREE_OPS);
        let opt = format!("{option}={pattern}");
        args.push(&opt);
        let out = resect(&args);
        assert_fails_saying(&out, &[&format!("{option} '{pattern}'"), len, "expected 3"]);
    }
    // The mirror and the recorder share the options and the check (the window is
    // never opened).
    for cmd in ["mirror", "record"] {
        let mut args = vec![cmd, "--op", "plane:0,0,0,1,0,0", "--hide", "10"];
        if cmd == "record" {
            args.extend(["--out", "unused.poses"]);
        }
        let out = resect(&args);
        assert_fails_saying(&out, &["--hide '10'", "2 characters, expected 1"]);
    }
    let out = resect(&["render", "--phantom-tets", "5000", "--hide", "1"]);
    assert_fails_saying(&out, &["--hide '1'", "no operations"]);
}

#[test]
fn size_and_camera_errors_name_the_option() {
    for (size, what) in [
        ("1x", "height ''"),
        ("x5", "width ''"),
        ("0x10", "width '0'"),
        ("12", "expected WxH"),
    ] {
        let out = resect(&["render", &format!("--size={size}")]);
        assert_fails_saying(&out, &[&format!("--size {size}"), what]);
    }
    let out = resect(&["render", "--camera=1,2,3,1,2,3"]);
    assert_fails_saying(&out, &["--camera 1,2,3,1,2,3", "same point"]);
    let out = resect(&["render", "--camera=1,2,3"]);
    assert_fails_saying(&out, &["--camera 1,2,3", "six numbers"]);
    let out = resect(&["replay", "missing.poses", "--size", "7x"]);
    assert_fails_saying(&out, &["--size 7x", "height ''"]);
    let Some(renderer) = support::renderer() else {
        return;
    };
    // Beyond the device's limit per side, and beyond the memory it may take.
    let out = resect(&["render", "--size", "100000x10"]);
    assert_fails_saying(&out, &["--size 100000x10", "each side must be 1..="]);
    // A square a little over the frame budget (about 110 bytes per pixel); 29 GB at
    // 16384² on the 23 GB machines CI runs on.
    let allowed = renderer.frame_memory_allowed() as f64;
    let side = (allowed * 1.2 / 110.0).sqrt().ceil() as u32;
    if side <= 16384 {
        let size = format!("{side}x{side}");
        let out = resect(&["render", "--size", &size]);
        assert_fails_saying(&out, &[&format!("--size {size}"), "GB, more than the"]);
    } else {
        eprintln!("NOTE: {allowed:.0} bytes per frame allowed: no legal size is too large here");
    }
}

/// Runs `resect render` on the 20,000-tet phantom with `args`, writing `stem.png` and
/// `stem.json` (the `--ids` counts) in `dir`; returns the PNG's path and the counts.
fn render_to(
    dir: &std::path::Path,
    stem: &str,
    args: &[&str],
) -> (PathBuf, serde_json::Map<String, serde_json::Value>) {
    let (png, ids) = (
        dir.join(format!("{stem}.png")),
        dir.join(format!("{stem}.json")),
    );
    let out = Command::new(EXE)
        .args(["render", "--phantom-tets", "20000"])
        .args(args)
        .arg("--out")
        .arg(&png)
        .arg("--ids")
        .arg(&ids)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&ids).unwrap()).unwrap();
    (png, v.as_object().unwrap().clone())
}

/// Runs `resect render` with `args` on the 20,000-tet phantom at 200×150 and returns
/// the `--ids` counts.
fn render_ids(name: &str, args: &[&str]) -> serde_json::Map<String, serde_json::Value> {
    let dir = scratch(name);
    let (_, counts) = render_to(&dir, "out", &[&["--size", "200x150"], args].concat());
    std::fs::remove_dir_all(&dir).unwrap();
    counts
}

fn n(counts: &serde_json::Map<String, serde_json::Value>, key: &str) -> u64 {
    counts[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} in {counts:?}"))
}

#[test]
fn a_pattern_that_matches_no_region_is_an_error() {
    if !gpu() {
        return;
    }
    // Inside op 0 is x < 0, inside op 1 is x > 50: no region is inside both.
    let out = resect(&[
        "render",
        "--phantom-tets",
        "5000",
        "--op",
        "plane:0,0,0,1,0,0",
        "--op",
        "plane:50,0,0,-1,0,0",
        "--ghost",
        "11",
        "--out",
        "/dev/null",
    ]);
    assert_fails_saying(&out, &["--ghost '11' matches no region", "00", "01", "10"]);
}

#[test]
fn the_mirror_warns_about_a_pattern_that_matches_no_region() {
    let Some(x) = xvfb::start_xvfb() else {
        return;
    };
    let out = Command::new(EXE)
        .env("DISPLAY", &x.display)
        .args(["mirror", "--frames", "120", "--phantom-tets", "5000"])
        .args(["--op", "plane:0,0,0,1,0,0", "--op", "plane:50,0,0,-1,0,0"])
        .args(["--ghost", "11", "--hide", "0x"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("--ghost '11' matches no region"),
        "{stderr}"
    );
    assert!(!stderr.contains("--hide '0x'"), "{stderr}");
}

#[test]
fn the_camera_option_sees_the_organ_from_far_away() {
    if !gpu() {
        return;
    }
    let c = render_ids(
        "far",
        &["--op", "plane:0,0,0,1,0,0", "--camera=-6.6,0,700,-6.6,0,0"],
    );
    assert!(n(&c, "0") > 300 && n(&c, "1") > 300, "{c:?}");
}

#[test]
fn hidden_regions_take_their_tumours_and_vessels_with_them() {
    if !gpu() {
        return;
    }
    let all = 200 * 150;
    for option in ["--hide", "--ghost"] {
        let c = render_ids(option, &["--op", "plane:0,0,0,1,0,0", option, "x"]);
        assert_eq!(
            (n(&c, "0"), n(&c, "1"), n(&c, "extra")),
            (0, 0, 0),
            "{option}: {c:?}"
        );
        assert_eq!(n(&c, "background"), all);
    }
    let shown = render_ids("shown", &["--op", "plane:0,0,0,1,0,0"]);
    assert!(n(&shown, "0") > 1000 && n(&shown, "1") > 1000, "{shown:?}");
}

#[test]
fn a_tall_picture_holds_the_whole_organ() {
    if !gpu() {
        return;
    }
    let dir = scratch("tall");
    let png = dir.join("tall.png");
    let out = Command::new(EXE)
        .args([
            "render",
            "--phantom-tets",
            "20000",
            "--size",
            "120x480",
            "--out",
        ])
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (w, h, rgba) = read_png(&png);
    assert_eq!((w, h), (120, 480));
    let (w, h) = (w as usize, h as usize);
    let px = |x: usize, y: usize| &rgba[4 * (y * w + x)..4 * (y * w + x) + 4];
    let background = px(0, 0).to_vec();
    // The border is background all round; the organ is in the middle.
    for y in 0..h {
        assert_eq!(px(0, y), &background[..], "left edge, row {y}");
        assert_eq!(px(w - 1, y), &background[..], "right edge, row {y}");
    }
    assert_ne!(px(w / 2, h / 2), &background[..]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Width, height and RGBA bytes of a PNG file.
fn read_png(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut rgba = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut rgba).unwrap();
    (info.width, info.height, rgba)
}

#[test]
fn pictures_have_the_size_asked_for_and_a_legend_where_it_fits() {
    if !gpu() {
        return;
    }
    let dir = scratch("legend");
    let picture = |size: &str, legend: bool| {
        let mut args = vec!["--op", "plane:0,0,0,1,0,0", "--ghost", "1", "--size", size];
        if !legend {
            args.push("--no-legend");
        }
        let (png, counts) = render_to(&dir, &format!("{size}-{legend}"), &args);
        let total: u64 = counts.values().map(|v| v.as_u64().unwrap()).sum();
        let (w, h, rgba) = read_png(&png);
        assert_eq!(
            total,
            u64::from(w) * u64::from(h),
            "{size}: every pixel counted once"
        );
        (w, h, rgba)
    };
    // An odd size, exactly; the legend (two regions) in its corner, nothing else
    // changed.
    let (w, h, with) = picture("723x411", true);
    assert_eq!((w, h), (723, 411));
    let (_, _, without) = picture("723x411", false);
    let [x0, y0, x1, y1] = resect::app::legend::legend_rect(2, (w, h)).unwrap();
    let mut in_legend = 0;
    for (i, (a, b)) in with.chunks(4).zip(without.chunks(4)).enumerate() {
        let (x, y) = ((i as u32 % w) as f32, (i as u32 / w) as f32);
        let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
        if a != b {
            assert!(inside, "pixel ({x}, {y}) outside the legend changed");
            in_legend += 1;
        }
    }
    assert!(
        in_legend as f32 > 0.5 * (x1 - x0) * (y1 - y0),
        "{in_legend} legend pixels"
    );
    // Too small for the text: no legend at all.
    let (w, h, small) = picture("500x300", true);
    assert_eq!((w, h), (500, 300));
    assert_eq!(
        small,
        picture("500x300", false).2,
        "a 500x300 picture has no legend"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_default_view_shows_both_sides_of_each_cut() {
    if !gpu() {
        return;
    }
    // THREE_OPS cut across x, y and z; every one of their sides is in the picture.
    let c = render_ids("sides", &THREE_OPS);
    for k in 0..3 {
        let side = |bit: char| -> u64 {
            c.iter()
                .filter(|(code, _)| code.len() == 3 && code.chars().nth(k) == Some(bit))
                .map(|(_, v)| v.as_u64().unwrap())
                .sum()
        };
        assert!(side('0') > 0 && side('1') > 0, "op {k}: {c:?}");
    }
    // The direction is an option too; straight from the front the back of the z cut
    // is hidden.
    let front = render_ids(
        "front",
        &[&THREE_OPS[..], &["--look-from", "0,0,1"]].concat(),
    );
    let back: u64 = ["001", "011", "101", "111"]
        .iter()
        .map(|k| n(&front, k))
        .sum();
    assert_eq!(back, 0, "{front:?}");
    let out = resect(&["render", "--look-from", "0,0,0"]);
    assert_fails_saying(&out, &["--look-from 0,0,0", "zero"]);
    let out = resect(&["render", "--look-from", "0,1,0,0,2,0"]);
    assert_fails_saying(&out, &["--look-from 0,1,0,0,2,0", "up direction"]);
}

/// Runs `resect args` with its stdout a pipe whose reading end is closed at once (as
/// `| head -1` does once it has its line; closing before the first write makes the
/// write fail every time, not only when the pipe's buffer is full). The command must
/// finish without a panic, with exit code 0.
fn assert_survives_closed_pipe(args: &[&str]) {
    let mut child = Command::new(EXE)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
}

#[test]
fn commands_survive_a_reader_that_stops_early() {
    let dir = scratch("pipe");
    let mesh = dir.join("phantom.vtu");
    let mesh = mesh.to_str().unwrap();
    let made = resect(&["mesh", "phantom", "--tets", "5000", "--out", mesh]);
    assert!(made.status.success());
    assert_survives_closed_pipe(&["mesh", "info", mesh]);
    assert_survives_closed_pipe(&["mesh", "info", "--json", mesh]);
    assert_survives_closed_pipe(&["partition", mesh, "--op", "plane:0,0,0,1,0,0"]);
    if gpu() {
        let png = dir.join("pipe.png");
        let ids = dir.join("pipe.json");
        let (png, ids) = (png.to_str().unwrap(), ids.to_str().unwrap());
        let args = [
            "render",
            mesh,
            "--op",
            "plane:0,0,0,1,0,0",
            "--size",
            "64x48",
        ];
        let mut all = args.to_vec();
        all.extend(["--out", png, "--ids", ids]);
        assert_survives_closed_pipe(&all);
        // The command still finished its files.
        assert!(std::fs::metadata(png).unwrap().len() > 0);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(ids).unwrap()).unwrap();
        assert!(v["0"].as_u64().unwrap() > 0, "{v}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_tool_fails_before_the_mesh_is_built() {
    // A 2M-tet phantom would take seconds to build: the tool is checked first, so the
    // phantom's build line never appears.
    for cmd in [
        &["partition", "--phantom-tets", "2000000"][..],
        &["render", "--phantom-tets", "2000000", "--out", "/dev/null"][..],
    ] {
        let mut args = cmd.to_vec();
        args.extend(["--op", "sphere:0,0,0,1e200"]);
        let out = resect(&args);
        assert_fails_saying(&out, &["out of range"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !err.contains("phantom:"),
            "{cmd:?}: the mesh was built first: {err}"
        );
    }
}

/// The real liver sample's mesh and one of its veins.
fn sample(rel: &str) -> String {
    format!("{}/assets/liver-spl/{rel}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn surfaces_are_drawn_inside_the_regions_they_lie_in() {
    if !gpu() {
        return;
    }
    // A bad surface fails, naming the option and the file, before the mesh is loaded.
    let out = resect(&["render", "--surface", "no-such-vein.ply"]);
    assert_fails_saying(&out, &["--surface", "no-such-vein.ply"]);
    let (mesh, ivc) = (sample("liver_50k.msh"), sample("vessels/ivc.ply"));
    // Seen from straight above the centre (+Z in the sample's RAS coordinates, far
    // enough that neither side hides the other), the vena cava stands out of the
    // liver's top, on the inside (x < 58) of the plane.
    let plane = [
        mesh.as_str(),
        "--op",
        "plane:58,12,0,1,0,0",
        "--camera=58.3,11.5,500,58.3,11.5,0",
    ];
    let with_vein = |more: &[&str]| {
        let mut args = plane.to_vec();
        args.extend(["--surface", ivc.as_str()]);
        args.extend(more);
        render_ids("vein", &args)
    };
    let without = render_ids("no-vein", &plane);
    let shown = with_vein(&[]);
    assert_eq!(n(&without, "extra"), 0, "{without:?}");
    assert!(n(&shown, "extra") > 100, "{shown:?}");
    // Hidden or ghosted with the region it lies in; the other region is untouched.
    for option in ["--hide", "--ghost"] {
        let c = with_vein(&[option, "1"]);
        assert_eq!(n(&c, "extra"), 0, "{option}: {c:?}");
        assert_eq!(n(&c, "0"), n(&shown, "0"), "{option}: {c:?}");
    }
    let other_hidden = with_vein(&["--hide", "0"]);
    assert_eq!(n(&other_hidden, "extra"), n(&shown, "extra"));
}

#[test]
fn camera_up_direction_is_checked() {
    let out = resect(&["render", "--camera=0,0,10,0,0,0,0,0,1"]);
    assert_fails_saying(&out, &["--camera 0,0,10,0,0,0,0,0,1", "up direction"]);
    let out = resect(&["render", "--camera=0,0,10,0,0,0,1,2"]);
    assert_fails_saying(&out, &["six numbers", "nine"]);
}

#[test]
fn version_names_the_commit() {
    let out = resect(&["--version"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let git = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned());
    let commit = git.unwrap_or_else(|| "unknown".into());
    assert_eq!(
        text.trim(),
        format!("resect {} (commit {commit})", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn errors_say_each_cause_once_and_logs_have_no_colour_in_a_pipe() {
    let out = resect(&["mesh", "info", "no-such-dir/liver.msh"]);
    assert_fails_saying(&out, &["no-such-dir/liver.msh"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        stderr.matches("No such file or directory").count(),
        1,
        "{stderr}"
    );
    let out = resect(&[
        "partition",
        "--phantom-tets",
        "5000",
        "--op",
        "plane:0,0,0,1,0,0",
    ]);
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("phantom:"),
        "the log line is there: {stderr}"
    );
    assert!(
        !stderr.contains('\u{1b}'),
        "no ANSI escapes off a terminal: {stderr:?}"
    );
}

/// The cut surface takes the colour of its distance to the nearest tumour: a box
/// organ 40 mm wide with a ball tumour of radius 6 mm whose centre lies 9 mm below
/// the cut z = 23, seen from above with bands at 10 and 20 mm. The face is red over
/// the ball (3 to 5 mm away, by the ball's tets), yellow around it and green in the
/// corners (24 mm and more); the id buffer counts the face as its region either way.
#[test]
fn the_cut_surface_is_coloured_by_its_distance_to_the_tumour() {
    if !gpu() {
        return;
    }
    let dir = scratch("cut-colors");
    let mut mesh = resect::mesh::grid::box_mesh([20, 20, 20], [0.0; 3], [40.0; 3]);
    for t in 0..mesh.tets.len() {
        let inside = mesh.tets[t]
            .iter()
            .all(|&v| resect::geom::dist(mesh.positions[v as usize], [20.0, 20.0, 14.0]) <= 6.0);
        if inside {
            mesh.materials[t] = 2;
        }
    }
    let file = dir.join("ball.vtu");
    resect::mesh::io::write_tet_mesh(&file, &mesh, Default::default()).unwrap();
    let view = [
        file.to_str().unwrap(),
        "--op",
        "plane:0,0,23,0,0,1",
        "--hide",
        "0",
        "--camera",
        "20,20,95,20,20,23",
        "--size",
        "300x300",
        "--no-legend",
    ];
    let (png, ids) = render_to(
        &dir,
        "bands",
        &[&view[..], &["--cut-colors", "10,20"]].concat(),
    );
    let (plain_png, plain_ids) =
        render_to(&dir, "plain", &[&view[..], &["--no-cut-colors"]].concat());
    assert_eq!(ids, plain_ids, "the bands count as their region");
    // Pixels of each band, by colour (under the plane's translucent gizmo), with
    // their mean distance from the image centre.
    let band_of = |[r, g, b]: [f64; 3]| {
        if r > g + 20.0 && r > b + 5.0 {
            Some(0)
        } else if r > 150.0 && g > r && r > b + 10.0 {
            Some(1)
        } else if g > r + 50.0 && g > b + 10.0 {
            Some(2)
        } else {
            None
        }
    };
    let bands = |path: &std::path::Path| {
        let (w, h, rgba) = read_png(path);
        let mut out = [(0usize, 0.0f64); 3];
        for (i, px) in rgba.chunks_exact(4).enumerate() {
            let Some(band) = band_of([px[0], px[1], px[2]].map(f64::from)) else {
                continue;
            };
            let (x, y) = ((i as u32 % w) as f64, (i as u32 / w) as f64);
            let d = ((x - w as f64 / 2.0).powi(2) + (y - h as f64 / 2.0).powi(2)).sqrt();
            out[band].0 += 1;
            out[band].1 += d;
        }
        out.map(|(n, d)| (n, if n > 0 { d / n as f64 } else { 0.0 }))
    };
    let [red, yellow, green] = bands(&png);
    assert!(
        red.0 > 500 && yellow.0 > 500 && green.0 > 50,
        "{red:?} {yellow:?} {green:?}"
    );
    assert!(
        red.1 < yellow.1 && yellow.1 < green.1,
        "bands out of order: {red:?} {yellow:?} {green:?}"
    );
    // Just off the centre (where the plane's gizmo marks its point): red.
    let (w, h, rgba) = read_png(&png);
    let near = &rgba[4 * (w * (h / 2 - h / 10) + w / 2) as usize..][..3];
    let near = [near[0], near[1], near[2]].map(f64::from);
    assert_eq!(
        band_of(near),
        Some(0),
        "the face over the ball is red: {near:?}"
    );
    let plain = bands(&plain_png);
    assert_eq!(
        plain.map(|b| b.0)[..],
        [0, 0, 0],
        "no bands without cut colours"
    );
    // Thresholds are checked before any work.
    let out = resect(&["render", "--cut-colors", "10,5"]);
    assert_fails_saying(&out, &["--cut-colors 10,5", "0 < NEAR < FAR"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
