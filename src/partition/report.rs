//! The partition report (`report.json`), schema documented in the README.

use super::region::{code_string, region_stats};
use super::Partition;
use serde_json::{json, Map, Value};

/// Builds the report. `input` is (vertices, tets, volume) of the mesh as loaded;
/// `timings` are extra top-level timings (load, write, …) in milliseconds.
pub fn build(p: &Partition, input: (usize, usize, f64), timings: &[(String, f64)]) -> Value {
    let ops = p.ops.len();
    let regions: Vec<Value> = region_stats(p)
        .into_iter()
        .map(|r| {
            let mats: Map<String, Value> = r
                .materials
                .iter()
                .map(|(m, (n, v))| (m.to_string(), json!({"tets": n, "volume": v})))
                .collect();
            json!({
                "code": code_string(r.code, ops),
                "tets": r.tets,
                "volume": r.volume,
                "volume_ml": r.volume / 1000.0,
                "materials": mats,
            })
        })
        .collect();
    let operations: Vec<Value> = p
        .ops
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let t: Map<String, Value> = o
                .stats
                .timings_ms
                .iter()
                .map(|(n, v)| (n.clone(), json!(v)))
                .collect();
            json!({
                "index": k,
                "tool": o.tool,
                "op": o.label,
                "tets_split": o.stats.tets_split,
                "tets_created": o.stats.tets_created,
                "vertices_created": o.stats.vertices_created,
                "vertices_snapped": o.stats.vertices_snapped,
                "snaps_declined": o.stats.snaps_declined,
                "repair_rounds": o.stats.repair_rounds,
                "degenerate_created": o.stats.degenerate_created,
                "degenerate_share": o.stats.degenerate_share,
                "degenerate_parents": o.stats.degenerate_parents,
                "degenerate_share_new": o.stats.degenerate_share_new,
                "min_dihedral_created_deg": o.stats.min_dihedral_created_deg,
                "min_quality_created": o.stats.min_quality_created,
                "inside_volume": o.stats.inside_volume,
                "cut_area": o.stats.cut_area,
                "misses_mesh": o.stats.misses_mesh,
                "note": o.stats.note,
                "refine": o.stats.refine,
                "bias": o.stats.bias,
                "timings_ms": t,
            })
        })
        .collect();
    let q = crate::mesh::quality::summarize(&p.mesh, None);
    let total: f64 = p.mesh.volume();
    let mut timings_ms: Map<String, Value> =
        timings.iter().map(|(n, v)| (n.clone(), json!(v))).collect();
    timings_ms.insert(
        "operations".into(),
        json!(p
            .ops
            .iter()
            .map(|o| o
                .stats
                .timings_ms
                .iter()
                .find(|(n, _)| n == "total")
                .map_or(0.0, |x| x.1))
            .collect::<Vec<_>>()),
    );
    json!({
        "mesh": {"vertices": input.0, "tets": input.1, "volume": input.2, "volume_ml": input.2 / 1000.0},
        "result": {"vertices": p.mesh.positions.len(), "tets": p.mesh.tets.len(), "volume": total,
                   "volume_relative_error": (total - p.original_volume).abs() / p.original_volume.abs()},
        "operations": operations,
        "regions": regions,
        "quality": q,
        "tolerances": p.tolerances,
        "timings_ms": timings_ms,
    })
}
