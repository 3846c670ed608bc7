//! The plan file: a versioned JSON document holding the plan with its undo and redo
//! steps, the mesh it was made on (path and content hash), tumour and vessel
//! references and notes. docs/plan-format.md describes every field.
//!
//! Reading checks the format and version before anything else (a newer file is
//! refused naming both versions), then the structure (serde's errors carry line and
//! column), then the meaning (tools in their domain, strategy indices, operation
//! ids, region ids); an error never leaves a half-read plan behind. Writing is
//! atomic: a temporary file beside the target, fsync, rename over the target, fsync
//! of the folder, so a crash leaves either the old file or the new one.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::colors::Rgb;
use super::{
    ColorEntry, History, Plan, PlanOp, Strategy, Visibility, VisibilityEntry, MAX_NEXT_OP_ID,
    MAX_OPS,
};
use crate::partition::tool::Tool;

/// The `format` field of every plan file.
pub const FORMAT: &str = "resect-plan";
/// The plan file version this resect writes and the newest it reads. Version 2
/// added region colours (`colors`); version 1 files are read as they are.
pub const VERSION: u32 = 2;

/// Why a plan file could not be read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanFileError {
    /// The file system refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Not JSON, or JSON of the wrong shape.
    #[error("{path}: line {line}, column {column}: {msg}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was expected.
        msg: String,
    },
    /// The JSON is not a resect plan.
    #[error("{path}: not a resect plan (expected \"format\": \"{FORMAT}\", found {found})")]
    NotAPlan {
        /// The file.
        path: PathBuf,
        /// The format field found.
        found: String,
    },
    /// Written by a newer resect.
    #[error("{path}: plan file version {found} is newer than this resect reads (version {VERSION}); open it with a newer resect")]
    Newer {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u64,
    },
    /// Well-formed JSON whose content is inconsistent.
    #[error("{path}: {what}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Where in the document and what is wrong.
        what: String,
    },
    /// The plan was made on another mesh.
    #[error("{path}: the plan was made on mesh {plan_mesh} ({plan_hash}), but the mesh given ({mesh}) has content hash {mesh_hash}; pass --force to use it anyway")]
    MeshMismatch {
        /// The plan file.
        path: PathBuf,
        /// The mesh the plan names.
        plan_mesh: String,
        /// Its hash in the plan.
        plan_hash: String,
        /// The mesh given now.
        mesh: String,
        /// Its hash.
        mesh_hash: String,
    },
    /// A journal line that is complete but damaged, or out of sequence.
    #[error("{path}: line {line} (byte {byte}): {what}; the plan file and the journal are left as they are (the last good state is change {last_good}); move the journal aside, or open with --force to continue from the last good state (the journal is then kept aside as .damaged when the plan is written)")]
    Journal {
        /// The journal.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Byte offset of the line's start.
        byte: u64,
        /// What is wrong.
        what: String,
        /// Number of the last change that was read intact.
        last_good: u64,
    },
    /// A plan is not written over one whose content writing would destroy.
    #[error("{path}: not written: {what}")]
    Target {
        /// The plan file that would be written.
        path: PathBuf,
        /// What is there and how to keep or recover it.
        what: String,
    },
    /// Another session holds the plan's journal.
    #[error("{path}: another resect has this plan open (its journal {journal} is locked); close that session first, or give another file")]
    InUse {
        /// The plan file.
        path: PathBuf,
        /// Its journal.
        journal: PathBuf,
    },
}

impl PlanFileError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> PlanFileError {
        PlanFileError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    fn syntax(path: &Path, e: &serde_json::Error) -> PlanFileError {
        // serde_json appends " at line L column C"; the variant says it once.
        let msg = e.to_string();
        let msg = match msg.rfind(" at line ") {
            Some(i) => msg[..i].to_string(),
            None => msg,
        };
        PlanFileError::Syntax {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            msg,
        }
    }
}

/// The mesh a plan was made on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshRef {
    /// Where it was read from: a file path, or `phantom:N` for the built-in phantom.
    pub path: String,
    /// [`super::hash::mesh_hash`] of the mesh as partitioned.
    pub hash: String,
    /// Its vertex count.
    pub vertices: usize,
    /// Its tet count.
    pub tets: usize,
}

impl MeshRef {
    /// The reference to `mesh`, read from `path`.
    pub fn of(path: &str, mesh: &crate::mesh::TetMesh) -> MeshRef {
        MeshRef {
            path: path.to_string(),
            hash: super::hash::mesh_hash(mesh),
            vertices: mesh.positions.len(),
            tets: mesh.tets.len(),
        }
    }
}

/// Where a tumour or a vessel tree comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum AnatomyRef {
    /// The tets of one material of the plan's mesh.
    Material {
        /// The material id.
        material: u32,
    },
    /// A triangle surface file (STL, OBJ, PLY, glTF).
    File {
        /// Its path.
        path: String,
        /// Its content hash, when known.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        hash: Option<String>,
        /// Its path relative to the plan file's folder, tried when `path` is gone
        /// (the plan and its files moved together).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        relative: Option<String>,
    },
}

impl AnatomyRef {
    /// The material id, for a reference to mesh material.
    pub fn material(&self) -> Option<u32> {
        match self {
            AnatomyRef::Material { material } => Some(*material),
            AnatomyRef::File { .. } => None,
        }
    }

    /// Short description for messages.
    pub fn describe(&self) -> String {
        match self {
            AnatomyRef::Material { material } => format!("material {material}"),
            AnatomyRef::File { path, .. } => format!("surface file {path}"),
        }
    }
}

/// Tumours and vessels the plan refers to.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Anatomy {
    /// Tumours, each on its own.
    #[serde(default)]
    pub tumours: Vec<AnatomyRef>,
    /// Vessel trees.
    #[serde(default)]
    pub vessels: Vec<AnatomyRef>,
}

impl Anatomy {
    /// The tumour materials present in `mesh` (ids from
    /// [`crate::mesh::phantom::MAT_TUMOUR`] on), each one tumour.
    pub fn from_materials(mesh: &crate::mesh::TetMesh) -> Anatomy {
        let mut mats: Vec<u32> = mesh
            .materials
            .iter()
            .copied()
            .filter(|&m| m >= crate::mesh::phantom::MAT_TUMOUR)
            .collect();
        mats.sort_unstable();
        mats.dedup();
        Anatomy {
            tumours: mats
                .into_iter()
                .map(|material| AnatomyRef::Material { material })
                .collect(),
            vessels: Vec::new(),
        }
    }
}

/// Everything of a plan document except its plan and undo/redo steps.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanHeader {
    /// The document's id (journals name it, so a journal is never applied to
    /// another plan).
    pub id: String,
    /// The mesh.
    pub mesh: MeshRef,
    /// Tumours and vessels.
    pub anatomy: Anatomy,
    /// Free text.
    pub notes: String,
}

impl PlanHeader {
    /// A header for a new document on `mesh`, with a fresh id.
    pub fn new(mesh: MeshRef, anatomy: Anatomy) -> PlanHeader {
        let mut h = super::hash::Fnv64::default();
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        h.write(&now.to_le_bytes());
        h.u32(std::process::id());
        h.write(mesh.hash.as_bytes());
        PlanHeader {
            id: format!("{:016x}", h.value()),
            mesh,
            anatomy,
            notes: String::new(),
        }
    }
}

/// A plan document: header and history.
#[derive(Clone, Debug)]
pub struct PlanDoc {
    /// Mesh, anatomy, notes, id.
    pub header: PlanHeader,
    /// The plan with its undo and redo steps.
    pub history: History,
    /// The last journal change folded into this document (see [`super::journal`]).
    pub journal_seq: u64,
}

impl PlanDoc {
    /// Refuses the document when `mesh_hash` is not the hash of the mesh it was made
    /// on, unless `force`.
    pub fn check_mesh(
        &self,
        path: &Path,
        mesh: &str,
        mesh_hash: &str,
        force: bool,
    ) -> Result<(), PlanFileError> {
        if force || self.header.mesh.hash == mesh_hash {
            return Ok(());
        }
        Err(PlanFileError::MeshMismatch {
            path: path.to_path_buf(),
            plan_mesh: self.header.mesh.path.clone(),
            plan_hash: self.header.mesh.hash.clone(),
            mesh: mesh.to_string(),
            mesh_hash: mesh_hash.to_string(),
        })
    }
}

/// An operation as written.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct OpOnDisk {
    id: u64,
    tool: Tool,
    #[serde(default)]
    strategy: Option<usize>,
}

/// A visibility entry as written: the region by its stable id.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct VisibilityOnDisk {
    #[serde(default)]
    strategy: Option<usize>,
    region: String,
    mode: Visibility,
}

/// A region's colour as written: the region by its stable id.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ColorOnDisk {
    #[serde(default)]
    strategy: Option<usize>,
    region: String,
    color: Rgb,
}

/// A plan (the current one, or an undo/redo step) as written.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PlanOnDisk {
    ops: Vec<OpOnDisk>,
    #[serde(default)]
    strategies: Vec<Strategy>,
    #[serde(default)]
    active: Option<usize>,
    #[serde(default)]
    visibility: Vec<VisibilityOnDisk>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    colors: Vec<ColorOnDisk>,
    #[serde(default)]
    pending: Option<Tool>,
    next_op_id: u64,
}

impl PlanOnDisk {
    pub(crate) fn of(plan: &Plan) -> PlanOnDisk {
        PlanOnDisk {
            ops: plan
                .ops
                .iter()
                .map(|o| OpOnDisk {
                    id: o.id,
                    tool: o.tool.clone(),
                    strategy: o.strategy,
                })
                .collect(),
            strategies: plan.strategies.clone(),
            active: plan.active,
            visibility: plan
                .visibility
                .iter()
                .map(|e| VisibilityOnDisk {
                    strategy: e.strategy,
                    region: plan.region_id(e.strategy, e.key),
                    mode: e.mode,
                })
                .collect(),
            colors: plan
                .colors
                .iter()
                .map(|e| ColorOnDisk {
                    strategy: e.strategy,
                    region: plan.region_id(e.strategy, e.key),
                    color: e.color,
                })
                .collect(),
            pending: plan.pending.clone(),
            next_op_id: plan.next_op_id,
        }
    }

    /// The plan, checked; `at` names this plan in messages (`plan`, `undo[3]`).
    pub(crate) fn into_plan(self, at: &str) -> Result<Plan, String> {
        if self.ops.len() > MAX_OPS {
            return Err(format!(
                "{at}: {} operations, at most {MAX_OPS} allowed",
                self.ops.len()
            ));
        }
        if self.next_op_id > MAX_NEXT_OP_ID {
            return Err(format!(
                "{at}.next_op_id: {} is above the largest id a plan uses, {MAX_NEXT_OP_ID}",
                self.next_op_id
            ));
        }
        let strategies = self.strategies.len();
        let mut ops: Vec<PlanOp> = Vec::with_capacity(self.ops.len());
        for (k, o) in self.ops.into_iter().enumerate() {
            o.tool
                .check()
                .map_err(|e| format!("{at}.ops[{k}] (id {}): {e}", o.id))?;
            if let Some(s) = o.strategy.filter(|&s| s >= strategies) {
                return Err(format!(
                    "{at}.ops[{k}] (id {}): strategy {s} does not exist ({strategies} strategies)",
                    o.id
                ));
            }
            if o.id >= self.next_op_id || ops.iter().any(|p| p.id == o.id) {
                return Err(format!(
                    "{at}.ops[{k}]: id {} is repeated or not below next_op_id {}",
                    o.id, self.next_op_id
                ));
            }
            ops.push(PlanOp {
                id: o.id,
                tool: o.tool,
                strategy: o.strategy,
            });
        }
        if let Some(t) = &self.pending {
            t.check().map_err(|e| format!("{at}.pending: {e}"))?;
        }
        if let Some(s) = self.active.filter(|&s| s >= strategies) {
            return Err(format!("{at}.active: strategy {s} does not exist"));
        }
        let mut plan = Plan {
            ops,
            strategies: self.strategies,
            active: self.active,
            visibility: Vec::new(),
            colors: Vec::new(),
            pending: self.pending,
            next_op_id: self.next_op_id,
        };
        let mut visibility = Vec::with_capacity(self.visibility.len());
        for (k, e) in self.visibility.into_iter().enumerate() {
            if let Some(s) = e.strategy.filter(|&s| s >= strategies) {
                return Err(format!("{at}.visibility[{k}]: strategy {s} does not exist"));
            }
            let key = plan
                .key_of_region_id(e.strategy, &e.region)
                .map_err(|m| format!("{at}.visibility[{k}]: {m}"))?;
            visibility.push(VisibilityEntry {
                strategy: e.strategy,
                key,
                mode: e.mode,
            });
        }
        visibility.sort_by_key(|e| (e.strategy, e.key));
        plan.visibility = visibility;
        plan.colors = colors_of(&plan, self.colors, at)?;
        Ok(plan)
    }
}

/// The colour entries of `plan` (its operations and strategies read), checked:
/// each names a region of an existing view, once.
fn colors_of(plan: &Plan, on_disk: Vec<ColorOnDisk>, at: &str) -> Result<Vec<ColorEntry>, String> {
    let strategies = plan.strategies.len();
    let mut colors: Vec<ColorEntry> = Vec::with_capacity(on_disk.len());
    for (k, e) in on_disk.into_iter().enumerate() {
        if let Some(s) = e.strategy.filter(|&s| s >= strategies) {
            return Err(format!("{at}.colors[{k}]: strategy {s} does not exist"));
        }
        let key = plan
            .key_of_region_id(e.strategy, &e.region)
            .map_err(|m| format!("{at}.colors[{k}]: {m}"))?;
        if colors
            .iter()
            .any(|c| c.strategy == e.strategy && c.key == key)
        {
            return Err(format!(
                "{at}.colors[{k}]: region '{}' has a colour already",
                e.region
            ));
        }
        colors.push(ColorEntry {
            strategy: e.strategy,
            key,
            color: e.color,
        });
    }
    colors.sort_by_key(|e| (e.strategy, e.key));
    Ok(colors)
}

/// The history's steps as a plan file holds them (and the lines of the first
/// journal format).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StepsOnDisk {
    pub(crate) plan: PlanOnDisk,
    #[serde(default)]
    pub(crate) undo: Vec<PlanOnDisk>,
    #[serde(default)]
    pub(crate) redo: Vec<PlanOnDisk>,
}

impl StepsOnDisk {
    pub(crate) fn of(history: &History) -> StepsOnDisk {
        let (plan, undo, redo) = history.steps();
        StepsOnDisk {
            plan: PlanOnDisk::of(plan),
            undo: undo.iter().map(PlanOnDisk::of).collect(),
            redo: redo.iter().map(PlanOnDisk::of).collect(),
        }
    }

    pub(crate) fn into_history(self) -> Result<History, String> {
        let plan = self.plan.into_plan("plan")?;
        let undo = self
            .undo
            .into_iter()
            .enumerate()
            .map(|(k, p)| p.into_plan(&format!("undo[{k}]")))
            .collect::<Result<Vec<_>, _>>()?;
        let redo = self
            .redo
            .into_iter()
            .enumerate()
            .map(|(k, p)| p.into_plan(&format!("redo[{k}]")))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(History::from_steps(plan, undo, redo))
    }
}

/// The whole file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileOnDisk {
    format: String,
    version: u32,
    id: String,
    mesh: MeshRef,
    #[serde(default)]
    anatomy: Anatomy,
    #[serde(default)]
    notes: String,
    plan: PlanOnDisk,
    #[serde(default)]
    undo: Vec<PlanOnDisk>,
    #[serde(default)]
    redo: Vec<PlanOnDisk>,
    #[serde(default)]
    journal_seq: u64,
}

/// The fields read first, whatever else the file holds.
#[derive(Deserialize)]
struct Head {
    format: Option<serde_json::Value>,
    version: Option<serde_json::Value>,
}

/// The document as plan-file text (pretty JSON, a newline at the end).
pub fn to_text(doc: &PlanDoc) -> String {
    let steps = StepsOnDisk::of(&doc.history);
    let file = FileOnDisk {
        format: FORMAT.into(),
        version: VERSION,
        id: doc.header.id.clone(),
        mesh: doc.header.mesh.clone(),
        anatomy: doc.header.anatomy.clone(),
        notes: doc.header.notes.clone(),
        plan: steps.plan,
        undo: steps.undo,
        redo: steps.redo,
        journal_seq: doc.journal_seq,
    };
    let mut s = serde_json::to_string_pretty(&file).expect("a plan always serialises");
    s.push('\n');
    s
}

/// Reads a plan from its text; `path` names it in errors.
pub fn from_text(path: &Path, text: &str) -> Result<PlanDoc, PlanFileError> {
    let head: Head = serde_json::from_str(text).map_err(|e| PlanFileError::syntax(path, &e))?;
    let not_a_plan = |found: String| PlanFileError::NotAPlan {
        path: path.to_path_buf(),
        found,
    };
    match &head.format {
        Some(serde_json::Value::String(f)) if f == FORMAT => {}
        Some(other) => return Err(not_a_plan(other.to_string())),
        None => return Err(not_a_plan("no format field".into())),
    }
    match head.version.as_ref().and_then(serde_json::Value::as_u64) {
        Some(v) if v > u64::from(VERSION) => {
            return Err(PlanFileError::Newer {
                path: path.to_path_buf(),
                found: v,
            })
        }
        Some(v) if v >= 1 => {}
        _ => {
            return Err(PlanFileError::Invalid {
                path: path.to_path_buf(),
                what: format!(
                    "\"version\" must be a whole number from 1 to {VERSION}, found {}",
                    head.version
                        .map_or("nothing".to_string(), |v| v.to_string())
                ),
            })
        }
    }
    let file: FileOnDisk =
        serde_json::from_str(text).map_err(|e| PlanFileError::syntax(path, &e))?;
    let invalid = |what: String| PlanFileError::Invalid {
        path: path.to_path_buf(),
        what,
    };
    let steps = StepsOnDisk {
        plan: file.plan,
        undo: file.undo,
        redo: file.redo,
    };
    let history = steps.into_history().map_err(invalid)?;
    Ok(PlanDoc {
        header: PlanHeader {
            id: file.id,
            mesh: file.mesh,
            anatomy: file.anatomy,
            notes: file.notes,
        },
        history,
        journal_seq: file.journal_seq,
    })
}

/// Reads a plan file (without its journal: see [`super::journal::open`]).
pub fn read(path: &Path) -> Result<PlanDoc, PlanFileError> {
    let bytes = std::fs::read(path).map_err(|e| PlanFileError::io(path, e))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| PlanFileError::Invalid {
        path: path.to_path_buf(),
        what: format!("byte {}: not UTF-8 text", e.valid_up_to()),
    })?;
    from_text(path, text)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, fsync,
/// rename over `path`, fsync of the folder. On error the old file is untouched and
/// the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PlanFileError> {
    let dir = folder_of(path);
    let name = path
        .file_name()
        .ok_or_else(|| PlanFileError::Invalid {
            path: path.to_path_buf(),
            what: "expected a file name".into(),
        })?
        .to_string_lossy()
        .into_owned();
    // Unique per process and per call: two threads saving at once never share one.
    static SAVES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = SAVES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp-{}-{n}", std::process::id()));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(PlanFileError::io(path, e));
    }
    sync_dir(&dir).map_err(|e| PlanFileError::io(&dir, e))
}

/// The folder holding `path`: its parent, or `.` for a bare file name.
pub(crate) fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// fsync of a folder, so a rename or a new file in it is durable.
pub(crate) fn sync_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}

/// Writes the document to `path` atomically.
pub fn write(path: &Path, doc: &PlanDoc) -> Result<(), PlanFileError> {
    write_atomic(path, to_text(doc).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> PlanDoc {
        let mut plan = Plan::from_tools(vec![Tool::Sphere {
            center: [1.0, 2.0, 3.0],
            radius: 0.1 + 0.2,
        }])
        .unwrap();
        plan.new_strategy();
        plan.pending = Some(Tool::Plane {
            point: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
        });
        plan.commit_pending().unwrap();
        plan.set_visibility(0b11, Visibility::Hidden);
        plan.set_color(0b10, Some(Rgb([0x12, 0xab, 0xef])));
        let mut history = History::new(Plan::default());
        history
            .edit(|p| {
                *p = plan;
                Ok::<_, ()>(())
            })
            .unwrap();
        PlanDoc {
            header: PlanHeader {
                id: "0123".into(),
                mesh: MeshRef {
                    path: "phantom:5000".into(),
                    hash: "fnv1a64:0000000000000001".into(),
                    vertices: 10,
                    tets: 20,
                },
                anatomy: Anatomy::default(),
                notes: "left lobe first".into(),
            },
            history,
            journal_seq: 3,
        }
    }

    #[test]
    fn a_document_round_trips_exactly() {
        let d = doc();
        let text = to_text(&d);
        let back = from_text(Path::new("p.json"), &text).unwrap();
        assert_eq!(back.header, d.header);
        assert_eq!(back.history.steps(), d.history.steps());
        assert_eq!(back.journal_seq, 3);
        assert_eq!(to_text(&back), text);
        assert!(text.contains("\"region\": \"o0+o1+\""), "{text}");
        assert!(text.contains("\"color\": \"#12abef\""), "{text}");
        assert_eq!(
            back.history.plan().color_of(0b10),
            Some(Rgb([0x12, 0xab, 0xef]))
        );
    }

    #[test]
    fn version_1_files_without_colours_are_read() {
        let text = to_text(&doc());
        let start = text.find("\"colors\"").expect("the plan has colours");
        let end = start + text[start..].find(']').unwrap() + 1;
        let v1 = format!("{}{}", &text[..start], &text[end..].trim_start_matches(','))
            .replace(&format!("\"version\": {VERSION}"), "\"version\": 1");
        let back = from_text(Path::new("p.json"), &v1).unwrap_or_else(|e| panic!("{e}\n{v1}"));
        assert!(back.history.plan().colors.is_empty());
        assert_eq!(back.history.plan().ops, doc().history.plan().ops);
    }

    #[test]
    fn bad_colours_are_named() {
        let text = to_text(&doc());
        let e = from_text(Path::new("p.json"), &text.replace("#12abef", "#12abeg"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("#12abeg") && e.contains("#rrggbb") && e.contains("line"),
            "{e}"
        );
        let twice = text.replace(
            "\"colors\": [",
            "\"colors\": [{\"strategy\": 0, \"region\": \"o0-o1+\", \"color\": \"#000000\"},",
        );
        let e = from_text(Path::new("p.json"), &twice)
            .unwrap_err()
            .to_string();
        assert!(e.contains("plan.colors[1]") && e.contains("o0-o1+"), "{e}");
        let no_op = text.replace("\"region\": \"o0-o1+\"", "\"region\": \"o0-o7+\"");
        let e = from_text(Path::new("p.json"), &no_op)
            .unwrap_err()
            .to_string();
        assert!(e.contains("plan.colors[0]") && e.contains("id 7"), "{e}");
    }

    #[test]
    fn newer_versions_and_other_documents_are_refused_by_name() {
        let text = to_text(&doc()).replace(&format!("\"version\": {VERSION}"), "\"version\": 7");
        let e = from_text(Path::new("p.json"), &text)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("p.json")
                && e.contains("version 7")
                && e.contains(&format!("version {VERSION}")),
            "{e}"
        );
        let e = from_text(Path::new("p.json"), "{\"format\": \"x\"}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a resect plan"), "{e}");
        let e = from_text(
            Path::new("p.json"),
            "{\n\"format\": \"resect-plan\",\n\"version\": 1,\n\"id\": 5}",
        )
        .unwrap_err();
        match e {
            PlanFileError::Syntax { line, .. } => assert_eq!(line, 4),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn inconsistent_content_names_the_element() {
        let text = to_text(&doc());
        let bad_region = text.replace("o0+o1+", "o0+o9+");
        let e = from_text(Path::new("p.json"), &bad_region)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plan.visibility[0]") && e.contains("id 9"),
            "{e}"
        );
        let bad_radius = text.replace("0.30000000000000004", "-1.0");
        let e = from_text(Path::new("p.json"), &bad_radius)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plan.ops[0] (id 0)") && e.contains("radius"),
            "{e}"
        );
        let max_id = text.replace(
            "\"next_op_id\": 2",
            &format!("\"next_op_id\": {}", u64::MAX),
        );
        let e = from_text(Path::new("p.json"), &max_id)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plan.next_op_id") && e.contains(&u64::MAX.to_string()),
            "{e}"
        );
        let no_strategy = text.replacen("\"strategy\": 0", "\"strategy\": 3", 1);
        let e = from_text(Path::new("p.json"), &no_strategy)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plan.ops[1] (id 1): strategy 3 does not exist (1 strategies)"),
            "{e}"
        );
        let unknown_tool = text.replace("\"kind\": \"sphere\"", "\"kind\": \"surface\"");
        let e = from_text(Path::new("p.json"), &unknown_tool)
            .unwrap_err()
            .to_string();
        assert!(e.contains("surface") && e.contains("line"), "{e}");
    }
}
