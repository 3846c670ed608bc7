//! The runtime's knobs (besides `XRSIM_LOG=1`, which prints every error an entry
//! point returns to stderr), read from the environment when an instance is created
//! (or set per thread by in-process tests with [`set_thread_config`]).

use std::cell::RefCell;
use std::path::PathBuf;

/// Which hand holds the pen (the other holds the panel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hand {
    /// `/user/hand/left`.
    Left,
    /// `/user/hand/right`.
    Right,
}

/// Everything an instance is configured with.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// `XRSIM_POSES`: the pose file to replay (none: a still head and hands).
    pub poses: Option<PathBuf>,
    /// `XRSIM_DUMP`: write the submitted projection layers as PNG into this folder.
    pub dump: Option<PathBuf>,
    /// `XRSIM_DUMP_EVERY`: dump every N-th frame (default 1).
    pub dump_every: u64,
    /// `XRSIM_FAIL_SESSION=1`: xrCreateSession fails with XR_ERROR_RUNTIME_FAILURE.
    pub fail_session: bool,
    /// `XRSIM_UNFOCUS=A..B`: the session leaves FOCUSED at frame A and returns at frame B.
    pub unfocus: Option<(u64, u64)>,
    /// `XRSIM_LOSE_AT=N`: the session is lost (LOSS_PENDING) at frame N.
    pub lose_at: Option<u64>,
    /// `XRSIM_EXIT_AFTER=N`: request exit when frame N is waited for, after N frames (besides the end of the pose file).
    pub exit_after: Option<u64>,
    /// `XRSIM_PROFILE`: the interaction profile the simulated controllers are
    /// (default: the first one suggested, in the order of [`crate::profiles::PROFILES`]).
    pub profile: Option<String>,
    /// `XRSIM_PEN_HAND=left|right` (default right).
    pub pen_hand: Hand,
    /// `XRSIM_HAPTICS`: append every haptic pulse as a JSON line to this file.
    pub haptics: Option<PathBuf>,
    /// `XRSIM_VIEW_SIZE=N`: the recommended image size of each view, N×N pixels
    /// (16 to the maximum 2048; default 640). Small views make long replays cheap.
    pub view_size: u32,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            poses: None,
            dump: None,
            dump_every: 1,
            fail_session: false,
            unfocus: None,
            lose_at: None,
            exit_after: None,
            profile: None,
            pen_hand: Hand::Right,
            haptics: None,
            view_size: crate::instance::VIEW_SIZE,
        }
    }
}

thread_local! {
    static THREAD_CONFIG: RefCell<Option<Config>> = const { RefCell::new(None) };
}

/// Makes instances created on this thread use `config` instead of the
/// environment (for in-process tests, which share one process environment).
pub fn set_thread_config(config: Option<Config>) {
    THREAD_CONFIG.with(|c| *c.borrow_mut() = config);
}

/// The configuration for a new instance: this thread's, else the environment's.
pub(crate) fn current() -> Result<Config, String> {
    if let Some(c) = THREAD_CONFIG.with(|c| c.borrow().clone()) {
        return Ok(c);
    }
    from_vars(|name| std::env::var(name).ok())
}

/// Reads the configuration from variables looked up by `var` (the environment).
pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> Result<Config, String> {
    let number = |name: &str| -> Result<Option<u64>, String> {
        var(name)
            .map(|v| {
                v.trim()
                    .parse::<u64>()
                    .map_err(|_| format!("{name}={v}: expected a whole number"))
            })
            .transpose()
    };
    let flag = |name: &str| -> Result<bool, String> {
        match var(name).as_deref() {
            None | Some("") | Some("0") => Ok(false),
            Some("1") => Ok(true),
            Some(v) => Err(format!("{name}={v}: expected 0 or 1")),
        }
    };
    let unfocus = var("XRSIM_UNFOCUS")
        .map(|v| {
            parse_span(&v).ok_or(format!(
                "XRSIM_UNFOCUS={v}: expected FIRST..END frames, FIRST < END"
            ))
        })
        .transpose()?;
    let pen_hand = match var("XRSIM_PEN_HAND").as_deref() {
        None | Some("right") => Hand::Right,
        Some("left") => Hand::Left,
        Some(v) => return Err(format!("XRSIM_PEN_HAND={v}: expected left or right")),
    };
    let dump_every = number("XRSIM_DUMP_EVERY")?.unwrap_or(1);
    if dump_every == 0 {
        return Err("XRSIM_DUMP_EVERY=0: expected at least 1".into());
    }
    let view_size = match number("XRSIM_VIEW_SIZE")? {
        None => crate::instance::VIEW_SIZE,
        Some(n) if (16..=u64::from(crate::instance::MAX_VIEW_SIZE)).contains(&n) => n as u32,
        Some(n) => {
            return Err(format!(
                "XRSIM_VIEW_SIZE={n}: expected 16 to {} pixels",
                crate::instance::MAX_VIEW_SIZE
            ))
        }
    };
    Ok(Config {
        poses: var("XRSIM_POSES").map(PathBuf::from),
        dump: var("XRSIM_DUMP").map(PathBuf::from),
        dump_every,
        fail_session: flag("XRSIM_FAIL_SESSION")?,
        unfocus,
        lose_at: number("XRSIM_LOSE_AT")?,
        exit_after: number("XRSIM_EXIT_AFTER")?,
        profile: var("XRSIM_PROFILE"),
        pen_hand,
        haptics: var("XRSIM_HAPTICS").map(PathBuf::from),
        view_size,
    })
}

fn parse_span(v: &str) -> Option<(u64, u64)> {
    let (a, b) = v.split_once("..")?;
    let (a, b) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
    (a < b).then_some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars<'a>(list: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |n| {
            list.iter()
                .find(|(k, _)| *k == n)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn knobs_parse_and_bad_values_name_the_variable() {
        let c = from_vars(vars(&[
            ("XRSIM_UNFOCUS", "10..20"),
            ("XRSIM_LOSE_AT", "7"),
            ("XRSIM_PEN_HAND", "left"),
        ]))
        .unwrap();
        assert_eq!(c.unfocus, Some((10, 20)));
        assert_eq!(c.lose_at, Some(7));
        assert_eq!(c.pen_hand, Hand::Left);
        let e = from_vars(vars(&[("XRSIM_UNFOCUS", "20..10")])).unwrap_err();
        assert!(e.starts_with("XRSIM_UNFOCUS=20..10"), "{e}");
        let e = from_vars(vars(&[("XRSIM_LOSE_AT", "soon")])).unwrap_err();
        assert!(e.contains("XRSIM_LOSE_AT"), "{e}");
        assert_eq!(from_vars(vars(&[])).unwrap(), Config::default());
    }
}
