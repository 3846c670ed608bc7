//! Moving an export's staged files into their folder all or nothing: a file of the
//! same name already there is set aside first, and when a later move fails every
//! file moved in is taken out again and what it replaced put back.

use std::io;
use std::path::{Path, PathBuf};

/// One file moved in: where it went, and where what it replaced was set aside.
struct Moved {
    to: PathBuf,
    replaced: Option<PathBuf>,
}

/// Moves the files `names` from `stage` into `dir` with `rename` (the file system's,
/// or a stand-in in tests). Files of the same names in `dir` are moved into
/// `stage/.replaced` first. On a failure, what was moved in is undone in reverse
/// order and the error names the file; an undo that fails too is named as well.
pub fn move_in(
    names: &[String],
    stage: &Path,
    dir: &Path,
    mut rename: impl FnMut(&Path, &Path) -> io::Result<()>,
) -> Result<(), String> {
    let aside = stage.join(".replaced");
    std::fs::create_dir_all(&aside).map_err(|e| format!("{}: {e}", aside.display()))?;
    let mut moved: Vec<Moved> = Vec::new();
    for name in names {
        let to = dir.join(name);
        if let Err(e) = move_one(
            (&stage.join(name), &to),
            &aside.join(name),
            &mut rename,
            &mut moved,
        ) {
            let undo = undo(&moved, &mut rename);
            return Err(match undo {
                Ok(()) => format!(
                    "{e}; the {} files moved before it were taken out again",
                    moved.len()
                ),
                Err(u) => format!("{e}; undoing the files moved before it failed too: {u}"),
            });
        }
    }
    Ok(())
}

/// Moves `from` to `to`, setting aside a file at `to` as `aside` first.
fn move_one(
    (from, to): (&Path, &Path),
    aside: &Path,
    rename: &mut impl FnMut(&Path, &Path) -> io::Result<()>,
    moved: &mut Vec<Moved>,
) -> Result<(), String> {
    let named = |p: &Path, e: io::Error| format!("{}: {e}", p.display());
    let replaced = match to.symlink_metadata() {
        Ok(_) => {
            rename(to, aside).map_err(|e| named(to, e))?;
            Some(aside.to_path_buf())
        }
        Err(_) => None,
    };
    if let Err(e) = rename(from, to) {
        let e = named(to, e);
        if let Some(a) = &replaced {
            rename(a, to).map_err(|u| format!("{e}; putting back what it replaced: {u}"))?;
        }
        return Err(e);
    }
    moved.push(Moved {
        to: to.to_path_buf(),
        replaced,
    });
    Ok(())
}

/// Takes the `moved` files out again, last first, putting back what they replaced.
fn undo(
    moved: &[Moved],
    rename: &mut impl FnMut(&Path, &Path) -> io::Result<()>,
) -> Result<(), String> {
    for m in moved.iter().rev() {
        std::fs::remove_file(&m.to).map_err(|e| format!("{}: {e}", m.to.display()))?;
        if let Some(a) = &m.replaced {
            rename(a, &m.to).map_err(|e| format!("{}: {e}", m.to.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder with `keep.txt` and `b.txt` ("old"), and a stage with a, b and c.
    fn folders(name: &str) -> (PathBuf, PathBuf) {
        let dir = std::env::temp_dir().join(format!("resect-stage-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let stage = dir.join(".stage");
        std::fs::create_dir_all(&stage).unwrap();
        std::fs::write(dir.join("keep.txt"), "mine").unwrap();
        std::fs::write(dir.join("b.txt"), "old").unwrap();
        for n in ["a.txt", "b.txt", "c.txt"] {
            std::fs::write(stage.join(n), "new").unwrap();
        }
        (dir, stage)
    }

    fn listing(dir: &Path) -> Vec<(String, String)> {
        let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read_to_string(&p).unwrap())
            })
            .collect();
        v.sort();
        v
    }

    fn names() -> Vec<String> {
        ["a.txt", "b.txt", "c.txt"].map(String::from).to_vec()
    }

    #[test]
    fn a_failed_move_takes_out_what_was_moved_in_and_puts_back_what_it_replaced() {
        let (dir, stage) = folders("fail");
        let before = listing(&dir);
        let err = move_in(&names(), &stage, &dir, |from, to| {
            if from.ends_with("c.txt") {
                Err(io::Error::other("disk full"))
            } else {
                std::fs::rename(from, to)
            }
        })
        .unwrap_err();
        assert!(
            err.contains("c.txt: disk full") && err.contains("2 files"),
            "{err}"
        );
        assert_eq!(listing(&dir), before, "the folder is as it was");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn all_moves_replace_files_of_the_same_name() {
        let (dir, stage) = folders("ok");
        move_in(&names(), &stage, &dir, |a, b| std::fs::rename(a, b)).unwrap();
        let new = |n: &str| (n.to_string(), "new".to_string());
        let keep = ("keep.txt".to_string(), "mine".to_string());
        assert_eq!(
            listing(&dir),
            [new("a.txt"), new("b.txt"), new("c.txt"), keep]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
