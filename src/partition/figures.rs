//! The figures of one committed cut: quality of the created tets, the inside
//! volume and the cut area. Not part of the partition proper (timed apart);
//! they read the partition and fill only its volume cache.

use super::commit::Committed;
use super::steps::Cut;
use super::{interface, OpStats, Partition, RefineStats};
use crate::mesh::quality;
use rayon::prelude::*;

/// Quality figures of the children of split tets, merged over parents (minima
/// and counts: the same for any split of the work).
#[derive(Clone, Copy)]
struct ChildQuality {
    min_q: f64,
    /// Smallest normal cosine (the smallest dihedral angle is taken of it).
    min_c: f64,
    /// Degenerate children, and those of them whose parent was not degenerate.
    degenerate: usize,
    degenerate_from_good: usize,
    /// Degenerate parents, and the children of the other parents.
    bad_parents: usize,
    from_good: usize,
}

impl ChildQuality {
    const NONE: ChildQuality = ChildQuality {
        min_q: f64::INFINITY,
        min_c: f64::INFINITY,
        degenerate: 0,
        degenerate_from_good: 0,
        bad_parents: 0,
        from_good: 0,
    };

    fn merge(self, o: ChildQuality) -> ChildQuality {
        ChildQuality {
            min_q: self.min_q.min(o.min_q),
            min_c: self.min_c.min(o.min_c),
            degenerate: self.degenerate + o.degenerate,
            degenerate_from_good: self.degenerate_from_good + o.degenerate_from_good,
            bad_parents: self.bad_parents + o.bad_parents,
            from_good: self.from_good + o.from_good,
        }
    }

    /// Parent `i`'s own quality, then its children's. Parents that were already
    /// degenerate (real meshes carry slivers) have their children counted apart,
    /// so the figure measures what cutting created.
    fn of_parent(p: &Partition, c: &Committed, i: usize) -> ChildQuality {
        let dq = p.tolerances.degenerate_quality;
        let pq = quality::tet_quality(c.old_tets[i].map(|v| p.mesh.positions[v as usize]));
        let bad = pq < dq;
        let kids = &c.created[c.offsets[i] as usize..c.offsets[i + 1] as usize];
        let mut acc = ChildQuality {
            bad_parents: bad as usize,
            from_good: if bad { 0 } else { kids.len() },
            ..ChildQuality::NONE
        };
        for &t in kids {
            let pts = p.mesh.tet_points(t as usize);
            let q = quality::tet_quality(pts);
            acc.min_q = acc.min_q.min(q);
            acc.min_c = acc.min_c.min(quality::min_normal_cosine(pts));
            if q < dq {
                acc.degenerate += 1;
                acc.degenerate_from_good += !bad as usize;
            }
        }
        acc
    }
}

/// `a / b`, 0 when `b` is 0.
fn share(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// The operation's figures after `commit`.
pub(super) fn figures(p: &mut Partition, cut: &Cut, c: &Committed) -> OpStats {
    let cq = (0..cut.sides.straddling.len())
        .into_par_iter()
        .map(|i| ChildQuality::of_parent(p, c, i))
        .reduce(|| ChildQuality::NONE, ChildQuality::merge);
    let none = c.created.is_empty();
    let (inside_volume, inside_tets) =
        p.volumes
            .inside((&p.mesh, &p.codes), cut.bit, &cut.sides.chunk_sides);
    let cut_area = interface::cut_area_among(p, cut.bit, &c.changed);
    let n = p.mesh.tets.len();
    OpStats {
        tets_split: cut.sides.straddling.len(),
        tets_created: c.created.len(),
        vertices_created: c.vertices_created,
        vertices_snapped: cut.snapped,
        snaps_declined: cut.snaps_declined,
        repair_rounds: cut.repair_rounds,
        degenerate_created: cq.degenerate,
        degenerate_parents: cq.bad_parents,
        degenerate_share_new: share(cq.degenerate_from_good, cq.from_good),
        degenerate_share: share(cq.degenerate, c.created.len()),
        min_dihedral_created_deg: if none {
            0.0
        } else {
            quality::dihedral_of_cosine(cq.min_c)
        },
        min_quality_created: if none { 0.0 } else { cq.min_q },
        inside_volume,
        cut_area,
        misses_mesh: inside_tets == 0 || inside_tets == n,
        note: if inside_tets == 0 {
            "tool misses the mesh: no tet is inside it, the inside region is empty".into()
        } else if inside_tets == n {
            "the mesh lies wholly inside the tool: the outside region is empty".into()
        } else {
            String::new()
        },
        refine: RefineStats::default(),
        bias: None,
        surface: None,
        timings_ms: Vec::new(),
    }
}
