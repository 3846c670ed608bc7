//! Writes the runtime manifest `xr-sim.json` next to the built library
//! (`target/<profile>/libxr_sim.so`), with the library's absolute path, so
//! `XR_RUNTIME_JSON=target/<profile>/xr-sim.json` selects this runtime.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    // OUT_DIR is <target>/<profile>/build/xr-sim-<hash>/out.
    let Some(profile_dir) = out.ancestors().nth(3) else {
        panic!("unexpected OUT_DIR layout: {}", out.display());
    };
    let library = profile_dir.join("libxr_sim.so");
    let manifest = serde_json_free(&library.to_string_lossy());
    let path = profile_dir.join("xr-sim.json");
    if let Err(e) = std::fs::write(&path, manifest) {
        panic!("cannot write {}: {e}", path.display());
    }
}

/// The manifest text (written by hand: the build script has no dependencies).
fn serde_json_free(library: &str) -> String {
    let escaped = library.replace('\\', "\\\\").replace('"', "\\\"");
    format!(
        "{{\n  \"file_format_version\": \"1.0.0\",\n  \"runtime\": {{\n    \"name\": \"xr-sim\",\n    \"library_path\": \"{escaped}\"\n  }}\n}}\n"
    )
}
