//! The outer frame loop every mode shares.
//!
//! A [`FrameTarget`] is where frames go and what paces them: a fixed session clock
//! for a headless replay, `xrWaitFrame` for the headset, the window's redraw for the
//! desktop mirror. It owns the [`PoseSource`] that gives each frame's input (a pose
//! file, OpenXR actions, the desktop emulation). [`run_frames`] asks the target for
//! the next frame, samples the source at that frame's time, lets the client make the
//! frame, and hands the result back to the target to show. The loop keeps the frame
//! statistics, so every mode measures its frames the same way.

use serde::Serialize;

use super::client::{Client, FrameOut, PanelSource};
use crate::interact::{InputFrame, PanelEvent, PoseSource};

/// What the target says about the next frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tick {
    /// Make a frame at `t` (seconds on the source's clock) and show it; `draw` says
    /// whether the target will draw this one (the client then prepares its panel).
    Frame {
        /// The frame's time (predicted display time in xr).
        t: f64,
        /// Whether it is drawn.
        draw: bool,
    },
    /// Make a frame at `t` that is not shown: the session clock holds while jobs run.
    Hold {
        /// The held time.
        t: f64,
    },
    /// No frame now (e.g. the XR session is not running yet); ask again.
    Wait,
    /// The session is over.
    End,
}

/// Where frames go and what paces them.
pub trait FrameTarget {
    /// The input of the frames.
    type Source: PoseSource;
    /// Why the loop stops early.
    type Error;
    /// Waits until the next frame is due (the target's own pacing) and says what it is.
    fn next(&mut self, client: &mut Client) -> Result<Tick, Self::Error>;
    /// The pose source sampled at each frame's time.
    fn source(&mut self) -> &mut Self::Source;
    /// The panel drawn flat over a window, with the mouse's events on it since the
    /// last frame; `None` (the default): the panel is the tracked one.
    fn window_panel(&mut self) -> Option<WindowPanelInput> {
        None
    }
    /// Shows (draws, submits, records) a frame the client made of `input` for a
    /// [`Tick::Frame`].
    fn show(
        &mut self,
        client: &Client,
        input: &InputFrame,
        out: &FrameOut,
    ) -> Result<(), Self::Error>;
}

/// A window panel's rectangle (`[x0, y0, x1, y1]`, window pixels) and its events.
pub type WindowPanelInput = ([f32; 4], Vec<PanelEvent>);

/// Percentiles of frame times.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Percentiles {
    /// Frames measured.
    pub frames: usize,
    /// Median (ms).
    pub p50: f64,
    /// 99th percentile (ms).
    pub p99: f64,
    /// Largest (ms).
    pub max: f64,
}

impl Percentiles {
    /// Of a set of samples (ms).
    pub fn of(mut v: Vec<f64>) -> Percentiles {
        if v.is_empty() {
            return Percentiles::default();
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Percentiles {
            frames: v.len(),
            p50: at(0.5),
            p99: at(0.99),
            max: v[v.len() - 1],
        }
    }
}

/// CPU time of the client's frame (input, panel, scene), split by whether a
/// partition job was running.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct FrameTimes {
    /// No job running.
    pub idle: Percentiles,
    /// A partition job running on the worker.
    pub busy: Percentiles,
}

/// What the loop counted.
#[derive(Clone, Debug, Default)]
pub struct LoopStats {
    /// Frames shown ([`Tick::Frame`]).
    pub frames: u64,
    /// Frames made while the clock held ([`Tick::Hold`]).
    pub hold_frames: u64,
    idle_ms: Vec<f64>,
    busy_ms: Vec<f64>,
}

impl LoopStats {
    fn record(&mut self, out: &FrameOut) {
        if out.during_job {
            self.busy_ms.push(out.cpu_ms);
        } else {
            self.idle_ms.push(out.cpu_ms);
        }
    }

    /// The client's frame times so far, idle and during jobs.
    pub fn times(&self) -> FrameTimes {
        FrameTimes {
            idle: Percentiles::of(self.idle_ms.clone()),
            busy: Percentiles::of(self.busy_ms.clone()),
        }
    }
}

/// Runs frames on `target` until it says [`Tick::End`] or fails; `observe` sees the
/// client and every shown frame (tests check each frame's scene against the state).
/// An error stops the loop where it happened: the plan stays the client's.
pub fn run_frames<T: FrameTarget>(
    client: &mut Client,
    target: &mut T,
    observe: &mut dyn FnMut(&Client, &FrameOut),
) -> Result<LoopStats, T::Error> {
    let mut stats = LoopStats::default();
    loop {
        match target.next(client)? {
            Tick::End => return Ok(stats),
            Tick::Wait => {}
            Tick::Hold { t } => {
                let input = target.source().frame(t);
                let out = client.frame(&input, false);
                stats.record(&out);
                stats.hold_frames += 1;
            }
            Tick::Frame { t, draw } => {
                let input = target.source().frame(t);
                let out = match target.window_panel() {
                    None => client.frame(&input, draw),
                    Some((rect, events)) => {
                        let panel = PanelSource::Window {
                            rect,
                            events: &events,
                        };
                        client.frame_with(&input, panel, draw)
                    }
                };
                stats.record(&out);
                stats.frames += 1;
                observe(client, &out);
                target.show(client, &input, &out)?;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::client::ClientOptions;
    use crate::interact::command::Command;
    use crate::partition::Partition;

    /// A scripted target: frames at given times, a hold before the second.
    struct Script {
        ticks: Vec<Tick>,
        source: Recorder,
        shown: Vec<f64>,
    }

    #[derive(Default)]
    struct Recorder {
        asked: Vec<f64>,
    }

    impl PoseSource for Recorder {
        fn frame(&mut self, t: f64) -> InputFrame {
            self.asked.push(t);
            let mut f = InputFrame {
                t,
                ..InputFrame::default()
            };
            if self.asked.len() == 1 {
                f.commands
                    .push(Command::AddTool(crate::interact::ToolKind::Plane));
            }
            f
        }
    }

    impl FrameTarget for Script {
        type Source = Recorder;
        type Error = String;
        fn next(&mut self, _client: &mut Client) -> Result<Tick, String> {
            if self.ticks.is_empty() {
                return Err("ran past the end".into());
            }
            Ok(self.ticks.remove(0))
        }
        fn source(&mut self) -> &mut Recorder {
            &mut self.source
        }
        fn show(
            &mut self,
            client: &Client,
            input: &InputFrame,
            _out: &FrameOut,
        ) -> Result<(), String> {
            let t = input.t;
            if client.plan().pending.is_none() {
                return Err("the first frame's command was not applied".into());
            }
            self.shown.push(t);
            Ok(())
        }
    }

    fn client() -> Client {
        let params = crate::mesh::phantom::PhantomParams {
            target_tets: 20_000,
        };
        let mesh = crate::mesh::phantom::generate(&params)
            .expect("a small phantom")
            .mesh;
        let base = Partition::new(mesh, Default::default()).expect("a valid mesh");
        Client::new(base, ClientOptions::default())
    }

    #[test]
    fn frames_and_holds_sample_the_source_at_their_times_and_only_frames_are_shown() {
        let mut c = client();
        let mut s = Script {
            ticks: vec![
                Tick::Frame { t: 0.0, draw: true },
                Tick::Wait,
                Tick::Hold { t: 0.0 },
                Tick::Hold { t: 0.0 },
                Tick::Frame {
                    t: 0.5,
                    draw: false,
                },
                Tick::End,
            ],
            source: Recorder::default(),
            shown: Vec::new(),
        };
        let mut observed = 0;
        let stats = run_frames(&mut c, &mut s, &mut |_, _| observed += 1).unwrap();
        assert_eq!(s.source.asked, vec![0.0, 0.0, 0.0, 0.5]);
        assert_eq!(s.shown, vec![0.0, 0.5]);
        assert_eq!((stats.frames, stats.hold_frames, observed), (2, 2, 2));
        assert_eq!(stats.times().idle.frames + stats.times().busy.frames, 4);
    }

    #[test]
    fn an_error_of_the_target_stops_the_loop_with_that_error() {
        let mut c = client();
        let mut s = Script {
            ticks: vec![Tick::Wait],
            source: Recorder::default(),
            shown: Vec::new(),
        };
        let err = run_frames(&mut c, &mut s, &mut |_, _| {}).unwrap_err();
        assert_eq!(err, "ran past the end");
        assert!(s.source.asked.is_empty());
    }
}
