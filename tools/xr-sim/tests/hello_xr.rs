//! An outside client against the built runtime through the real Khronos loader:
//! the Khronos sample `hello_xr -g Vulkan2` (and `-g Vulkan`) (Debian `libopenxr-utils`), with
//! and without the core validation layer.

use std::path::{Path, PathBuf};
use std::process::Command;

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

/// Runs hello_xr for about `seconds` with its standard input held open (it
/// quits when standard input ends); returns (success, output).
fn run_hello_xr(graphics: &str, dump: &Path, layers: Option<&str>, seconds: u32) -> (bool, String) {
    let found = Command::new("sh")
        .args(["-c", "command -v hello_xr"])
        .output()
        .expect("sh");
    assert!(
        found.status.success(),
        "hello_xr is not installed (apt-get install libopenxr-utils; tools/deps.sh lists it)"
    );
    let script = format!(
        "sleep {seconds} | timeout -s INT {} hello_xr -g {graphics} -v",
        seconds + 20
    );
    let mut cmd = Command::new("sh");
    cmd.args(["-c", &script])
        .env("XR_RUNTIME_JSON", manifest())
        .env("XRSIM_DUMP", dump)
        .env("XRSIM_DUMP_EVERY", "20")
        .env_remove("XR_ENABLE_API_LAYERS");
    if let Some(l) = layers {
        cmd.env("XR_ENABLE_API_LAYERS", l);
    }
    let out = cmd.output().expect("run hello_xr");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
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

#[test]
fn hello_xr_reaches_focused_renders_and_exits_cleanly() {
    let dump = scratch("hello");
    let (ok, output) = run_hello_xr("Vulkan2", &dump, None, 5);
    assert!(ok, "hello_xr failed:\n{output}");
    assert!(output.contains("Instance RuntimeName=xr-sim"), "{output}");
    assert!(
        output.contains("XR_SESSION_STATE_VISIBLE->XR_SESSION_STATE_FOCUSED"),
        "{output}"
    );
    check_frames(&dump, &output);
    let _ = std::fs::remove_dir_all(&dump);
}

#[test]
fn hello_xr_under_the_core_validation_layer_reports_nothing() {
    let dump = scratch("validated");
    let (ok, output) = run_hello_xr(
        "Vulkan2",
        &dump,
        Some("XR_APILAYER_LUNARG_core_validation"),
        5,
    );
    assert!(ok, "hello_xr failed:\n{output}");
    assert!(
        output.contains("Core Validation output type"),
        "the layer did not load:\n{output}"
    );
    assert!(
        output.contains("XR_SESSION_STATE_VISIBLE->XR_SESSION_STATE_FOCUSED"),
        "{output}"
    );
    for bad in ["VALID_ERROR", "VALID_WARNING", "VUID-"] {
        assert!(!output.contains(bad), "the layer reported {bad}:\n{output}");
    }
    check_frames(&dump, &output);
    let _ = std::fs::remove_dir_all(&dump);
}

#[test]
fn hello_xr_on_vulkan_enable_v1() {
    // XR_KHR_vulkan_enable: the application makes its own instance and device
    // with the (empty) extension lists the runtime names.
    let dump = scratch("enable1");
    let (ok, output) = run_hello_xr(
        "Vulkan",
        &dump,
        Some("XR_APILAYER_LUNARG_core_validation"),
        4,
    );
    assert!(ok, "hello_xr failed:\n{output}");
    assert!(
        output.contains("XR_SESSION_STATE_VISIBLE->XR_SESSION_STATE_FOCUSED"),
        "{output}"
    );
    assert!(!output.contains("VALID_ERROR"), "{output}");
    check_frames(&dump, &output);
    let _ = std::fs::remove_dir_all(&dump);
}
