//! Progress for long work, on stderr, only when a person watches a terminal: a bar
//! for a known number of steps (the operations of a partition), a spinner with the
//! elapsed time otherwise (a large phantom, a replay). Nothing is drawn into pipes,
//! logs or CI output, and the bar is cleared when the work ends.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// A bar or spinner that clears itself when dropped; inert off a terminal.
pub struct Progress(Option<ProgressBar>);

impl Progress {
    /// `steps` steps (0: a spinner) labelled `what`, shown only if `worth_it` and
    /// stderr is a terminal.
    pub fn new(steps: u64, what: &str, worth_it: bool) -> Progress {
        if !worth_it || !std::io::stderr().is_terminal() {
            return Progress(None);
        }
        let (bar, template) = if steps == 0 {
            (ProgressBar::new_spinner(), "{spinner} {msg} ({elapsed})")
        } else {
            (
                ProgressBar::new(steps),
                "{msg} [{bar:30}] {pos}/{len} ({elapsed})",
            )
        };
        if let Ok(style) = ProgressStyle::with_template(template) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(what.to_owned());
        bar.enable_steady_tick(Duration::from_millis(150));
        Progress(Some(bar))
    }

    /// One step done.
    pub fn step(&self) {
        if let Some(b) = &self.0 {
            b.inc(1);
        }
    }

    /// Runs `f` with the bar hidden, so lines printed meanwhile stay readable.
    pub fn suspend<T>(&self, f: impl FnOnce() -> T) -> T {
        match &self.0 {
            Some(b) => b.suspend(f),
            None => f(),
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}
