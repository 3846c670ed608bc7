//! Pose files (the resect format, version 1, JSON Lines) read and sampled by the
//! runtime: line 1 a header `{"format":"resect-poses","version":1,"units":"m",
//! "space":"world","devices":[...]}`, then samples `{"t":..,"head":{"p":[..],"q":[..]},
//! "pen":..,"panel":..,"buttons":{"tip":..,"secondary":..},"sync":..}`. The
//! file's world space is this runtime's STAGE space.

use std::path::Path;

use glam::{Quat, Vec3};
use serde_json::Value;

/// A rigid pose: `stage_from_device`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Orientation.
    pub q: Quat,
    /// Position in metres.
    pub p: Vec3,
}

impl Pose {
    /// The identity.
    pub const IDENTITY: Pose = Pose {
        q: Quat::IDENTITY,
        p: Vec3::ZERO,
    };

    /// `self * other` (apply `other` first). Composing with a pose that does not
    /// rotate keeps the other orientation bit for bit (a device located in STAGE
    /// space is exactly the pose file's), otherwise the product is renormalised.
    pub fn mul(&self, other: &Pose) -> Pose {
        let q = if self.q == Quat::IDENTITY {
            other.q
        } else if other.q == Quat::IDENTITY {
            self.q
        } else {
            (self.q * other.q).normalize()
        };
        Pose {
            q,
            p: self.p + self.q * other.p,
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let q = self.q.conjugate();
        Pose {
            q,
            p: -(q * self.p),
        }
    }

    fn lerp(&self, other: &Pose, s: f32) -> Pose {
        Pose {
            q: self.q.slerp(other.q, s).normalize(),
            p: self.p.lerp(other.p, s),
        }
    }
}

/// The two buttons a pose file records.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Buttons {
    /// The pen's tip (select / trigger).
    pub tip: bool,
    /// The pen's secondary button.
    pub secondary: bool,
}

/// One sample of a pose file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Seconds.
    pub t: f64,
    /// `stage_from_head`.
    pub head: Option<Pose>,
    /// `stage_from_pen`.
    pub pen: Option<Pose>,
    /// `stage_from_panel`.
    pub panel: Option<Pose>,
    /// Buttons.
    pub buttons: Buttons,
    /// The client must be settled before the clock passes this sample.
    pub sync: bool,
}

/// What the devices are at one moment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Devices {
    /// `stage_from_head`.
    pub head: Option<Pose>,
    /// `stage_from_pen`.
    pub pen: Option<Pose>,
    /// `stage_from_panel`.
    pub panel: Option<Pose>,
    /// Buttons held at that moment.
    pub buttons: Buttons,
}

/// A parsed pose file.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseFile {
    /// Samples, strictly increasing in `t` (at least one).
    pub samples: Vec<Sample>,
}

/// Where the devices are without a pose file: standing head, pen in the right
/// hand and panel in the left, in front at waist height.
pub fn still_devices() -> Devices {
    Devices {
        head: Some(Pose {
            q: Quat::IDENTITY,
            p: Vec3::new(0.0, 1.6, 0.0),
        }),
        pen: Some(Pose {
            q: Quat::IDENTITY,
            p: Vec3::new(0.2, 1.2, -0.4),
        }),
        panel: Some(Pose {
            q: Quat::IDENTITY,
            p: Vec3::new(-0.2, 1.2, -0.4),
        }),
        buttons: Buttons::default(),
    }
}

impl PoseFile {
    /// Reads a pose file; errors name the file and line.
    pub fn read(path: &Path) -> Result<PoseFile, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        PoseFile::parse(&text).map_err(|(line, msg)| format!("{}:{line}: {msg}", path.display()))
    }

    /// Parses pose-file text; an error is (1-based line, message).
    pub fn parse(text: &str) -> Result<PoseFile, (usize, String)> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty());
        let (hl, header) = lines
            .next()
            .ok_or((1, "empty file: expected a header line".to_string()))?;
        let devices = parse_header(header).map_err(|m| (hl, m))?;
        let mut samples: Vec<Sample> = Vec::new();
        for (line, text) in lines {
            let s = parse_sample(text, &devices).map_err(|m| (line, m))?;
            if let Some(prev) = samples.last() {
                if s.t <= prev.t {
                    return Err((
                        line,
                        format!("t = {} does not increase (previous {})", s.t, prev.t),
                    ));
                }
            }
            samples.push(s);
        }
        if samples.is_empty() {
            return Err((hl, "no samples after the header".into()));
        }
        Ok(PoseFile { samples })
    }

    /// The time of the last sample.
    pub fn end(&self) -> f64 {
        self.samples[self.samples.len() - 1].t
    }

    /// The devices at time `t` (seconds): positions interpolated linearly and
    /// orientations by slerp when both neighbours track the device, else the
    /// earlier sample's value; buttons those of the last sample at or before `t`.
    pub fn at(&self, t: f64) -> Devices {
        let i = self.samples.partition_point(|s| s.t <= t);
        if i == 0 {
            let s = &self.samples[0];
            return Devices {
                head: s.head,
                pen: s.pen,
                panel: s.panel,
                buttons: Buttons::default(),
            };
        }
        let a = &self.samples[i - 1];
        // At a sample's own time its values exactly (as resect's replay samples).
        let Some(b) = self.samples.get(i).filter(|_| t > a.t) else {
            return Devices {
                head: a.head,
                pen: a.pen,
                panel: a.panel,
                buttons: a.buttons,
            };
        };
        let s = ((t - a.t) / (b.t - a.t)) as f32;
        let mix = |x: Option<Pose>, y: Option<Pose>| match (x, y) {
            (Some(x), Some(y)) => Some(x.lerp(&y, s)),
            (x, _) => x,
        };
        Devices {
            head: mix(a.head, b.head),
            pen: mix(a.pen, b.pen),
            panel: mix(a.panel, b.panel),
            buttons: a.buttons,
        }
    }

    /// The first `sync` sample strictly after `t`, if any.
    pub fn next_sync_after(&self, t: f64) -> Option<f64> {
        self.samples.iter().find(|s| s.sync && s.t > t).map(|s| s.t)
    }

    /// Every change of a button, in time order: (time, buttons after the change).
    pub fn button_changes(&self) -> Vec<(f64, Buttons)> {
        let mut held = Buttons::default();
        let mut out = Vec::new();
        for s in &self.samples {
            if s.buttons != held {
                held = s.buttons;
                out.push((s.t, held));
            }
        }
        out
    }
}

fn parse_header(text: &str) -> Result<Vec<String>, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("header is not JSON ({e})"))?;
    let want = |key: &str, expected: Value| -> Result<(), String> {
        match v.get(key) {
            Some(x) if *x == expected => Ok(()),
            other => Err(format!(
                "header {key} is {}, expected {expected}",
                other.map_or("missing".into(), |x| x.to_string())
            )),
        }
    };
    want("format", Value::from("resect-poses"))?;
    want("version", Value::from(1))?;
    want("units", Value::from("m"))?;
    want("space", Value::from("world"))?;
    let devices = v
        .get("devices")
        .and_then(Value::as_array)
        .ok_or("header devices: expected a list of device names")?;
    devices
        .iter()
        .map(|d| match d.as_str() {
            Some(n @ ("head" | "pen" | "panel")) => Ok(n.to_string()),
            _ => Err(format!(
                "header devices: {d} is not one of head, pen, panel"
            )),
        })
        .collect()
}

fn parse_sample(text: &str, devices: &[String]) -> Result<Sample, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("sample is not JSON ({e})"))?;
    let t = v
        .get("t")
        .and_then(Value::as_f64)
        .filter(|t| t.is_finite())
        .ok_or("t: expected a number of seconds")?;
    let device = |name: &str| -> Result<Option<Pose>, String> {
        match v.get(name) {
            None | Some(Value::Null) => Ok(None),
            Some(_) if !devices.iter().any(|d| d == name) => {
                Err(format!("{name}: not listed in the header's devices"))
            }
            Some(p) => parse_pose(p).map(Some).map_err(|m| format!("{name}: {m}")),
        }
    };
    let button = |name: &str| -> Result<bool, String> {
        match v.get("buttons").and_then(|b| b.get(name)) {
            None => Ok(false),
            Some(b) => b
                .as_bool()
                .ok_or(format!("buttons.{name}: expected true or false")),
        }
    };
    let sync = match v.get("sync") {
        None => false,
        Some(b) => b.as_bool().ok_or("sync: expected true or false")?,
    };
    Ok(Sample {
        t,
        head: device("head")?,
        pen: device("pen")?,
        panel: device("panel")?,
        buttons: Buttons {
            tip: button("tip")?,
            secondary: button("secondary")?,
        },
        sync,
    })
}

fn parse_pose(v: &Value) -> Result<Pose, String> {
    let numbers = |key: &str, n: usize| -> Result<Vec<f32>, String> {
        let list = v
            .get(key)
            .and_then(Value::as_array)
            .filter(|a| a.len() == n);
        let list = list.ok_or(format!("{key}: expected {n} numbers"))?;
        list.iter()
            .map(|x| x.as_f64().filter(|x| x.is_finite()).map(|x| x as f32))
            .collect::<Option<Vec<f32>>>()
            .ok_or(format!("{key}: expected {n} finite numbers"))
    };
    let p = numbers("p", 3)?;
    let q = numbers("q", 4)?;
    let q = Quat::from_xyzw(q[0], q[1], q[2], q[3]);
    if (q.length() - 1.0).abs() > 1e-3 {
        return Err(format!(
            "q has length {}, expected a unit quaternion",
            q.length()
        ));
    }
    Ok(Pose {
        q: q.normalize(),
        p: Vec3::new(p[0], p[1], p[2]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = r#"{"format":"resect-poses","version":1,"units":"m","space":"world","devices":["head","pen","panel"]}
{"t":0.0,"head":{"p":[0,1.6,0],"q":[0,0,0,1]},"pen":{"p":[0,1,0],"q":[0,0,0,1]},"panel":null,"buttons":{"tip":false,"secondary":false}}

{"t":1.0,"head":{"p":[1,1.6,0],"q":[0,0,0,1]},"pen":null,"buttons":{"tip":true,"secondary":false},"sync":true}
{"t":2.0,"head":{"p":[1,1.6,0],"q":[0,0,0,1]},"buttons":{"tip":false,"secondary":false}}
"#;

    #[test]
    fn samples_interpolate_and_buttons_hold() {
        let f = PoseFile::parse(FILE).unwrap();
        assert_eq!(f.samples.len(), 3);
        let d = f.at(0.25);
        assert!((d.head.unwrap().p.x - 0.25).abs() < 1e-6);
        // The pen is untracked in the next sample: the earlier value holds.
        assert_eq!(d.pen.unwrap().p, Vec3::new(0.0, 1.0, 0.0));
        assert!(!d.buttons.tip);
        assert!(f.at(1.5).buttons.tip);
        assert_eq!(f.at(1.5).pen, None);
        assert_eq!(f.next_sync_after(0.5), Some(1.0));
        assert_eq!(f.next_sync_after(1.0), None);
        let changes = f.button_changes();
        assert_eq!(changes.len(), 2);
        assert_eq!(changes[0].0, 1.0);
        assert_eq!(f.end(), 2.0);
    }

    #[test]
    fn bad_lines_are_named() {
        let bad = FILE.replace(r#""t":2.0"#, r#""t":0.5"#);
        assert_eq!(PoseFile::parse(&bad).unwrap_err().0, 5);
        let bad = FILE.replace(r#""q":[0,0,0,1]},"pen""#, r#""q":[0,0,0,2]},"pen""#);
        let (line, msg) = PoseFile::parse(&bad).unwrap_err();
        assert_eq!(line, 2);
        assert!(msg.starts_with("head: q has length 2"), "{msg}");
        assert_eq!(PoseFile::parse("{\"format\":\"other\"}").unwrap_err().0, 1);
    }
}
