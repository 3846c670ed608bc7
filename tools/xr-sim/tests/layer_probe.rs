//! Shows that the core validation layer is live when the tests rely on its
//! silence: through the real loader and xr-sim, a child process makes one
//! deliberate mistake (xrGetSystem with a mistyped structure) and the layer
//! must report it. (No test harness: the loader reads XR_ENABLE_API_LAYERS once,
//! so the mistake runs in a fresh process.)

use std::path::Path;
use std::process::{Command, ExitCode};

use openxr as xr;

const CHILD: &str = "XRSIM_LAYER_PROBE_CHILD";

fn mistake() -> ExitCode {
    // SAFETY: the system's OpenXR loader, whose functions follow the specification.
    let entry = unsafe { xr::Entry::load(&()) }.expect("OpenXR loader (libopenxr-loader1)");
    let app = xr::ApplicationInfo {
        application_name: "layer probe",
        api_version: xr::Version::new(1, 0, 0),
        ..Default::default()
    };
    let instance = entry
        .create_instance(&app, &xr::ExtensionSet::default(), &[], &())
        .expect("instance");
    let info = xr::sys::SystemGetInfo {
        ty: xr::sys::StructureType::SESSION_BEGIN_INFO,
        next: std::ptr::null(),
        form_factor: xr::FormFactor::HEAD_MOUNTED_DISPLAY,
    };
    let mut system = xr::sys::SystemId::NULL;
    // SAFETY: valid pointers; the structure's type tag is wrong on purpose.
    let r = unsafe { (instance.fp().get_system)(instance.as_raw(), &info, &mut system) };
    println!("xrGetSystem with a mistyped structure returned {r:?}");
    if r == xr::sys::Result::ERROR_VALIDATION_FAILURE {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn main() -> ExitCode {
    if std::env::var_os(CHILD).is_some() {
        return mistake();
    }
    let exe = std::env::current_exe().expect("own path");
    let profile = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let manifest = profile.join("xr-sim.json");
    assert!(
        manifest.exists(),
        "{} missing (tools/xr-sim/build.rs writes it)",
        manifest.display()
    );
    let out = Command::new(&exe)
        .env(CHILD, "1")
        .env("XR_RUNTIME_JSON", &manifest)
        .env("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation")
        .output()
        .expect("run the child");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let reported = text.contains("VALID_ERROR") && text.contains("VUID-XrSystemGetInfo-type-type");
    if out.status.success() && reported {
        println!("the core validation layer reported the deliberate mistake");
        ExitCode::SUCCESS
    } else {
        println!("the core validation layer did not report the deliberate mistake:\n{text}");
        ExitCode::FAILURE
    }
}
