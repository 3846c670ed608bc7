//! `resect export PLAN --to DIR`: the plan's regions, cut surfaces, labelmaps and
//! report in the formats other tools open (docs/exports.md). All or nothing: every
//! file is written into a staging folder inside DIR first and moved into DIR only
//! when all of them were written, so a failure leaves DIR as it was.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};

use resect::geom::Tolerances;
use resect::mesh::io;
use resect::partition::region::region_stats;
use resect::plan::export::{
    csv::report_csv, gltf, nrrd, stage, ExportModel, ExportRegion, ExportView,
};

use super::report::{open_plan_partition, report_json, PlanPartition};

/// One export format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
    /// `plan.gltf` + `plan.bin`: regions and cut surfaces, one node each.
    Gltf,
    /// `plan.glb`: the same in one binary file.
    Glb,
    /// `VIEW-region-CODE.stl` per region of every view (binary STL).
    Stl,
    /// `partition.msh`: the partitioned tet mesh with region codes and materials (Gmsh 4.1).
    Msh,
    /// `partition.vtu`: the same as VTK XML, with the region legend.
    Vtu,
    /// `VIEW.seg.nrrd` per view: a 3D Slicer segmentation labelmap (see --spacing).
    Nrrd,
    /// `report.json`: the figures of `resect report --json`.
    Json,
    /// `report.csv`: the same, one row per strategy, region and tumour.
    Csv,
    /// `summary.png`: a render of every strategy and a chart of the volumes.
    Png,
}

/// Arguments of `resect export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The plan file (with its journal's changes).
    pub plan: PathBuf,
    /// The mesh; default: the one the plan names.
    pub mesh: Option<PathBuf>,
    /// The folder to write into (made if missing; files of the same names are replaced).
    #[arg(long)]
    pub to: PathBuf,
    /// Formats, comma-separated or repeated; default: all.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub format: Vec<ExportFormat>,
    /// Voxel edge of the NRRD labelmaps, mm.
    #[arg(long, default_value_t = 1.0)]
    pub spacing: f64,
    /// Size WxH of each strategy's picture in the PNG summary.
    #[arg(long, default_value = "480x400")]
    pub panel_size: String,
    /// Vulkan device name substring for the PNG summary.
    #[arg(long)]
    pub gpu: Option<String>,
    /// Use the plan on a mesh whose content hash differs, or past a damaged journal.
    #[arg(long)]
    pub force: bool,
}

/// Files staged for the export, by name.
type Staged = Vec<(String, Vec<u8>)>;

/// The STL file name of a region of a view.
fn stl_name(v: &ExportView, r: &ExportRegion) -> String {
    format!("{}-region-{}.stl", v.slug, r.code.replace('*', "all"))
}

/// The files of one format (`Png` is rendered by the caller).
/// `dir` is where the export goes: a tool without an `--op` form (a bent grid)
/// is written there as OBJ for the `.vtu` legend to name.
fn encode(
    f: ExportFormat,
    pp: &PlanPartition,
    m: &ExportModel,
    spacing: f64,
    dir: &std::path::Path,
) -> Result<Staged> {
    let err = |e: String| anyhow::anyhow!(e);
    Ok(match f {
        ExportFormat::Gltf => {
            let (json, bin) = gltf::document(m, Some("plan.bin")).map_err(err)?;
            vec![
                ("plan.gltf".into(), json.into_bytes()),
                ("plan.bin".into(), bin),
            ]
        }
        ExportFormat::Glb => vec![("plan.glb".into(), gltf::glb(m).map_err(err)?)],
        ExportFormat::Stl => stl_files(m)?,
        ExportFormat::Msh => vec![(
            "partition.msh".into(),
            tet_mesh(pp, io::TetFormat::Msh, &dir.join("partition.msh"))?,
        )],
        ExportFormat::Vtu => vec![(
            "partition.vtu".into(),
            tet_mesh(pp, io::TetFormat::Vtu, &dir.join("partition.vtu"))?,
        )],
        ExportFormat::Nrrd => m
            .views
            .iter()
            .map(|v| {
                let map = nrrd::labelmap(&pp.part, v, spacing)?;
                Ok((format!("{}.seg.nrrd", v.slug), nrrd::seg_nrrd(&map, v)))
            })
            .collect::<Result<_>>()?,
        ExportFormat::Json => {
            let views = pp.views();
            vec![("report.json".into(), report_json(&views)?.into_bytes())]
        }
        ExportFormat::Csv => {
            let views = pp.views();
            let text = report_csv(&views, m).map_err(err)?;
            vec![("report.csv".into(), text.into_bytes())]
        }
        ExportFormat::Png => Vec::new(),
    })
}

/// One binary STL per region of every view.
fn stl_files(m: &ExportModel) -> Result<Staged> {
    let mut out = Vec::new();
    for v in &m.views {
        for r in &v.regions {
            let bytes = io::surface_to_bytes(io::SurfaceFormat::StlBinary, &r.surface)
                .with_context(|| stl_name(v, r))?;
            out.push((stl_name(v, r), bytes));
        }
    }
    Ok(out)
}

/// The partitioned mesh with its codes (and, in a `.vtu`, the region legend).
fn tet_mesh(pp: &PlanPartition, format: io::TetFormat, out: &std::path::Path) -> Result<Vec<u8>> {
    let ops = resect::plan::op_forms::op_forms(
        &pp.plan.tools(),
        &resect::plan::op_forms::OpFiles::beside(out),
    )?;
    let legend = super::legend(&region_stats(&pp.part), ops, Some(&Tolerances::default()));
    let cells = io::CellData {
        code: Some(&pp.part.codes),
        ops: pp.part.ops.len(),
        legend: Some(&legend),
    };
    Ok(io::tet_mesh_to_bytes(
        format,
        &pp.part.mesh,
        cells,
        &io::TetWriteOptions::default(),
    )?)
}

/// The formats asked for, each once, in the order of [`ExportFormat`].
fn chosen(formats: &[ExportFormat]) -> Vec<ExportFormat> {
    ExportFormat::value_variants()
        .iter()
        .copied()
        .filter(|f| match formats.is_empty() {
            // Without the renderer, "all" is all that this build can write.
            true => cfg!(feature = "gpu") || *f != ExportFormat::Png,
            false => formats.contains(f),
        })
        .collect()
}

/// Makes `dir` (and its parents) and a fresh staging folder in it.
fn staging_dir(dir: &Path) -> Result<PathBuf> {
    if dir.exists() && !dir.is_dir() {
        bail!("--to {}: exists and is not a folder", dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--to {}: cannot make the folder", dir.display()))?;
    let stage = dir.join(format!(".resect-export-{}", std::process::id()));
    // One left by a process that died with this id holds nothing of value.
    let _ = std::fs::remove_dir_all(&stage);
    std::fs::create_dir(&stage)
        .with_context(|| format!("--to {}: cannot write into the folder", dir.display()))?;
    Ok(stage)
}

/// Refuses `files` when two have one name (one would overwrite the other) or when
/// a folder stands where one goes, before anything is written.
fn check_names(files: &Staged, dir: &Path) -> Result<()> {
    let mut seen = std::collections::BTreeSet::new();
    for (name, _) in files {
        if !seen.insert(name) {
            bail!("two exported files are named {name}: nothing was written");
        }
        let to = dir.join(name);
        if to.is_dir() {
            bail!(
                "{}: a folder is in the way of the exported file: nothing was written",
                to.display()
            );
        }
    }
    Ok(())
}

/// Writes `files` into `stage`, then moves them into `dir`, all or nothing.
fn commit(files: &Staged, stage: &Path, dir: &Path) -> Result<()> {
    for (name, bytes) in files {
        let p = stage.join(name);
        std::fs::write(&p, bytes).with_context(|| p.display().to_string())?;
    }
    let names: Vec<String> = files.iter().map(|(n, _)| n.clone()).collect();
    stage::move_in(&names, stage, dir, |a, b| std::fs::rename(a, b)).map_err(anyhow::Error::msg)
}

/// `resect export`.
pub fn export_cmd(a: ExportArgs) -> Result<ExitCode> {
    let formats = chosen(&a.format);
    let panel = super::parse_size("--panel-size", &a.panel_size)?;
    if formats.contains(&ExportFormat::Nrrd) && !(a.spacing.is_finite() && a.spacing > 0.0) {
        bail!(
            "--spacing {}: expected a positive number of millimetres",
            a.spacing
        );
    }
    let pp = open_plan_partition(
        &a.plan,
        a.mesh.as_deref(),
        a.force,
        &super::plan_args::AnatomyArgs::default(),
    )?;
    let model = ExportModel::build(&pp.part, &pp.plan);
    let mut files = Staged::new();
    for &f in &formats {
        files.extend(
            encode(f, &pp, &model, a.spacing, &a.to)
                .with_context(|| format!("--format {f:?}").to_lowercase())?,
        );
    }
    if formats.contains(&ExportFormat::Png) {
        files.push((
            "summary.png".into(),
            summary_png(&pp, &model, panel, &a.gpu)?,
        ));
    }
    check_names(&files, &a.to)?;
    let stage = staging_dir(&a.to)?;
    let done = commit(&files, &stage, &a.to);
    let _ = std::fs::remove_dir_all(&stage);
    done?;
    for (name, bytes) in &files {
        say!(
            "wrote {} ({} bytes)",
            a.to.join(name).display(),
            bytes.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "gpu")]
fn summary_png(
    pp: &PlanPartition,
    m: &ExportModel,
    panel: (u32, u32),
    gpu: &Option<String>,
) -> Result<Vec<u8>> {
    super::export_png::summary(pp, m, panel, gpu)
}

#[cfg(not(feature = "gpu"))]
fn summary_png(
    _: &PlanPartition,
    _: &ExportModel,
    _: (u32, u32),
    _: &Option<String>,
) -> Result<Vec<u8>> {
    bail!("--format png needs the renderer: this resect was built without the `gpu` feature")
}
