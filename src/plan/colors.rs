//! The colours a plan's regions are drawn in: one fixed palette shared by the
//! client's renderer, its panel and legend, and the exports, so a region has the
//! same colour on screen and in a glTF file.

/// Colour (linear RGBA) of the region with index `i` of a view (its place in the
/// view's regions, sorted by key): a fixed, distinguishable palette.
pub fn region_color(i: usize) -> [f32; 4] {
    const P: [[f32; 3]; 8] = [
        [0.80, 0.36, 0.30],
        [0.33, 0.60, 0.80],
        [0.45, 0.72, 0.38],
        [0.85, 0.70, 0.30],
        [0.60, 0.45, 0.75],
        [0.35, 0.75, 0.70],
        [0.85, 0.50, 0.65],
        [0.60, 0.60, 0.55],
    ];
    let c = P[i % P.len()];
    [c[0], c[1], c[2], 1.0]
}

/// Colour of tool gizmos and cut surfaces: alpha < 1, so they are ghosted (never
/// occlude the organ and never write the id buffer).
pub const GIZMO_COLOR: [f32; 4] = [0.55, 0.85, 1.0, 0.35];
