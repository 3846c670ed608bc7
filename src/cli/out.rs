//! The standard output of every command. `println!` panics when the reader has gone
//! away (`resect mesh info … | head -1` closes the pipe after one line); every
//! command prints through [`say!`] instead, which stops writing quietly on a broken
//! pipe and lets the command finish its files. Any other write error (a full disk,
//! say) is kept and turns the exit status into a failure at the end.

use std::io::{ErrorKind, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// Set once a write failed: nothing more is written.
static STOPPED: AtomicBool = AtomicBool::new(false);
/// The first write error other than a broken pipe.
static FAILURE: Mutex<Option<std::io::Error>> = Mutex::new(None);

/// Prints a line to standard output (the arguments of `println!`).
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::out::line(format_args!($($arg)*))
    };
}

/// Writes `args` and a newline to standard output unless an earlier write failed.
pub fn line(args: std::fmt::Arguments<'_>) {
    if STOPPED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    let written = out.write_fmt(args).and_then(|()| out.write_all(b"\n"));
    if let Err(e) = written {
        STOPPED.store(true, Ordering::Relaxed);
        if e.kind() != ErrorKind::BrokenPipe {
            let mut first = FAILURE.lock().unwrap_or_else(|p| p.into_inner());
            first.get_or_insert(e);
        }
    }
}

/// Flushes standard output; returns the first write error that was not a broken pipe.
pub fn finish() -> Option<std::io::Error> {
    if !STOPPED.load(Ordering::Relaxed) {
        if let Err(e) = std::io::stdout().lock().flush() {
            if e.kind() != ErrorKind::BrokenPipe {
                return Some(e);
            }
        }
    }
    FAILURE.lock().unwrap_or_else(|p| p.into_inner()).take()
}
