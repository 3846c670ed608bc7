//! Where each tumour's smallest margin to the cut lies, drawn while the panel's
//! Compare tab is open: a thin rod between the two closest points (on the tumour's
//! surface and on the cut surface) of the active view, with a marker at each end.
//! Drawn as x-ray extras, so they show through the organ.

use glam::Vec3;

use super::gizmo::{cylinder_gizmo, point_marker};
use crate::plan::report::ViewFigures;
use crate::view::SurfaceMesh;

/// Colour of the margin rods and their end markers.
pub const MARGIN_COLOR: [f32; 4] = [1.0, 0.3, 0.85, 0.9];
/// Radius of a rod (mm).
const ROD_MM: f32 = 0.5;
/// Half-diagonal of an end marker (mm).
const END_MM: f32 = 1.5;

/// The rods and markers of the view of `active` among `views`.
pub fn margin_marks(views: &[ViewFigures], active: Option<usize>) -> Vec<(SurfaceMesh, [f32; 4])> {
    let Some(view) = views.iter().find(|v| v.strategy == active) else {
        return Vec::new();
    };
    let f = |p: [f64; 3]| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
    let mut out = Vec::new();
    for [on_tumour, on_cut] in view.tumours.iter().filter_map(|t| t.margin_at) {
        let (a, b) = (f(on_tumour), f(on_cut));
        if (b - a).length() > ROD_MM {
            out.push((cylinder_gizmo(a, b, ROD_MM), MARGIN_COLOR));
        }
        out.push((point_marker(a, END_MM), MARGIN_COLOR));
        out.push((point_marker(b, END_MM), MARGIN_COLOR));
    }
    out
}
