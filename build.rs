//! Build step: compiles `shaders/*.wgsl` to SPIR-V 1.3 in `OUT_DIR` (feature `gpu` only),
//! and names the git commit being built in `RESECT_VERSION` (for `resect --version`).
//!
//! A shader that does not parse or validate fails the build with naga's report, which
//! names the file and line. Shaders are written for Vulkan's clip space (Y down, Z in
//! [0, 1]), so naga's `ADJUST_COORDINATE_SPACE` Y flip is switched off.
//!
//! A shader with lines ending in `// multiview-only` or `// mono-only` is compiled
//! twice: `NAME.spv` without the multiview-only lines (one view, as every device runs
//! it) and `NAME_multiview.spv` without the mono-only lines (single-pass stereo with
//! `@builtin(view_index)`, for devices with multiview). Dropped lines become empty,
//! so naga's line numbers stay those of the file.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    version();
    #[cfg(feature = "gpu")]
    shaders::compile_all();
}

/// `RESECT_VERSION` = the package version and the commit (`unknown` outside a git
/// checkout). Reruns when HEAD moves (a commit, a checkout), not on edits.
fn version() {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
    };
    let commit = git(&["rev-parse", "--short=12", "HEAD"]);
    for watched in ["HEAD", "logs/HEAD"] {
        if let Some(p) = git(&["rev-parse", "--path-format=absolute", "--git-path", watched]) {
            if std::path::Path::new(&p).exists() {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
    println!(
        "cargo:rustc-env=RESECT_VERSION={} (commit {})",
        std::env::var("CARGO_PKG_VERSION").expect("cargo sets it"),
        commit.as_deref().unwrap_or("unknown")
    );
}

#[cfg(feature = "gpu")]
mod shaders {
    use std::path::PathBuf;

    /// The package directory, read when the script runs: `env!` would bake in the
    /// directory the script was compiled in, and a target directory copied from
    /// another checkout would then compile (and watch) that checkout's shaders.
    fn manifest_dir() -> PathBuf {
        PathBuf::from(
            std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
        )
    }

    pub fn compile_all() {
        let dir = manifest_dir().join("shaders");
        println!("cargo:rerun-if-changed={}", dir.display());
        let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
        let mut sources: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", dir.display())))
            .filter_map(|entry| entry.ok().map(|entry| entry.path()))
            .filter(|path| path.extension().is_some_and(|ext| ext == "wgsl"))
            .collect();
        sources.sort();
        for path in sources {
            println!("cargo:rerun-if-changed={}", path.display());
            let shown = path
                .strip_prefix(manifest_dir())
                .unwrap_or(&path)
                .display()
                .to_string();
            let source = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| fail(&format!("cannot read {shown}: {e}")));
            let stem = path
                .file_stem()
                .expect("a .wgsl file has a stem")
                .to_string_lossy();
            let has_variants = source.lines().any(|l| marker(l).is_some());
            let mut outputs = vec![(stem.to_string(), variant(&source, Variant::Mono))];
            if has_variants {
                let multiview = variant(&source, Variant::Multiview);
                outputs.push((format!("{stem}_multiview"), multiview));
            }
            for (name, text) in outputs {
                let words = compile(&text, &format!("{shown} ({name})"));
                let target = out.join(name).with_extension("spv");
                let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
                std::fs::write(&target, bytes)
                    .unwrap_or_else(|e| fail(&format!("cannot write {}: {e}", target.display())));
            }
        }
    }

    #[derive(Clone, Copy, PartialEq, Eq)]
    enum Variant {
        Mono,
        Multiview,
    }

    /// The variant a marked line belongs to alone.
    fn marker(line: &str) -> Option<Variant> {
        let line = line.trim_end();
        if line.ends_with("// multiview-only") {
            Some(Variant::Multiview)
        } else if line.ends_with("// mono-only") {
            Some(Variant::Mono)
        } else {
            None
        }
    }

    /// `source` with the other variant's lines emptied (line numbers unchanged).
    fn variant(source: &str, keep: Variant) -> String {
        source
            .lines()
            .map(|line| match marker(line) {
                Some(only) if only != keep => "",
                _ => line,
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn compile(source: &str, shown: &str) -> Vec<u32> {
        let module = naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| fail(&e.emit_to_string_with_path(source, shown)));
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::MULTIVIEW | naga::valid::Capabilities::IMMEDIATES,
        )
        .validate(&module)
        .unwrap_or_else(|e| fail(&e.emit_to_string_with_path(source, shown)));
        let mut options = naga::back::spv::Options {
            lang_version: (1, 3),
            ..Default::default()
        };
        options
            .flags
            .remove(naga::back::spv::WriterFlags::ADJUST_COORDINATE_SPACE);
        naga::back::spv::write_vec(&module, &info, &options, None)
            .unwrap_or_else(|e| fail(&format!("{shown}: SPIR-V generation failed: {e}")))
    }

    fn fail(message: &str) -> ! {
        // Cargo shows a failed build script's stderr; keep naga's file:line report intact.
        eprintln!("error: shader compilation failed\n{message}");
        std::process::exit(1);
    }
}
