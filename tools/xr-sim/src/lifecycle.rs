//! The session state machine and the frame-call order, as plain values.

use openxr_sys as xr;
use xr::SessionState as S;

/// A session's lifecycle: the state the application was last told and what it may call.
#[derive(Clone, Debug, PartialEq)]
pub struct Lifecycle {
    state: S,
    /// Between a successful xrBeginSession and xrEndSession.
    running: bool,
    exit_requested: bool,
}

impl Default for Lifecycle {
    fn default() -> Self {
        Self::new()
    }
}

impl Lifecycle {
    /// A new session: IDLE, and READY at once (both are reported).
    pub fn new() -> Lifecycle {
        Lifecycle {
            state: S::READY,
            running: false,
            exit_requested: false,
        }
    }

    /// The states a new session reports, in order.
    pub fn initial_events() -> Vec<S> {
        vec![S::IDLE, S::READY]
    }

    /// The current state.
    pub fn state(&self) -> S {
        self.state
    }

    /// Whether the session is running (begun, not ended).
    pub fn running(&self) -> bool {
        self.running
    }

    /// Whether the application should render (VISIBLE or FOCUSED).
    pub fn visible(&self) -> bool {
        matches!(self.state, S::VISIBLE | S::FOCUSED)
    }

    /// Whether input goes to the application.
    pub fn focused(&self) -> bool {
        self.state == S::FOCUSED
    }

    /// xrBeginSession: READY → SYNCHRONIZED → VISIBLE → FOCUSED.
    pub fn begin(&mut self) -> Result<Vec<S>, xr::Result> {
        if self.running {
            return Err(xr::Result::ERROR_SESSION_RUNNING);
        }
        if self.state != S::READY {
            return Err(xr::Result::ERROR_SESSION_NOT_READY);
        }
        self.running = true;
        Ok(self.go(&[S::SYNCHRONIZED, S::VISIBLE, S::FOCUSED]))
    }

    /// Focus lost (`false`: FOCUSED → VISIBLE) or regained (VISIBLE → FOCUSED).
    pub fn set_focus(&mut self, focused: bool) -> Vec<S> {
        match (focused, self.state) {
            (false, S::FOCUSED) => self.go(&[S::VISIBLE]),
            (true, S::VISIBLE) if self.running && !self.exit_requested => self.go(&[S::FOCUSED]),
            _ => Vec::new(),
        }
    }

    /// xrRequestExitSession or the end of the pose file: down to STOPPING.
    pub fn request_exit(&mut self) -> Result<Vec<S>, xr::Result> {
        if !self.running {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        if self.exit_requested {
            return Ok(Vec::new());
        }
        self.exit_requested = true;
        let path: &[S] = match self.state {
            S::FOCUSED => &[S::VISIBLE, S::SYNCHRONIZED, S::STOPPING],
            S::VISIBLE => &[S::SYNCHRONIZED, S::STOPPING],
            S::SYNCHRONIZED => &[S::STOPPING],
            _ => &[],
        };
        Ok(self.go(path))
    }

    /// xrEndSession: STOPPING → IDLE → EXITING.
    pub fn end(&mut self) -> Result<Vec<S>, xr::Result> {
        if !self.running {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        if self.state != S::STOPPING {
            return Err(xr::Result::ERROR_SESSION_NOT_STOPPING);
        }
        self.running = false;
        Ok(self.go(&[S::IDLE, S::EXITING]))
    }

    /// The runtime loses the session: LOSS_PENDING, from any state.
    pub fn lose(&mut self) -> Vec<S> {
        if self.state == S::LOSS_PENDING {
            return Vec::new();
        }
        self.go(&[S::LOSS_PENDING])
    }

    /// Whether the session is lost (every further call but destroy fails).
    pub fn lost(&self) -> bool {
        self.state == S::LOSS_PENDING
    }

    fn go(&mut self, path: &[S]) -> Vec<S> {
        if let Some(last) = path.last() {
            self.state = *last;
        }
        path.to_vec()
    }
}

/// The order of xrWaitFrame, xrBeginFrame and xrEndFrame, and the deterministic
/// clock: frame n is displayed at `t0 + n × period`.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameOrder {
    /// Display time of frame 0, nanoseconds.
    pub t0: i64,
    /// Nanoseconds between frames.
    pub period: i64,
    /// Frames waited so far.
    waited: u64,
    /// The display time of the frame waited for and not yet begun.
    pending: Option<i64>,
    /// The display time of the frame begun and not yet ended.
    begun: Option<i64>,
}

impl FrameOrder {
    /// A clock starting at `t0` with `period` nanoseconds per frame.
    pub fn new(t0: i64, period: i64) -> FrameOrder {
        FrameOrder {
            t0,
            period,
            waited: 0,
            pending: None,
            begun: None,
        }
    }

    /// The number of frames waited for so far.
    pub fn frames(&self) -> u64 {
        self.waited
    }

    /// The display time of the last waited frame (or `t0` before any).
    pub fn last_display_time(&self) -> i64 {
        self.t0 + self.waited.saturating_sub(1) as i64 * self.period
    }

    /// Whether a waited frame has not been begun yet.
    pub fn pending(&self) -> bool {
        self.pending.is_some()
    }

    /// xrWaitFrame: the next frame's (index, predicted display time). A second
    /// wait before the frame is begun is XR_ERROR_CALL_ORDER_INVALID here (the
    /// session first waits for another thread to begin it).
    pub fn wait(&mut self) -> Result<(u64, i64), xr::Result> {
        if self.pending.is_some() {
            return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
        }
        let index = self.waited;
        let time = self.t0 + index as i64 * self.period;
        self.waited += 1;
        self.pending = Some(time);
        Ok((index, time))
    }

    /// xrBeginFrame: needs a waited frame; a frame begun and not ended is
    /// discarded (XR_FRAME_DISCARDED).
    pub fn begin(&mut self) -> Result<xr::Result, xr::Result> {
        let time = self
            .pending
            .take()
            .ok_or(xr::Result::ERROR_CALL_ORDER_INVALID)?;
        let code = if self.begun.is_some() {
            xr::Result::FRAME_DISCARDED
        } else {
            xr::Result::SUCCESS
        };
        self.begun = Some(time);
        Ok(code)
    }

    /// Whether xrEndFrame for `display_time` may be called now: needs a begun
    /// frame of that predicted time.
    pub fn check_end(&self, display_time: i64) -> Result<(), xr::Result> {
        let begun = self.begun.ok_or(xr::Result::ERROR_CALL_ORDER_INVALID)?;
        if display_time != begun {
            return Err(xr::Result::ERROR_TIME_INVALID);
        }
        Ok(())
    }

    /// xrEndFrame for `display_time` (see [`FrameOrder::check_end`]).
    pub fn end(&mut self, display_time: i64) -> Result<(), xr::Result> {
        self.check_end(display_time)?;
        self.begun = None;
        Ok(())
    }

    /// Forgets a frame in flight (xrEndSession).
    pub fn reset(&mut self) {
        self.pending = None;
        self.begun = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifecycle_walks_the_specified_states() {
        let mut l = Lifecycle::new();
        assert_eq!(l.state(), S::READY);
        assert_eq!(l.end(), Err(xr::Result::ERROR_SESSION_NOT_RUNNING));
        assert_eq!(
            l.begin().unwrap(),
            vec![S::SYNCHRONIZED, S::VISIBLE, S::FOCUSED]
        );
        assert_eq!(l.begin(), Err(xr::Result::ERROR_SESSION_RUNNING));
        assert_eq!(l.end(), Err(xr::Result::ERROR_SESSION_NOT_STOPPING));
        assert_eq!(l.set_focus(false), vec![S::VISIBLE]);
        assert!(l.visible() && !l.focused());
        assert_eq!(l.set_focus(true), vec![S::FOCUSED]);
        assert_eq!(
            l.request_exit().unwrap(),
            vec![S::VISIBLE, S::SYNCHRONIZED, S::STOPPING]
        );
        assert_eq!(l.set_focus(true), Vec::<S>::new());
        assert_eq!(l.end().unwrap(), vec![S::IDLE, S::EXITING]);
        assert!(!l.running());
    }

    #[test]
    fn frame_calls_must_come_in_order() {
        let mut f = FrameOrder::new(1_000, 10);
        assert_eq!(f.begin(), Err(xr::Result::ERROR_CALL_ORDER_INVALID));
        assert_eq!(f.end(1_000), Err(xr::Result::ERROR_CALL_ORDER_INVALID));
        assert_eq!(f.wait(), Ok((0, 1_000)));
        assert_eq!(f.wait(), Err(xr::Result::ERROR_CALL_ORDER_INVALID));
        assert_eq!(f.begin(), Ok(xr::Result::SUCCESS));
        assert_eq!(f.end(999), Err(xr::Result::ERROR_TIME_INVALID));
        assert_eq!(f.end(1_000), Ok(()));
        assert_eq!(f.wait(), Ok((1, 1_010)));
        assert_eq!(f.begin(), Ok(xr::Result::SUCCESS));
        assert_eq!(f.wait(), Ok((2, 1_020)));
        // Frame 1 was never ended: beginning frame 2 discards it.
        assert_eq!(f.begin(), Ok(xr::Result::FRAME_DISCARDED));
        assert_eq!(f.end(1_020), Ok(()));
    }
}
