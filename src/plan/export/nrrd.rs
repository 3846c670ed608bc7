//! A view's regions as a labelmap in a 3D Slicer segmentation file (`.seg.nrrd`):
//! one label per region (its index in the view plus one; 0 is outside the organ) on
//! a regular grid in the mesh's RAS millimetres, with the `Segment{N}_*` keys Slicer
//! reads (name, colour, label value, extent) so the file opens as a segmentation
//! beside the patient's CT.
//!
//! Voxelisation: a voxel takes the label of the tet its centre lies in. Each tet
//! visits only the voxel centres inside its bounding box (the grid is its own spatial
//! index) and tests them by barycentric coordinates; a centre on a face shared by two
//! tets goes to the first in mesh order, so the result is deterministic. The labelled
//! volume of a region converges to its volume as the spacing shrinks; the error is a
//! boundary layer (see the tests for the figures at stated spacings).

use super::ExportView;
use crate::geom::{cross, dot, sub, P3};
use crate::partition::Partition;
use std::fmt::Write as _;
use std::io::Write as _;

/// Voxels a labelmap may have (a larger grid is refused, naming the spacing).
pub const MAX_VOXELS: usize = 1 << 30;

/// A labelmap: labels in x-fastest order on a grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Labelmap {
    /// Voxels along x, y, z.
    pub sizes: [usize; 3],
    /// Centre of voxel (0, 0, 0) (mesh millimetres).
    pub origin: P3,
    /// Edge length of a voxel (mm).
    pub spacing: f64,
    /// Label per voxel: region index + 1, 0 outside.
    pub labels: Vec<u16>,
}

/// Why a labelmap cannot be made.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum LabelmapError {
    /// The spacing is not a positive finite number.
    #[error("--spacing {0}: expected a positive number of millimetres")]
    BadSpacing(f64),
    /// The grid would be too large.
    #[error("--spacing {spacing} mm: the grid would have {voxels} voxels (at most {MAX_VOXELS}); choose a larger spacing")]
    TooManyVoxels {
        /// The spacing asked for.
        spacing: f64,
        /// Voxels it needs.
        voxels: usize,
    },
    /// More regions than labels.
    #[error("{0} regions do not fit 16-bit labels")]
    TooManyRegions(usize),
}

impl Labelmap {
    /// Voxels carrying `label`.
    pub fn count(&self, label: u16) -> usize {
        self.labels.iter().filter(|&&l| l == label).count()
    }

    /// Index range `[lo, hi]` of voxels whose centre may lie in `[a, b]` on axis `k`
    /// (empty when `lo > hi`).
    fn range(&self, k: usize, a: f64, b: f64) -> (usize, usize) {
        let lo = ((a - self.origin[k]) / self.spacing).ceil().max(0.0);
        let hi = ((b - self.origin[k]) / self.spacing).floor();
        let hi = hi.min(self.sizes[k] as f64 - 1.0);
        if hi < lo {
            (1, 0)
        } else {
            (lo as usize, hi as usize)
        }
    }
}

/// The grid over `p`'s bounding box at `spacing`: voxel centres half a spacing in.
fn grid(p: &Partition, spacing: f64) -> Result<Labelmap, LabelmapError> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(LabelmapError::BadSpacing(spacing));
    }
    let bb = p.mesh.bounds();
    let ext = bb.extent();
    let n = |k: usize| ((ext[k] / spacing).ceil() as usize).max(1);
    let sizes = [n(0), n(1), n(2)];
    let voxels = sizes.iter().try_fold(1usize, |a, &b| a.checked_mul(b));
    let voxels = voxels
        .filter(|&v| v <= MAX_VOXELS)
        .ok_or(LabelmapError::TooManyVoxels {
            spacing,
            voxels: voxels.unwrap_or(usize::MAX),
        })?;
    let origin = std::array::from_fn(|k| bb.min[k] + 0.5 * spacing);
    Ok(Labelmap {
        sizes,
        origin,
        spacing,
        labels: vec![0; voxels],
    })
}

/// Whether `x` lies in the tet `t` (closed), by the signs of its barycentric
/// coordinates.
fn in_tet(t: &[P3; 4], x: P3) -> bool {
    let det = |a: P3, b: P3, c: P3, d: P3| dot(sub(b, a), cross(sub(c, a), sub(d, a)));
    let whole = det(t[0], t[1], t[2], t[3]);
    let parts = [
        det(x, t[1], t[2], t[3]),
        det(t[0], x, t[2], t[3]),
        det(t[0], t[1], x, t[3]),
        det(t[0], t[1], t[2], x),
    ];
    parts.iter().all(|&v| v * whole >= 0.0)
}

/// The labelmap of view `v` of `p` at `spacing` mm.
pub fn labelmap(p: &Partition, v: &ExportView, spacing: f64) -> Result<Labelmap, LabelmapError> {
    if v.regions.len() >= u16::MAX as usize {
        return Err(LabelmapError::TooManyRegions(v.regions.len()));
    }
    let mut map = grid(p, spacing)?;
    let keys: Vec<u64> = v.regions.iter().map(|r| r.key).collect();
    let [nx, ny, _] = map.sizes;
    for t in 0..p.mesh.tets.len() {
        let Ok(i) = keys.binary_search(&(p.codes[t] & v.mask)) else {
            continue;
        };
        let label = i as u16 + 1;
        let pts = p.mesh.tet_points(t);
        let r = |k: usize| {
            let (a, b) = pts
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                    (a.min(q[k]), b.max(q[k]))
                });
            map.range(k, a, b)
        };
        let (rx, ry, rz) = (r(0), r(1), r(2));
        for z in rz.0..=rz.1 {
            for y in ry.0..=ry.1 {
                for x in rx.0..=rx.1 {
                    let slot = x + nx * (y + ny * z);
                    if map.labels[slot] != 0 {
                        continue;
                    }
                    let c = [x, y, z].map(|i| i as f64);
                    let at = std::array::from_fn(|k| map.origin[k] + c[k] * spacing);
                    if in_tet(&pts, at) {
                        map.labels[slot] = label;
                    }
                }
            }
        }
    }
    Ok(map)
}

/// Index extent `xmin xmax ymin ymax zmin zmax` of the voxels labelled `label`
/// (Slicer's `0 -1 0 -1 0 -1` when there are none).
fn extent(map: &Labelmap, label: u16) -> String {
    let [nx, ny, _] = map.sizes;
    let mut lo = [usize::MAX; 3];
    let mut hi = [0usize; 3];
    for (i, _) in map.labels.iter().enumerate().filter(|(_, &l)| l == label) {
        let c = [i % nx, (i / nx) % ny, i / (nx * ny)];
        for k in 0..3 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    if lo[0] == usize::MAX {
        return "0 -1 0 -1 0 -1".into();
    }
    format!(
        "{} {} {} {} {} {}",
        lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]
    )
}

/// The `.seg.nrrd` file of `map`, the labelmap of view `v`: a text header and the
/// gzip-compressed little-endian labels (`unsigned char` when every label fits).
pub fn seg_nrrd(map: &Labelmap, v: &ExportView) -> Vec<u8> {
    let wide = v.regions.len() > u8::MAX as usize;
    let [nx, ny, nz] = map.sizes;
    let s = map.spacing;
    let o = map.origin;
    let mut h = String::from("NRRD0004\n# resect export: one label per region of the view\n");
    let _ = writeln!(
        h,
        "type: {}",
        if wide {
            "unsigned short"
        } else {
            "unsigned char"
        }
    );
    h.push_str("dimension: 3\nspace: right-anterior-superior\n");
    let _ = writeln!(h, "sizes: {nx} {ny} {nz}");
    let _ = writeln!(h, "space directions: ({s},0,0) (0,{s},0) (0,0,{s})");
    h.push_str("kinds: domain domain domain\n");
    if wide {
        h.push_str("endian: little\n");
    }
    h.push_str("encoding: gzip\n");
    let _ = writeln!(h, "space origin: ({},{},{})", o[0], o[1], o[2]);
    for (i, r) in v.regions.iter().enumerate() {
        let c = r.color;
        let name = format!("{} {}", v.name, r.code).replace(['\n', '|'], " ");
        let _ = writeln!(h, "Segment{i}_Color:={} {} {}", c[0], c[1], c[2]);
        let _ = writeln!(h, "Segment{i}_ColorAutoGenerated:=0");
        let _ = writeln!(h, "Segment{i}_Extent:={}", extent(map, i as u16 + 1));
        let _ = writeln!(h, "Segment{i}_ID:=region_{}", r.id);
        let _ = writeln!(h, "Segment{i}_LabelValue:={}", i + 1);
        let _ = writeln!(h, "Segment{i}_Layer:=0");
        let _ = writeln!(h, "Segment{i}_Name:={name}");
        let _ = writeln!(h, "Segment{i}_NameAutoGenerated:=0");
        let _ = writeln!(h, "Segment{i}_Tags:=resect.volume_ml:{}|", r.volume_ml);
    }
    h.push_str("Segmentation_ContainedRepresentationNames:=Binary labelmap|\n");
    h.push_str("Segmentation_MasterRepresentation:=Binary labelmap\n");
    h.push_str("Segmentation_ReferenceImageExtentOffset:=0 0 0\n\n");
    let raw: Vec<u8> = if wide {
        map.labels.iter().flat_map(|l| l.to_le_bytes()).collect()
    } else {
        map.labels.iter().map(|&l| l as u8).collect()
    };
    let mut gz = flate2::write::GzEncoder::new(h.into_bytes(), flate2::Compression::default());
    gz.write_all(&raw).expect("writing to a Vec cannot fail");
    gz.finish().expect("writing to a Vec cannot fail")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::mesh::grid::box_mesh;
    use crate::partition::Tool;
    use crate::plan::export::ExportModel;
    use crate::plan::Plan;

    fn halves() -> (Partition, ExportModel) {
        let tool = Tool::Plane {
            point: [0.0, 0.0, 3.0],
            normal: [0.0, 0.0, 1.0],
        };
        let mesh = box_mesh([5, 5, 5], [0.0; 3], [10.0; 3]);
        let mut p = Partition::new(mesh, Tolerances::default()).unwrap();
        p.apply(&tool).unwrap();
        let m = ExportModel::build(&p, &Plan::from_tools(vec![tool]).unwrap());
        (p, m)
    }

    #[test]
    fn voxel_volumes_match_the_regions_of_a_cut_box() {
        let (p, m) = halves();
        // 0.5 mm voxels: the box's faces and the cut at z = 3 fall between centres.
        let map = labelmap(&p, &m.views[0], 0.5).unwrap();
        assert_eq!(map.sizes, [20, 20, 20]);
        let v = 0.125e-3; // mL per voxel
        let below = map.count(2) as f64 * v;
        let above = map.count(1) as f64 * v;
        assert_eq!(map.count(0), 0, "every centre lies in a tet");
        assert!((below - 0.3).abs() < 1e-12, "inside (z < 3): {below} mL");
        assert!((above - 0.7).abs() < 1e-12, "outside: {above} mL");
    }

    #[test]
    fn the_header_names_every_segment() {
        let (p, m) = halves();
        let map = labelmap(&p, &m.views[0], 1.0).unwrap();
        let bytes = seg_nrrd(&map, &m.views[0]);
        let text = String::from_utf8_lossy(&bytes[..bytes.len().min(2000)]).to_string();
        let header = &text[..text.find("\n\n").unwrap()];
        assert!(header.contains("space: right-anterior-superior"));
        assert!(header.contains("sizes: 10 10 10"));
        assert!(header.contains("space origin: (0.5,0.5,0.5)"));
        assert!(header.contains("Segment1_LabelValue:=2"));
        assert!(header.contains("Segment1_Extent:=0 9 0 9 0 2"), "{header}");
    }

    #[test]
    fn bad_spacings_are_refused() {
        let (p, m) = halves();
        for s in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                labelmap(&p, &m.views[0], s),
                Err(LabelmapError::BadSpacing(_))
            ));
        }
        let e = labelmap(&p, &m.views[0], 1e-4).unwrap_err();
        assert!(e.to_string().contains("choose a larger spacing"), "{e}");
    }
}
