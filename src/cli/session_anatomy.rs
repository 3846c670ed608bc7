//! The tumours and vessels a session (mirror, record, replay, xr) measures in its
//! clinical figures and draws: the mesh's tumour materials (those the plan names,
//! else all), the plan's surface files and those given with `--tumour` and
//! `--vessels`, which the plan the session saves keeps; and the figures its report
//! ends with.

use anyhow::Result;

use resect::app::client::Client;
use resect::app::scene::{TUMOUR_COLOR, VESSEL_COLOR};
use resect::jobs::figures::{FigureAnatomy, NamedCenterline, NamedSurface};

use super::plan_args::{
    read_anatomy_files, read_vessel_files, AnatomyArgs, AnatomyFile, Loaded, MeshInfo,
};

impl AnatomyArgs {
    /// Adds these files to the plan's anatomy (the opened plan's, else the new
    /// one's in `info`), reads every surface file it names (refusing a changed one
    /// unless `force`) and gives them to `client`: measured in the figures and
    /// drawn inside the organ with the region they lie in.
    pub fn attach(
        &self,
        client: &mut Client,
        loaded: Option<&mut Loaded>,
        info: &mut MeshInfo,
        force: bool,
    ) -> Result<()> {
        let plan_path = loaded.as_ref().map(|l| l.path.clone());
        let anatomy = match loaded {
            Some(l) => &mut l.opened.doc.header.anatomy,
            None => info.anatomy_mut(),
        };
        self.add_to(anatomy)?;
        let named = |files: Vec<AnatomyFile>| -> Vec<NamedSurface> {
            files
                .into_iter()
                .map(|f| NamedSurface {
                    name: f.name,
                    surface: f.surface,
                })
                .collect()
        };
        let (vessel_files, centerlines) =
            read_vessel_files(&anatomy.vessels, force, plan_path.as_deref())?;
        let figures = FigureAnatomy {
            materials: super::report::tumour_materials(anatomy, &client.snapshot().partition.mesh)?,
            tumour_files: named(read_anatomy_files(
                &anatomy.tumours,
                force,
                plan_path.as_deref(),
            )?),
            vessel_files: named(vessel_files),
            centerlines: centerlines
                .into_iter()
                .map(|c| NamedCenterline {
                    name: c.name,
                    centerline: c.centerline,
                })
                .collect(),
        };
        for f in &figures.tumour_files {
            // As `resect report` does: a tumour it cannot measure is refused.
            let part = &client.snapshot().partition;
            if let Some(why) = resect::plan::anatomy::tumour_problem(part, &f.name, &f.surface) {
                anyhow::bail!(why);
            }
        }
        for f in &figures.tumour_files {
            client.add_surface(&f.surface, TUMOUR_COLOR);
        }
        for f in &figures.vessel_files {
            client.add_surface(&f.surface, VESSEL_COLOR);
        }
        client.set_anatomy(figures);
        Ok(())
    }
}

/// The clinical figures of every view of the client's plan, waited for (10 minutes
/// at most), as `resect report --json` writes them.
pub(super) fn figures_json(client: &mut Client) -> Result<serde_json::Value> {
    anyhow::ensure!(
        client.settle_figures(std::time::Duration::from_secs(600)),
        "the clinical figures of the session's last plan did not come within 10 minutes"
    );
    let figures = client.figures().expect("settled");
    Ok(serde_json::to_value(&figures.views)?)
}
