//! Partitions whose regions come from a mesh file's region codes (the `code` cell
//! array of `.vtu`/`.vtk`, the physical groups, Medit references and TetGen
//! attributes resect writes) rather than from applying tools here.
//!
//! A stored operation has a bit and, when the file says, a label (its `--op` form),
//! but no tool: nothing is cut again. Everything else is what an applied operation
//! leaves: one code per tet with no bit beyond the operations, the candidate list of
//! faces between different codes, and figures (inside volume, cut area) from the
//! tets themselves. Further tools can be applied on top; their bits follow.

use super::interface::{all_candidates, cut_area};
use super::region::{low_mask, volume_where};
use super::{OpRecord, OpStats, Partition, PartitionError, MAX_OPS};
use crate::geom::{Aabb, Tolerances, P3};
use crate::mesh::TetMesh;
use rayon::prelude::*;

impl Partition {
    /// A partition of `mesh` whose tet `t` lies in region `codes[t]`, with one
    /// stored operation per label (bit k = operation k; a label is the operation's
    /// `--op` form when the file keeps it, else empty). Refuses codes of the wrong
    /// count, more than [`MAX_OPS`] operations, and a code with a bit past the
    /// operations, naming the first tet that has one.
    pub fn from_stored_codes(
        mesh: TetMesh,
        codes: Vec<u64>,
        labels: Vec<String>,
        tolerances: Tolerances,
    ) -> Result<Partition, PartitionError> {
        let ops = labels.len();
        let bad = |msg: String| Err(PartitionError::BadCodes(msg));
        if ops > MAX_OPS {
            return bad(format!(
                "{ops} operations, but a partition holds at most {MAX_OPS}"
            ));
        }
        if codes.len() != mesh.tets.len() {
            return bad(format!(
                "{} codes for {} tets; expected one code per tet",
                codes.len(),
                mesh.tets.len()
            ));
        }
        let mask = low_mask(ops);
        if let Some((t, &c)) = codes.iter().enumerate().find(|(_, &c)| c & !mask != 0) {
            return bad(format!(
                "tet {t} has code {c}, which sets bit {} (operation {}), but there are only {ops} operation(s); \
                 expected codes below {}",
                63 - (c & !mask).leading_zeros(),
                63 - (c & !mask).leading_zeros(),
                mask as u128 + 1
            ));
        }
        let mut p = Partition::new(mesh, tolerances)?;
        p.codes.copy_from_slice(&codes);
        p.candidates = all_candidates(&p);
        p.ops = labels
            .into_iter()
            .enumerate()
            .map(|(k, label)| OpRecord {
                tool: None,
                label,
                stats: stored_stats(&p, k),
            })
            .collect();
        Ok(p)
    }
}

/// The figures a stored operation has: its inside volume and cut area, from the tets.
fn stored_stats(p: &Partition, k: usize) -> OpStats {
    let bit = 1u64 << k;
    let inside_volume = volume_where(p, |c| c & bit != 0);
    let misses_mesh = inside_volume == 0.0 || inside_volume == p.original_volume;
    OpStats {
        inside_volume,
        cut_area: cut_area(p, bit),
        misses_mesh,
        note: if misses_mesh {
            "stored codes: every tet is on one side of this operation".into()
        } else {
            String::new()
        },
        ..OpStats::default()
    }
}

/// Cells per axis of a [`TetGrid`] at most.
const GRID_MAX: usize = 128;

/// A uniform grid over a mesh's box: each cell lists the tets whose boxes overlap it.
struct TetGrid {
    bounds: Aabb,
    dims: [usize; 3],
    cells: Vec<Vec<u32>>,
}

impl TetGrid {
    /// About two tets per cell, at most [`GRID_MAX`] cells per axis.
    fn new(mesh: &TetMesh) -> TetGrid {
        let bounds = mesh.bounds();
        let e = bounds.extent().map(|x| x.max(f64::MIN_POSITIVE));
        let side = (e[0] * e[1] * e[2] / (mesh.tets.len().max(1) as f64 / 2.0)).cbrt();
        let dims = e.map(|x| ((x / side).ceil() as usize).clamp(1, GRID_MAX));
        let mut cells = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        let mut g = TetGrid {
            bounds,
            dims,
            cells: Vec::new(),
        };
        for t in 0..mesh.tets.len() {
            let b = Aabb::from_points(&mesh.tet_points(t));
            let (lo, hi) = (g.cell_of(b.min), g.cell_of(b.max));
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        cells[g.index([x, y, z])].push(t as u32);
                    }
                }
            }
        }
        g.cells = cells;
        g
    }

    /// The cell holding `p` (clamped into the grid).
    fn cell_of(&self, p: P3) -> [usize; 3] {
        let e = self.bounds.extent();
        std::array::from_fn(|k| {
            let f = if e[k] > 0.0 {
                (p[k] - self.bounds.min[k]) / e[k]
            } else {
                0.0
            };
            ((f * self.dims[k] as f64).floor().max(0.0) as usize).min(self.dims[k] - 1)
        })
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// The tets of the cells at Chebyshev distance `ring` from `c`.
    fn ring(&self, c: [usize; 3], ring: usize) -> impl Iterator<Item = u32> + '_ {
        let r = ring as isize;
        let range = move |k: usize| {
            let lo = (c[k] as isize - r).max(0) as usize;
            let hi = ((c[k] as isize + r) as usize).min(self.dims[k] - 1);
            lo..=hi
        };
        range(2)
            .flat_map(move |z| {
                range(1).flat_map(move |y| {
                    range(0).filter_map(move |x| {
                        let d = [x, y, z]
                            .iter()
                            .zip(c)
                            .map(|(&a, b)| a.abs_diff(b))
                            .max()
                            .unwrap_or(0);
                        (d == ring).then(|| self.index([x, y, z]))
                    })
                })
            })
            .flat_map(move |i| self.cells[i].iter().copied())
    }
}

/// How far outside a tet (in barycentric terms) a point may lie and still count as in it.
const BARY_SLACK: f64 = 1e-9;

/// Whether `q` lies in the tet `p` (up to [`BARY_SLACK`]).
fn in_tet(p: &[P3; 4], q: P3) -> bool {
    use crate::geom::tet_volume;
    let total = tet_volume(p[0], p[1], p[2], p[3]);
    if total <= 0.0 {
        return false;
    }
    let parts = [
        tet_volume(q, p[1], p[2], p[3]),
        tet_volume(p[0], q, p[2], p[3]),
        tet_volume(p[0], p[1], q, p[3]),
        tet_volume(p[0], p[1], p[2], q),
    ];
    parts.iter().all(|&v| v >= -BARY_SLACK * total)
}

/// Squared distance from `q` to the centroid of tet `p`.
fn centroid_dist2(p: &[P3; 4], q: P3) -> f64 {
    (0..3)
        .map(|k| {
            let c = (p[0][k] + p[1][k] + p[2][k] + p[3][k]) / 4.0;
            (c - q[k]) * (c - q[k])
        })
        .sum()
}

/// Where a point is in the mesh: in a tet, or outside every tet and nearest to one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointTet {
    /// The point lies in this tet (up to a relative 1e-9 of its volume).
    Inside(u32),
    /// The point lies in no tet (outside the organ, or in a crack between tets by
    /// rounding); this tet's centroid is the nearest among the closest grid cells
    /// that hold tets.
    Nearest(u32),
}

impl PointTet {
    /// The tet.
    pub fn tet(self) -> u32 {
        match self {
            PointTet::Inside(t) | PointTet::Nearest(t) => t,
        }
    }
}

/// The tet each point lies in, or the one nearest to it ([`PointTet`]); `None` for
/// every point of a mesh without tets. Deterministic: ties go to the lowest tet id.
pub fn locate_points(p: &Partition, points: &[P3]) -> Vec<Option<PointTet>> {
    if p.mesh.tets.is_empty() {
        return vec![None; points.len()];
    }
    let grid = TetGrid::new(&p.mesh);
    let reach = grid.dims.iter().copied().max().unwrap_or(1);
    points
        .par_iter()
        .map(|&q| {
            let c = grid.cell_of(q);
            if let Some(t) = grid
                .ring(c, 0)
                .find(|&t| in_tet(&p.mesh.tet_points(t as usize), q))
            {
                return Some(PointTet::Inside(t));
            }
            (0..=reach)
                .map(|r| grid.ring(c, r).collect::<Vec<u32>>())
                .find(|ts| !ts.is_empty())
                .unwrap_or_default()
                .into_iter()
                .map(|t| (centroid_dist2(&p.mesh.tet_points(t as usize), q), t))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .map(|(_, t)| PointTet::Nearest(t))
        })
        .collect()
}

/// The code of the tet each point lies in, or of the nearest one
/// ([`locate_points`]); 0 in a mesh without tets.
pub(crate) fn located_codes(p: &Partition, points: &[P3]) -> Vec<u64> {
    locate_points(p, points)
        .into_iter()
        .map(|l| l.map_or(0, |l| p.codes[l.tet() as usize]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::partition::region::{point_codes, region_stats};
    use crate::partition::Tool;

    fn cut_box() -> Partition {
        let m = crate::mesh::grid::box_mesh([8, 8, 8], [0.0; 3], [8.0; 3]);
        let mut p = Partition::new(m, Tolerances::default()).unwrap();
        for t in [
            Tool::Plane {
                point: [3.3, 0.0, 0.0],
                normal: [1.0, 0.0, 0.0],
            },
            Tool::Plane {
                point: [0.0, 5.1, 0.0],
                normal: [0.2, 1.0, 0.0],
            },
        ] {
            p.apply(&t).unwrap();
        }
        p
    }

    /// The stored partition of an applied one has the same regions, volumes,
    /// candidates and operation figures.
    #[test]
    fn stored_codes_give_the_applied_partition_back() {
        let p = cut_box();
        let labels = p.ops.iter().map(|o| o.label.clone()).collect();
        let s = Partition::from_stored_codes(p.mesh.clone(), p.codes.clone(), labels, p.tolerances)
            .unwrap();
        s.sanity_check().unwrap();
        assert_eq!(s.candidates, p.candidates);
        assert_eq!(
            format!("{:?}", region_stats(&s)),
            format!("{:?}", region_stats(&p))
        );
        for (a, b) in s.ops.iter().zip(&p.ops) {
            assert!(a.tool.is_none());
            assert_eq!(a.label, b.label);
            assert_eq!(a.stats.cut_area.to_bits(), b.stats.cut_area.to_bits());
            let rel = (a.stats.inside_volume - b.stats.inside_volume).abs() / b.stats.inside_volume;
            assert!(
                rel < 1e-12,
                "{} vs {}",
                a.stats.inside_volume,
                b.stats.inside_volume
            );
        }
    }

    /// Wrong counts and a bit past the operations are refused, naming the tet.
    #[test]
    fn inconsistent_codes_are_refused_naming_the_tet() {
        let p = cut_box();
        let mut codes = p.codes.clone();
        codes[17] = 0b100;
        let e = Partition::from_stored_codes(
            p.mesh.clone(),
            codes,
            vec![String::new(); 2],
            p.tolerances,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("tet 17 has code 4") && e.contains("operation 2"),
            "{e}"
        );
        let e = Partition::from_stored_codes(
            p.mesh.clone(),
            p.codes[1..].to_vec(),
            vec![String::new(); 2],
            p.tolerances,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("codes for") && e.contains("one code per tet"),
            "{e}"
        );
        let e = Partition::from_stored_codes(
            p.mesh.clone(),
            p.codes.clone(),
            vec![String::new(); MAX_OPS + 1],
            p.tolerances,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("at most 64"), "{e}");
    }

    /// Points inside and outside the organ, away from the cuts, get the codes the
    /// tools give them.
    #[test]
    fn located_codes_agree_with_the_tools_away_from_the_cuts() {
        let p = cut_box();
        let labels = vec![String::new(); 2];
        let s = Partition::from_stored_codes(p.mesh.clone(), p.codes.clone(), labels, p.tolerances)
            .unwrap();
        let mut points = Vec::new();
        for i in 0..12 {
            for j in 0..12 {
                let q = [
                    -1.7 + i as f64 * 0.97,
                    -1.3 + j as f64 * 0.93,
                    2.0 + 0.4 * j as f64,
                ];
                let away = (q[0] - 3.3).abs() > 0.3 && (0.2 * q[0] + q[1] - 5.1).abs() > 0.4;
                if away {
                    points.push(q);
                }
            }
        }
        assert!(points.len() > 80);
        assert_eq!(located_codes(&s, &points), point_codes(&p, &points));
        assert_eq!(point_codes(&s, &points), point_codes(&p, &points));
    }
}
