//! `resect xr` end to end on the test runtime (tools/xr-sim, loaded by the Khronos
//! loader through its manifest): the shipped sessions replayed through OpenXR give
//! the same plan, regions and volumes as headless replays, both eyes show the organ
//! and not the hidden regions, the runtime's own read-back agrees with the client's,
//! and faults (no runtime, failed session, focus loss, session loss, exit) end as a
//! user would expect.

mod support;
#[path = "support/xvfb.rs"]
mod xvfb;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

const EXE: &str = env!("CARGO_BIN_EXE_resect");

/// The test runtime's manifest, written by its build beside the binaries.
fn manifest() -> PathBuf {
    Path::new(EXE).parent().unwrap().join("xr-sim.json")
}

/// Whether the XR tests run here: a Vulkan device and the runtime's manifest (with
/// `RESECT_REQUIRE_GPU=1` a missing one fails the test).
fn xr_ready() -> bool {
    if support::renderer().is_none() {
        return false;
    }
    let ok = manifest().is_file();
    if !ok {
        let msg = format!(
            "{} is missing: build it with `cargo build -p xr-sim`",
            manifest().display()
        );
        assert!(
            !std::env::var("RESECT_REQUIRE_GPU").is_ok_and(|v| v == "1"),
            "RESECT_REQUIRE_GPU=1 but {msg}"
        );
        eprintln!("SKIPPED: {msg}");
    }
    ok
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("resect-xr-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn session(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/sessions")
        .join(name)
}

/// `resect xr` on xr-sim with `env` (XRSIM_* knobs) and `args`.
fn xr(env: &[(&str, &str)], args: &[&str]) -> Output {
    let mut c = Command::new(EXE);
    c.arg("xr")
        .args(args)
        .env("XR_RUNTIME_JSON", manifest())
        // Small views keep a whole session cheap on a CPU renderer.
        .env("XRSIM_VIEW_SIZE", "256")
        .env_remove("XR_ENABLE_API_LAYERS");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn ok(out: &Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "stdout: {}\nstderr: {stderr}",
        String::from_utf8_lossy(&out.stdout)
    );
    stderr
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The parts of a report that the session decides (not timings).
fn planned(rep: &Value) -> [(&'static str, Value); 4] {
    ["plan", "regions", "result", "view"].map(|k| (k, rep[k].clone()))
}

fn headless(session_file: &Path, dir: &Path) -> Value {
    let out = Command::new(EXE)
        .args(["replay", "--no-render", "--out"])
        .arg(dir)
        .arg(session_file)
        .output()
        .unwrap();
    ok(&out);
    json(&dir.join("report.json"))
}

/// Runs one shipped session both ways and checks what the issue asks.
fn check_session(name: &str, layers: bool) {
    let dir = scratch(&format!("{name}-{layers}"));
    let file = session(name);
    let replayed = headless(&file, &dir.join("replay"));
    let (client_dump, runtime_dump) = (dir.join("client"), dir.join("runtime"));
    std::fs::create_dir_all(&runtime_dump).unwrap();
    let mut env = vec![
        ("XRSIM_POSES", file.to_str().unwrap()),
        ("XRSIM_DUMP", runtime_dump.to_str().unwrap()),
        ("XRSIM_DUMP_EVERY", "120"),
    ];
    if layers {
        env.push(("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation"));
        env.push(("RESECT_VALIDATION", "1"));
    }
    let out = xr(
        &env,
        &[
            "phantom:50000",
            "--dump",
            client_dump.to_str().unwrap(),
            "--every",
            "120",
            "--out",
            dir.join("xr").to_str().unwrap(),
        ],
    );
    let stderr = ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    if layers {
        // The core validation layer prints what it finds to stdout.
        for bad in ["VUID", "Error", "ERROR"] {
            assert!(!stdout.contains(bad), "validation: {stdout}");
        }
    }
    assert!(
        stdout.contains("the XR session ended"),
        "{stdout}\n{stderr}"
    );
    let through_xr = json(&dir.join("xr/report.json"));
    assert_eq!(through_xr["session"]["depth_layer"], true);
    // The client-sync handshake is used, with and without the API layer between.
    let extensions = through_xr["session"]["extensions"].as_array().unwrap();
    assert!(
        extensions.iter().any(|e| e == "XR_RESECT_client_sync"),
        "{extensions:?}"
    );
    if layers {
        assert_eq!(through_xr["session"]["validation"]["errors"], 0, "{stderr}");
    }
    for ((k, a), (_, b)) in planned(&replayed).iter().zip(planned(&through_xr).iter()) {
        assert_eq!(a, b, "{name}: '{k}' differs between replay and xr");
    }
    assert!(through_xr["session"]["focused_frames"].as_u64().unwrap() > 100);
    check_dumps(name, &client_dump, &runtime_dump);
}

/// The depth the runtime received with an eye (xr-sim's dump: width, height, nearZ,
/// farZ, then f32 depths): it covers at least the organ's pixels, the rest is the far
/// plane, and what it covers lies where the organ and the devices are, 5 cm to 1.5 m
/// from the eye once linearised with the submitted near and far planes.
fn check_depth(what: &str, path: &Path, organ_pixels: usize) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{what}: {}: {e}", path.display()));
    let word = |i: usize| <[u8; 4]>::try_from(&bytes[4 * i..4 * i + 4]).unwrap();
    let (w, h) = (u32::from_le_bytes(word(0)), u32::from_le_bytes(word(1)));
    let (near, far) = (f32::from_le_bytes(word(2)), f32::from_le_bytes(word(3)));
    assert_eq!(bytes.len(), 16 + 4 * (w * h) as usize, "{what}");
    assert!(near > 0.0 && far > near, "{what}: near {near}, far {far}");
    let depths: Vec<f32> = (4..4 + (w * h) as usize)
        .map(|i| f32::from_le_bytes(word(i)))
        .collect();
    let covered: Vec<f32> = depths.iter().copied().filter(|&d| d < 1.0).collect();
    assert!(depths.iter().all(|d| (0.0..=1.0).contains(d)), "{what}");
    assert!(
        covered.len() >= organ_pixels,
        "{what}: {} pixels have depth",
        covered.len()
    );
    assert!(covered.len() < depths.len(), "{what}: no far plane left");
    for d in covered {
        let metres = near * far / (far - d * (far - near));
        assert!(
            (0.05..1.5).contains(&metres),
            "{what}: a surface {metres} m away"
        );
    }
}

/// Both eyes show the organ, hidden regions have no pixels, what the runtime read
/// back of the submitted layers is what the client read back, and each eye's depth
/// came with it.
fn check_dumps(name: &str, client: &Path, runtime: &Path) {
    let frames = json(&client.join("frames.json"));
    let frames = frames.as_array().unwrap();
    assert!(frames.len() >= 3, "{name}: {} frames dumped", frames.len());
    for f in frames {
        let n = f["frame"].as_u64().unwrap();
        let eyes = f["eyes"].as_array().unwrap();
        assert_eq!(eyes.len(), 2);
        let mut images = Vec::new();
        for (k, eye) in eyes.iter().enumerate() {
            let pixels = eye["region_pixels"].as_object().unwrap();
            let organ: u64 = pixels.values().map(|v| v.as_u64().unwrap()).sum();
            // The organ fills 1–4 % of a 256×256 view from where the head stands.
            assert!(
                organ > 500,
                "{name} frame {n} eye {k}: {organ} organ pixels"
            );
            for hidden in eye["hidden"].as_array().unwrap() {
                let h = hidden.as_str().unwrap();
                assert!(
                    pixels.get(h).is_none_or(|v| v.as_u64() == Some(0)),
                    "{name} frame {n} eye {k}: hidden region {h} drawn"
                );
            }
            let depth = runtime.join(format!("frame_{n:06}_eye{k}.depth"));
            check_depth(&format!("{name} frame {n} eye {k}"), &depth, organ as usize);
            let ours =
                resect::render::load_png_rgba(client.join(eye["file"].as_str().unwrap())).unwrap();
            let theirs =
                resect::render::load_png_rgba(runtime.join(format!("frame_{n:06}_eye{k}.png")))
                    .unwrap();
            assert!(
                ours == theirs,
                "{name} frame {n} eye {k}: the runtime saw another image"
            );
            images.push(ours);
        }
        // The eyes see the scene from two places.
        assert!(images[0] != images[1], "{name} frame {n}: both eyes alike");
    }
}

#[test]
fn figure1_through_openxr_equals_the_headless_replay() {
    if xr_ready() {
        check_session("figure1.poses", false);
    }
}

#[test]
fn figure7_through_openxr_equals_the_headless_replay() {
    if xr_ready() {
        check_session("figure7.poses", false);
    }
}

#[test]
fn panel_session_under_the_validation_layers_equals_the_headless_replay() {
    if xr_ready() {
        check_session("panel.poses", true);
    }
}

#[test]
fn without_a_runtime_the_error_says_so() {
    let dir = scratch("none");
    let out = Command::new(EXE)
        .args(["xr", "phantom:5000", "--out"])
        .arg(&dir)
        .env("XR_RUNTIME_JSON", dir.join("no-such-runtime.json"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no OpenXR runtime"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_failed_session_creation_is_a_clear_error() {
    if !xr_ready() {
        return;
    }
    let dir = scratch("fail");
    let out = xr(
        &[("XRSIM_FAIL_SESSION", "1")],
        &["phantom:5000", "--out", dir.to_str().unwrap()],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("xrCreateSession failed"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn focus_loss_pauses_input_and_the_plan_still_comes_out_the_same() {
    if !xr_ready() {
        return;
    }
    let dir = scratch("unfocus");
    let file = session("figure1.poses");
    let replayed = headless(&file, &dir.join("replay"));
    // Frames 3..40: the first 0.4 s of the session, before the first click.
    let out = xr(
        &[
            ("XRSIM_POSES", file.to_str().unwrap()),
            ("XRSIM_UNFOCUS", "3..40"),
        ],
        &["phantom:50000", "--out", dir.join("xr").to_str().unwrap()],
    );
    ok(&out);
    let rep = json(&dir.join("xr/report.json"));
    let s = &rep["session"];
    let (frames, focused) = (
        s["frames"].as_u64().unwrap(),
        s["focused_frames"].as_u64().unwrap(),
    );
    assert!(focused + 37 <= frames, "{focused} focused of {frames}");
    for ((k, a), (_, b)) in planned(&replayed).iter().zip(planned(&rep).iter()) {
        assert_eq!(a, b, "'{k}' differs after a focus loss");
    }
}

#[test]
fn session_loss_and_exit_requests_end_cleanly_keeping_the_plan() {
    if !xr_ready() {
        return;
    }
    let file = session("figure1.poses");
    for (knob, value, says) in [
        ("XRSIM_LOSE_AT", "900", "was lost"),
        ("XRSIM_EXIT_AFTER", "900", "the XR session ended"),
    ] {
        let dir = scratch(knob);
        let out = xr(
            &[("XRSIM_POSES", file.to_str().unwrap()), (knob, value)],
            &[
                "phantom:50000",
                "--op",
                "plane:0,0,0,1,0,0",
                "--out",
                dir.to_str().unwrap(),
            ],
        );
        ok(&out);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains(says), "{knob}: {stdout}");
        let rep = json(&dir.join("report.json"));
        let ops = rep["plan"]["operations"].as_array().unwrap();
        // The plan given on the command line is kept, with what the pen added.
        assert!(!ops.is_empty(), "{knob}: {rep}");
        assert_eq!(ops[0]["op"], "plane:0.0,0.0,0.0,1.0,0.0,0.0", "{knob}");
        let frames = rep["session"]["frames"].as_u64().unwrap();
        assert!((850..=960).contains(&frames), "{knob}: {frames} frames");
    }
}

#[test]
fn resect_alone_picks_xr_when_a_runtime_is_active_and_the_mirror_otherwise() {
    let dir = scratch("default");
    // No runtime, no display: the mirror is chosen, and says why it cannot open.
    let out = Command::new(EXE)
        .current_dir(&dir)
        .env("XR_RUNTIME_JSON", dir.join("none.json"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stdout.contains("starting the desktop mirror"), "{stdout}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    if !xr_ready() {
        return;
    }
    let out = Command::new(EXE)
        .current_dir(&dir)
        .env("XR_RUNTIME_JSON", manifest())
        .env("XRSIM_EXIT_AFTER", "20")
        .output()
        .unwrap();
    ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("starting the head-mounted mode"),
        "{stdout}"
    );
    assert!(dir.join("out/xr/report.json").is_file());
}

/// Pixels of a screenshot's `w`×`h` top-left window that differ from the window's
/// corner (its clear colour), or 0 while no window is drawn there (the root is black).
fn drawn_pixels(shot: &Path, w: u32, h: u32) -> usize {
    let Ok((sw, sh, px)) = resect::render::load_png_rgba(shot) else {
        return 0;
    };
    let at = |x: u32, y: u32| &px[((y * sw + x) * 4) as usize..((y * sw + x) * 4 + 3) as usize];
    let corner = at(1, 1).to_vec();
    if corner == [0, 0, 0] {
        return 0;
    }
    let (w, h) = (w.min(sw), h.min(sh));
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            at(x, y)
                .iter()
                .zip(&corner)
                .any(|(a, b)| a.abs_diff(*b) > 8)
        })
        .count()
}

#[test]
fn the_mirror_window_shows_the_left_eye_while_the_headset_draws() {
    if !xr_ready() {
        return;
    }
    let Some(x) = xvfb::start_xvfb() else {
        return;
    };
    let dir = scratch("mirror");
    let log = |name: &str| std::fs::File::create(dir.join(name)).unwrap();
    let mut child = Command::new(EXE)
        .args(["xr", "phantom:50000", "--mirror", "--out"])
        .arg(dir.join("xr"))
        .env("XR_RUNTIME_JSON", manifest())
        .env("XRSIM_VIEW_SIZE", "256")
        .env("XRSIM_POSES", session("figure1.poses"))
        .env("RESECT_VALIDATION", "1")
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("XR_ENABLE_API_LAYERS")
        .stdout(log("stdout"))
        .stderr(log("stderr"))
        .spawn()
        .unwrap();
    // Screenshots of the X display while the session runs, until one shows the scene
    // in the window (at the top left: Xvfb has no window manager).
    let shot = dir.join("shot.png");
    let mut drawn = 0;
    while drawn == 0 && child.try_wait().unwrap().is_none() {
        std::thread::sleep(std::time::Duration::from_millis(400));
        let target = PathBuf::from(format!("PNG32:{}", shot.display()));
        if resect::render::screenshot_x11(&x.display, &target).is_ok() {
            drawn = drawn_pixels(&shot, 800, 600);
        }
    }
    let status = child.wait().unwrap();
    let stdout = std::fs::read_to_string(dir.join("stdout")).unwrap();
    let stderr = std::fs::read_to_string(dir.join("stderr")).unwrap();
    assert_eq!(status.code(), Some(0), "{stdout}\n{stderr}");
    // The organ and the devices cover a part of the window, not a stray pixel or two.
    assert!(
        drawn > 800 * 600 / 200,
        "{drawn} pixels drawn in the mirror"
    );
    let rep = json(&dir.join("xr/report.json"));
    let s = &rep["session"];
    assert_eq!(s["mirror"]["platform"], "xlib", "{s}");
    assert_eq!(s["mirror"]["frames"], s["rendered_frames"], "{s}");
    assert_eq!(s["validation"]["errors"], 0, "{stderr}");
}
