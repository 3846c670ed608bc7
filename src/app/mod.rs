//! Wiring between the geometry core and the renderer: a partition snapshot and a
//! view (which regions are hidden or ghosted) become the plain-data scene the
//! renderer draws. Kept free of `unsafe`; everything GPU lives in `render`.
#![forbid(unsafe_code)]

pub mod client;
pub mod cut_colors;
pub mod frames;
pub mod gizmo;
pub mod legend;
pub mod margins;
#[cfg(feature = "gpu")]
pub mod replay;
pub mod scene;
pub mod synth;
