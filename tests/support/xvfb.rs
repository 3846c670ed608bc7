//! A private Xvfb server for window tests (Debian: xvfb).
#![allow(dead_code)]

use std::process::{Child, Command, Stdio};

/// A private X server, killed on drop.
pub struct Xvfb {
    child: Child,
    /// Its display, e.g. `:3`.
    pub display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts Xvfb on a free display, or `None` (after saying why) when it cannot run;
/// with `RESECT_REQUIRE_GPU=1` that fails the test instead.
pub fn start_xvfb() -> Option<Xvfb> {
    let require = std::env::var("RESECT_REQUIRE_GPU").is_ok_and(|v| v == "1");
    // `-displayfd 1`: Xvfb picks a free display number itself and prints it on stdout
    // once it accepts connections, so parallel runs on a shared machine never collide.
    let child = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "800x600x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn();
    let mut child = match child {
        Ok(c) => c,
        Err(e) => {
            assert!(
                !require,
                "RESECT_REQUIRE_GPU=1 but Xvfb cannot start: {e} (install xvfb)"
            );
            eprintln!("SKIPPED: cannot start Xvfb ({e}); install xvfb x11-apps imagemagick");
            return None;
        }
    };
    let mut line = String::new();
    let stdout = child.stdout.take().expect("stdout was piped");
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line)
        .expect("reading Xvfb's display number");
    let number: u32 = line
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("Xvfb printed {line:?} instead of a display number"));
    Some(Xvfb {
        child,
        display: format!(":{number}"),
    })
}
