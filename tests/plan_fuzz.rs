//! Mutation fuzzing of plan files and journals (the stable proptest stand-in for
//! `cargo fuzz`, as tests/io_fuzz.rs does for the mesh formats): a real plan and a
//! real journal get flipped bytes, cuts, lost or repeated lines and out-of-range
//! numbers. Reading never panics; an error names the file and points inside it
//! (line within the text, byte within the journal); an accepted plan is sound.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use proptest::prelude::*;
use resect::partition::Tool;
use resect::plan::file::{self, Anatomy, MeshRef, PlanDoc, PlanFileError, PlanHeader};
use resect::plan::journal::{self, Autosave};
use resect::plan::{History, Plan, Visibility, MAX_OPS};

/// A document with strategies, visibility and undo steps, and its journal of
/// four changes (written by [`Autosave`]): three edits, each line holding its new
/// plan, and an undo, whose line holds plan keys only.
fn seeds(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    let path = dir.join("seed.plan.json");
    let doc = PlanDoc {
        header: PlanHeader::new(
            MeshRef {
                path: "phantom:5000".into(),
                hash: "fnv1a64:0123456789abcdef".into(),
                vertices: 900,
                tets: 5000,
            },
            Anatomy::default(),
        ),
        history: History::new(Plan::default()),
        journal_seq: 0,
    };
    let mut a = Autosave::start(&path, &doc, false).unwrap();
    let mut h = doc.history.clone();
    let tools = [
        Tool::Plane {
            point: [1.0, 2.0, 3.0],
            normal: [0.0, 0.5, 1.0],
        },
        Tool::Sphere {
            center: [4.0, 5.0, 6.0],
            radius: 7.5,
        },
        Tool::Ellipsoid {
            center: [0.0; 3],
            radii: [1.0, 2.0, 3.0],
            rotation: [0.0, 0.0, 0.0, 1.0],
        },
    ];
    for (k, t) in tools.into_iter().enumerate() {
        h.edit(|p| {
            if k == 1 {
                p.new_strategy();
            }
            p.pending = Some(t);
            p.commit_pending()?;
            p.set_visibility(1, Visibility::Hidden);
            Ok::<_, resect::plan::PlanError>(())
        })
        .unwrap();
        a.record(&h).unwrap();
    }
    // An undo: a line of plan keys only, naming plans of earlier lines and of the
    // plan file.
    assert!(h.undo());
    a.record(&h).unwrap();
    let plan = file::to_text(&PlanDoc { history: h, ..doc });
    let journal = std::fs::read(journal::journal_path(&path)).unwrap();
    (plan.into_bytes(), journal)
}

#[derive(Clone, Debug)]
enum Change {
    Flip(usize, u8),
    Cut(usize),
    DropLine(usize),
    RepeatLine(usize),
    Number(usize, usize),
}

const ODD_NUMBERS: [&str; 6] = ["-1", "1e999", "18446744073709551616", "0", "65", "-0.0"];

fn change() -> impl Strategy<Value = Change> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Change::Flip(i, x)),
        any::<usize>().prop_map(Change::Cut),
        any::<usize>().prop_map(Change::DropLine),
        any::<usize>().prop_map(Change::RepeatLine),
        (any::<usize>(), 0..ODD_NUMBERS.len()).prop_map(|(i, k)| Change::Number(i, k)),
    ]
}

/// Byte ranges of the lines (with their newlines).
fn line_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut start = 0;
    for (i, _) in b.iter().enumerate().filter(|(_, &c)| c == b'\n') {
        spans.push((start, i + 1));
        start = i + 1;
    }
    if start < b.len() {
        spans.push((start, b.len()));
    }
    spans
}

fn make(b: &mut Vec<u8>, c: &Change) {
    if b.is_empty() {
        return;
    }
    let n = b.len();
    match *c {
        Change::Flip(i, x) => b[i % n] ^= x,
        Change::Cut(i) => b.truncate(i % n),
        Change::DropLine(i) | Change::RepeatLine(i) => {
            let spans = line_spans(b);
            let (s, e) = spans[i % spans.len()];
            if matches!(c, Change::DropLine(_)) {
                b.drain(s..e);
            } else {
                let line = b[s..e].to_vec();
                b.splice(s..s, line);
            }
        }
        Change::Number(i, k) => {
            let starts: Vec<usize> = (0..n)
                .filter(|&j| b[j].is_ascii_digit() && (j == 0 || !b[j - 1].is_ascii_alphanumeric()))
                .collect();
            if let Some(&s) = starts.get(i % starts.len().max(1)) {
                let e = (s..n)
                    .find(|&j| !(b[j].is_ascii_digit() || b[j] == b'.'))
                    .unwrap_or(n);
                b.splice(s..e, ODD_NUMBERS[k].bytes());
            }
        }
    }
}

/// An accepted plan is within the plan's limits and its tools in their domain.
fn sound(doc: &PlanDoc) {
    let (plan, undo, redo) = doc.history.steps();
    for p in std::iter::once(plan).chain(undo).chain(redo) {
        assert!(p.ops.len() <= MAX_OPS);
        for o in &p.ops {
            o.tool.check().unwrap();
            assert!(o.id < p.next_op_id);
        }
        assert!(p.active.is_none_or(|s| s < p.strategies.len()));
    }
}

fn dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("plan_fuzz-{test}"));
    std::fs::create_dir_all(&d).unwrap();
    d
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("IO_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(512),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn damaged_plans_give_errors_inside_the_file(changes in prop::collection::vec(change(), 1..4)) {
        let d = dir("plans");
        let (mut plan, _) = seeds(&d);
        for c in &changes {
            make(&mut plan, c);
        }
        let lines = plan.split(|&b| b == b'\n').count();
        let path = d.join("fuzzed.plan.json");
        std::fs::write(&path, &plan).unwrap();
        let got = catch_unwind(AssertUnwindSafe(|| file::read(&path)));
        let got = got.map_err(|_| TestCaseError::fail(format!("panicked on {changes:?}")))?;
        match got {
            Ok(doc) => sound(&doc),
            Err(e) => {
                let text = e.to_string();
                prop_assert!(text.contains("fuzzed.plan.json"), "{}", text);
                if let PlanFileError::Syntax { line, .. } = e {
                    prop_assert!(line >= 1 && line <= lines, "line {} of {}: {}", line, lines, text);
                }
            }
        }
    }

    #[test]
    fn damaged_journals_give_errors_at_a_line_and_byte(changes in prop::collection::vec(change(), 1..4)) {
        let d = dir("journals");
        let (plan, mut journal_bytes) = seeds(&d);
        for c in &changes {
            make(&mut journal_bytes, c);
        }
        let path = d.join("fuzzed-j.plan.json");
        // The plan as saved before the four journaled changes.
        let base = file::from_text(&path, std::str::from_utf8(&plan).unwrap()).unwrap();
        let empty = PlanDoc { history: History::new(Plan::default()), journal_seq: 0, ..base };
        file::write(&path, &empty).unwrap();
        std::fs::write(journal::journal_path(&path), &journal_bytes).unwrap();
        let got = catch_unwind(AssertUnwindSafe(|| journal::open(&path, false)));
        let got = got.map_err(|_| TestCaseError::fail(format!("panicked on {changes:?}")))?;
        match got {
            Ok(o) => {
                sound(&o.doc);
                prop_assert!(o.restored <= 4 + 4, "restored {}", o.restored);
            }
            Err(PlanFileError::Journal { byte, line, last_good, .. }) => {
                prop_assert!((byte as usize) < journal_bytes.len());
                prop_assert!(line >= 1 && last_good <= 4);
                // With --force the last good state opens.
                let o = journal::open(&path, true).unwrap();
                prop_assert_eq!(o.doc.journal_seq, last_good);
                prop_assert!(o.damaged);
            }
            Err(other) => prop_assert!(false, "unexpected error {}", other),
        }
    }
}
