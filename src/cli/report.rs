//! `resect report PLAN`: partitions the plan's mesh with its operations and prints
//! the clinical figures of every strategy side by side (JSON with `--json`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Args;

use resect::geom::Tolerances;
use resect::partition::Partition;
use resect::plan::centerlines::RadiusFrom;
use resect::plan::file::Anatomy;
use resect::plan::report::ViewFigures;

use super::plan_args::{
    mesh_spec_of_path, read_anatomy_files, read_vessel_files, AnatomyArgs, PlanArgs,
};

/// Arguments of `resect report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The plan file (with its journal's changes).
    pub plan: PathBuf,
    /// The mesh; default: the one the plan names.
    pub mesh: Option<PathBuf>,
    /// Use the plan on a mesh whose content hash differs, or past a damaged journal.
    #[arg(long)]
    pub force: bool,
    /// Also write the figures as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub anatomy: AnatomyArgs,
}

/// The tumour materials the plan names (all the mesh's when it names none),
/// refusing one the mesh does not have (it would be reported R0: nothing of it is
/// left anywhere).
pub(super) fn tumour_materials(
    anatomy: &Anatomy,
    mesh: &resect::mesh::TetMesh,
) -> Result<Vec<u32>> {
    let mut present: Vec<u32> = mesh.materials.clone();
    present.sort_unstable();
    present.dedup();
    let mut named = Vec::new();
    for (k, t) in anatomy.tumours.iter().enumerate() {
        let Some(m) = t.material() else { continue };
        if present.binary_search(&m).is_err() {
            let list: Vec<String> = present.iter().map(u32::to_string).collect();
            bail!(
                "anatomy.tumours[{k}]: material {m} is not in the mesh (its materials are {})",
                list.join(", ")
            );
        }
        named.push(m);
    }
    if named.is_empty() {
        return Ok(Anatomy::from_materials(mesh)
            .tumours
            .iter()
            .filter_map(|t| t.material())
            .collect());
    }
    Ok(named)
}

/// A plan opened on its mesh and partitioned with its operations.
pub struct PlanPartition {
    /// The partition (operation k of the plan is bit k).
    pub part: Partition,
    /// The plan as it was saved, with its journal's changes.
    pub plan: resect::plan::Plan,
    /// The tumour materials measured.
    pub tumours: Vec<u32>,
    /// Tumours given as surface files (the plan's and the command's).
    pub tumour_files: Vec<super::plan_args::AnatomyFile>,
    /// Vessels given as surface files.
    pub vessel_files: Vec<super::plan_args::AnatomyFile>,
    /// Vessels given as centerline files.
    pub centerline_files: Vec<super::plan_args::CenterlineFile>,
}

/// Opens `plan` (with its journal) on `mesh` or the plan's own mesh, refusing another
/// mesh (or a changed surface file) unless `force`, and applies its operations;
/// `extra` adds tumour and vessel files to the plan's.
pub fn open_plan_partition(
    plan: &std::path::Path,
    mesh: Option<&std::path::Path>,
    force: bool,
    extra: &AnatomyArgs,
) -> Result<PlanPartition> {
    let args = PlanArgs {
        plan: Some(plan.to_path_buf()),
        save_plan: None,
        force,
    };
    let loaded = args.open()?.expect("--plan was given");
    // The plan's surface files, and those given here (read before the mesh).
    let mut anatomy = loaded.opened.doc.header.anatomy.clone();
    extra.add_to(&mut anatomy)?;
    let tumour_files = read_anatomy_files(&anatomy.tumours, force, Some(plan))?;
    let (vessel_files, centerline_files) = read_vessel_files(&anatomy.vessels, force, Some(plan))?;
    let spec = match mesh {
        Some(p) => mesh_spec_of_path(p),
        None => loaded.mesh_spec().to_string(),
    };
    let mesh = super::spec_mesh(&spec)?;
    loaded.check_mesh(&spec, &mesh, force)?;
    let tumours = tumour_materials(&anatomy, &mesh)?;
    let plan = loaded.opened.doc.history.plan().clone();
    let mut part = Partition::new(mesh, Tolerances::default())?;
    for (k, tool) in plan.tools().iter().enumerate() {
        part.apply(tool)
            .with_context(|| format!("operation {k} ({})", tool.describe()))?;
    }
    for f in &tumour_files {
        if let Some(why) = resect::plan::anatomy::tumour_problem(&part, &f.name, &f.surface) {
            bail!("{}: {why}", f.path);
        }
    }
    Ok(PlanPartition {
        part,
        plan,
        tumours,
        tumour_files,
        vessel_files,
        centerline_files,
    })
}

impl PlanPartition {
    /// The clinical figures of every view (trunk, then each strategy).
    pub fn views(&self) -> Vec<ViewFigures> {
        fn named(f: &super::plan_args::AnatomyFile) -> (&str, &resect::geom::TriSurface) {
            (f.name.as_str(), &f.surface)
        }
        resect::jobs::figures::figures_named(
            &self.part,
            &self.plan,
            &self.tumours,
            self.tumour_files.iter().map(named),
            self.vessel_files.iter().map(named),
            self.centerline_files
                .iter()
                .map(|c| (c.name.as_str(), &c.centerline)),
        )
    }
}

/// `resect report`.
pub fn report_cmd(a: ReportArgs) -> Result<ExitCode> {
    let pp = open_plan_partition(&a.plan, a.mesh.as_deref(), a.force, &a.anatomy)?;
    let views = pp.views();
    let vessels_given = !(pp.vessel_files.is_empty() && pp.centerline_files.is_empty());
    print_table(&views, vessels_given);
    print_crossings(&views);
    if let Some(j) = &a.json {
        std::fs::write(j, report_json(&views)?).with_context(|| j.display().to_string())?;
        say!("wrote {}", j.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The figures as `resect report --json` writes them.
pub fn report_json(views: &[ViewFigures]) -> Result<String> {
    Ok(serde_json::to_string_pretty(views)?)
}

/// The crossings of each view, one line each: where, the radius and the angle
/// (surfaces first, then centerlines, each saying which it is).
fn print_crossings(views: &[ViewFigures]) {
    let at = |p: [f64; 3]| format!("{:.1},{:.1},{:.1}", p[0], p[1], p[2]);
    for v in views {
        for c in &v.vessels {
            let figures = if c.branching {
                format!(
                    "branching: radius uncertain ({:.2} mm for the loop's area), angle unknown",
                    c.radius_mm
                )
            } else {
                format!(
                    "radius {:.2} mm, at {:.0}° to the cut",
                    c.radius_mm, c.angle_deg
                )
            };
            say!(
                "{}: cut crosses {} (surface) at {}: {figures}",
                v.name,
                c.vessel,
                at(c.point)
            );
        }
        for c in &v.centerlines {
            let r = c
                .radius_mm
                .map_or("unknown".into(), |r| format!("{r:.2} mm"));
            let source = c.radius_source.as_deref().unwrap_or("");
            let radius = match c.radius_from {
                RadiusFrom::Array => format!("radius {r} (array {source})"),
                RadiusFrom::Surface => format!("radius {r} (to {source})"),
                RadiusFrom::Unknown => {
                    "radius unknown (no radius array, no surface of the vessel)".into()
                }
            };
            say!(
                "{}: cut crosses {} (centerline) at {}: {radius}, at {:.0}° to the cut",
                v.name,
                c.vessel,
                at(c.point),
                c.angle_deg
            );
        }
    }
}

/// The figures side by side; the vessel crossings' count only when vessels were
/// given (none given is not "none crossed").
fn print_table(views: &[ViewFigures], vessels_given: bool) {
    let mut rows: Vec<(String, Vec<String>)> = Vec::new();
    let mut row = |label: &str, cell: &dyn Fn(&ViewFigures) -> String| {
        rows.push((label.to_string(), views.iter().map(cell).collect()));
    };
    row("", &|v| v.name.clone());
    row("resected (mL)", &|v| format!("{:.2}", v.resected_ml));
    row("remnant (mL)", &|v| format!("{:.2}", v.remnant_ml));
    row("remnant share (%)", &|v| {
        format!("{:.1}", v.remnant_percent)
    });
    row("cut surface (cm²)", &|v| format!("{:.2}", v.cut_area_cm2));
    if vessels_given {
        row("vessel crossings", &|v| {
            (v.vessels.len() + v.centerlines.len()).to_string()
        });
    }
    if let Some(first) = views.first() {
        for (k, t) in first.tumours.iter().enumerate() {
            let label = format!("tumour {} left (mL)", t.name);
            row(&label, &|v| {
                let t = &v.tumours[k];
                format!(
                    "{:.3}{}",
                    t.in_remnant_ml,
                    if t.r0 { " (R0)" } else { " (not R0)" }
                )
            });
            let label = format!("tumour {} margin (mm)", t.name);
            row(
                &label,
                &|v| match (v.tumours[k].margin_mm, v.tumours[k].margin_at) {
                    (Some(m), Some([p, _])) => {
                        format!("{m:.2} at {:.0},{:.0},{:.0}", p[0], p[1], p[2])
                    }
                    _ => "no cut".into(),
                },
            );
        }
    }
    print_aligned(&rows);
}

/// Rows of a label and one cell per view, the labels padded to the longest and
/// each cell right-aligned in a column wide enough for every cell.
fn print_aligned(rows: &[(String, Vec<String>)]) {
    let width = |s: &String| s.chars().count();
    let label = rows.iter().map(|r| width(&r.0)).max().unwrap_or(0) + 2;
    let cell = rows
        .iter()
        .flat_map(|r| r.1.iter().map(width))
        .max()
        .unwrap_or(0)
        .max(26)
        + 2;
    for (l, cells) in rows {
        let cells: Vec<String> = cells.iter().map(|c| format!("{c:>cell$}")).collect();
        say!("{l:<label$}{}", cells.join(""));
    }
}
