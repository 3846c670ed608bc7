//! Autosave and crash recovery: every completed change of a plan is appended to a
//! journal beside the plan file (`PLAN.journal`) and fsync'ed before the next one;
//! saving replaces the plan file atomically and empties the journal.
//!
//! A journal line is `CHECK JSON\n`: CHECK is the 16 hex digits of the FNV-1a hash
//! ([`super::hash::Fnv64`]) of JSON's bytes, and JSON holds the document id, the
//! change's number and the whole history after the change (plan, undo and redo
//! steps). A change is complete once its newline is on disk: a kill in the middle of
//! an append leaves a line without one, which reopening ignores and says so. A
//! complete line that fails its check, names another document or skips a number is
//! damage: reopening refuses with the line and byte, and leaves both files as they
//! are. Changes up to the plan file's `journal_seq` are in the plan already (a crash
//! between the rename of a save and the emptying of the journal leaves them).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::file::{self, PlanDoc, PlanFileError, PlanHeader, StepsOnDisk};
use super::hash::Fnv64;
use super::History;

/// The journal beside `plan`: its path with `.journal` appended.
pub fn journal_path(plan: &Path) -> PathBuf {
    let mut s = plan.as_os_str().to_owned();
    s.push(".journal");
    PathBuf::from(s)
}

/// A plan file opened with its journal.
#[derive(Debug)]
pub struct Opened {
    /// The document with every intact change of the journal applied.
    pub doc: PlanDoc,
    /// Changes taken from the journal (made after the last save).
    pub restored: u64,
    /// What reopening found and did, for the user (restored changes, an unfinished
    /// last change ignored, damage skipped with `force`).
    pub notes: Vec<String>,
    /// The journal had a damaged line (only with `force`): it must be moved aside,
    /// not appended to.
    pub damaged: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LineOnDisk {
    doc: String,
    seq: u64,
    steps: StepsOnDisk,
}

/// Opens the plan at `path` and applies its journal. A damaged journal line is an
/// error naming the line and byte, unless `force`: then the document is the last
/// good state before it, with a note.
pub fn open(path: &Path, force: bool) -> Result<Opened, PlanFileError> {
    let mut doc = file::read(path)?;
    let jpath = journal_path(path);
    let bytes = match std::fs::read(&jpath) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(PlanFileError::io(&jpath, e)),
    };
    let mut opened = Opened {
        restored: 0,
        notes: Vec::new(),
        damaged: false,
        doc: doc.clone(),
    };
    let (mut pos, mut line) = (0usize, 0usize);
    while pos < bytes.len() {
        line += 1;
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            opened.notes.push(format!(
                "{}: line {line} (byte {pos}) is an unfinished change (its write was interrupted); ignored",
                jpath.display()
            ));
            break;
        };
        match read_line(&bytes[pos..pos + len], &doc) {
            Ok(None) => {}
            Ok(Some((seq, history))) => {
                doc.history = history;
                doc.journal_seq = seq;
                opened.restored += 1;
            }
            Err(what) => {
                let err = PlanFileError::Journal {
                    path: jpath.clone(),
                    line,
                    byte: pos as u64,
                    what,
                    last_good: doc.journal_seq,
                };
                if !force {
                    return Err(err);
                }
                opened.notes.push(format!("{err} (continuing: --force)"));
                opened.damaged = true;
                break;
            }
        }
        pos += len + 1;
    }
    if opened.restored > 0 {
        opened.notes.insert(
            0,
            format!(
                "{}: restored {} change(s) made after the last save, up to change {}",
                jpath.display(),
                opened.restored,
                doc.journal_seq
            ),
        );
    }
    opened.doc = doc;
    Ok(opened)
}

/// One complete line: `None` when it is already in the plan file, else its number
/// and history; an error says what is wrong.
fn read_line(line: &[u8], doc: &PlanDoc) -> Result<Option<(u64, History)>, String> {
    let text = std::str::from_utf8(line)
        .map_err(|e| format!("not UTF-8 text at byte {} of the line", e.valid_up_to()))?;
    let (check, json) = text
        .split_once(' ')
        .filter(|(c, _)| c.len() == 16)
        .ok_or("expected 16 hex digits of a check, a space, then JSON")?;
    let check = u64::from_str_radix(check, 16).map_err(|_| "the check is not hex digits")?;
    let mut h = Fnv64::default();
    h.write(json.as_bytes());
    if h.value() != check {
        return Err("the check does not match the line's content (the line is damaged)".into());
    }
    let l: LineOnDisk = serde_json::from_str(json)
        .map_err(|e| format!("column {} of the JSON: {e}", e.column() + 17))?;
    if l.doc != doc.header.id {
        return Err(format!(
            "the change belongs to plan {}, not to this plan {}",
            l.doc, doc.header.id
        ));
    }
    if l.seq <= doc.journal_seq {
        return Ok(None);
    }
    if l.seq != doc.journal_seq + 1 {
        return Err(format!(
            "change {} follows change {}: changes in between are missing",
            l.seq, doc.journal_seq
        ));
    }
    Ok(Some((l.seq, l.steps.into_history()?)))
}

/// Writes `doc` to `path` when no session follows (`resect partition
/// --save-plan`): the plan file atomically, then any journal beside it is removed
/// (its changes are folded into `doc` when it was opened from there, and belong to
/// an overwritten plan otherwise).
pub fn write_new(path: &Path, doc: &PlanDoc) -> Result<(), PlanFileError> {
    file::write(path, doc)?;
    let jpath = journal_path(path);
    match std::fs::remove_file(&jpath) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(PlanFileError::io(&jpath, e)),
    }
    match jpath.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => file::sync_dir(dir).map_err(|e| PlanFileError::io(dir, e)),
        None => Ok(()),
    }
}

/// Journals the changes of one document and saves it.
#[derive(Debug)]
pub struct Autosave {
    path: PathBuf,
    journal: File,
    header: PlanHeader,
    /// Number of the last change written.
    seq: u64,
    /// Bytes of the journal that hold complete lines.
    len: u64,
    /// The history's steps as last written (compared each frame: cheaper than
    /// serialising them).
    last: Steps,
}

/// A history's current plan, undo steps and redo steps.
type Steps = (super::Plan, Vec<super::Plan>, Vec<super::Plan>);

fn steps_of(history: &History) -> Steps {
    let (plan, undo, redo) = history.steps();
    (plan.clone(), undo.to_vec(), redo.to_vec())
}

fn same_steps(history: &History, last: &Steps) -> bool {
    let (plan, undo, redo) = history.steps();
    (plan, undo, redo) == (&last.0, last.1.as_slice(), last.2.as_slice())
}

impl Autosave {
    /// Starts autosaving `doc` at `path`: saves it there first (folding in what was
    /// restored from a journal), then starts an empty journal. A damaged journal
    /// (`damaged`, see [`Opened::damaged`]) is renamed to `PLAN.journal.damaged`
    /// (or `.damaged-N`) first, never overwritten.
    pub fn start(path: &Path, doc: &PlanDoc, damaged: bool) -> Result<Autosave, PlanFileError> {
        let jpath = journal_path(path);
        if damaged && jpath.exists() {
            let aside = (0..)
                .map(|n| {
                    let mut s = jpath.as_os_str().to_owned();
                    s.push(if n == 0 {
                        ".damaged".to_string()
                    } else {
                        format!(".damaged-{n}")
                    });
                    PathBuf::from(s)
                })
                .find(|p| !p.exists())
                .expect("some name is free");
            std::fs::rename(&jpath, &aside).map_err(|e| PlanFileError::io(&jpath, e))?;
        }
        file::write(path, doc)?;
        // Append mode: after the journal is cut back (a failed append, a save),
        // the next line goes to its new end, not to the old write position.
        let journal = File::options()
            .create(true)
            .append(true)
            .open(&jpath)
            .and_then(|f| f.set_len(0).and_then(|()| f.sync_all()).map(|()| f))
            .map_err(|e| PlanFileError::io(&jpath, e))?;
        if let Some(dir) = jpath.parent().filter(|d| !d.as_os_str().is_empty()) {
            file::sync_dir(dir).map_err(|e| PlanFileError::io(dir, e))?;
        }
        Ok(Autosave {
            path: path.to_path_buf(),
            journal,
            header: doc.header.clone(),
            seq: doc.journal_seq,
            len: 0,
            last: steps_of(&doc.history),
        })
    }

    /// The plan file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The document's header (id, mesh, anatomy, notes).
    pub fn header(&self) -> &PlanHeader {
        &self.header
    }

    /// Number of the last change journaled.
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// Appends the history as a change when it differs from the last one written
    /// (an open drag counts as the state before it); returns the change's number,
    /// once it is on disk.
    pub fn record(&mut self, history: &History) -> Result<Option<u64>, PlanFileError> {
        if same_steps(history, &self.last) {
            return Ok(None);
        }
        let steps = steps_json(history);
        let seq = self.seq + 1;
        let json = format!(
            "{{\"doc\":{},\"seq\":{seq},\"steps\":{steps}}}",
            serde_json::to_string(&self.header.id).expect("a string serialises")
        );
        let mut h = Fnv64::default();
        h.write(json.as_bytes());
        let line = format!("{:016x} {json}\n", h.value());
        let jpath = journal_path(&self.path);
        let appended = (|| {
            // After a failed append, the partial line goes before the next one.
            self.journal.set_len(self.len)?;
            let mut f = &self.journal;
            f.write_all(line.as_bytes())?;
            f.sync_data()
        })();
        appended.map_err(|e| PlanFileError::io(&jpath, e))?;
        self.len += line.len() as u64;
        self.seq = seq;
        self.last = steps_of(history);
        Ok(Some(seq))
    }

    /// Saves the document (header and `history`) over the plan file atomically, then
    /// empties the journal.
    pub fn save(&mut self, history: &History) -> Result<(), PlanFileError> {
        self.record(history)?;
        let doc = PlanDoc {
            header: self.header.clone(),
            history: history.clone(),
            journal_seq: self.seq,
        };
        file::write(&self.path, &doc)?;
        let jpath = journal_path(&self.path);
        self.journal
            .set_len(0)
            .and_then(|()| self.journal.sync_data())
            .map_err(|e| PlanFileError::io(&jpath, e))?;
        self.len = 0;
        Ok(())
    }
}

fn steps_json(history: &History) -> String {
    serde_json::to_string(&StepsOnDisk::of(history)).expect("a plan always serialises")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::partition::tool::Tool;
    use crate::plan::file::{Anatomy, MeshRef};
    use crate::plan::Plan;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("resect-journal-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn new_doc() -> PlanDoc {
        PlanDoc {
            header: PlanHeader::new(
                MeshRef {
                    path: "phantom:5000".into(),
                    hash: "fnv1a64:00000000000000ff".into(),
                    vertices: 1,
                    tets: 1,
                },
                Anatomy::default(),
            ),
            history: History::new(Plan::default()),
            journal_seq: 0,
        }
    }

    fn add_sphere(h: &mut History, r: f64) {
        h.edit(|p| {
            p.pending = Some(Tool::Sphere {
                center: [0.0; 3],
                radius: r,
            });
            p.commit_pending()
        })
        .unwrap();
    }

    #[test]
    fn changes_survive_without_a_save_and_undo_survives_a_save() {
        let d = dir("survive");
        let path = d.join("p.plan.json");
        let doc = new_doc();
        let mut a = Autosave::start(&path, &doc, false).unwrap();
        let mut h = doc.history.clone();
        for r in [1.0, 2.0, 3.0] {
            add_sphere(&mut h, r);
            a.record(&h).unwrap();
        }
        assert!(h.undo());
        assert_eq!(a.record(&h).unwrap(), Some(4));
        assert_eq!(a.record(&h).unwrap(), None, "no change, no line");
        drop(a); // as if killed: no save
        let o = open(&path, false).unwrap();
        assert_eq!(o.restored, 4);
        assert_eq!(o.doc.history.steps(), h.steps());
        assert!(o.notes[0].contains("restored 4 change(s)"), "{:?}", o.notes);
        // Saved, the journal is empty and redo is still there.
        let mut a = Autosave::start(&path, &o.doc, false).unwrap();
        a.save(&h).unwrap();
        assert_eq!(std::fs::metadata(journal_path(&path)).unwrap().len(), 0);
        let mut back = open(&path, false).unwrap().doc.history;
        assert!(back.redo());
        assert_eq!(back.plan().ops.len(), 3);
        // A change after the save goes to the emptied journal's start.
        assert!(h.redo());
        assert_eq!(a.record(&h).unwrap(), Some(5));
        let o = open(&path, false).unwrap();
        assert_eq!((o.restored, o.doc.history.steps()), (1, h.steps()));
    }

    #[test]
    fn an_unfinished_line_is_ignored_and_damage_is_refused() {
        let d = dir("damage");
        let path = d.join("p.plan.json");
        let doc = new_doc();
        let mut a = Autosave::start(&path, &doc, false).unwrap();
        let mut h = doc.history.clone();
        for r in [1.0, 2.0] {
            add_sphere(&mut h, r);
            a.record(&h).unwrap();
        }
        drop(a);
        let jpath = journal_path(&path);
        let full = std::fs::read(&jpath).unwrap();
        let first = full.iter().position(|&b| b == b'\n').unwrap() + 1;
        // Cut inside the second line: the first change is kept.
        std::fs::write(&jpath, &full[..first + 30]).unwrap();
        let o = open(&path, false).unwrap();
        assert_eq!((o.restored, o.doc.history.plan().ops.len()), (1, 1));
        assert!(o
            .notes
            .iter()
            .any(|n| n.contains("line 2") && n.contains("unfinished")));
        // A flipped byte inside a complete line: refused with line and byte.
        let mut bad = full.clone();
        bad[first + 40] ^= 0x01;
        std::fs::write(&jpath, &bad).unwrap();
        let e = open(&path, false).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains(&format!("byte {first}")) && e.contains("change 1"),
            "{e}"
        );
        assert_eq!(std::fs::read(&jpath).unwrap(), bad, "left as it was");
        // With force: the last good state, and the damaged journal is kept aside.
        let o = open(&path, true).unwrap();
        assert!(o.damaged && o.doc.history.plan().ops.len() == 1);
        Autosave::start(&path, &o.doc, true).unwrap();
        let mut aside = jpath.as_os_str().to_owned();
        aside.push(".damaged");
        assert_eq!(std::fs::read(PathBuf::from(aside)).unwrap(), bad);
        assert_eq!(open(&path, false).unwrap().doc.history.plan().ops.len(), 1);
    }
}
