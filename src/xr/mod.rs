//! The head-mounted mode: the client in an OpenXR session.
//!
//! The runtime is found by the Khronos loader at run time (`libopenxr_loader.so.1`;
//! the active runtime's manifest, or `XR_RUNTIME_JSON`). API version 1.0 is asked
//! for. Vulkan comes through `XR_KHR_vulkan_enable2` (the runtime creates the
//! renderer's instance and device) or, where only that exists,
//! `XR_KHR_vulkan_enable`. Both eyes are drawn into one two-layer swapchain
//! ([`crate::render::Renderer::render_external`]), in the runtime's reference space
//! (STAGE when offered, else LOCAL: see [`views`] for the spaces).
//!
//! The frame loop follows xrWaitFrame: a partition job runs on the client's worker
//! and never blocks it. Input is read only while the session is FOCUSED
//! ([`lifecycle`]). When the runtime offers `XR_RESECT_client_sync` (the test
//! runtime in tools/xr-sim does), the client tells it when jobs are in flight so a
//! recorded session replays deterministically.
//!
//! All `unsafe` of the mode is here, each block with its contract.
#![deny(clippy::undocumented_unsafe_blocks, clippy::missing_safety_doc)]

pub mod input;
pub mod lifecycle;
pub mod profiles;
mod run;
pub mod views;
mod vulkan;

pub use run::{probe, run, EyeDump, XrDumpedFrame, XrOptions, XrOutcome};
pub use vulkan::Enable;

use openxr as xr;

use crate::render::RenderError;

/// Why the head-mounted mode could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum XrError {
    /// No OpenXR loader, or no runtime behind it.
    #[error("no OpenXR runtime is available: {0}")]
    NoRuntime(String),
    /// An OpenXR call failed.
    #[error("{call} failed: {result}")]
    Call {
        /// The function.
        call: &'static str,
        /// Its result.
        result: xr::sys::Result,
    },
    /// The runtime lacks something resect needs.
    #[error("the OpenXR runtime cannot be used: {0}")]
    Unsupported(String),
    /// Drawing failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// Writing a dumped frame failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A partition job did not finish after the session.
    #[error("a partition job has not finished in {0} s after the session ended")]
    JobTimeout(u64),
}

/// Names the failing call of an OpenXR result.
pub(crate) fn xr_call<T>(call: &'static str, r: xr::Result<T>) -> Result<T, XrError> {
    r.map_err(|result| XrError::Call { call, result })
}
