//! The clinical figures of every view ([`crate::plan::report::figures_with`]: trunk and
//! each strategy), computed on a thread of their own so the frame never waits.
//!
//! A request carries the snapshot, the plan as far as the figures depend on it
//! ([`FiguresKey`]: operations, strategies and visibility; not the tool being placed
//! nor which strategy is active) and the tumours and vessels to measure. The thread
//! drops every request but the newest, like the previews; the client shows the last
//! result, marked stale while its key is not the current one.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_channel::{unbounded, Receiver, Sender};

use super::Snapshot;
use crate::geom::TriSurface;
use crate::mesh::io::Centerline;
use crate::plan::centerlines::{paired_surface, CenterlineVessel};
use crate::plan::report::{figures_with, Measured, Tumour, Vessel, ViewFigures};
use crate::plan::Plan;

/// A surface given with the plan (`--tumour FILE`, `--vessels FILE`), with the name
/// the figures give it.
#[derive(Clone, Debug)]
pub struct NamedSurface {
    /// Its name (the file's).
    pub name: String,
    /// The surface.
    pub surface: TriSurface,
}

/// What the figures measure: tumour materials, tumour surfaces and vessel surfaces.
#[derive(Clone, Debug, Default)]
pub struct FigureAnatomy {
    /// Tumour materials of the mesh.
    pub materials: Vec<u32>,
    /// Tumours as closed surfaces.
    pub tumour_files: Vec<NamedSurface>,
    /// Vessel surfaces.
    pub vessel_files: Vec<NamedSurface>,
    /// Vessel centerlines (`.vtp`), their radius from the vessel surface of the same
    /// name when they carry none.
    pub centerlines: Vec<NamedCenterline>,
}

/// A vessel centerline given with the plan (`--vessels FILE.vtp`), with its name.
#[derive(Clone, Debug)]
pub struct NamedCenterline {
    /// Its name (the file's).
    pub name: String,
    /// The centerline.
    pub centerline: Centerline,
}

impl FigureAnatomy {
    /// The tumour materials of `mesh` (as [`crate::plan::file::Anatomy::from_materials`]
    /// finds them), no surfaces.
    pub fn of_materials(mesh: &crate::mesh::TetMesh) -> FigureAnatomy {
        let anatomy = crate::plan::file::Anatomy::from_materials(mesh);
        FigureAnatomy {
            materials: anatomy
                .tumours
                .iter()
                .filter_map(|t| t.material())
                .collect(),
            ..FigureAnatomy::default()
        }
    }

    /// The figures of every view of `plan` over `part` (trunk, then each strategy).
    pub fn figures(&self, part: &crate::partition::Partition, plan: &Plan) -> Vec<ViewFigures> {
        figures_named(
            part,
            plan,
            &self.materials,
            self.tumour_files
                .iter()
                .map(|f| (f.name.as_str(), &f.surface)),
            self.vessel_files
                .iter()
                .map(|f| (f.name.as_str(), &f.surface)),
            self.centerlines
                .iter()
                .map(|c| (c.name.as_str(), &c.centerline)),
        )
    }
}

/// The figures ([`figures_with`]) of tumour materials, tumour surfaces, vessel
/// surfaces and vessel centerlines, each file with its name; a centerline takes its
/// radius from the vessel surface of the same name when it has none.
pub fn figures_named<'a>(
    part: &crate::partition::Partition,
    plan: &Plan,
    materials: &[u32],
    tumours: impl Iterator<Item = (&'a str, &'a TriSurface)>,
    vessels: impl Iterator<Item = (&'a str, &'a TriSurface)>,
    centerlines: impl Iterator<Item = (&'a str, &'a Centerline)>,
) -> Vec<ViewFigures> {
    let tumours: Vec<Tumour<'_>> = materials
        .iter()
        .map(|&m| Tumour::Material(m))
        .chain(tumours.map(|(name, surface)| Tumour::Surface { name, surface }))
        .collect();
    let vessels: Vec<Vessel<'_>> = vessels
        .map(|(name, surface)| Vessel { name, surface })
        .collect();
    let centerlines: Vec<CenterlineVessel<'_>> = centerlines
        .map(|(name, centerline)| CenterlineVessel {
            name,
            centerline,
            surface: paired_surface(name, &vessels),
        })
        .collect();
    let measured = Measured {
        tumours: &tumours,
        vessels: &vessels,
        centerlines: &centerlines,
    };
    figures_with(part, plan, &measured)
}

/// What a set of figures was computed from.
#[derive(Clone, Debug, PartialEq)]
pub struct FiguresKey {
    /// The snapshot's id.
    pub snapshot: u64,
    /// Which anatomy (the client counts its changes).
    pub anatomy: u64,
    /// The plan without its pending tool and active strategy (neither changes them).
    pub plan: Plan,
}

impl FiguresKey {
    /// The key of `plan`'s figures on snapshot `snapshot` with anatomy `anatomy`.
    pub fn of(snapshot: u64, anatomy: u64, plan: &Plan) -> FiguresKey {
        FiguresKey {
            snapshot,
            anatomy,
            plan: Plan {
                pending: None,
                active: None,
                ..plan.clone()
            },
        }
    }

    /// Whether this is the key of `plan`'s figures on `snapshot` with `anatomy`
    /// (without copying the plan: the frame asks every frame).
    pub fn is_of(&self, snapshot: u64, anatomy: u64, plan: &Plan) -> bool {
        let p = &self.plan;
        self.snapshot == snapshot
            && self.anatomy == anatomy
            && p.ops == plan.ops
            && p.strategies == plan.strategies
            && p.visibility == plan.visibility
            && p.next_op_id == plan.next_op_id
    }
}

/// Figures of every view, with what they were computed from.
#[derive(Clone, Debug)]
pub struct Figures {
    /// What they were computed from.
    pub key: FiguresKey,
    /// Trunk, then each strategy.
    pub views: Vec<ViewFigures>,
    /// Milliseconds they took.
    pub ms: f64,
}

struct Request {
    key: FiguresKey,
    snapshot: Arc<Snapshot>,
    anatomy: Arc<FigureAnatomy>,
}

/// The figures thread has stopped (it panicked): no figures will come.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the figures thread has stopped")]
pub struct Stopped;

/// The figures thread and its channels.
pub struct FiguresJob {
    tx: Option<Sender<Request>>,
    /// Dropped to stop the thread, also while it waits on its hold.
    stop: Option<Sender<()>>,
    replies: Receiver<Figures>,
    requested: Option<FiguresKey>,
    thread: Option<JoinHandle<()>>,
}

impl FiguresJob {
    /// Starts the thread with a rayon pool of `threads`. `hold`, for tests: before
    /// each computation the thread waits for a message on it (or its closing).
    pub fn start(threads: usize, hold: Option<Receiver<()>>) -> FiguresJob {
        let (tx, rx) = unbounded::<Request>();
        let (reply_tx, replies) = unbounded();
        let (stop, stopped) = unbounded::<()>();
        let thread = std::thread::Builder::new()
            .name("resect-figures".into())
            .spawn(move || {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads.max(1))
                    .thread_name(|i| format!("resect-figures-{i}"))
                    .build()
                    .expect("a rayon pool with at least one thread starts");
                let hold = hold.map(|h| (h, stopped));
                figures_loop(&pool, &rx, &reply_tx, hold.as_ref());
            })
            .expect("the figures thread starts");
        FiguresJob {
            tx: Some(tx),
            stop: Some(stop),
            replies,
            requested: None,
            thread: Some(thread),
        }
    }

    /// Asks for the figures of `plan` on `snapshot` with `anatomy` (counted as
    /// `anatomy_id`) unless they were the last asked for.
    pub fn request(
        &mut self,
        plan: &Plan,
        snapshot: &Arc<Snapshot>,
        (anatomy, anatomy_id): (&Arc<FigureAnatomy>, u64),
    ) {
        let asked = self.requested.as_ref();
        if asked.is_some_and(|k| k.is_of(snapshot.id, anatomy_id, plan)) {
            return;
        }
        let key = FiguresKey::of(snapshot.id, anatomy_id, plan);
        let (snapshot, anatomy) = (snapshot.clone(), anatomy.clone());
        self.requested = Some(key.clone());
        if let Some(tx) = &self.tx {
            // The thread only stops when the sender is dropped.
            let _ = tx.send(Request {
                key,
                snapshot,
                anatomy,
            });
        }
    }

    /// Waits up to `timeout` for the next figures (for batch callers, not the
    /// frame); `Err` when the thread has stopped (none will come).
    pub fn wait(&self, timeout: std::time::Duration) -> Result<Option<Figures>, Stopped> {
        use crossbeam_channel::RecvTimeoutError;
        match self.replies.recv_timeout(timeout) {
            Ok(f) => Ok(Some(f)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => Err(Stopped),
        }
    }

    /// The newest figures that arrived since the last poll (never blocks).
    pub fn poll(&self) -> Option<Figures> {
        self.replies.try_iter().last()
    }
}

impl Drop for FiguresJob {
    fn drop(&mut self) {
        self.tx = None;
        self.stop = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn figures_loop(
    pool: &rayon::ThreadPool,
    rx: &Receiver<Request>,
    tx: &Sender<Figures>,
    hold: Option<&(Receiver<()>, Receiver<()>)>,
) {
    while let Ok(mut req) = rx.recv() {
        if let Some((h, stopped)) = hold {
            // A closed hold releases every computation; a stop ends the thread.
            crossbeam_channel::select! {
                recv(h) -> _ => {}
                recv(stopped) -> _ => return,
            }
        }
        while let Ok(newer) = rx.try_recv() {
            req = newer; // superseded requests are dropped
        }
        let t0 = Instant::now();
        let views = pool.install(|| req.anatomy.figures(&req.snapshot.partition, &req.key.plan));
        let _ = tx.send(Figures {
            key: req.key,
            views,
            ms: t0.elapsed().as_secs_f64() * 1e3,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::mesh::grid::box_mesh;
    use crate::partition::tool::Tool;
    use crate::partition::Partition;
    use std::time::Duration;

    #[test]
    fn the_figures_of_the_newest_request_come_back_equal_to_a_direct_computation() {
        let mesh = box_mesh([4, 4, 4], [0.0; 3], [10.0; 3]);
        let base = Partition::new(mesh, Tolerances::default()).unwrap();
        let (mut jobs, _) = super::super::Jobs::start(base, super::super::JobOptions::default());
        let tool = Tool::Plane {
            point: [0.0, 0.0, 4.0],
            normal: [0.0, 0.0, 1.0],
        };
        let id = jobs.request_partition(vec![tool.clone()]);
        let snapshot = loop {
            match jobs.wait(Duration::from_secs(60)).expect("a reply") {
                super::super::Reply::Done { request, snapshot } if request == id => break snapshot,
                _ => {}
            }
        };
        let mut plan = Plan::from_tools(vec![tool]).unwrap();
        plan.new_strategy();
        let inside = plan.key(1);
        plan.set_visibility(inside, crate::plan::Visibility::Hidden);
        let (release, hold) = unbounded();
        let mut figures = FiguresJob::start(1, Some(hold));
        let anatomy = Arc::new(FigureAnatomy::default());
        figures.request(&Plan::default(), &snapshot, (&anatomy, 0));
        figures.request(&plan, &snapshot, (&anatomy, 0));
        let key = FiguresKey::of(snapshot.id, 0, &plan);
        // Held: nothing arrives; then the newest request is the one computed.
        std::thread::sleep(Duration::from_millis(50));
        assert!(figures.poll().is_none());
        drop(release);
        let got = loop {
            if let Some(f) = figures.poll() {
                break f;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        assert_eq!(got.key, key);
        assert_eq!(got.views, anatomy.figures(&snapshot.partition, &plan));
        // Strategy 1 hides the box below z = 4 (0.4 of its 1 mL); the trunk nothing.
        assert_eq!(got.views.len(), 2);
        assert_eq!(got.views[0].resected_ml, 0.0);
        assert!(
            (got.views[1].resected_ml - 0.4).abs() < 1e-9,
            "{:?}",
            got.views[1]
        );
    }

    #[test]
    fn a_key_ignores_the_tool_being_placed_and_the_active_strategy_only() {
        let mut plan = Plan::from_tools(vec![Tool::Plane {
            point: [0.0; 3],
            normal: [1.0, 0.0, 0.0],
        }])
        .unwrap();
        let key = FiguresKey::of(7, 1, &plan);
        plan.new_strategy();
        assert!(!key.is_of(7, 1, &plan), "a new strategy is a new view");
        let key = FiguresKey::of(7, 1, &plan);
        plan.set_active(None).unwrap();
        plan.pending = Some(Tool::Sphere {
            center: [0.0; 3],
            radius: 1.0,
        });
        assert!(key.is_of(7, 1, &plan));
        assert_eq!(key, FiguresKey::of(7, 1, &plan));
        assert!(!key.is_of(8, 1, &plan) && !key.is_of(7, 2, &plan));
        plan.set_visibility(1, crate::plan::Visibility::Hidden);
        assert!(
            !key.is_of(7, 1, &plan),
            "hiding a region changes the figures"
        );
    }
}
