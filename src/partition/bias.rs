//! The volume bias of a shape's cut, and the offset that cancels it.
//!
//! Every crossing lies exactly on the shape, so the cut's facets are chords of a
//! convex surface: inscribed, they leave out a thin shell between facet and
//! shape, of about area × mean sagitta — (a² + b² + c²) / (24 R) for a facet
//! with edges a, b, c on a sphere of radius R. Relative to the shape's volume
//! that grows as (edge / R)², so the smaller the tumour the more it came out too
//! small (−7.9 % for r = 5 mm on the 280k liver). Refining until the shell is
//! negligible would cost hundreds of thousands of tets for small shapes; instead
//! the cut is planned twice. The first plan, on the shape and without node
//! snapping (which moves a few vertices by less than the deviation, either way),
//! measures the shell:
//! the shape's signed distance integrated over each facet (by the edge-midpoint
//! rule, exact for the quadratic gap between a chord and a curved surface). The
//! second plan, the one committed, cuts the shape grown by the single offset δ
//! that closes the total shell: vertices land δ outside the shape, facet middles
//! about as far inside, and the inside volume comes out unbiased. δ is of the
//! order of the mean sagitta, within the deviation tolerance, which the second
//! plan's snapping keeps to (it allows what δ has not used) — and is reported
//! ([`BiasCorrection`]). Sums run over parents in order: the same δ on any
//! number of threads.

use super::steps::{Children, Cut};
use super::TetMesh;
use crate::geom::{add, cross, norm, scale, sub, KahanSum, P3};
use crate::mesh::TET_FACES;
use rayon::prelude::*;
use serde::Serialize;

/// The bias correction of one shape cut.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct BiasCorrection {
    /// How far the shape was grown along its normals for the committed cut
    /// (mesh units; negative: shrunk).
    pub offset: f64,
    /// The volume between the shape and the facets of the cut planned on the
    /// shape itself (positive: the facets lie inside, the cut was too small).
    pub gap_volume: f64,
    /// Area of those facets.
    pub facet_area: f64,
    /// Facets measured.
    pub facets: usize,
}

/// The shell between a planned cut's facets and `shape`, and its derivative.
#[derive(Clone, Copy, Debug, Default)]
struct Gap {
    /// Σ area × mean signed value of `shape` over the facet (negative inside).
    signed: f64,
    /// Σ area × the facet's normal displacement per unit offset of the shape.
    moved: f64,
    area: f64,
    facets: usize,
}

/// A tool's signed value (inside < 0; the signed distance near the boundary).
pub(super) type Field<'a> = &'a (dyn Fn(P3) -> f64 + Sync);

impl Gap {
    fn add(&mut self, pts: [P3; 3], value: Field, probe: (Field, f64)) {
        let [a, b, c] = pts;
        let area = 0.5 * norm(cross(sub(b, a), sub(c, a)));
        let mid = |p: P3, q: P3| scale(add(p, q), 0.5);
        let mean = (value(mid(a, b)) + value(mid(b, c)) + value(mid(c, a))) / 3.0;
        let centre = scale(add(add(a, b), c), 1.0 / 3.0);
        let (grown, d) = probe;
        let moved = (value(centre) - grown(centre)) / d;
        self.signed += area * mean;
        self.moved += area * moved;
        self.area += area;
        self.facets += 1;
    }
}

/// The shell of the planned cut: the faces of inside children, and of untouched
/// inside tets, whose three vertices all lie on the tool.
fn gap(mesh: &TetMesh, cut: &Cut, kids: &Children, value: Field, probe: (Field, f64)) -> Gap {
    let base_v = mesh.positions.len() as u32;
    let on = |v: u32| v >= base_v || cut.signs[v as usize] == 0;
    let point = |v: u32| {
        if v < base_v {
            mesh.positions[v as usize]
        } else {
            kids.new_points[(v - base_v) as usize]
        }
    };
    let face_gap = |tet: [u32; 4]| {
        let mut g = Gap::default();
        for l in TET_FACES {
            let f = l.map(|i| tet[i]);
            if f.iter().all(|&v| on(v)) {
                g.add(f.map(point), value, probe);
            }
        }
        g
    };
    let straddling = &cut.sides.straddling;
    let parts: Vec<Gap> = (0..straddling.len())
        .into_par_iter()
        .map(|i| {
            let mine = &kids.tets[kids.offsets[i] as usize..kids.offsets[i + 1] as usize];
            let mut g = Gap::default();
            for &(tet, side) in mine {
                if side < 0 {
                    g = merge(g, face_gap(tet));
                }
            }
            g
        })
        .collect();
    let flat: Vec<Gap> = cut
        .sides
        .on_tool
        .par_iter()
        .filter(|&&t| cut.sides.inside.get(t as usize))
        .map(|&t| face_gap(mesh.tets[t as usize]))
        .collect();
    // In order, compensated: the same sums on any number of threads.
    let (mut s, mut m, mut a, mut n) = (
        KahanSum::default(),
        KahanSum::default(),
        KahanSum::default(),
        0,
    );
    for g in parts.iter().chain(&flat) {
        s.add(g.signed);
        m.add(g.moved);
        a.add(g.area);
        n += g.facets;
    }
    Gap {
        signed: s.value(),
        moved: m.value(),
        area: a.value(),
        facets: n,
    }
}

fn merge(a: Gap, b: Gap) -> Gap {
    Gap {
        signed: a.signed + b.signed,
        moved: a.moved + b.moved,
        area: a.area + b.area,
        facets: a.facets + b.facets,
    }
}

/// The offset that closes the shell of a planned cut, for a tool with signed
/// value `value` and the value `probe.0` of the tool grown by `probe.1`, or
/// `None` when there is nothing to correct (no facet, or no facet that an
/// offset moves).
pub(super) fn correction(
    mesh: &TetMesh,
    cut: &Cut,
    kids: &Children,
    value: Field,
    probe: (Field, f64),
) -> Option<BiasCorrection> {
    let g = gap(mesh, cut, kids, value, probe);
    // (`moved` is NaN-safe here: a NaN fails the comparison and is refused.)
    let movable = g.moved.abs() > 1e-9 * g.area;
    if g.facets == 0 || !movable {
        return None;
    }
    let offset = -g.signed / g.moved;
    offset.is_finite().then_some(BiasCorrection {
        offset,
        gap_volume: -g.signed,
        facet_area: g.area,
        facets: g.facets,
    })
}
