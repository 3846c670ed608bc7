//! Background partition jobs and live previews.
//!
//! One worker thread runs partition requests in order (a request made while one runs
//! waits in the channel); each produces an immutable [`Snapshot`] that the frame loop
//! picks up between frames, so the frame never waits for a job. The worker keeps the
//! snapshots of the plan's operation prefixes it made, so undoing an operation or
//! switching back is instant and a new operation costs one cut.
//!
//! A second thread computes [`Preview`]s: the volume a placed tool would cut, from
//! vertex classification only. Previews are superseded: the thread drops every
//! request but the newest.
//!
//! The worker's rayon pool leaves one core to the frame thread (at least one thread).
//! Results do not depend on the thread count (the partitioner is deterministic).
#![forbid(unsafe_code)]

pub mod figures;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_channel::{unbounded, Receiver, Sender};

use crate::geom::KahanSum;
use crate::partition::interface::{material_surface, MaterialSurface};
use crate::partition::region::{region_stats, RegionStats};
use crate::partition::tool::Tool;
use crate::partition::Partition;

/// Snapshot prefixes kept besides the base (oldest are dropped first).
const CACHED_PREFIXES: usize = 8;

/// An immutable partition result with the figures the client shows.
#[derive(Debug)]
pub struct Snapshot {
    /// Increases with every snapshot made.
    pub id: u64,
    /// The request that made it (0 for the base).
    pub request: u64,
    /// The partition.
    pub partition: Arc<Partition>,
    /// Leaf regions with their figures.
    pub regions: Vec<RegionStats>,
    /// Tumour surfaces, one per tumour material.
    pub tumours: Vec<MaterialSurface>,
    /// Milliseconds the job took (partition and figures).
    pub job_ms: f64,
}

impl Snapshot {
    fn make(id: u64, request: u64, partition: Arc<Partition>, t0: Instant) -> Snapshot {
        // Built here, on the worker, so the frame thread's first extraction is cheap.
        partition.candidate_index();
        let regions = region_stats(&partition);
        let tumours = partition
            .mesh
            .material_counts()
            .into_iter()
            .filter(|&(m, _)| m >= crate::mesh::phantom::MAT_TUMOUR)
            .map(|(m, _)| material_surface(&partition, m))
            .collect();
        Snapshot {
            id,
            request,
            partition,
            regions,
            tumours,
            job_ms: t0.elapsed().as_secs_f64() * 1e3,
        }
    }

    /// The tools applied, in order.
    pub fn tools(&self) -> Vec<Tool> {
        self.partition
            .ops
            .iter()
            .map(|o| {
                o.tool
                    .clone()
                    .expect("the worker's partitions are made by applying tools")
            })
            .collect()
    }
}

/// The volume a tool would cut, estimated from vertex classification.
#[derive(Clone, Debug, PartialEq)]
pub struct Preview {
    /// The preview request it answers.
    pub request: u64,
    /// The snapshot it was computed on.
    pub snapshot: u64,
    /// The tool.
    pub tool: Tool,
    /// Estimated volume inside the tool (mm³): each tet counts with the share of its
    /// vertices inside.
    pub inside_volume: f64,
    /// The same for tumour tets (mm³).
    pub inside_tumour: f64,
    /// Milliseconds it took.
    pub ms: f64,
}

/// What comes back from the threads.
#[derive(Debug)]
#[non_exhaustive]
pub enum Reply {
    /// Operation `done` of `total` of a request is finished.
    Progress {
        /// The request.
        request: u64,
        /// Operations applied so far.
        done: usize,
        /// Operations to apply.
        total: usize,
    },
    /// A request finished.
    Done {
        /// The request.
        request: u64,
        /// Its result.
        snapshot: Arc<Snapshot>,
    },
    /// A request failed at operation `op`; `snapshot` holds the operations before it.
    Failed {
        /// The request.
        request: u64,
        /// Index of the operation that failed.
        op: usize,
        /// Its tool (so the client can tell whether its plan still has it there).
        tool: Tool,
        /// Why.
        error: String,
        /// The result of the operations before `op`.
        snapshot: Arc<Snapshot>,
    },
    /// A preview.
    Preview(Preview),
}

struct PartitionRequest {
    id: u64,
    tools: Vec<Tool>,
}

struct PreviewRequest {
    id: u64,
    tool: Tool,
    snapshot: Arc<Snapshot>,
}

/// A test hook that fails operations on the worker: given an operation's index and
/// tool, `Some(fault)` makes it fail (see [`Fault`]).
pub type FaultHook = Arc<dyn Fn(usize, &Tool) -> Option<Fault> + Send + Sync>;

/// How a [`FaultHook`] fails an operation.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// Refused with this message before the partition is touched.
    Refuse(String),
    /// The partitioner fails after this step of the operation
    /// (`Partition::apply_with_fault`): the worker sees a real, mid-operation error.
    After(crate::partition::Step),
}

/// Options of the job threads.
#[derive(Clone, Default)]
pub struct JobOptions {
    /// Threads of the worker's rayon pool (default: cores − 1, at least 1).
    pub threads: Option<usize>,
    /// Fails chosen operations (fault-injection tests; `None` in the client).
    pub fault: Option<FaultHook>,
}

impl std::fmt::Debug for JobOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JobOptions")
            .field("threads", &self.threads)
            .field("fault", &self.fault.as_ref().map(|_| "set"))
            .finish()
    }
}

/// Threads of a worker's rayon pool: `threads`, or cores − 1 (at least 1).
pub fn worker_threads(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).max(1))
    })
}

/// The job threads and their channels.
pub struct Jobs {
    partition_tx: Option<Sender<PartitionRequest>>,
    preview_tx: Option<Sender<PreviewRequest>>,
    replies: Receiver<Reply>,
    pending: Arc<AtomicUsize>,
    next_request: u64,
    threads: Vec<JoinHandle<()>>,
}

impl Jobs {
    /// Starts the threads over the unpartitioned `base`; returns them with the base
    /// snapshot.
    pub fn start(base: Partition, options: JobOptions) -> (Jobs, Arc<Snapshot>) {
        let base = Arc::new(Snapshot::make(0, 0, Arc::new(base), Instant::now()));
        let (reply_tx, replies) = unbounded();
        let (partition_tx, partition_rx) = unbounded::<PartitionRequest>();
        let (preview_tx, preview_rx) = unbounded::<PreviewRequest>();
        let pending = Arc::new(AtomicUsize::new(0));
        let threads = worker_threads(options.threads);
        let worker = {
            let (base, tx, pending) = (base.clone(), reply_tx.clone(), pending.clone());
            let fault = options.fault.clone();
            std::thread::Builder::new()
                .name("resect-partition".into())
                .spawn(move || {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .thread_name(|i| format!("resect-partition-{i}"))
                        .build()
                        .expect("a rayon pool with at least one thread starts");
                    let mut cache = PrefixCache::new(base, fault);
                    for req in partition_rx {
                        let last = pool.install(|| cache.run(&req, &tx));
                        // Not pending any more once its result can be seen.
                        pending.fetch_sub(1, Ordering::SeqCst);
                        let _ = tx.send(last);
                    }
                })
                .expect("the partition thread starts")
        };
        let previewer = std::thread::Builder::new()
            .name("resect-preview".into())
            .spawn(move || preview_loop(preview_rx, reply_tx))
            .expect("the preview thread starts");
        (
            Jobs {
                partition_tx: Some(partition_tx),
                preview_tx: Some(preview_tx),
                replies,
                pending,
                next_request: 1,
                threads: vec![worker, previewer],
            },
            base,
        )
    }

    /// Asks for the partition by `tools` (applied in order); returns the request id.
    pub fn request_partition(&mut self, tools: Vec<Tool>) -> u64 {
        let id = self.next_id();
        self.pending.fetch_add(1, Ordering::SeqCst);
        if let Some(tx) = &self.partition_tx {
            // The worker only stops when the sender is dropped.
            let _ = tx.send(PartitionRequest { id, tools });
        }
        id
    }

    /// Asks for a preview of `tool` on `snapshot`; older previews still queued are
    /// dropped.
    pub fn request_preview(&mut self, tool: Tool, snapshot: Arc<Snapshot>) -> u64 {
        let id = self.next_id();
        if let Some(tx) = &self.preview_tx {
            let _ = tx.send(PreviewRequest { id, tool, snapshot });
        }
        id
    }

    fn next_id(&mut self) -> u64 {
        let id = self.next_request;
        self.next_request += 1;
        id
    }

    /// Partition requests not finished yet.
    pub fn pending(&self) -> usize {
        self.pending.load(Ordering::SeqCst)
    }

    /// Every reply available now (never blocks).
    pub fn poll(&self) -> Vec<Reply> {
        self.replies.try_iter().collect()
    }

    /// Waits up to `timeout` for the next reply (for batch callers, not the frame).
    pub fn wait(&self, timeout: std::time::Duration) -> Option<Reply> {
        self.replies.recv_timeout(timeout).ok()
    }
}

impl Drop for Jobs {
    fn drop(&mut self) {
        self.partition_tx = None;
        self.preview_tx = None;
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Snapshots of operation prefixes: `slots[k]` is the result of the first k tools.
struct PrefixCache {
    slots: Vec<Option<Arc<Snapshot>>>,
    next_id: u64,
    fault: Option<FaultHook>,
}

impl PrefixCache {
    fn new(base: Arc<Snapshot>, fault: Option<FaultHook>) -> PrefixCache {
        PrefixCache {
            slots: vec![Some(base)],
            next_id: 1,
            fault,
        }
    }

    /// The longest cached prefix of `tools`: (its length, snapshot).
    fn longest(&self, tools: &[Tool]) -> (usize, Arc<Snapshot>) {
        let base = self.slots[0].clone().expect("the base is always cached");
        let mut best = (0, base);
        for (k, slot) in self.slots.iter().enumerate().skip(1) {
            let Some(s) = slot else { continue };
            if k > tools.len() {
                break;
            }
            let same = s
                .partition
                .ops
                .iter()
                .zip(tools)
                .all(|(o, t)| o.tool.as_ref() == Some(t));
            if same {
                best = (k, s.clone());
            } else {
                break;
            }
        }
        best
    }

    /// Runs a request, sending its progress; returns its final reply.
    fn run(&mut self, req: &PartitionRequest, tx: &Sender<Reply>) -> Reply {
        let t0 = Instant::now();
        let (start, snap) = self.longest(&req.tools);
        let total = req.tools.len();
        if start == total {
            return Reply::Done {
                request: req.id,
                snapshot: snap,
            };
        }
        // Later prefixes belong to another branch of the plan now.
        self.slots.truncate(start + 1);
        let mut done = snap;
        let mut part = (*done.partition).clone();
        for (k, tool) in req.tools.iter().enumerate().skip(start) {
            if let Err(e) = self.apply(&mut part, k, tool) {
                // A failed operation leaves `part` as it was; the reply carries the
                // last completed prefix, the only kind of snapshot ever cached.
                return Reply::Failed {
                    request: req.id,
                    op: k,
                    tool: tool.clone(),
                    error: e,
                    snapshot: done,
                };
            }
            let _ = tx.send(Reply::Progress {
                request: req.id,
                done: k + 1,
                total,
            });
            if k + 1 < total {
                // Keep the intermediate prefix too: undo returns to it instantly.
                done = self.keep(k + 1, req.id, part.clone(), t0);
            }
        }
        let snapshot = self.keep(total, req.id, part, t0);
        Reply::Done {
            request: req.id,
            snapshot,
        }
    }

    /// Applies operation `k` (its tool) to `part`, or says why not; the fault hook,
    /// when set, can fail it.
    fn apply(&self, part: &mut Partition, k: usize, tool: &Tool) -> Result<(), String> {
        let step = match self.fault.as_ref().and_then(|f| f(k, tool)) {
            Some(Fault::Refuse(msg)) => return Err(msg),
            Some(Fault::After(step)) => Some(step),
            None => None,
        };
        part.apply_with_fault(tool, step)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    /// Stores the snapshot of the first `len` tools.
    fn keep(&mut self, len: usize, request: u64, part: Partition, t0: Instant) -> Arc<Snapshot> {
        let s = Arc::new(Snapshot::make(self.next_id, request, Arc::new(part), t0));
        self.next_id += 1;
        if self.slots.len() <= len {
            self.slots.resize(len + 1, None);
        }
        self.slots[len] = Some(s.clone());
        // Bound memory: keep the base and the newest prefixes.
        let filled: Vec<usize> = (1..self.slots.len())
            .filter(|&k| self.slots[k].is_some())
            .collect();
        if filled.len() > CACHED_PREFIXES {
            for &k in &filled[..filled.len() - CACHED_PREFIXES] {
                self.slots[k] = None;
            }
        }
        s
    }
}

fn preview_loop(rx: Receiver<PreviewRequest>, tx: Sender<Reply>) {
    // Tet volumes of the snapshot last previewed (computed once per snapshot).
    let mut volumes: Option<(u64, Vec<f64>)> = None;
    while let Ok(mut req) = rx.recv() {
        while let Ok(newer) = rx.try_recv() {
            req = newer; // superseded previews are dropped
        }
        let t0 = Instant::now();
        let p = &req.snapshot.partition;
        if volumes
            .as_ref()
            .is_none_or(|(id, _)| *id != req.snapshot.id)
        {
            let v = (0..p.mesh.tets.len())
                .map(|t| p.mesh.tet_volume(t))
                .collect();
            volumes = Some((req.snapshot.id, v));
        }
        let vols = &volumes.as_ref().expect("just filled").1;
        let (inside, tumour) = preview_volume(p, &req.tool, vols);
        let _ = tx.send(Reply::Preview(Preview {
            request: req.id,
            snapshot: req.snapshot.id,
            tool: req.tool,
            inside_volume: inside,
            inside_tumour: tumour,
            ms: t0.elapsed().as_secs_f64() * 1e3,
        }));
    }
}

/// Volume inside `tool` estimated from vertex classification: every tet counts with
/// the share of its vertices inside (deterministic chunked sums). Returns (all,
/// tumour material).
pub fn preview_volume(p: &Partition, tool: &Tool, tet_volumes: &[f64]) -> (f64, f64) {
    use rayon::prelude::*;
    let inside = tool.inside_all(&p.mesh.positions);
    let parts: Vec<(KahanSum, KahanSum)> = crate::mesh::chunk_ranges(p.mesh.tets.len())
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|r| {
            let (mut a, mut b) = (KahanSum::default(), KahanSum::default());
            for t in r {
                let n = p.mesh.tets[t]
                    .iter()
                    .filter(|&&v| inside[v as usize])
                    .count();
                if n > 0 {
                    let v = tet_volumes[t] * n as f64 * 0.25;
                    a.add(v);
                    if p.mesh.materials[t] >= crate::mesh::phantom::MAT_TUMOUR {
                        b.add(v);
                    }
                }
            }
            (a, b)
        })
        .collect();
    let (mut a, mut b) = (KahanSum::default(), KahanSum::default());
    for (x, y) in parts {
        a.merge(x);
        b.merge(y);
    }
    (a.value(), b.value())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::mesh::grid::box_mesh;
    use std::time::Duration;

    fn plane(z: f64) -> Tool {
        Tool::Plane {
            point: [0.0, 0.0, z],
            normal: [0.0, 0.0, 1.0],
        }
    }

    fn wait_done(jobs: &Jobs, request: u64) -> Arc<Snapshot> {
        loop {
            match jobs
                .wait(Duration::from_secs(60))
                .expect("a reply within a minute")
            {
                Reply::Done {
                    request: r,
                    snapshot,
                } if r == request => return snapshot,
                Reply::Failed { error, .. } => panic!("job failed: {error}"),
                _ => {}
            }
        }
    }

    #[test]
    fn queued_requests_finish_in_order_and_prefixes_are_reused() {
        let mesh = box_mesh([4, 4, 4], [0.0; 3], [1.0; 3]);
        let base = Partition::new(mesh, Tolerances::default()).unwrap();
        let (mut jobs, snap0) = Jobs::start(base.clone(), JobOptions::default());
        assert!(snap0.partition.ops.is_empty());
        let a = jobs.request_partition(vec![plane(0.3)]);
        let b = jobs.request_partition(vec![plane(0.3), plane(0.6)]);
        let sa = wait_done(&jobs, a);
        let sb = wait_done(&jobs, b);
        assert_eq!(jobs.pending(), 0);
        assert_eq!(sa.partition.ops.len(), 1);
        assert_eq!(sb.partition.ops.len(), 2);
        // Same as a direct partition.
        let mut direct = base.clone();
        direct.apply(&plane(0.3)).unwrap();
        direct.apply(&plane(0.6)).unwrap();
        assert_eq!(sb.partition.codes, direct.codes);
        assert_eq!(sb.partition.mesh.tets, direct.mesh.tets);
        // Undo: the one-op prefix comes back from the cache (the same Arc).
        let c = jobs.request_partition(vec![plane(0.3)]);
        let sc = wait_done(&jobs, c);
        assert!(Arc::ptr_eq(&sc.partition, &sa.partition));
        // Inside volume of the box below z = 0.6 is 0.6.
        let inside: f64 = sb
            .regions
            .iter()
            .filter(|r| r.code & 0b10 != 0)
            .map(|r| r.volume)
            .sum();
        assert!((inside - 0.6).abs() < 1e-12, "{inside}");
    }

    #[test]
    fn a_failing_operation_returns_the_prefix_and_an_error() {
        let mesh = box_mesh([2, 2, 2], [0.0; 3], [1.0; 3]);
        let base = Partition::new(mesh, Tolerances::default()).unwrap();
        let options = JobOptions {
            threads: Some(1),
            ..JobOptions::default()
        };
        let (mut jobs, _) = Jobs::start(base, options);
        let bad = Tool::Sphere {
            center: [0.5; 3],
            radius: -1.0,
        };
        let id = jobs.request_partition(vec![plane(0.5), bad.clone()]);
        loop {
            match jobs.wait(Duration::from_secs(60)).unwrap() {
                Reply::Failed {
                    request,
                    op,
                    tool,
                    error,
                    snapshot,
                } => {
                    assert_eq!((request, op, tool), (id, 1, bad.clone()));
                    assert!(error.contains("radius"), "{error}");
                    assert_eq!(snapshot.partition.ops.len(), 1);
                    break;
                }
                Reply::Done { .. } => panic!("must fail"),
                _ => {}
            }
        }
    }

    #[test]
    fn a_failure_replies_with_the_completed_prefix_that_is_cached() {
        let mesh = box_mesh([3, 3, 3], [0.0; 3], [1.0; 3]);
        let base = Partition::new(mesh, Tolerances::default()).unwrap();
        let options = JobOptions {
            threads: Some(1),
            fault: Some(Arc::new(|k, _| {
                (k == 2).then(|| Fault::Refuse("injected".to_string()))
            })),
        };
        let (mut jobs, _) = Jobs::start(base, options);
        let id = jobs.request_partition(vec![plane(0.3), plane(0.6), plane(0.9)]);
        let failed = loop {
            match jobs.wait(Duration::from_secs(60)).unwrap() {
                Reply::Failed {
                    request,
                    op,
                    snapshot,
                    ..
                } => {
                    assert_eq!((request, op), (id, 2));
                    break snapshot;
                }
                Reply::Done { .. } => panic!("must fail"),
                _ => {}
            }
        };
        assert_eq!(failed.tools(), vec![plane(0.3), plane(0.6)]);
        // The same two operations again come from the cache: the very snapshot.
        let again = jobs.request_partition(vec![plane(0.3), plane(0.6)]);
        let done = wait_done(&jobs, again);
        assert!(Arc::ptr_eq(&done, &failed));
    }

    /// A fault in the middle of an operation (after each step in turn, the
    /// sphere's refinement included) fails the request with the completed
    /// prefix, bit-identical to the same prefix computed directly, and the next
    /// operation from that cached prefix is right too.
    #[test]
    fn a_fault_inside_an_operation_leaves_the_prefix_as_computed() {
        use crate::partition::Step;
        let mesh = box_mesh([4, 4, 4], [0.0; 3], [1.0; 3]);
        let base = Partition::new(mesh, Tolerances::default()).unwrap();
        let sphere = Tool::Sphere {
            center: [0.52, 0.47, 0.5],
            radius: 0.2,
        };
        let mut direct = base.clone();
        direct.apply(&plane(0.3)).unwrap();
        let prefix = direct.state_hash();
        direct.apply(&plane(0.6)).unwrap();
        let both = direct.state_hash();
        for step in Step::ALL {
            let options = JobOptions {
                threads: Some(1),
                fault: Some(Arc::new(move |k, t| {
                    (k == 1 && matches!(t, Tool::Sphere { .. })).then_some(Fault::After(step))
                })),
            };
            let (mut jobs, _) = Jobs::start(base.clone(), options);
            let id = jobs.request_partition(vec![plane(0.3), sphere.clone()]);
            let failed = loop {
                match jobs.wait(Duration::from_secs(60)).unwrap() {
                    Reply::Failed {
                        request,
                        op,
                        error,
                        snapshot,
                        ..
                    } => {
                        assert_eq!((request, op), (id, 1), "{step:?}");
                        assert!(error.contains("injected"), "{step:?}: {error}");
                        break snapshot;
                    }
                    Reply::Done { .. } => panic!("{step:?}: must fail"),
                    _ => {}
                }
            };
            assert_eq!(failed.partition.state_hash(), prefix, "{step:?}");
            let next = jobs.request_partition(vec![plane(0.3), plane(0.6)]);
            let done = wait_done(&jobs, next);
            assert_eq!(done.partition.state_hash(), both, "{step:?}");
        }
    }

    #[test]
    fn preview_estimates_the_cut_volume() {
        let mesh = box_mesh([10, 10, 10], [0.0; 3], [1.0; 3]);
        let base = Partition::new(mesh, Tolerances::default()).unwrap();
        let (mut jobs, snap) = Jobs::start(base, JobOptions::default());
        jobs.request_preview(plane(0.5), snap.clone());
        let p = loop {
            if let Reply::Preview(p) = jobs.wait(Duration::from_secs(60)).unwrap() {
                break p;
            }
        };
        // Vertices on z = 0.5 are not inside, so the layer of tets below it counts
        // about half: 0.4 + 0.05.
        assert!((p.inside_volume - 0.45).abs() < 0.03, "{}", p.inside_volume);
        assert_eq!(p.inside_tumour, 0.0);
    }

    /// The preview of a bent grid (its inside by the winding number at the
    /// vertices) is close to what the grid cuts, and sees the bump.
    #[test]
    fn preview_of_a_bent_grid_follows_its_cut() {
        use crate::partition::region::region_stats;
        use crate::partition::tool::GridTool;
        let mesh = box_mesh([10, 10, 10], [0.0; 3], [1.0; 3]);
        let base = Partition::new(mesh, Tolerances::default()).unwrap();
        // Rim outside the unit box; inside is x below the sheet.
        let flat = GridTool::flat([0.55, 0.5, 0.5], [1.0, 0.0, 0.0], 1.6, 1.6, 17);
        let k = flat.nearest_point([0.55, 0.5, 0.5]).0;
        let bent = Tool::Grid(flat.dragged(k, [0.3, 0.0, 0.0], 0.6));
        let volumes: Vec<f64> = (0..base.mesh.tets.len())
            .map(|t| base.mesh.tet_volume(t))
            .collect();
        let (preview, _) = preview_volume(&base, &bent, &volumes);
        let mut cut = base.clone();
        cut.apply(&bent).unwrap();
        let inside: f64 = region_stats(&cut)
            .iter()
            .filter(|r| r.code & 1 == 1)
            .map(|r| r.volume)
            .sum();
        assert!(
            inside > 0.6,
            "the bump adds to the flat grid's 0.55: {inside}"
        );
        assert!(
            (preview - inside).abs() < 0.03,
            "preview {preview}, cut {inside}"
        );
    }
}
