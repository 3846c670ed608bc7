//! Pose files: recorded device poses and buttons, replayed deterministically.
//!
//! Format (version 1), JSON Lines, UTF-8. Line 1 is the header:
//!
//! ```json
//! {"format":"resect-poses","version":1,"units":"m","space":"world",
//!  "devices":["head","pen","panel"],"mesh":"phantom:50000","note":"..."}
//! ```
//!
//! `units` must be `"m"` and `space` `"world"` (metres, y up; see
//! [`WorldFromMesh`](super::WorldFromMesh) for where the organ sits). `devices` lists
//! the tracked devices the file has (any of head, pen, panel). `mesh` (optional) names
//! the mesh the session was made for, in the CLI's form (`phantom:N` or a path);
//! `ops` (optional) the operations already in the plan when it starts (CLI forms).
//! Every further line is one sample:
//!
//! ```json
//! {"t":0.5,"head":{"p":[0,1.6,0],"q":[0,0,0,1]},"pen":{"p":[...],"q":[...]},
//!  "panel":null,"buttons":{"tip":false,"secondary":false}}
//! ```
//!
//! `t` is seconds and strictly increases; `p` a position in metres; `q` a unit
//! quaternion `[x, y, z, w]` (|q| within 1e-3 of 1); a listed device that is absent or
//! `null` is untracked in that sample. `"sync": true` (optional) marks a sample that
//! must meet a settled client: a replay holds its clock before it until every
//! partition job has finished (what a surgeon does by waiting for the result).
//! `"commands": [...]` (optional) carries the commands given at that time other than
//! by the pen on the panel (desktop keys, `--hide`/`--ghost`), in
//! [`Command`]'s serialised form. Empty lines and a UTF-8 byte-order mark are
//! allowed; unknown or repeated keys, devices listed twice, more than
//! [`MAX_OPS`] header operations and positions beyond [`MAX_POSITION_M`] are not.
//!
//! Sampling at time t: positions are interpolated linearly and orientations by slerp
//! between the samples around t when both track the device (else the earlier
//! sample's value holds); buttons hold the state of the last sample at or before t,
//! and every change of state is an edge at that sample's exact time, so a click
//! shorter than a frame is never lost.

use std::io::Write;
use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::command::Command;
use super::pose::{Button, ButtonEdge, Buttons, InputFrame, Pose, PoseSource};
use crate::partition::tool::Tool;
use crate::partition::MAX_OPS;

/// The `format` value of a pose file's header.
pub const FORMAT: &str = "resect-poses";
/// The version this build reads and writes.
pub const VERSION: u64 = 1;
/// Largest distance of a tracked device from the world origin, metres. Tracking
/// spaces are rooms; the bound keeps every later conversion (millimetres, f32
/// matrices, clip space) finite.
pub const MAX_POSITION_M: f64 = 1.0e4;

/// A pose file that could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PoseFileError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line is malformed.
    #[error("{path}:{line}: {msg}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was wrong and what was expected.
        msg: String,
    },
}

/// The header of a pose file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u64,
    /// Always `"m"`.
    pub units: String,
    /// Always `"world"`.
    pub space: String,
    /// Devices present (head, pen, panel).
    pub devices: Vec<String>,
    /// The mesh the session was made for (`phantom:N` or a path), if stated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// Operations already in the plan when the session starts (CLI forms, e.g.
    /// `plane:0,0,0,1,0,0`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ops: Vec<String>,
    /// The surface the panel's Surface button placed when the session was made
    /// (`--tool-surface`, `FILE[@TX,TY,TZ,QX,QY,QZ,QW,S]`); a replay uses it unless
    /// given another.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool_surface: Option<String>,
}

impl Header {
    /// A version-1 header for the three devices.
    pub fn new(mesh: Option<String>, note: Option<String>) -> Header {
        Header {
            format: FORMAT.into(),
            version: VERSION,
            units: "m".into(),
            space: "world".into(),
            devices: ["head", "pen", "panel"].map(String::from).to_vec(),
            mesh,
            note,
            ops: Vec::new(),
            tool_surface: None,
        }
    }
}

/// One sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sample {
    /// Seconds.
    pub t: f64,
    /// `world_from_head`.
    pub head: Option<Pose>,
    /// `world_from_pen`.
    pub pen: Option<Pose>,
    /// `world_from_panel`.
    pub panel: Option<Pose>,
    /// Button state.
    pub buttons: Buttons,
    /// The replay waits for running jobs before this sample.
    pub sync: bool,
    /// Commands given at this sample's time other than by the pen on the panel
    /// (desktop keys, the command line's `--hide` / `--ghost`), in order.
    pub commands: Vec<Command>,
}

/// A parsed pose file.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseFile {
    /// The header.
    pub header: Header,
    /// Samples, strictly increasing in time (at least one).
    pub samples: Vec<Sample>,
}

const DEVICES: [&str; 3] = ["head", "pen", "panel"];

impl PoseFile {
    /// Reads and checks a pose file.
    pub fn read(path: impl AsRef<Path>) -> Result<PoseFile, PoseFileError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PoseFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        PoseFile::parse(&text, path)
    }

    /// Parses pose-file text; `path` names it in errors. A UTF-8 byte-order mark
    /// before the header is skipped.
    pub fn parse(text: &str, path: &Path) -> Result<PoseFile, PoseFileError> {
        let err = |line: usize, msg: String| PoseFileError::Parse {
            path: path.to_path_buf(),
            line,
            msg,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty());
        let (hl, htext) = lines
            .next()
            .ok_or_else(|| err(1, "empty file: expected a header line".into()))?;
        let hv = strict_json(htext).map_err(|e| err(hl, format!("header is not JSON ({e})")))?;
        let header = parse_header(hv).map_err(|m| err(hl, m))?;
        let mut samples: Vec<Sample> = Vec::new();
        for (ln, l) in lines {
            let v = strict_json(l).map_err(|e| {
                err(
                    ln,
                    format!("not a JSON sample ({e}): a truncated line, a missing brace, a repeated key, or a non-number such as NaN?"),
                )
            })?;
            let s = parse_sample(&v, &header.devices).map_err(|m| err(ln, m))?;
            if let Some(prev) = samples.last() {
                if s.t <= prev.t {
                    return Err(err(
                        ln,
                        format!(
                            "time {} does not increase (previous sample at {}); times must strictly increase",
                            s.t, prev.t
                        ),
                    ));
                }
            }
            samples.push(s);
        }
        if samples.is_empty() {
            return Err(err(hl, "no samples after the header".into()));
        }
        Ok(PoseFile { header, samples })
    }

    /// Writes the file (header and samples).
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), PoseFileError> {
        let path = path.as_ref();
        let io = |source| PoseFileError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut w = PoseWriter::create(path, &self.header)?;
        for s in &self.samples {
            w.push(s).map_err(io)?;
        }
        w.finish().map_err(io)
    }

    /// The sample time span.
    pub fn duration(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.t) - self.samples[0].t
    }
}

fn field(v: &Value, k: &str) -> String {
    v.get(k).map_or("missing".into(), |x| x.to_string())
}

/// The header line's checks: format and version first (so an old or foreign file
/// says so), then every field, no unknown keys, devices listed once, and operations
/// the plan can hold and parse.
fn parse_header(hv: Value) -> Result<Header, String> {
    if hv.get("format").and_then(Value::as_str) != Some(FORMAT) {
        return Err(format!(
            "header format is {}, expected \"{FORMAT}\"",
            field(&hv, "format")
        ));
    }
    if hv.get("version").and_then(Value::as_u64) != Some(VERSION) {
        return Err(format!(
            "unsupported version {}, this build reads version {VERSION}",
            field(&hv, "version")
        ));
    }
    let header: Header = serde_json::from_value(hv).map_err(|e| format!("header: {e}"))?;
    if header.units != "m" {
        return Err(format!("units \"{}\", expected \"m\"", header.units));
    }
    if header.space != "world" {
        return Err(format!("space \"{}\", expected \"world\"", header.space));
    }
    for (i, d) in header.devices.iter().enumerate() {
        if !DEVICES.contains(&d.as_str()) {
            return Err(format!(
                "unknown device \"{d}\", expected head, pen or panel"
            ));
        }
        if header.devices[..i].contains(d) {
            return Err(format!("device \"{d}\" is listed twice in \"devices\""));
        }
    }
    if header.ops.len() > MAX_OPS {
        return Err(format!(
            "\"ops\" has {} operations; a plan holds at most {MAX_OPS}",
            header.ops.len()
        ));
    }
    for (k, op) in header.ops.iter().enumerate() {
        Tool::parse(op).map_err(|e| format!("ops[{k}] \"{op}\": {e}"))?;
    }
    Ok(header)
}

/// Parses one line of JSON, refusing an object with a repeated key (serde_json keeps
/// the last one silently).
fn strict_json(text: &str) -> Result<Value, serde_json::Error> {
    use serde::de::{DeserializeSeed, Error, MapAccess, SeqAccess, Visitor};
    struct Strict;
    impl<'de> DeserializeSeed<'de> for Strict {
        type Value = Value;
        fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
            d.deserialize_any(Strict)
        }
    }
    impl<'de> Visitor<'de> for Strict {
        type Value = Value;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("JSON")
        }
        fn visit_bool<E>(self, b: bool) -> Result<Value, E> {
            Ok(Value::Bool(b))
        }
        fn visit_i64<E>(self, x: i64) -> Result<Value, E> {
            Ok(x.into())
        }
        fn visit_u64<E>(self, x: u64) -> Result<Value, E> {
            Ok(x.into())
        }
        fn visit_f64<E: Error>(self, x: f64) -> Result<Value, E> {
            serde_json::Number::from_f64(x)
                .map(Value::Number)
                .ok_or_else(|| E::custom(format!("number {x} is out of range")))
        }
        fn visit_str<E>(self, s: &str) -> Result<Value, E> {
            Ok(Value::String(s.to_owned()))
        }
        fn visit_unit<E>(self) -> Result<Value, E> {
            Ok(Value::Null)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Value, A::Error> {
            let mut v = Vec::new();
            while let Some(x) = a.next_element_seed(Strict)? {
                v.push(x);
            }
            Ok(Value::Array(v))
        }
        fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Value, A::Error> {
            let mut m = serde_json::Map::new();
            while let Some(k) = a.next_key::<String>()? {
                let x = a.next_value_seed(Strict)?;
                if m.insert(k.clone(), x).is_some() {
                    return Err(A::Error::custom(format!("key \"{k}\" appears twice")));
                }
            }
            Ok(Value::Object(m))
        }
    }
    let mut de = serde_json::Deserializer::from_str(text);
    let v = Strict.deserialize(&mut de)?;
    de.end()?;
    Ok(v)
}

/// `N` finite numbers at key `key` of `v` (named `what.key` in errors).
fn finite<const N: usize>(v: &Value, what: &str, key: &str) -> Result<[f64; N], String> {
    let x = v
        .get(key)
        .ok_or_else(|| format!("{what}: missing \"{key}\""))?;
    let a = x
        .as_array()
        .filter(|a| a.len() == N)
        .ok_or_else(|| format!("{what}.{key}: expected an array of {N} numbers, found {x}"))?;
    let mut out = [0.0; N];
    for (k, e) in a.iter().enumerate() {
        out[k] = e
            .as_f64()
            .filter(|f| f.is_finite())
            .ok_or_else(|| format!("{what}.{key}[{k}]: expected a finite number, found {e}"))?;
    }
    Ok(out)
}

/// Refuses keys of an object other than `allowed` (`what` names it in the error).
fn only_keys(v: &Value, what: &str, allowed: &[&str]) -> Result<(), String> {
    let obj = v
        .as_object()
        .ok_or_else(|| format!("{what}: expected an object, found {v}"))?;
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(format!(
            "{what}: unknown key \"{k}\", expected {}",
            allowed.join(" or ")
        )),
        None => Ok(()),
    }
}

fn parse_pose(v: &Value, dev: &str) -> Result<Option<Pose>, String> {
    if v.is_null() {
        return Ok(None);
    }
    only_keys(v, dev, &["p", "q"])?;
    let p: [f64; 3] = finite(v, dev, "p")?;
    if let Some(k) = (0..3).find(|&k| p[k].abs() > MAX_POSITION_M) {
        return Err(format!(
            "{dev}.p[{k}] = {}: expected a position within ±{MAX_POSITION_M} m of the origin",
            p[k]
        ));
    }
    let q: [f64; 4] = finite(v, dev, "q")?;
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (n - 1.0).abs() > 1e-3 {
        return Err(format!(
            "{dev}.q has length {n:.6}, expected a unit quaternion (within 1e-3)"
        ));
    }
    Ok(Some(Pose::new(
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32),
        Quat::from_xyzw(q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32).normalize(),
    )))
}

fn parse_buttons(b: &Value) -> Result<Buttons, String> {
    only_keys(b, "buttons", &["tip", "secondary"])?;
    let flag = |name: &str| -> Result<bool, String> {
        match b.get(name) {
            None => Ok(false),
            Some(Value::Bool(x)) => Ok(*x),
            Some(x) => Err(format!("buttons.{name}: expected true or false, found {x}")),
        }
    };
    Ok(Buttons {
        tip: flag("tip")?,
        secondary: flag("secondary")?,
    })
}

fn parse_sample(v: &Value, devices: &[String]) -> Result<Sample, String> {
    let obj = v
        .as_object()
        .ok_or_else(|| format!("expected a JSON object per sample, found {v}"))?;
    let t = obj
        .get("t")
        .ok_or("missing time \"t\"")?
        .as_f64()
        .filter(|t| t.is_finite())
        .ok_or_else(|| format!("\"t\": expected a finite number, found {}", obj["t"]))?;
    let mut s = Sample {
        t,
        ..Sample::default()
    };
    for (k, x) in obj {
        match k.as_str() {
            "t" => {}
            "buttons" => s.buttons = parse_buttons(x)?,
            "sync" => {
                s.sync = x
                    .as_bool()
                    .ok_or_else(|| format!("\"sync\": expected true or false, found {x}"))?
            }
            "commands" => {
                s.commands = serde_json::from_value(x.clone()).map_err(|e| {
                    format!("\"commands\": {e} (expected an array of commands such as \"undo\" or {{\"add_tool\":\"sphere\"}})")
                })?
            }
            d if DEVICES.contains(&d) => {
                if !devices.iter().any(|h| h == d) {
                    return Err(format!("device \"{d}\" is not listed in the header"));
                }
                let pose = parse_pose(x, d)?;
                match d {
                    "head" => s.head = pose,
                    "pen" => s.pen = pose,
                    _ => s.panel = pose,
                }
            }
            other => return Err(format!("unknown key \"{other}\" in a sample, expected t, head, pen, panel, buttons, sync or commands")),
        }
    }
    Ok(s)
}

fn pose_json(p: &Option<Pose>) -> Value {
    match p {
        None => Value::Null,
        Some(p) => serde_json::json!({
            "p": p.position.to_array(),
            "q": p.orientation.to_array(),
        }),
    }
}

/// Writes a pose file line by line (for recording a live source).
pub struct PoseWriter {
    out: std::io::BufWriter<std::fs::File>,
}

impl PoseWriter {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, header: &Header) -> Result<PoseWriter, PoseFileError> {
        let io = |source| PoseFileError::Io {
            path: path.to_path_buf(),
            source,
        };
        let f = std::fs::File::create(path).map_err(io)?;
        let mut out = std::io::BufWriter::new(f);
        let h = serde_json::to_string(header).expect("a header serializes");
        writeln!(out, "{h}").map_err(io)?;
        Ok(PoseWriter { out })
    }

    /// Appends a sample.
    pub fn push(&mut self, s: &Sample) -> std::io::Result<()> {
        let mut v = serde_json::json!({
            "t": s.t,
            "head": pose_json(&s.head),
            "pen": pose_json(&s.pen),
            "panel": pose_json(&s.panel),
            "buttons": {"tip": s.buttons.tip, "secondary": s.buttons.secondary},
        });
        if s.sync {
            v["sync"] = Value::Bool(true);
        }
        if !s.commands.is_empty() {
            v["commands"] = serde_json::to_value(&s.commands).expect("commands serialize");
        }
        writeln!(self.out, "{v}")
    }

    /// Flushes the file.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Replays a [`PoseFile`] as a [`PoseSource`].
pub struct PoseFileSource {
    file: PoseFile,
    /// Time of the previous request (edges after it are reported next).
    last_t: Option<f64>,
}

impl PoseFileSource {
    /// A source over `file`.
    pub fn new(file: PoseFile) -> PoseFileSource {
        PoseFileSource { file, last_t: None }
    }

    /// The file being replayed.
    pub fn file(&self) -> &PoseFile {
        &self.file
    }

    /// Index of the last sample at or before `t` (0 before the first).
    fn index_at(&self, t: f64) -> usize {
        self.file
            .samples
            .partition_point(|s| s.t <= t)
            .saturating_sub(1)
    }

    /// The pose of one device at `t`.
    fn device_at(&self, t: f64, get: impl Fn(&Sample) -> Option<Pose>) -> Option<Pose> {
        let s = &self.file.samples;
        let i = self.index_at(t);
        let a = get(&s[i])?;
        match s.get(i + 1).and_then(|n| get(n).map(|b| (n.t, b))) {
            Some((tb, b)) if t > s[i].t => {
                let f = ((t - s[i].t) / (tb - s[i].t)).clamp(0.0, 1.0) as f32;
                Some(a.interpolate(&b, f))
            }
            _ => Some(a),
        }
    }

    /// Time of the first sync sample after `t`, if any.
    pub fn next_sync_after(&self, t: f64) -> Option<f64> {
        let s = &self.file.samples;
        let start = s.partition_point(|x| x.t <= t);
        s[start..].iter().find(|x| x.sync).map(|x| x.t)
    }

    /// Pen pose at `t`.
    pub fn pen_at(&self, t: f64) -> Option<Pose> {
        self.device_at(t, |s| s.pen)
    }
}

impl PoseSource for PoseFileSource {
    fn frame(&mut self, t: f64) -> InputFrame {
        let s = &self.file.samples;
        let mut edges = Vec::new();
        let mut commands = Vec::new();
        let from = self.last_t.unwrap_or(f64::NEG_INFINITY);
        let start = s.partition_point(|x| x.t <= from);
        for i in start..s.len() {
            if s[i].t > t {
                break;
            }
            commands.extend(s[i].commands.iter().cloned());
            let prev = if i == 0 {
                Buttons::default()
            } else {
                s[i - 1].buttons
            };
            for (button, was, now) in [
                (Button::Tip, prev.tip, s[i].buttons.tip),
                (Button::Secondary, prev.secondary, s[i].buttons.secondary),
            ] {
                if was != now {
                    edges.push(ButtonEdge {
                        t: s[i].t,
                        button,
                        pressed: now,
                        pen: s[i].pen,
                    });
                }
            }
        }
        self.last_t = Some(t);
        let i = self.index_at(t);
        let buttons = if t < s[0].t {
            Buttons::default()
        } else {
            s[i].buttons
        };
        InputFrame {
            t,
            head: self.device_at(t, |x| x.head),
            pen: self.device_at(t, |x| x.pen),
            panel: self.device_at(t, |x| x.panel),
            buttons,
            edges,
            commands,
        }
    }

    fn end_time(&self) -> Option<f64> {
        self.file.samples.last().map(|s| s.t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = r#"{"format":"resect-poses","version":1,"units":"m","space":"world","devices":["head","pen","panel"]}"#;

    fn parse(body: &str) -> Result<PoseFile, PoseFileError> {
        PoseFile::parse(&format!("{HEADER}\n{body}"), Path::new("s.poses"))
    }

    fn msg(r: Result<PoseFile, PoseFileError>) -> String {
        r.expect_err("must fail").to_string()
    }

    const S0: &str = r#"{"t":0,"pen":{"p":[0,0,0],"q":[0,0,0,1]},"buttons":{"tip":false}}"#;
    const S1: &str =
        r#"{"t":1,"pen":{"p":[1,0,0],"q":[0,0.7071068,0,0.7071068]},"buttons":{"tip":true}}"#;

    #[test]
    fn interpolates_and_reports_exact_edges() {
        let f = parse(&format!("{S0}\n{S1}\n")).unwrap();
        let mut src = PoseFileSource::new(f);
        let a = src.frame(0.25);
        assert!(a.edges.is_empty());
        let pen = a.pen.unwrap();
        assert!((pen.position.x - 0.25).abs() < 1e-6);
        let angle = pen.orientation.angle_between(Quat::IDENTITY);
        assert!((angle - std::f32::consts::FRAC_PI_2 * 0.25).abs() < 1e-4);
        assert!(!a.buttons.tip && a.head.is_none());
        let b = src.frame(2.0);
        assert_eq!(b.edges.len(), 1);
        assert_eq!(b.edges[0].t, 1.0);
        assert!(b.edges[0].pressed && b.buttons.tip);
        // The same window twice reports nothing new.
        assert!(src.frame(2.0).edges.is_empty());
    }

    #[test]
    fn a_click_inside_one_frame_gives_both_edges() {
        let body = [
            S0.to_string(),
            S0.replace("\"t\":0", "\"t\":0.01").replace("false", "true"),
            S0.replace("\"t\":0", "\"t\":0.02"),
        ]
        .join("\n");
        let mut src = PoseFileSource::new(parse(&body).unwrap());
        let f = src.frame(0.05);
        let kinds: Vec<(f64, bool)> = f.edges.iter().map(|e| (e.t, e.pressed)).collect();
        assert_eq!(kinds, vec![(0.01, true), (0.02, false)]);
        assert!(!f.buttons.tip);
    }

    #[test]
    fn round_trips_through_the_writer() {
        let f = parse(&format!("{S0}\n{S1}\n")).unwrap();
        let dir = std::env::temp_dir().join(format!("resect-poses-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rt.poses");
        f.write(&path).unwrap();
        let g = PoseFile::read(&path).unwrap();
        assert_eq!(f, g);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn commands_round_trip_and_reach_the_frame_once() {
        let mut f = parse(&format!("{S0}\n{S1}\n")).unwrap();
        f.samples[1].commands = vec![
            Command::Undo,
            Command::AddTool(crate::interact::ToolKind::Sphere),
            Command::SetVisibilityMany {
                keys: vec![1, 3],
                mode: crate::plan::Visibility::Hidden,
            },
        ];
        let dir = std::env::temp_dir().join(format!("resect-cmds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.poses");
        f.write(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains(r#""commands":["undo",{"add_tool":"sphere"}"#),
            "{text}"
        );
        let g = PoseFile::read(&path).unwrap();
        assert_eq!(f, g);
        std::fs::remove_dir_all(&dir).unwrap();
        let mut src = PoseFileSource::new(g);
        assert!(src.frame(0.5).commands.is_empty());
        assert_eq!(src.frame(1.5).commands, f.samples[1].commands);
        assert!(src.frame(2.0).commands.is_empty());
        let m = msg(parse(
            &S0.replace("\"buttons\"", "\"commands\":[\"jump\"],\"buttons\""),
        ));
        assert!(
            m.contains("s.poses:2: \"commands\"") && m.contains("unknown variant"),
            "{m}"
        );
    }

    #[test]
    fn bad_input_names_the_line() {
        let wrong_version = PoseFile::parse(
            &HEADER.replace("\"version\":1", "\"version\":7"),
            Path::new("s.poses"),
        );
        assert!(msg(wrong_version).contains("s.poses:1: unsupported version 7"));
        let m = msg(parse(&format!("{S1}\n{S0}\n")));
        assert!(
            m.contains("s.poses:3:") && m.contains("does not increase"),
            "{m}"
        );
        let m = msg(parse(&S0.replace("[0,0,0]", "[0,NaN,0]")));
        assert!(m.contains("s.poses:2:"), "{m}");
        let m = msg(parse(&S0.replace("[0,0,0,1]", "[0,0,0,2]")));
        assert!(
            m.contains("s.poses:2:") && m.contains("unit quaternion"),
            "{m}"
        );
        let m = msg(parse(&format!("{S0}\n{}", &S1[..30])));
        assert!(m.contains("s.poses:3:") && m.contains("truncated"), "{m}");
        let m = msg(parse(&S0.replace("\"t\":0", "\"t\":\"soon\"")));
        assert!(m.contains("s.poses:2:") && m.contains("\"t\""), "{m}");
        let m = msg(parse(&S0.replace("pen", "hand")));
        assert!(m.contains("unknown key \"hand\""), "{m}");
        let m = msg(parse(""));
        assert!(m.contains("no samples"), "{m}");
        let m = msg(PoseFile::parse(
            &HEADER.replace("\"m\"", "\"mm\""),
            Path::new("s.poses"),
        ));
        assert!(m.contains("units \"mm\""), "{m}");
        let m = msg(PoseFile::parse(
            "{\"format\":\"other\"}",
            Path::new("s.poses"),
        ));
        assert!(m.contains("expected \"resect-poses\""), "{m}");
    }
}
