//! Headless replay: the whole client driven by a pose file, frames drawn offscreen.
//!
//! The session clock advances one frame period per frame. Determinism: before a
//! sample marked `sync` (see [`pose_file`](crate::interact::pose_file)) and at the end,
//! the clock holds while partition jobs run (frames keep being made at the same
//! session time, so the frame loop never waits) until the snapshot is the plan's; the
//! clicks after a sync therefore always meet the same plan and snapshot, whatever the
//! machine's speed. Frames made while holding are not counted for `--every`, so the
//! written frames do not depend on timing.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::client::{Client, FrameOut};
use super::frames::{run_frames, FrameTarget, FrameTimes, Percentiles, Tick};
use crate::interact::pose_file::PoseFileSource;
use crate::interact::InputFrame;
use crate::render::{decode_region_id, RenderError, Renderer, ID_XRAY};

/// Why a replay stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// Drawing or writing a frame failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A job never finished.
    #[error("a partition job has not finished in {0} s; the session cannot go on")]
    JobTimeout(u64),
    /// The frame rate or the session's length cannot be replayed.
    #[error("{0}")]
    Timing(String),
}

/// Session frames a replay makes at most (about 9 hours at 30 frames per second).
pub const MAX_REPLAY_FRAMES: u64 = 1_000_000;
/// Highest frame rate a replay takes (frames per session second).
pub const MAX_FPS: f64 = 1000.0;

/// Checks a replay's frame rate: finite, above 0 and at most [`MAX_FPS`].
pub fn check_fps(fps: f64) -> Result<f64, String> {
    if fps.is_finite() && fps > 0.0 && fps <= MAX_FPS {
        Ok(fps)
    } else {
        Err(format!(
            "frame rate {fps}: expected a number of frames per second above 0 and at most {MAX_FPS}"
        ))
    }
}

/// The session frames a replay of `duration` seconds at `fps` makes, or why it is
/// refused.
pub fn frame_count(duration: f64, fps: f64) -> Result<u64, String> {
    let fps = check_fps(fps)?;
    let frames = (duration * fps).ceil() + 1.0;
    if frames > MAX_REPLAY_FRAMES as f64 {
        return Err(format!(
            "the session spans {duration} s: {frames:.0} frames at {fps} frames per second, more than the {MAX_REPLAY_FRAMES} a replay makes; give a lower --fps or a shorter pose file"
        ));
    }
    Ok(frames as u64)
}

/// How to replay.
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    /// Session frames per second.
    pub fps: f64,
    /// Draw and save every N-th session frame (and the last one); 0 saves only the last.
    pub every: u64,
    /// Where PNG frames go (none: frames are drawn but not written).
    pub out: Option<PathBuf>,
    /// Image size.
    pub size: (u32, u32),
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            fps: 30.0,
            every: 30,
            out: None,
            size: (640, 480),
        }
    }
}

/// A frame that was drawn.
#[derive(Clone, Debug, Serialize)]
pub struct DrawnFrame {
    /// Session frame index.
    pub frame: u64,
    /// Session time (s).
    pub t: f64,
    /// PNG written, relative to the output directory.
    pub file: Option<String>,
    /// Pixels of each region (by its name in the view) in the id buffer.
    pub region_pixels: BTreeMap<String, usize>,
    /// Regions hidden in this frame's view.
    pub hidden: Vec<String>,
    /// Pixels of the tool being placed (its x-ray covers the organ) in the id buffer.
    pub tool_pixels: usize,
}

/// What a replay did.
#[derive(Clone, Debug, Serialize)]
pub struct ReplayOutcome {
    /// Session frames.
    pub frames: u64,
    /// Extra frames drawn while the clock held for a job.
    pub hold_frames: u64,
    /// Frames drawn on the GPU.
    pub drawn: Vec<DrawnFrame>,
    /// Client frame times.
    pub frame_times_ms: FrameTimes,
    /// Time each live preview took on the preview thread (ms).
    pub preview_ms: Percentiles,
}

/// The headless replay as a frame target: a fixed session clock over the pose file,
/// holding before `sync` samples and at the end until the client is settled, and an
/// offscreen renderer for the frames it draws.
struct ReplayTarget<'a> {
    source: &'a mut PoseFileSource,
    renderer: Option<&'a mut Renderer>,
    opts: &'a ReplayOptions,
    /// Session frames, and the first and last sample times.
    frames: u64,
    t0: f64,
    end: f64,
    /// The session frame to make next, and the previous one's time.
    step: u64,
    t_prev: f64,
    /// Where the session is.
    phase: Phase,
    /// Whether the frame just made is drawn.
    drawing: bool,
    /// When the current hold began.
    held_since: Option<Instant>,
    drawn: Vec<DrawnFrame>,
}

/// Where a replay is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Making session frame `step`.
    Session,
    /// After the last session frame: holding, then the final frame at the last sample.
    Final,
    /// The final frame is made.
    Done,
}

/// The longest a replay holds for a job.
const MAX_HOLD: Duration = Duration::from_secs(600);

impl ReplayTarget<'_> {
    /// The session time of frame `step` (the last frame reaches the last sample
    /// whatever the rounding of step · dt).
    fn time_of(&self, step: u64) -> f64 {
        if step + 1 == self.frames {
            self.end
        } else {
            self.t0 + step as f64 / self.opts.fps
        }
    }

    /// Holds the clock at `t` until the client is settled (its snapshot is the plan's
    /// and no job runs): `Some(hold tick)` while it is not.
    fn hold(&mut self, client: &Client, t: f64) -> Result<Option<Tick>, ReplayError> {
        if client.jobs_pending() == 0 && client.up_to_date() {
            self.held_since = None;
            return Ok(None);
        }
        let since = *self.held_since.get_or_insert_with(Instant::now);
        if since.elapsed() > MAX_HOLD {
            return Err(ReplayError::JobTimeout(MAX_HOLD.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(4));
        Ok(Some(Tick::Hold { t }))
    }
}

impl FrameTarget for ReplayTarget<'_> {
    type Source = PoseFileSource;
    type Error = ReplayError;

    fn next(&mut self, client: &mut Client) -> Result<Tick, ReplayError> {
        match self.phase {
            Phase::Done => Ok(Tick::End),
            Phase::Final => {
                let t = self.end;
                if let Some(hold) = self.hold(client, t)? {
                    return Ok(hold);
                }
                self.drawing = self.renderer.is_some();
                Ok(Tick::Frame {
                    t,
                    draw: self.drawing,
                })
            }
            Phase::Session => {
                let t = self.time_of(self.step);
                let last = self.step + 1 == self.frames;
                let sync = self.source.next_sync_after(self.t_prev);
                if last || sync.is_some_and(|e| e <= t) {
                    if let Some(hold) = self.hold(client, self.t_prev)? {
                        return Ok(hold);
                    }
                }
                let every = self.opts.every;
                // The last frame is drawn once the client has settled (Final).
                self.drawing = every > 0
                    && self.step.is_multiple_of(every)
                    && !last
                    && self.renderer.is_some();
                Ok(Tick::Frame {
                    t,
                    draw: self.drawing,
                })
            }
        }
    }

    fn source(&mut self) -> &mut PoseFileSource {
        self.source
    }

    fn show(
        &mut self,
        client: &Client,
        input: &InputFrame,
        out: &FrameOut,
    ) -> Result<(), ReplayError> {
        let t = input.t;
        let step = self.step.min(self.frames - 1);
        if self.drawing {
            if let Some(r) = self.renderer.as_deref_mut() {
                self.drawn
                    .push(draw_frame(r, client, out, step, t, self.opts)?);
            }
        }
        match self.phase {
            Phase::Session if self.step + 1 == self.frames => self.phase = Phase::Final,
            Phase::Session => {
                self.step += 1;
                self.t_prev = t;
            }
            Phase::Final => self.phase = Phase::Done,
            Phase::Done => {}
        }
        Ok(())
    }
}

/// Replays `source` through `client`, drawing with `renderer` (none: the client runs
/// and builds its scenes, nothing is drawn). The replay ends with the client settled
/// (every job the session started has finished), so the plan and the snapshot that
/// the caller reports agree; the last frame is drawn after that. Errors: the
/// renderer's, a job that never ends, or a frame rate or session length that cannot
/// be replayed ([`frame_count`]).
pub fn replay(
    client: &mut Client,
    source: &mut PoseFileSource,
    renderer: Option<&mut Renderer>,
    opts: &ReplayOptions,
) -> Result<ReplayOutcome, ReplayError> {
    replay_with(client, source, renderer, opts, &mut |_, _| {})
}

/// [`replay`], calling `observe` with the client and the result of every session
/// frame (and of the final frame after the client settled), for tests that check
/// each frame's scene against the client's state.
pub fn replay_with(
    client: &mut Client,
    source: &mut PoseFileSource,
    renderer: Option<&mut Renderer>,
    opts: &ReplayOptions,
    observe: &mut dyn FnMut(&Client, &FrameOut),
) -> Result<ReplayOutcome, ReplayError> {
    let frames = frame_count(source.file().duration(), opts.fps).map_err(ReplayError::Timing)?;
    let samples = &source.file().samples;
    let (t0, end) = (samples[0].t, samples[samples.len() - 1].t);
    let mut target = ReplayTarget {
        source,
        renderer,
        opts,
        frames,
        t0,
        end,
        step: 0,
        t_prev: t0,
        phase: Phase::Session,
        drawing: false,
        held_since: None,
        drawn: Vec::new(),
    };
    let stats = run_frames(client, &mut target, observe)?;
    Ok(ReplayOutcome {
        frames,
        hold_frames: stats.hold_frames,
        drawn: target.drawn,
        frame_times_ms: stats.times(),
        preview_ms: Percentiles::of(client.preview_ms.clone()),
    })
}

/// Draws a frame's scene, writes its PNG when asked, and counts its regions' pixels.
fn draw_frame(
    r: &mut Renderer,
    client: &Client,
    out: &FrameOut,
    step: u64,
    t: f64,
    opts: &ReplayOptions,
) -> Result<DrawnFrame, ReplayError> {
    let frame = r.render_offscreen(&out.scene, opts.size.0, opts.size.1)?;
    let file = match &opts.out {
        Some(dir) => {
            let name = format!("frame_{step:05}.png");
            frame.save_png(dir.join(&name))?;
            Some(name)
        }
        None => None,
    };
    let counts = region_counts(client, &frame);
    Ok(DrawnFrame {
        frame: step,
        t,
        file,
        region_pixels: counts.region_pixels,
        hidden: counts.hidden,
        tool_pixels: counts.tool_pixels,
    })
}

/// What a drawn frame's id buffer shows of the client's view.
#[derive(Clone, Debug, Default)]
pub struct RegionCounts {
    /// Pixels of each region (by its name in the view).
    pub region_pixels: BTreeMap<String, usize>,
    /// Regions hidden in the view.
    pub hidden: Vec<String>,
    /// Pixels of the tool being placed (its x-ray).
    pub tool_pixels: usize,
}

/// Counts the pixels of each of `client`'s regions in `frame`'s id buffer.
pub fn region_counts(client: &Client, frame: &crate::render::Frame) -> RegionCounts {
    let regions = client.regions();
    let mut region_pixels = BTreeMap::new();
    let histogram = frame.id_histogram();
    let tool_pixels = histogram.get(&ID_XRAY).copied().unwrap_or(0);
    for (id, n) in histogram {
        if let Some(r) = decode_region_id(id).and_then(|i| regions.get(i as usize)) {
            region_pixels.insert(display_name(&r.name), n);
        }
    }
    RegionCounts {
        region_pixels,
        hidden: regions
            .iter()
            .filter(|r| r.visibility == crate::plan::Visibility::Hidden)
            .map(|r| display_name(&r.name))
            .collect(),
        tool_pixels,
    }
}

/// A region's name for reports (`organ` before any operation).
pub fn display_name(name: &str) -> String {
    if name.is_empty() {
        "organ".into()
    } else {
        name.into()
    }
}

/// The plan as reports give it: operations with their exact `--op` forms and
/// strategies, the strategies, the active one and the tool being placed. A tool
/// without a reproducible form of its own (a bent grid, a surface whose file does
/// not hold it) is written as OBJ by `files` ([`crate::plan::op_forms`]).
pub fn plan_json(
    plan: &crate::plan::Plan,
    files: &crate::plan::op_forms::OpFiles,
) -> Result<serde_json::Value, crate::mesh::io::IoError> {
    let tools: Vec<_> = plan.ops.iter().map(|o| o.tool.clone()).collect();
    let forms = crate::plan::op_forms::op_forms(&tools, files)?;
    Ok(serde_json::json!({
        "operations": plan.ops.iter().zip(forms).map(|(o, op)| serde_json::json!({
            "tool": o.tool,
            "op": op,
            "strategy": o.strategy,
        })).collect::<Vec<_>>(),
        "strategies": plan.strategies,
        "active": plan.active,
        "pending": plan.pending,
        "visibility": plan.visibility,
    }))
}

/// The current view as reports give it: its regions with their figures and
/// visibility, and the volumes table.
pub fn view_json(client: &Client) -> serde_json::Value {
    serde_json::json!({
        "regions": client.regions().iter().map(|r| serde_json::json!({
            "name": display_name(&r.name),
            "tets": r.tets,
            "volume": r.volume,
            "tumour_volume": r.tumour_volume,
            "visibility": r.visibility,
        })).collect::<Vec<_>>(),
        "volumes": client.volumes(),
    })
}
