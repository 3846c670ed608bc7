//! Tolerances, in one documented place.
//!
//! Decisions are exact; tolerances only steer *constructions* (where a new vertex
//! goes, when a crossing is close enough to a vertex to reuse it). Absolute values
//! are relative to the mesh's bounding-box diagonal so the same defaults serve a
//! mesh in millimetres and one in metres, and for analytic shapes also to the
//! shape's own size (its local radius of curvature), so that a 5 mm tumour is cut
//! as faithfully, relative to its size, as a 40 mm one.

use serde::{Deserialize, Serialize};

/// Tolerances for partitioning operations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// Node snapping: a crossing closer to an edge end than this fraction of the
    /// edge length is replaced by that end vertex (the vertex is treated as lying
    /// on the tool; it is not moved). Removes most slivers. Default 0.1: on the
    /// 50k liver it leaves about 1 % of created tets degenerate (0.05 leaves 4–5 %,
    /// none leaves 12–15 %), and the cut stays within 10 % of the local edge length.
    pub snap_fraction: f64,
    /// Analytic shapes: the largest allowed distance of the cut surface from the
    /// tool, as a fraction of the bounding-box diagonal. Default 1e-3
    /// (0.4 mm on a 400 mm organ).
    pub max_deviation_rel: f64,
    /// Analytic shapes: the same bound as a fraction of the shape's local radius
    /// of curvature (`Shape::deviation_scale`: the radius of a sphere or a
    /// cylinder, the smallest principal radius of an ellipsoid near the cut);
    /// the smaller of this and `max_deviation_rel` applies. Default 0.02: a
    /// 10 mm sphere is cut within 0.2 mm, a 1.5 mm one within 30 µm. With the
    /// bias correction (`cancel_volume_bias`) that keeps the inside volume of
    /// spheres of 1.5–40 mm inside the real liver within 0.1 % (0.01 costs
    /// about twice the tets for no gain a surgeon can read; 0.05 lets 1.5 mm
    /// spheres drift to 0.5 %; see docs/benchmarks.md).
    #[serde(default = "default_radius_rel")]
    pub max_deviation_radius_rel: f64,
    /// Analytic shapes: cancel the volume bias of the cut's inscribed facets by
    /// cutting the shape grown by the offset that closes the gap between facets
    /// and shape (`partition::bias`). Default on; off, a convex shape's inside
    /// volume comes out low by about area × mean sagitta.
    #[serde(default = "default_true")]
    pub cancel_volume_bias: bool,
    /// Analytic shapes: the same bound relative to the local edge length (the
    /// longest edge of the tet concerned); the smaller of the two applies.
    /// Default 0.1. Keeps small shapes resolved on coarse meshes.
    pub max_deviation_edge_rel: f64,
    /// A created tet counts as degenerate when its quality (see
    /// `mesh::quality::tet_quality`, 1 for the regular tet) is below this.
    /// Default 0.05, in the spirit of the paper's Nienhuys ratio.
    pub degenerate_quality: f64,
}

fn default_true() -> bool {
    true
}

fn default_radius_rel() -> f64 {
    Tolerances::default().max_deviation_radius_rel
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            snap_fraction: 0.1,
            max_deviation_rel: 1e-3,
            max_deviation_radius_rel: 0.02,
            cancel_volume_bias: true,
            max_deviation_edge_rel: 0.1,
            degenerate_quality: 0.05,
        }
    }
}

impl Tolerances {
    /// Absolute deviation for a mesh whose bounding-box diagonal is `diag`.
    pub fn max_deviation(&self, diag: f64) -> f64 {
        self.max_deviation_rel * diag
    }

    /// Deviation allowed for a shape whose local radius of curvature is
    /// `radius` (see `max_deviation_radius_rel`), on a mesh whose bounding-box
    /// diagonal is `diag`.
    pub fn shape_deviation(&self, diag: f64, radius: f64) -> f64 {
        self.max_deviation(diag)
            .min(self.max_deviation_radius_rel * radius)
    }

    /// The pokes refinement allows into a tet whose longest edge is `edge`,
    /// where the shape's deviation is `dev` (from [`Tolerances::shape_deviation`]).
    pub fn poke_deviation(&self, dev: f64, edge: f64) -> f64 {
        dev.min(self.max_deviation_edge_rel * edge)
    }
}
