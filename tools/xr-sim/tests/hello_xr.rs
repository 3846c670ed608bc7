//! An outside client against the built runtime through the real Khronos loader:
//! the Khronos sample `hello_xr -g Vulkan2` (and `-g Vulkan`) (Debian `libopenxr-utils`), with
//! and without the core validation layer.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `target/<profile>`, where the library and the manifest (build.rs) are.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/hello_xr-<hash>
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .to_path_buf()
}

fn manifest() -> PathBuf {
    let path = profile_dir().join("xr-sim.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (written by tools/xr-sim/build.rs)", path.display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("manifest is JSON");
    assert_eq!(json["file_format_version"], "1.0.0");
    let library = PathBuf::from(
        json["runtime"]["library_path"]
            .as_str()
            .expect("library_path"),
    );
    assert!(library.is_absolute(), "{}", library.display());
    assert!(library.exists(), "{} does not exist", library.display());
    path
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("xr-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// How a run of hello_xr ends.
enum Stop {
    /// Close its standard input after this many seconds (it quits then).
    StdinAfter(u64),
    /// Keep standard input open: the runtime must end the session.
    ByRuntime,
}

/// Runs `hello_xr -g <graphics> -v` with `env`; fails the test if it is still
/// running 30 s after it should have stopped. Returns (success, output).
fn run_hello_xr(
    graphics: &str,
    dir: &Path,
    env: &[(&str, OsString)],
    stop: Stop,
) -> (bool, String) {
    let found = Command::new("sh")
        .args(["-c", "command -v hello_xr"])
        .output()
        .expect("sh");
    assert!(
        found.status.success(),
        "hello_xr is not installed (apt-get install libopenxr-utils; tools/deps.sh lists it)"
    );
    let log = dir.join("hello_xr.log");
    let file = std::fs::File::create(&log).expect("log file");
    let mut cmd = Command::new("hello_xr");
    cmd.args(["-g", graphics, "-v"])
        .env("XR_RUNTIME_JSON", manifest())
        .env_remove("XR_ENABLE_API_LAYERS")
        .stdin(Stdio::piped())
        .stdout(file.try_clone().expect("log file"))
        .stderr(file);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("start hello_xr");
    let mut stdin = child.stdin.take();
    let started = Instant::now();
    let close_at = match stop {
        Stop::StdinAfter(s) => Some(Duration::from_secs(s)),
        Stop::ByRuntime => None,
    };
    let deadline = close_at.unwrap_or(Duration::ZERO) + Duration::from_secs(30);
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for hello_xr") {
            break status;
        }
        if close_at.is_some_and(|t| started.elapsed() >= t) {
            stdin = None;
        }
        if started.elapsed() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "hello_xr did not stop:\n{}",
                std::fs::read_to_string(&log).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    drop(stdin);
    (
        status.success(),
        std::fs::read_to_string(&log).expect("log"),
    )
}

fn rgba(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(
        std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    );
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png data");
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// The runtime's own dump shows hello_xr's scene: many frames, both eyes, a
/// background and coloured cubes, and the eyes differ (stereo).
fn check_frames(dump: &Path, output: &str) {
    let names: Vec<String> = std::fs::read_dir(dump)
        .expect("dump dir")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let frames = names.iter().filter(|n| n.ends_with("_eye0.png")).count();
    assert!(
        frames >= 3,
        "only {frames} dumped frames: {names:?}\n{output}"
    );
    let (w, h, left) = rgba(&dump.join("frame_000020_eye0.png"));
    let (_, _, right) = rgba(&dump.join("frame_000020_eye1.png"));
    assert_eq!((w, h), (640, 640));
    let colours: std::collections::HashSet<&[u8]> = left.chunks_exact(4).collect();
    assert!(
        colours.len() >= 3,
        "the left eye shows {} colours",
        colours.len()
    );
    let background = left[..4].to_vec();
    let drawn = left
        .chunks_exact(4)
        .filter(|p| *p != background.as_slice())
        .count();
    assert!(
        drawn > 1000,
        "only {drawn} pixels differ from the background"
    );
    assert_ne!(left, right, "both eyes got the same image");
}

const LAYER: &str = "XR_APILAYER_LUNARG_core_validation";

/// The runtime's knobs for a run: dump every `every` frames into `dir/dump`.
fn dump_env(dir: &Path, every: &'static str) -> (PathBuf, Vec<(&'static str, OsString)>) {
    let dump = dir.join("dump");
    (
        dump.clone(),
        vec![
            ("XRSIM_DUMP", dump.into_os_string()),
            ("XRSIM_DUMP_EVERY", every.into()),
        ],
    )
}

fn assert_layer_silent(output: &str) {
    assert!(
        output.contains("Core Validation output type"),
        "the layer did not load:\n{output}"
    );
    for bad in ["VALID_ERROR", "VALID_WARNING", "VUID-"] {
        assert!(!output.contains(bad), "the layer reported {bad}:\n{output}");
    }
}

const FOCUSED: &str = "XR_SESSION_STATE_VISIBLE->XR_SESSION_STATE_FOCUSED";

#[test]
fn hello_xr_reaches_focused_renders_and_exits_cleanly() {
    let dir = scratch("hello");
    let (dump, env) = dump_env(&dir, "10");
    let (ok, output) = run_hello_xr("Vulkan2", &dir, &env, Stop::StdinAfter(5));
    assert!(ok, "hello_xr failed:\n{output}");
    assert!(output.contains("Instance RuntimeName=xr-sim"), "{output}");
    assert!(output.contains(FOCUSED), "{output}");
    check_frames(&dump, &output);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn hello_xr_under_the_core_validation_layer_reports_nothing() {
    let dir = scratch("validated");
    let (dump, mut env) = dump_env(&dir, "10");
    env.push(("XR_ENABLE_API_LAYERS", LAYER.into()));
    let (ok, output) = run_hello_xr("Vulkan2", &dir, &env, Stop::StdinAfter(5));
    assert!(ok, "hello_xr failed:\n{output}");
    assert!(output.contains(FOCUSED), "{output}");
    assert_layer_silent(&output);
    check_frames(&dump, &output);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn hello_xr_on_vulkan_enable_v1() {
    // XR_KHR_vulkan_enable: the application makes its own instance and device
    // with the (empty) extension lists the runtime names.
    let dir = scratch("enable1");
    let (dump, mut env) = dump_env(&dir, "10");
    env.push(("XR_ENABLE_API_LAYERS", LAYER.into()));
    let (ok, output) = run_hello_xr("Vulkan", &dir, &env, Stop::StdinAfter(4));
    assert!(ok, "hello_xr failed:\n{output}");
    assert!(output.contains(FOCUSED), "{output}");
    assert_layer_silent(&output);
    check_frames(&dump, &output);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn hello_xr_replays_a_pose_file_and_exits_when_the_runtime_ends_the_session() {
    let dir = scratch("poses");
    let (dump, mut env) = dump_env(&dir, "5");
    let poses = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tap.poses");
    env.push(("XRSIM_POSES", poses.into_os_string()));
    env.push(("XR_ENABLE_API_LAYERS", LAYER.into()));
    let (ok, output) = run_hello_xr("Vulkan2", &dir, &env, Stop::ByRuntime);
    assert!(ok, "hello_xr failed:\n{output}");
    assert_layer_silent(&output);
    let states: Vec<&str> = output
        .lines()
        .filter_map(|l| l.split("XrEventDataSessionStateChanged: state ").nth(1))
        .collect();
    let wanted = [
        "XR_SESSION_STATE_FOCUSED->XR_SESSION_STATE_VISIBLE",
        "XR_SESSION_STATE_VISIBLE->XR_SESSION_STATE_SYNCHRONIZED",
        "XR_SESSION_STATE_SYNCHRONIZED->XR_SESSION_STATE_STOPPING",
        "XR_SESSION_STATE_STOPPING->XR_SESSION_STATE_IDLE",
        "XR_SESSION_STATE_IDLE->XR_SESSION_STATE_EXITING",
    ];
    for w in wanted {
        assert!(
            states.iter().any(|s| s.starts_with(w)),
            "no {w} in {states:?}"
        );
    }
    // The file ends at 0.3 s: frames 0..=27 are rendered, frame 28 asks to stop.
    let last = dump.join("frame_000025_eye0.png");
    assert!(last.exists(), "{} missing", last.display());
    assert!(!dump.join("frame_000030_eye0.png").exists());
    check_frames(&dump, &output);
    let _ = std::fs::remove_dir_all(&dir);
}
