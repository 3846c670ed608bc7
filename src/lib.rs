//! resect — global partitioning of tetrahedral meshes for resection planning.
//!
//! The geometry core (`geom`, `mesh`, `partition`) is usable without a GPU or a
//! window; see docs/ARCHITECTURE.md for the module graph, data flow and invariants.
#![warn(missing_docs)]
// Geometry code indexes parallel coordinate arrays by axis; iterator forms read worse.
#![allow(clippy::needless_range_loop)]

#[cfg(feature = "ui")]
pub mod app;
pub mod geom;
pub mod interact;
pub mod jobs;
pub mod mesh;
pub mod partition;
pub mod plan;
#[cfg(feature = "gpu")]
pub mod render;
#[cfg(feature = "ui")]
pub mod view;
#[cfg(feature = "gpu")]
pub mod xr;
