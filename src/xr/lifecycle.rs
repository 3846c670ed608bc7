//! The session lifecycle as a plain state machine, driven by the runtime's events.
//!
//! IDLE → READY (begin the session) → SYNCHRONIZED → VISIBLE → FOCUSED (input only
//! here) → … → STOPPING (end the session) → IDLE → EXITING (leave). LOSS_PENDING and
//! instance loss leave at once. Frames are made while the session runs (between
//! xrBeginSession and xrEndSession); input is read only while FOCUSED.

/// Session states as OpenXR numbers them (`XrSessionState`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// `XR_SESSION_STATE_UNKNOWN` or a value this build does not know.
    Unknown,
    /// `XR_SESSION_STATE_IDLE`.
    Idle,
    /// `XR_SESSION_STATE_READY`.
    Ready,
    /// `XR_SESSION_STATE_SYNCHRONIZED`.
    Synchronized,
    /// `XR_SESSION_STATE_VISIBLE`.
    Visible,
    /// `XR_SESSION_STATE_FOCUSED`.
    Focused,
    /// `XR_SESSION_STATE_STOPPING`.
    Stopping,
    /// `XR_SESSION_STATE_LOSS_PENDING`.
    LossPending,
    /// `XR_SESSION_STATE_EXITING`.
    Exiting,
}

impl State {
    /// From the raw `XrSessionState` value.
    pub fn from_raw(v: i32) -> State {
        match v {
            1 => State::Idle,
            2 => State::Ready,
            3 => State::Synchronized,
            4 => State::Visible,
            5 => State::Focused,
            6 => State::Stopping,
            7 => State::LossPending,
            8 => State::Exiting,
            _ => State::Unknown,
        }
    }
}

/// What the application must do after an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Nothing.
    None,
    /// Call xrBeginSession.
    Begin,
    /// Call xrEndSession.
    End,
    /// Leave the frame loop for this reason.
    Leave(Leave),
}

/// Why the frame loop ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Leave {
    /// The session ended normally (EXITING: the runtime or the user asked).
    Exited,
    /// The session was lost (LOSS_PENDING): the device went away.
    SessionLost,
    /// The instance is being lost (the runtime is going away).
    InstanceLost,
}

impl Leave {
    /// One line for the user.
    pub fn message(self) -> &'static str {
        match self {
            Leave::Exited => "the XR session ended",
            Leave::SessionLost => {
                "the XR session was lost (the headset went away); the plan is kept"
            }
            Leave::InstanceLost => "the OpenXR runtime is shutting down; the plan is kept",
        }
    }
}

/// Where the session is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lifecycle {
    /// The last state the runtime reported.
    pub state: State,
    /// Between xrBeginSession and xrEndSession.
    pub running: bool,
}

impl Default for Lifecycle {
    fn default() -> Self {
        Lifecycle {
            state: State::Unknown,
            running: false,
        }
    }
}

impl Lifecycle {
    /// Takes a session state change; returns what to do.
    pub fn on_state(&mut self, state: State) -> Step {
        self.state = state;
        match state {
            State::Ready if !self.running => {
                self.running = true;
                Step::Begin
            }
            State::Stopping if self.running => {
                self.running = false;
                Step::End
            }
            State::Exiting => Step::Leave(Leave::Exited),
            State::LossPending => Step::Leave(Leave::SessionLost),
            State::Ready
            | State::Stopping
            | State::Unknown
            | State::Idle
            | State::Synchronized
            | State::Visible
            | State::Focused => Step::None,
        }
    }

    /// The instance is being lost.
    pub fn on_instance_loss(&mut self) -> Step {
        Step::Leave(Leave::InstanceLost)
    }

    /// Frames are made (xrWaitFrame … xrEndFrame).
    pub fn frames(&self) -> bool {
        self.running
    }

    /// Input is read (xrSyncActions gives real values only while focused).
    pub fn input(&self) -> bool {
        self.running && self.state == State::Focused
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_whole_session_begins_takes_input_only_focused_and_ends() {
        let mut l = Lifecycle::default();
        assert!(!l.frames());
        assert_eq!(l.on_state(State::Idle), Step::None);
        assert_eq!(l.on_state(State::Ready), Step::Begin);
        assert!(l.frames() && !l.input());
        for s in [State::Synchronized, State::Visible] {
            assert_eq!(l.on_state(s), Step::None);
            assert!(l.frames() && !l.input());
        }
        assert_eq!(l.on_state(State::Focused), Step::None);
        assert!(l.input());
        // Focus lost (a system menu) and back.
        l.on_state(State::Visible);
        assert!(l.frames() && !l.input());
        l.on_state(State::Focused);
        assert!(l.input());
        l.on_state(State::Visible);
        l.on_state(State::Synchronized);
        assert_eq!(l.on_state(State::Stopping), Step::End);
        assert!(!l.frames());
        assert_eq!(l.on_state(State::Idle), Step::None);
        assert_eq!(l.on_state(State::Exiting), Step::Leave(Leave::Exited));
    }

    #[test]
    fn loss_leaves_and_repeated_states_do_not_begin_twice() {
        let mut l = Lifecycle::default();
        assert_eq!(l.on_state(State::Ready), Step::Begin);
        assert_eq!(l.on_state(State::Ready), Step::None);
        assert_eq!(
            l.on_state(State::LossPending),
            Step::Leave(Leave::SessionLost)
        );
        assert_eq!(l.on_instance_loss(), Step::Leave(Leave::InstanceLost));
        let mut idle = Lifecycle::default();
        assert_eq!(idle.on_state(State::Stopping), Step::None);
        assert_eq!(State::from_raw(5), State::Focused);
        assert_eq!(State::from_raw(42), State::Unknown);
    }
}
