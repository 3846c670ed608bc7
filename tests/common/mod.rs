//! Shared checks for partition tests: every invariant of DESIGN.md after an op.
#![allow(dead_code)]

use resect::geom::KahanSum;
use resect::mesh::{validate, TetMesh};
use resect::partition::interface::{extract_set, is_closed};
use resect::partition::region::{region_stats, RegionSet};
use resect::partition::Partition;

/// The repository's real liver sample (`assets/liver-spl`, see its README).
pub fn sample_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/liver-spl")
}

/// The sample's 50k-tet liver mesh.
pub fn sample_liver() -> TetMesh {
    let p = sample_dir().join("liver_50k.msh");
    resect::mesh::io::read_tet_mesh(&p)
        .unwrap_or_else(|e| panic!("the liver sample loads: {e}"))
        .0
}

/// Checks invariants 1–3 and the partition's bookkeeping; `input` is the mesh
/// before any operation.
pub fn check_invariants(p: &Partition, input: &TetMesh) {
    let rep = validate::validate(&p.mesh);
    assert!(
        rep.is_valid(),
        "mesh invalid after {} ops: {:?}",
        p.ops.len(),
        rep.problems
    );
    p.sanity_check().expect("partition bookkeeping");
    // The newest operation's inside volume (from cached chunk sums) is a fresh sum.
    if let Some(last) = p.ops.last() {
        let bit = 1u64 << (p.ops.len() - 1);
        let fresh = resect::partition::region::volume_where(p, |c| c & bit != 0);
        assert!(
            (last.stats.inside_volume - fresh).abs() <= 1e-13 * p.original_volume,
            "inside volume of op {}: {} vs a fresh sum {fresh}",
            p.ops.len() - 1,
            last.stats.inside_volume
        );
    }
    // Conserved.
    let total: f64 = region_stats(p).iter().map(|r| r.volume).sum();
    let rel = (total - p.original_volume).abs() / p.original_volume;
    assert!(
        rel <= 1e-12,
        "volume not conserved: {total} vs {} (rel {rel:e})",
        p.original_volume
    );
    // Children tile their parent.
    let mut per = vec![KahanSum::default(); input.tets.len()];
    for t in 0..p.mesh.tets.len() {
        per[p.origin[t] as usize].add(p.mesh.tet_volume(t));
    }
    for (o, s) in per.iter().enumerate() {
        let v = input.tet_volume(o);
        let pts = input.tet_points(o);
        let l = (0..4)
            .flat_map(|a| (0..4).map(move |b| (a, b)))
            .map(|(a, b)| resect::geom::dist(pts[a], pts[b]))
            .fold(0.0, f64::max);
        assert!(
            (s.value() - v).abs() <= 1e-12 * l * l * l,
            "tet {o}: children volume {} vs parent {v}",
            s.value()
        );
    }
    // Interfaces closed for several region sets.
    let mut sets = vec![RegionSet::all()];
    for k in 0..p.ops.len() {
        sets.push(RegionSet::side(k, true));
        sets.push(RegionSet::side(k, false));
    }
    for r in region_stats(p).iter().take(6) {
        sets.push(RegionSet::leaf(r.code, p.ops.len()));
    }
    for s in &sets {
        let i = extract_set(p, s);
        assert!(is_closed(&i.triangles), "interface of {s:?} is not closed");
    }
}

/// Bitwise comparison of two partitions.
pub fn same_partition(a: &Partition, b: &Partition) -> bool {
    a.mesh.tets == b.mesh.tets
        && a.codes == b.codes
        && a.mesh.materials == b.mesh.materials
        && a.mesh.positions.len() == b.mesh.positions.len()
        && a.mesh
            .positions
            .iter()
            .zip(&b.mesh.positions)
            .all(|(p, q)| p.map(f64::to_bits) == q.map(f64::to_bits))
        && a.candidates == b.candidates
        && a.adjacency == b.adjacency
}

/// Runs `f` in a rayon pool of `threads` threads (for determinism tests).
pub fn run_in_pool(threads: usize, f: impl FnOnce() -> Partition + Send) -> Partition {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// Adds `t` as the next operation of the plan's active strategy, as one undo step.
pub fn add_operation(h: &mut resect::plan::History, t: resect::partition::Tool) {
    h.edit(|p| {
        p.pending = Some(t);
        p.commit_pending()
    })
    .unwrap();
}
