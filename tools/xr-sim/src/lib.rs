//! xr-sim: a strict, headless OpenXR runtime for tests.
//!
//! The Khronos loader loads it through a manifest (`XR_RUNTIME_JSON`; the build
//! script writes `target/<profile>/xr-sim.json`, see the repository's README);
//! tests can also use it in-process with
//! `openxr::Entry::from_get_instance_proc_addr(xr_sim::get_instance_proc_addr(), &())`.
//! It renders nothing: it hands out swapchain images made on the application's
//! Vulkan device, replays a resect pose file (`XRSIM_POSES`) as head and
//! controller poses on a deterministic clock, and can write the submitted
//! projection views as PNG (`XRSIM_DUMP`). See [`config::Config`] for every knob
//! and [`ext`] for the client-sync handshake.
//!
//! It is stricter than the specification asks: it validates structure types
//! and next chains (unknown chained structures are XR_ERROR_VALIDATION_FAILURE),
//! handles (XR_ERROR_HANDLE_INVALID), the frame-call order
//! (XR_ERROR_CALL_ORDER_INVALID; a second xrWaitFrame before xrBeginFrame
//! waits for another thread to begin the frame, as specified, but gives up
//! after [`WAIT_FOR_BEGIN`] instead of blocking forever) and swapchain image order.
//! Every entry point catches panics and returns XR_ERROR_RUNTIME_FAILURE. No
//! lock of the runtime is held while it calls the application's Vulkan loader.

#![deny(clippy::undocumented_unsafe_blocks, clippy::missing_safety_doc)]

mod actions;
mod compositor;
pub mod config;
mod entry;
pub mod ext;
mod gpu;
mod instance;
pub mod lifecycle;
pub mod poses;
pub mod profiles;
mod registry;
mod session;
mod space;
mod swapchain;
mod util;
mod vulkan;

pub use actions::Pulse;
pub use entry::{get_instance_proc_addr, xrNegotiateLoaderRuntimeInterface};
pub use session::{
    Timeline, PERIOD as FRAME_PERIOD_NS, T0 as FIRST_DISPLAY_TIME_NS, WAIT_FOR_BEGIN,
};

/// The haptic pulses a session recorded, oldest first (`None`: no such session).
pub fn haptic_pulses(session: openxr_sys::Session) -> Option<Vec<Pulse>> {
    session::get(session)
        .ok()
        .map(|s| s.state().input.pulses.clone())
}
