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

use super::client::Client;
use crate::interact::pose_file::PoseFileSource;
use crate::interact::PoseSource;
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

/// Replays `source` through `client`, drawing with `renderer` (none: the client runs
/// and builds its scenes, nothing is drawn). Errors are the renderer's.
pub fn replay(
    client: &mut Client,
    source: &mut PoseFileSource,
    mut renderer: Option<&mut Renderer>,
    opts: &ReplayOptions,
) -> Result<ReplayOutcome, ReplayError> {
    let t0 = source.file().samples[0].t;
    let end = source.end_time().unwrap_or(t0);
    let dt = 1.0 / opts.fps;
    let (mut idle, mut busy) = (Vec::new(), Vec::new());
    let mut drawn = Vec::new();
    let mut hold_frames = 0u64;
    let mut step = 0u64;
    let mut t_prev = f64::NEG_INFINITY;
    let max_hold = Duration::from_secs(600);
    loop {
        let t = t0 + step as f64 * dt;
        let last = t >= end;
        let sync_due = last || source.next_sync_after(t_prev).is_some_and(|e| e <= t);
        if sync_due && !client.up_to_date() {
            // Hold the clock: draw a frame at the previous time (no new edges).
            let hold_start = Instant::now();
            loop {
                let input = source.frame(t_prev.max(t0));
                let busy_now = client.jobs_pending() > 0;
                let out = client.frame(&input, false);
                if busy_now {
                    busy.push(out.cpu_ms);
                }
                hold_frames += 1;
                if client.jobs_pending() == 0 && client.up_to_date() {
                    break;
                }
                if hold_start.elapsed() > max_hold {
                    return Err(ReplayError::JobTimeout(max_hold.as_secs()));
                }
                std::thread::sleep(Duration::from_millis(4));
            }
        }
        let draw = last || (opts.every > 0 && step % opts.every == 0);
        let busy_now = client.jobs_pending() > 0;
        let input = source.frame(t);
        let out = client.frame(&input, draw && renderer.is_some());
        if busy_now {
            busy.push(out.cpu_ms);
        } else {
            idle.push(out.cpu_ms);
        }
        if draw {
            if let Some(r) = renderer.as_deref_mut() {
                let frame = r.render_offscreen(&out.scene, opts.size.0, opts.size.1)?;
                let file = match &opts.out {
                    Some(dir) => {
                        let name = format!("frame_{step:05}.png");
                        frame.save_png(dir.join(&name))?;
                        Some(name)
                    }
                    None => None,
                };
                let regions = client.regions();
                let mut region_pixels = BTreeMap::new();
                let histogram = frame.id_histogram();
                let tool_pixels = histogram.get(&ID_XRAY).copied().unwrap_or(0);
                for (id, n) in histogram {
                    if let Some(i) = decode_region_id(id) {
                        if let Some(r) = regions.get(i as usize) {
                            region_pixels.insert(display_name(&r.name), n);
                        }
                    }
                }
                drawn.push(DrawnFrame {
                    frame: step,
                    t,
                    file,
                    region_pixels,
                    hidden: regions
                        .iter()
                        .filter(|r| r.visibility == crate::plan::Visibility::Hidden)
                        .map(|r| display_name(&r.name))
                        .collect(),
                    tool_pixels,
                });
            }
        }
        t_prev = t;
        step += 1;
        if last {
            break;
        }
    }
    Ok(ReplayOutcome {
        frames: step,
        hold_frames,
        drawn,
        frame_times_ms: FrameTimes {
            idle: Percentiles::of(idle),
            busy: Percentiles::of(busy),
        },
        preview_ms: Percentiles::of(client.preview_ms.clone()),
    })
}

/// A region's name for reports (`organ` before any operation).
pub fn display_name(name: &str) -> String {
    if name.is_empty() {
        "organ".into()
    } else {
        name.into()
    }
}
