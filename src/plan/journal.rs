//! Autosave and crash recovery: every completed change of a plan is appended to a
//! journal beside the plan file (`PLAN.journal`) and fsync'ed before the next one;
//! saving replaces the plan file atomically and empties the journal. A session holds
//! an exclusive lock on the journal for its life, so a second resect on the same
//! plan is refused instead of interleaving its lines.
//!
//! A journal line is `CHECK JSON\n`: CHECK is the 16 hex digits of the FNV-1a hash
//! ([`super::hash::Fnv64`]) of JSON's bytes, and JSON is
//! `{"doc": ID, "seq": N, "plans": {KEY: PLAN, ...}, "steps": {"plan": KEY, "undo":
//! [KEY, ...], "redo": [KEY, ...]}}`: the document id, the change's number, the plans
//! that are new with this change, and the history after it as plan keys. A plan's
//! KEY is the 16 hex digits of the FNV-1a hash of its compact JSON (as `plans`
//! holds it); each plan is written once, in the first line that needs it, and a key
//! resolves to a plan of the plan file's own steps or of an earlier intact line. A
//! line so holds what the change made (one plan for an edit, none for an undo), not
//! the whole history.
//!
//! A change is complete once its newline is on disk: a kill in the middle of an
//! append leaves a line without one, which reopening ignores and says so. A
//! complete line that fails its check, names another document, skips a number, or
//! names a plan no earlier line or the plan file holds is damage: reopening refuses
//! with the line and byte and changes nothing. Changes up to the plan file's
//! `journal_seq` are in the plan already (a crash between the rename of a save and
//! the emptying of the journal leaves them).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::file::{self, PlanDoc, PlanFileError, PlanHeader, PlanOnDisk, StepsOnDisk};
use super::hash::Fnv64;
use super::{History, Plan};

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
    #[serde(default)]
    plans: BTreeMap<String, PlanOnDisk>,
    steps: StepsLine,
}

/// A line's steps: plan keys, or whole plans in the lines of the first journal
/// format (written before plans were keyed), read so that their changes are
/// restored too.
#[derive(Deserialize)]
#[serde(untagged)]
enum StepsLine {
    Keys(StepKeys),
    Whole(Box<StepsOnDisk>),
}

/// A history's steps as plan keys.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StepKeys {
    plan: String,
    #[serde(default)]
    undo: Vec<String>,
    #[serde(default)]
    redo: Vec<String>,
}

/// The key naming a plan in a journal: FNV-1a of its compact JSON.
fn key_of_json(json: &str) -> u64 {
    let mut h = Fnv64::default();
    h.write(json.as_bytes());
    h.value()
}

/// The compact JSON of `plan` as a journal holds it.
fn plan_json(plan: &Plan) -> String {
    serde_json::to_string(&PlanOnDisk::of(plan)).expect("a plan always serialises")
}

/// The plans a journal's keys resolve to.
type Plans = HashMap<u64, Plan>;

/// The plans of `history` by key.
fn plans_of(history: &History) -> Plans {
    let (plan, undo, redo) = history.steps();
    std::iter::once(plan)
        .chain(undo)
        .chain(redo)
        .map(|p| (key_of_json(&plan_json(p)), p.clone()))
        .collect()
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
    let mut plans = plans_of(&doc.history);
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
        match read_line(&bytes[pos..pos + len], &doc, &mut plans) {
            Ok(None) => {}
            Ok(Some((seq, history))) => {
                doc.history = history;
                doc.journal_seq = seq;
                opened.restored += 1;
            }
            Err(what) => {
                if !force {
                    return Err(PlanFileError::Journal {
                        path: jpath.clone(),
                        line,
                        byte: pos as u64,
                        what,
                        last_good: doc.journal_seq,
                    });
                }
                let at = format!("{}: line {line} (byte {pos})", jpath.display());
                opened
                    .notes
                    .push(forced_note(&at, &what, doc.journal_seq, &jpath));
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

/// What `--force` does past the damaged line `at` of the journal `jpath`, for the
/// user.
fn forced_note(at: &str, what: &str, good: u64, jpath: &Path) -> String {
    format!(
        "{at}: {what}; continuing from the last good state, change {good} (--force): \
         the journal stays as it is until the plan is written, then it is kept as {}",
        damaged_path(jpath, 0).display()
    )
}

/// One complete line: `None` when it is already in the plan file, else its number
/// and history; its new plans join `plans`. An error says what is wrong.
fn read_line(
    line: &[u8],
    doc: &PlanDoc,
    plans: &mut Plans,
) -> Result<Option<(u64, History)>, String> {
    let text = std::str::from_utf8(line)
        .map_err(|e| format!("not UTF-8 text at byte {} of the line", e.valid_up_to()))?;
    let (check, json) = text
        .split_once(' ')
        .filter(|(c, _)| c.len() == 16)
        .ok_or("expected 16 hex digits of a check, a space, then JSON")?;
    let check = u64::from_str_radix(check, 16).map_err(|_| "the check is not hex digits")?;
    if key_of_json(json) != check {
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
    for (key, on_disk) in l.plans {
        let at = format!("plans.{key}");
        let plan = on_disk.into_plan(&at)?;
        let k = key_of_json(&plan_json(&plan));
        if format!("{k:016x}") != key {
            return Err(format!(
                "{at}: the plan's key is {k:016x} (the hash of its content), not {key}"
            ));
        }
        plans.insert(k, plan);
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
    let history = match l.steps {
        StepsLine::Keys(keys) => history_of(&keys, plans)?,
        StepsLine::Whole(whole) => whole.into_history()?,
    };
    Ok(Some((l.seq, history)))
}

/// The history `steps` names, its keys resolved in `plans`.
fn history_of(steps: &StepKeys, plans: &Plans) -> Result<History, String> {
    let get = |at: String, key: &str| -> Result<Plan, String> {
        u64::from_str_radix(key, 16)
            .ok()
            .filter(|_| key.len() == 16)
            .and_then(|k| plans.get(&k))
            .cloned()
            .ok_or(format!(
                "{at}: plan {key} is neither in an earlier line nor in the plan file"
            ))
    };
    let list = |name: &str, keys: &[String]| -> Result<Vec<Plan>, String> {
        keys.iter()
            .enumerate()
            .map(|(k, key)| get(format!("steps.{name}[{k}]"), key))
            .collect()
    };
    Ok(History::from_steps(
        get("steps.plan".into(), &steps.plan)?,
        list("undo", &steps.undo)?,
        list("redo", &steps.redo)?,
    ))
}

/// Where a damaged journal is kept: `PLAN.journal.damaged`, or `.damaged-N` when
/// that is taken.
fn damaged_path(jpath: &Path, n: usize) -> PathBuf {
    let mut s = jpath.as_os_str().to_owned();
    s.push(if n == 0 {
        ".damaged".to_string()
    } else {
        format!(".damaged-{n}")
    });
    PathBuf::from(s)
}

/// Renames the damaged journal `jpath` to the first free [`damaged_path`], never
/// over an earlier one; returns where it went.
fn keep_damaged(jpath: &Path) -> Result<PathBuf, PlanFileError> {
    let aside = (0..)
        .map(|n| damaged_path(jpath, n))
        .find(|p| !p.exists())
        .expect("some name is free");
    std::fs::rename(jpath, &aside).map_err(|e| PlanFileError::io(jpath, e))?;
    Ok(aside)
}

/// Writes `doc` to `path` when no session follows (`resect partition
/// --save-plan`): the plan file atomically, then the journal beside it is removed
/// (its changes are folded into `doc` when it was opened from there), or, when it
/// is `damaged` (opened with `--force`), kept as `PLAN.journal.damaged`. Callers
/// check the target first with [`check_target`].
pub fn write_new(path: &Path, doc: &PlanDoc, damaged: bool) -> Result<(), PlanFileError> {
    let jpath = journal_path(path);
    // Held until the journal is gone: no session may have it meanwhile.
    let _lock = lock_existing(path, &jpath)?;
    file::write(path, doc)?;
    let gone = if damaged {
        keep_damaged(&jpath).map(|_| ())
    } else {
        std::fs::remove_file(&jpath).map_err(|e| PlanFileError::io(&jpath, e))
    };
    match gone {
        Ok(()) => {}
        Err(PlanFileError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            return Ok(())
        }
        Err(e) => return Err(e),
    }
    let dir = file::folder_of(&jpath);
    file::sync_dir(&dir).map_err(|e| PlanFileError::io(&dir, e))
}

/// Opens the journal `jpath` of the plan `plan` (creating it when `create`) and
/// takes its exclusive lock; `None` when it is absent and not created. Refused
/// when another resect holds the lock.
fn lock_journal(plan: &Path, jpath: &Path, create: bool) -> Result<Option<File>, PlanFileError> {
    // Append mode: after the journal is cut back (a failed append, a save), the
    // next line goes to its new end, not to the old write position.
    let f = match File::options().create(create).append(true).open(jpath) {
        Ok(f) => f,
        Err(e) if !create && e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(PlanFileError::io(jpath, e)),
    };
    match f.try_lock() {
        Ok(()) => Ok(Some(f)),
        Err(std::fs::TryLockError::WouldBlock) => Err(PlanFileError::InUse {
            path: plan.to_path_buf(),
            journal: jpath.to_path_buf(),
        }),
        Err(std::fs::TryLockError::Error(e)) => Err(PlanFileError::io(jpath, e)),
    }
}

/// [`lock_journal`] of a journal that is there (`None` when it is not).
fn lock_existing(plan: &Path, jpath: &Path) -> Result<Option<File>, PlanFileError> {
    lock_journal(plan, jpath, false)
}

/// Whether `a` and `b` name the same file (the same absolute path when either is
/// not there).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => std::path::absolute(a).ok() == std::path::absolute(b).ok(),
    }
}

/// Refuses to write a plan at `target` when that would destroy something there: a
/// plan whose journal holds changes not yet saved into it (a session that ended
/// without saving), a plan or journal that cannot be read, a journal without its
/// plan, or a plan another resect has open. Writing back to `opened`, the plan this
/// command opened (`--plan`), is allowed: its journal is folded in already.
pub fn check_target(target: &Path, opened: Option<&Path>) -> Result<(), PlanFileError> {
    let jpath = journal_path(target);
    drop(lock_existing(target, &jpath)?);
    if opened.is_some_and(|o| same_file(o, target)) {
        return Ok(());
    }
    let refuse = |what: String| {
        Err(PlanFileError::Target {
            path: target.to_path_buf(),
            what,
        })
    };
    let aside = format!(
        "move {} and {} aside to write a new plan there",
        target.display(),
        jpath.display()
    );
    if !target.exists() {
        return match std::fs::metadata(&jpath) {
            Ok(m) if m.len() > 0 => refuse(format!(
                "no plan is there, but its journal {} holds changes; {aside}",
                jpath.display()
            )),
            _ => Ok(()),
        };
    }
    match open(target, false) {
        Ok(o) if o.restored == 0 => Ok(()),
        Ok(o) => refuse(format!(
            "its journal {} holds {} change(s) not yet saved into the plan (a session ended without saving), \
             which writing a new plan there would lose; open it with --plan {} to recover them \
             (and --save-plan {} to save them into it), or {aside}",
            jpath.display(),
            o.restored,
            target.display(),
            target.display()
        )),
        Err(e) => refuse(format!(
            "an existing plan that cannot be read is not overwritten ({e}); {aside}"
        )),
    }
}

/// Journals the changes of one document and saves it.
#[derive(Debug)]
pub struct Autosave {
    path: PathBuf,
    /// The journal, open and locked for the session's life.
    journal: File,
    header: PlanHeader,
    /// Number of the last change written.
    seq: u64,
    /// Bytes of the journal that hold complete lines.
    len: u64,
    /// The history's steps as last written, with their keys (compared each frame:
    /// cheaper than serialising them).
    last: Written,
    /// Keys of the plans on disk: the plan file's and those of the journal's lines.
    known: HashSet<u64>,
}

/// A plan with its journal key.
type Keyed = (Plan, u64);

/// A history's steps with their keys.
#[derive(Debug)]
struct Written {
    plan: Keyed,
    undo: Vec<Keyed>,
    redo: Vec<Keyed>,
}

impl Written {
    /// The steps of `history`, each serialised for its key.
    fn of(history: &History) -> Written {
        let keyed = |p: &Plan| (p.clone(), key_of_json(&plan_json(p)));
        let (plan, undo, redo) = history.steps();
        Written {
            plan: keyed(plan),
            undo: undo.iter().map(keyed).collect(),
            redo: redo.iter().map(keyed).collect(),
        }
    }

    fn keys(&self) -> impl Iterator<Item = u64> + '_ {
        std::iter::once(&self.plan)
            .chain(&self.undo)
            .chain(&self.redo)
            .map(|k| k.1)
    }

    fn same_as(&self, history: &History) -> bool {
        let (plan, undo, redo) = history.steps();
        let same =
            |a: &[Keyed], b: &[Plan]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.0 == *y);
        self.plan.0 == *plan && same(&self.undo, undo) && same(&self.redo, redo)
    }

    /// The key of `plan` when it is one of these steps, looked for where an edit,
    /// an undo or a redo moves steps to (`near`: the same place in its list and
    /// its neighbours), without serialising it.
    fn key_of(&self, plan: &Plan, near: Option<(&[Keyed], usize)>) -> Option<u64> {
        let around = near.into_iter().flat_map(|(list, i)| {
            [Some(i), i.checked_add(1), i.checked_sub(1)]
                .into_iter()
                .flatten()
                .filter_map(move |j| list.get(j))
        });
        around
            .chain(
                [Some(&self.plan), self.undo.last(), self.redo.last()]
                    .into_iter()
                    .flatten(),
            )
            .find(|k| k.0 == *plan)
            .map(|k| k.1)
    }
}

/// A change's line being built: its steps' keys and the plans new with it.
#[derive(Default)]
struct NewLine {
    plans: Vec<(u64, String)>,
}

impl NewLine {
    /// `plan` with its key, its JSON kept for the line when no file or line holds
    /// it yet.
    fn keyed(&mut self, plan: &Plan, old: Option<u64>, known: &HashSet<u64>) -> Keyed {
        let key = old.unwrap_or_else(|| {
            let json = plan_json(plan);
            let key = key_of_json(&json);
            if !known.contains(&key) && self.plans.iter().all(|p| p.0 != key) {
                self.plans.push((key, json));
            }
            key
        });
        (plan.clone(), key)
    }
}

/// The line's JSON: `{"doc", "seq", "plans", "steps"}`.
fn line_json(doc: &str, seq: u64, new: &NewLine, steps: &Written) -> String {
    let doc = serde_json::to_string(doc).expect("a string serialises");
    let plans: Vec<String> = new
        .plans
        .iter()
        .map(|(k, json)| format!("\"{k:016x}\":{json}"))
        .collect();
    let keys = |l: &[Keyed]| {
        l.iter()
            .map(|k| format!("\"{:016x}\"", k.1))
            .collect::<Vec<_>>()
            .join(",")
    };
    format!(
        "{{\"doc\":{doc},\"seq\":{seq},\"plans\":{{{}}},\"steps\":{{\"plan\":\"{:016x}\",\"undo\":[{}],\"redo\":[{}]}}}}",
        plans.join(","),
        steps.plan.1,
        keys(&steps.undo),
        keys(&steps.redo)
    )
}

impl Autosave {
    /// Starts autosaving `doc` at `path`: locks the journal (refused when another
    /// resect has the plan open), saves the plan there (folding in what was
    /// restored from a journal), then starts an empty journal. A damaged journal
    /// (`damaged`, see [`Opened::damaged`]) is renamed to `PLAN.journal.damaged` (or
    /// `.damaged-N`) first, never overwritten. Callers check a target they did not
    /// open with [`check_target`] first.
    pub fn start(path: &Path, doc: &PlanDoc, damaged: bool) -> Result<Autosave, PlanFileError> {
        let jpath = journal_path(path);
        if damaged {
            if let Some(_old) = lock_existing(path, &jpath)? {
                keep_damaged(&jpath)?;
            }
        }
        let journal = lock_journal(path, &jpath, true)?.expect("a created journal is there");
        file::write(path, doc)?;
        journal
            .set_len(0)
            .and_then(|()| journal.sync_all())
            .map_err(|e| PlanFileError::io(&jpath, e))?;
        let dir = file::folder_of(&jpath);
        file::sync_dir(&dir).map_err(|e| PlanFileError::io(&dir, e))?;
        let last = Written::of(&doc.history);
        Ok(Autosave {
            path: path.to_path_buf(),
            journal,
            header: doc.header.clone(),
            seq: doc.journal_seq,
            len: 0,
            known: last.keys().collect(),
            last,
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
    /// (an open drag counts as the state before it): the plans no file or earlier
    /// line holds, and the steps as keys. Returns the change's number, once it is
    /// on disk.
    pub fn record(&mut self, history: &History) -> Result<Option<u64>, PlanFileError> {
        if self.last.same_as(history) {
            return Ok(None);
        }
        let (plan, undo, redo) = history.steps();
        let mut new = NewLine::default();
        let old = &self.last;
        let steps = Written {
            plan: new.keyed(plan, old.key_of(plan, None), &self.known),
            undo: undo
                .iter()
                .enumerate()
                .map(|(i, p)| new.keyed(p, old.key_of(p, Some((&old.undo, i))), &self.known))
                .collect(),
            redo: redo
                .iter()
                .enumerate()
                .map(|(i, p)| new.keyed(p, old.key_of(p, Some((&old.redo, i))), &self.known))
                .collect(),
        };
        let seq = self.seq + 1;
        let json = line_json(&self.header.id, seq, &new, &steps);
        let line = format!("{:016x} {json}\n", key_of_json(&json));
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
        self.known.extend(new.plans.iter().map(|p| p.0));
        self.last = steps;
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
        // What is on disk now: the plan file's steps, the last ones written.
        self.known = self.last.keys().collect();
        Ok(())
    }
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
        let (path, _, mut a, mut h) = started("survive", "p.plan.json");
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
        let (path, _, mut a, mut h) = started("damage", "p.plan.json");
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

    /// A session autosaving a new document at `file` in the scratch folder `name`,
    /// and the document's history.
    fn started(name: &str, file: &str) -> (PathBuf, PlanDoc, Autosave, History) {
        let path = dir(name).join(file);
        let doc = new_doc();
        let a = Autosave::start(&path, &doc, false).unwrap();
        let h = doc.history.clone();
        (path, doc, a, h)
    }

    /// The journal's lines, without their newlines.
    fn lines(path: &Path) -> Vec<String> {
        let text = std::fs::read_to_string(journal_path(path)).unwrap();
        text.lines().map(str::to_string).collect()
    }

    #[test]
    fn lines_hold_what_a_change_made_not_the_whole_history() {
        use crate::partition::tool::GridTool;
        let (path, _, mut a, mut h) = started("bounded", "g.plan.json");
        let grid = GridTool::flat([0.0; 3], [0.0, 0.3, 1.0], 40.0, 30.0, 12);
        h.edit(|p| {
            p.pending = Some(Tool::Grid(grid.clone()));
            p.commit_pending()
        })
        .unwrap();
        a.record(&h).unwrap();
        // 50 drags of the grid's points: each a step of the history.
        let mut g = grid;
        for k in 0..50u64 {
            g = g.dragged(k as usize % 144, [0.0, 0.0, 0.25], 8.0);
            let tool = Tool::Grid(g.clone());
            h.edit(|p| {
                p.ops[0].tool = tool;
                Ok::<_, ()>(())
            })
            .unwrap();
            assert_eq!(a.record(&h).unwrap(), Some(k + 2));
        }
        assert_eq!(h.depth().0, crate::plan::MAX_UNDO_STEPS);
        let plan_size = plan_json(h.plan()).len();
        let sizes: Vec<usize> = lines(&path).iter().map(String::len).collect();
        // One new plan and 51 keys of 19 bytes at most, whatever the history's length.
        let bound = plan_size + 51 * 19 + 200;
        assert!(
            sizes.iter().all(|&s| s <= bound),
            "line sizes {sizes:?}, bound {bound}"
        );
        assert!(sizes[50] < 2 * sizes[1], "{sizes:?}");
        // Undo and redo write no plan, only keys.
        assert!(h.undo() && h.undo());
        a.record(&h).unwrap();
        assert!(h.redo());
        a.record(&h).unwrap();
        let tail = lines(&path);
        assert!(
            tail[51..].iter().all(|l| l.contains("\"plans\":{}")),
            "{:?}",
            &tail[51..]
        );
        let o = open(&path, false).unwrap();
        assert_eq!(o.restored, 53);
        assert_eq!(
            o.doc.history.steps(),
            h.steps(),
            "the same history, bit for bit"
        );
        // Saved, then changed: the next line names plans the plan file holds.
        a.save(&h).unwrap();
        assert!(h.undo());
        a.record(&h).unwrap();
        assert!(lines(&path)[0].contains("\"plans\":{}"));
        let o = open(&path, false).unwrap();
        assert_eq!((o.restored, o.doc.history.steps()), (1, h.steps()));
    }

    /// `line` with its check made right for its (edited) JSON.
    fn rechecked(line: &str) -> String {
        let json = &line[17..];
        format!("{:016x} {json}", key_of_json(json))
    }

    #[test]
    fn a_key_that_nothing_holds_is_damage() {
        let (path, _, mut a, mut h) = started("keys", "k.plan.json");
        add_sphere(&mut h, 1.0);
        a.record(&h).unwrap();
        drop(a);
        let line = &lines(&path)[0];
        let key = line.split("\"plan\":\"").nth(1).unwrap()[..16].to_string();
        let lost = rechecked(&line.replace(
            &format!("\"plan\":\"{key}\""),
            "\"plan\":\"00000000000000aa\"",
        ));
        std::fs::write(journal_path(&path), format!("{lost}\n")).unwrap();
        let e = open(&path, false).unwrap_err().to_string();
        assert!(
            e.contains("line 1") && e.contains("steps.plan: plan 00000000000000aa is neither"),
            "{e}"
        );
        // A plan filed under a key that is not its content's hash.
        let wrong = rechecked(&line.replace(&key, "00000000000000bb"));
        std::fs::write(journal_path(&path), format!("{wrong}\n")).unwrap();
        let e = open(&path, false).unwrap_err().to_string();
        assert!(
            e.contains(&format!("plans.00000000000000bb: the plan's key is {key}")),
            "{e}"
        );
    }

    #[test]
    fn a_second_session_on_a_plan_is_refused() {
        let (path, doc, mut a, mut h) = started("lock", "l.plan.json");
        let e = Autosave::start(&path, &doc, false).unwrap_err();
        assert!(matches!(e, PlanFileError::InUse { .. }), "{e}");
        let e = e.to_string();
        assert!(
            e.contains("l.plan.json") && e.contains("another resect has this plan open"),
            "{e}"
        );
        let e = write_new(&path, &doc, false).unwrap_err().to_string();
        assert!(e.contains("another resect"), "{e}");
        let e = check_target(&path, None).unwrap_err().to_string();
        assert!(e.contains("another resect"), "{e}");
        // The first session is untouched and goes on.
        add_sphere(&mut h, 1.0);
        assert_eq!(a.record(&h).unwrap(), Some(1));
        drop(a);
        assert!(
            Autosave::start(&path, &doc, false).is_ok(),
            "free once it ends"
        );
    }

    #[test]
    fn a_plan_with_unsaved_changes_is_not_written_over() {
        let (path, _, mut a, mut h) = started("target", "k.json");
        let d = path.parent().unwrap().to_path_buf();
        add_sphere(&mut h, 1.0);
        add_sphere(&mut h, 2.0);
        a.record(&h).unwrap();
        h.undo();
        a.record(&h).unwrap();
        drop(a); // killed before saving
        let journal = std::fs::read(journal_path(&path)).unwrap();
        let e = check_target(&path, None).unwrap_err().to_string();
        assert!(
            e.contains("k.json")
                && e.contains("holds 2 change(s)")
                && e.contains(&format!("--plan {}", path.display())),
            "{e}"
        );
        // The very plan the command opened is its own to write.
        check_target(&path, Some(&d.join(".").join("k.json"))).unwrap();
        assert!(check_target(&path, Some(&d.join("other.json"))).is_err());
        assert_eq!(std::fs::read(journal_path(&path)).unwrap(), journal);
        // A plan that cannot be read is not written over either.
        let bad = d.join("bad.json");
        std::fs::write(&bad, "{\"format\": \"resect-plan\", ").unwrap();
        let e = check_target(&bad, None).unwrap_err().to_string();
        assert!(
            e.contains("bad.json") && e.contains("cannot be read"),
            "{e}"
        );
        // A saved plan with an empty journal, or no file, may be written.
        let mut a = Autosave::start(&path, &open(&path, false).unwrap().doc, false).unwrap();
        a.save(&h).unwrap();
        drop(a);
        check_target(&path, None).unwrap();
        check_target(&d.join("new.json"), None).unwrap();
    }

    #[test]
    fn writing_a_forced_plan_keeps_its_damaged_journal() {
        let (path, _, mut a, mut h) = started("write-new", "w.json");
        add_sphere(&mut h, 1.0);
        a.record(&h).unwrap();
        add_sphere(&mut h, 2.0);
        a.record(&h).unwrap();
        drop(a);
        let jpath = journal_path(&path);
        let mut bad = std::fs::read(&jpath).unwrap();
        let n = bad.len();
        bad[n - 20] ^= 0x04;
        std::fs::write(&jpath, &bad).unwrap();
        let o = open(&path, true).unwrap();
        assert!(o.damaged);
        let note = o.notes.join("\n");
        assert!(
            note.contains("continuing from the last good state, change 1")
                && note.contains("w.json.journal.damaged")
                && !note.contains("left as they are"),
            "{note}"
        );
        write_new(&path, &o.doc, true).unwrap();
        assert!(!jpath.exists());
        assert_eq!(std::fs::read(damaged_path(&jpath, 0)).unwrap(), bad);
        assert_eq!(open(&path, false).unwrap().doc.history.plan().ops.len(), 1);
    }

    #[test]
    fn a_bare_file_name_lives_in_the_current_folder() {
        assert_eq!(file::folder_of(Path::new("k.json")), PathBuf::from("."));
        assert_eq!(file::folder_of(Path::new("d/k.json")), PathBuf::from("d"));
        assert_eq!(
            file::folder_of(&journal_path(Path::new("k.json"))),
            PathBuf::from(".")
        );
    }

    #[test]
    fn lines_of_the_first_format_are_restored() {
        let (path, doc, a, mut h) = started("first-format", "f.plan.json");
        drop(a);
        add_sphere(&mut h, 4.0);
        // As the first journal format wrote a change: the whole history.
        let steps = serde_json::to_string(&StepsOnDisk::of(&h)).unwrap();
        let json = format!(
            "{{\"doc\":\"{}\",\"seq\":1,\"steps\":{steps}}}",
            doc.header.id
        );
        std::fs::write(
            journal_path(&path),
            format!("{:016x} {json}\n", key_of_json(&json)),
        )
        .unwrap();
        let o = open(&path, false).unwrap();
        assert_eq!((o.restored, o.doc.history.steps()), (1, h.steps()));
    }
}
