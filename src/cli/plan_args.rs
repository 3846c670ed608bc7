//! The plan-file options every command that holds a plan takes: `--plan FILE` to
//! start from a plan (with what its journal restored), `--save-plan FILE` to write
//! one, `--force` to use a plan on another mesh or past a damaged journal.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;

use resect::mesh::io::{read_centerline, read_surface};
use resect::mesh::TetMesh;
use resect::plan::file::{Anatomy, AnatomyRef, MeshRef, PlanDoc, PlanHeader};
use resect::plan::hash::{centerline_hash, surface_hash};
use resect::plan::journal::{self, Opened};
use resect::plan::History;

/// `--plan`, `--save-plan`, `--force`.
#[derive(Args, Debug, Clone, Default)]
pub struct PlanArgs {
    /// Start from this plan file (docs/plan-format.md), with the changes its journal
    /// (FILE.journal) holds since its last save. Without a mesh argument, the plan's
    /// own mesh is used.
    #[arg(long)]
    pub plan: Option<PathBuf>,
    /// Write the plan to this file. Sessions (replay, mirror, record, xr) journal
    /// every change beside it (FILE.journal, fsync'ed) and save it at the end; the
    /// mirror, record and xr default to the --plan file.
    #[arg(long)]
    pub save_plan: Option<PathBuf>,
    /// Use a plan made on another mesh (content hash mismatch), or continue from the
    /// last good state of a damaged journal (which is kept as FILE.journal.damaged).
    #[arg(long)]
    pub force: bool,
}

/// The opened plan file and its path.
pub struct Loaded {
    /// Where it was read.
    pub path: PathBuf,
    /// What was read.
    pub opened: Opened,
}

impl PlanArgs {
    /// Opens `--plan` when given, printing what reopening found (restored changes).
    pub fn open(&self) -> Result<Option<Loaded>> {
        let Some(path) = &self.plan else {
            return Ok(None);
        };
        let opened = journal::open(path, self.force)?;
        for n in &opened.notes {
            say!("{n}");
        }
        Ok(Some(Loaded {
            path: path.clone(),
            opened,
        }))
    }
}

impl Loaded {
    /// The mesh the plan was made on (`phantom:N` or a path).
    pub fn mesh_spec(&self) -> &str {
        &self.opened.doc.header.mesh.path
    }

    /// Refuses the plan when `mesh` (read from `spec`) is not the one it was made
    /// on, unless `force`.
    /// A plan forced onto another mesh is used with a warning naming both hashes,
    /// and returned as what a report records of it.
    pub fn check_mesh(
        &self,
        spec: &str,
        mesh: &TetMesh,
        force: bool,
    ) -> Result<Option<serde_json::Value>> {
        let hash = resect::plan::hash::mesh_hash(mesh);
        let recorded = &self.opened.doc.header.mesh.hash;
        if !force && spec == self.mesh_spec() && *recorded != hash {
            bail!(
                "{}: the plan's own mesh {spec} changed since the plan was made (content hash \
                 {recorded} then, {hash} now); pass --force to use it anyway",
                self.path.display()
            );
        }
        self.opened.doc.check_mesh(&self.path, spec, &hash, force)?;
        let made_on = &self.opened.doc.header.mesh;
        if made_on.hash == hash {
            return Ok(None);
        }
        tracing::warn!(
            "{}: the plan was made on mesh {} ({}), used on {spec} with content hash {hash} anyway (--force)",
            self.path.display(),
            made_on.path,
            made_on.hash
        );
        Ok(Some(serde_json::json!({
            "plan": self.path.display().to_string(),
            "plan_mesh": made_on.path,
            "plan_mesh_hash": made_on.hash,
            "mesh": spec,
            "mesh_hash": hash,
        })))
    }
}

/// A mesh path as plans record it: absolute, so the plan opens from any folder.
pub fn mesh_spec_of_path(p: &Path) -> String {
    std::path::absolute(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// What a new plan document records of its mesh (taken before the mesh moves into
/// a partition).
pub struct MeshInfo {
    mesh: MeshRef,
    anatomy: Anatomy,
}

impl MeshInfo {
    /// The reference to `mesh` read from `spec` (`phantom:N`, or a path, recorded
    /// absolute), and its tumour materials.
    pub fn of(spec: &str, mesh: &TetMesh) -> MeshInfo {
        let spec = if spec.starts_with("phantom:") {
            spec.to_string()
        } else {
            mesh_spec_of_path(Path::new(spec))
        };
        MeshInfo {
            mesh: MeshRef::of(&spec, mesh),
            anatomy: Anatomy::from_materials(mesh),
        }
    }

    /// The tumours and vessels a new plan document records.
    pub fn anatomy_mut(&mut self) -> &mut Anatomy {
        &mut self.anatomy
    }
}

/// The document to write: the opened plan's header (its id, notes and anatomy)
/// with the mesh used now, or a new one; and `history`.
pub fn document(loaded: Option<&Loaded>, info: &MeshInfo, history: History) -> PlanDoc {
    let header = match loaded {
        Some(l) => PlanHeader {
            mesh: info.mesh.clone(),
            ..l.opened.doc.header.clone()
        },
        None => PlanHeader::new(info.mesh.clone(), info.anatomy.clone()),
    };
    PlanDoc {
        header,
        history,
        journal_seq: loaded.map_or(0, |l| l.opened.doc.journal_seq),
    }
}

/// Starts journaling `client`'s changes to `target` (saved first with the
/// client's current history).
#[cfg(feature = "gpu")]
pub fn start_autosave_opt(
    client: &mut resect::app::client::Client,
    target: Option<&Path>,
    loaded: Option<&Loaded>,
    info: &MeshInfo,
) -> Result<()> {
    match target {
        Some(t) => start_autosave(client, t, loaded, info),
        None => Ok(()),
    }
}

/// Saves the client's plan when it autosaves, saying where.
#[cfg(feature = "gpu")]
pub fn save_at_end(client: &mut resect::app::client::Client, autosaving: bool) -> Result<()> {
    if autosaving {
        let path = client.save_plan().map_err(anyhow::Error::msg)?;
        say!("saved the plan to {}", path.display());
    }
    Ok(())
}

/// Refuses `--op`, `--hide` and `--ghost` next to `--plan` in a session (the plan
/// holds the operations and what is shown).
pub fn refuse_scene_options(
    plan: &PlanArgs,
    ops: &[String],
    hide: &[String],
    ghost: &[String],
) -> Result<()> {
    anyhow::ensure!(
        plan.plan.is_none() || (ops.is_empty() && hide.is_empty() && ghost.is_empty()),
        "--plan holds the operations and what is shown: give --op, --hide and --ghost without it (resect partition --plan takes --op)"
    );
    Ok(())
}

/// Starts journaling `client`'s changes to `target` (saved first with the
/// client's current history).
#[cfg(feature = "gpu")]
pub fn start_autosave(
    client: &mut resect::app::client::Client,
    target: &Path,
    loaded: Option<&Loaded>,
    info: &MeshInfo,
) -> Result<()> {
    let doc = document(loaded, info, client.history().clone());
    journal::check_target(target, loaded.map(|l| l.path.as_path()))?;
    // A damaged journal is the opened file's own; a new target has none of ours.
    let damaged = loaded.is_some_and(|l| l.opened.damaged && journal::same_file(&l.path, target));
    let a = journal::Autosave::start(target, &doc, damaged)?;
    say!(
        "autosaving the plan to {} (every change journaled to {})",
        target.display(),
        journal::journal_path(target).display()
    );
    client.set_autosave(a);
    Ok(())
}

/// `--tumour FILE` and `--vessels FILE`: surface and centerline files given with a
/// plan, stored in it by path and content hash.
#[derive(Args, Debug, Clone, Default)]
pub struct AnatomyArgs {
    /// A tumour as a closed surface file (.stl, .obj, .ply, .gltf, .glb), measured as
    /// the mesh's tumour materials are (volume left in the remnant, R0, margin to the
    /// cut). A plan saved with it (--save-plan) keeps its path and content hash;
    /// otherwise (`resect report`) it is measured in that run only. Repeatable.
    #[arg(long = "tumour")]
    pub tumours: Vec<PathBuf>,
    /// A vessel: a surface file, or a centerline (.vtp polylines; its radius from its
    /// radius array, else from the surface of the same vessel, NAME.ply for
    /// NAME_centerline.vtp). The report lists where the cut crosses it. Kept in a
    /// saved plan as --tumour is, or measured in that run only. Repeatable.
    #[arg(long = "vessels")]
    pub vessels: Vec<PathBuf>,
}

/// A surface file the plan refers to, read.
pub struct AnatomyFile {
    /// How the report names it: the file's name.
    pub name: String,
    /// Where it was read.
    pub path: String,
    /// The surface.
    pub surface: resect::geom::TriSurface,
}

/// A centerline file the plan refers to, read.
pub struct CenterlineFile {
    /// How the report names it: the file's name.
    pub name: String,
    /// The centerline.
    pub centerline: resect::mesh::io::Centerline,
}

/// The content hash of the surface or centerline file `p`, by its extension.
fn file_hash(p: &Path) -> Result<String> {
    Ok(if resect::mesh::io::is_centerline_file(p) {
        centerline_hash(&read_centerline(p)?)
    } else {
        surface_hash(&read_surface(p)?)
    })
}

impl AnatomyArgs {
    /// Whether any file is given.
    pub fn any(&self) -> bool {
        !(self.tumours.is_empty() && self.vessels.is_empty())
    }

    /// `anatomy` with these files added (absolute paths and content hashes; a file
    /// it already names is given its current hash).
    pub fn add_to(&self, anatomy: &mut Anatomy) -> Result<()> {
        let refer = |p: &PathBuf| -> Result<AnatomyRef> {
            Ok(AnatomyRef::File {
                path: mesh_spec_of_path(p),
                hash: Some(file_hash(p)?),
                relative: None,
            })
        };
        let add = |list: &mut Vec<AnatomyRef>, r: AnatomyRef| {
            let same = |x: &AnatomyRef| match (x, &r) {
                (AnatomyRef::File { path: a, .. }, AnatomyRef::File { path: b, .. }) => a == b,
                _ => false,
            };
            match list.iter_mut().find(|x| same(x)) {
                Some(x) => *x = r,
                None => list.push(r),
            }
        };
        for p in &self.tumours {
            refuse_centerline_tumour(p)?;
            let surface = read_surface(p).context("--tumour")?;
            if let Some(why) = resect::plan::anatomy::open_tumour(&file_name_of(p), &surface) {
                bail!("--tumour {}: {why}", p.display());
            }
            add(&mut anatomy.tumours, refer(p).context("--tumour")?);
        }
        for p in &self.vessels {
            add(&mut anatomy.vessels, refer(p).context("--vessels")?);
        }
        Ok(())
    }
}

/// A tumour must be a closed surface, not a centerline.
fn refuse_centerline_tumour(p: &Path) -> Result<()> {
    anyhow::ensure!(
        !resect::mesh::io::is_centerline_file(p),
        "{}: a centerline (.vtp) is not a tumour surface; give it as --vessels, and a tumour as a closed surface ({})",
        p.display(),
        resect::mesh::io::SURFACE_EXTENSIONS
    );
    Ok(())
}

/// Refuses a file whose content hash `now` is not the `recorded` one unless `force`.
fn check_hash(path: &str, now: &str, recorded: Option<&String>, force: bool) -> Result<()> {
    if let Some(h) = recorded.filter(|h| *h != now) {
        if force {
            tracing::warn!(
                "{path}: content hash {now}, the plan recorded {h}; used anyway (--force)"
            );
        } else {
            anyhow::bail!(
                "{path}: the file changed since the plan recorded it (content hash {now}, the plan has {h}); \
                 give --force to use it as it is"
            );
        }
    }
    Ok(())
}

/// The file's name, as reports name it.
fn file_name(path: &str) -> String {
    file_name_of(Path::new(path))
}

/// The name of the file `path`, as reports name it.
fn file_name_of(path: &Path) -> String {
    path.file_name().map_or(path.display().to_string(), |n| {
        n.to_string_lossy().into_owned()
    })
}

/// Reads the file `path` with `read`, refusing it when its content hash (by
/// `hash`) is not the `recorded` one unless `force`.
fn read_checked<T, E: std::error::Error + Send + Sync + 'static>(
    (path, recorded): (&str, Option<&String>),
    force: bool,
    read: impl Fn(&Path) -> Result<T, E>,
    hash: impl Fn(&T) -> String,
) -> Result<T> {
    let value = read(Path::new(path))?;
    check_hash(path, &hash(&value), recorded, force)?;
    Ok(value)
}

/// Where the plan entry `entry` (e.g. `anatomy.tumours[0]`) finds its file: at
/// its absolute `path`, or when that is gone at its path `relative` to the folder
/// of the plan file `plan` (the plan and its files moved together).
fn locate(
    entry: &str,
    (path, relative): (&str, Option<&String>),
    plan: Option<&Path>,
) -> Result<PathBuf> {
    let absolute = Path::new(path);
    if absolute.exists() {
        return Ok(absolute.to_path_buf());
    }
    let folder = plan
        .and_then(|p| std::path::absolute(p).ok())
        .and_then(|p| p.parent().map(Path::to_path_buf));
    let beside = relative.zip(folder).map(|(r, d)| d.join(r));
    match beside {
        Some(b) if b.exists() => Ok(b),
        Some(b) => bail!(
            "{entry}: the file is neither at {path} nor at {} (its path relative to the plan)",
            b.display()
        ),
        None => bail!(
            "{entry}: the file is not at {path}, and the plan records no path relative to itself"
        ),
    }
}

/// The file of plan entry `entry` ([`locate`]): its path and recorded hash.
fn entry_file(
    entry: &str,
    r: &AnatomyRef,
    plan: Option<&Path>,
) -> Result<(String, Option<String>)> {
    match r {
        AnatomyRef::File {
            path,
            hash,
            relative,
        } => {
            let found = locate(entry, (path, relative.as_ref()), plan)?;
            Ok((found.display().to_string(), hash.clone()))
        }
        _ => bail!("{entry}: {} is no file", r.describe()),
    }
}

/// Reads the surface files among `refs` (the entries of `anatomy.tumours` of the
/// plan file `plan`, found as [`locate`] says), refusing one whose content hash is
/// not the one recorded unless `force` (and a centerline: tumours are surfaces).
pub fn read_anatomy_files(
    refs: &[AnatomyRef],
    force: bool,
    plan: Option<&Path>,
) -> Result<Vec<AnatomyFile>> {
    let mut out = Vec::new();
    for (k, r) in refs.iter().enumerate() {
        if r.material().is_some() {
            continue;
        }
        let entry = format!("anatomy.tumours[{k}]");
        let (path, hash) = entry_file(&entry, r, plan)?;
        refuse_centerline_tumour(Path::new(&path))?;
        let surface = read_checked((&path, hash.as_ref()), force, read_surface, surface_hash)
            .with_context(|| entry.clone())?;
        out.push(AnatomyFile {
            name: file_name(&path),
            path,
            surface,
        });
    }
    Ok(out)
}

/// Reads the vessel files among `refs` (the entries of `anatomy.vessels` of the
/// plan file `plan`, found as [`locate`] says): surfaces and centerlines (`.vtp`),
/// each refused when its content hash is not the one recorded unless `force`.
pub fn read_vessel_files(
    refs: &[AnatomyRef],
    force: bool,
    plan: Option<&Path>,
) -> Result<(Vec<AnatomyFile>, Vec<CenterlineFile>)> {
    let (mut surfaces, mut centerlines) = (Vec::new(), Vec::new());
    for (k, r) in refs.iter().enumerate() {
        let entry = format!("anatomy.vessels[{k}]");
        if r.material().is_some() {
            bail!(
                "{entry}: {}: vessels are measured from surface or centerline files \
                 (--vessels FILE), not from mesh materials (the phantom's vessels are not in its \
                 mesh: `resect mesh phantom --vessels FILE` writes their surfaces)",
                r.describe()
            );
        }
        let (path, hash) = entry_file(&entry, r, plan)?;
        let (name, recorded) = (file_name(&path), (path.as_str(), hash.as_ref()));
        if resect::mesh::io::is_centerline_file(Path::new(&path)) {
            let centerline = read_checked(recorded, force, read_centerline, centerline_hash)
                .with_context(|| entry.clone())?;
            centerlines.push(CenterlineFile { name, centerline });
        } else {
            let surface = read_checked(recorded, force, read_surface, surface_hash)
                .with_context(|| entry.clone())?;
            surfaces.push(AnatomyFile {
                name,
                path,
                surface,
            });
        }
    }
    Ok((surfaces, centerlines))
}

/// Records beside each file of `anatomy` its path relative to the folder of the
/// plan file `plan` (written next), so the plan finds its files when both move.
pub fn store_relative(anatomy: &mut Anatomy, plan: &Path) {
    let Some(folder) = std::path::absolute(plan)
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
    else {
        return;
    };
    for r in anatomy.tumours.iter_mut().chain(anatomy.vessels.iter_mut()) {
        if let AnatomyRef::File { path, relative, .. } = r {
            *relative =
                pathdiff::diff_paths(path.as_str(), &folder).map(|p| p.display().to_string());
        }
    }
}
