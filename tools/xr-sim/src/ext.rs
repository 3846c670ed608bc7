//! `XR_RESECT_client_sync`: the handshake that lets a replay through this runtime
//! be as deterministic as a headless replay.
//!
//! A pose file's `sync` samples mean "the client is settled here": a headless
//! replay holds its clock before such a sample until every partition job has
//! finished. Through a runtime the clock belongs to the runtime, so the client
//! tells it when it has work in flight:
//!
//! ```c
//! XrResult xrSetClientBusyRESECT(XrSession session, XrBool32 busy);
//! ```
//!
//! The client enables the extension only when the runtime offers it, looks the
//! function up with xrGetInstanceProcAddr, and calls it with `XR_TRUE` in the
//! frame it starts a job and `XR_FALSE` in the first frame after its last job
//! finished (before that frame's xrWaitFrame). While busy, the runtime's
//! display clock goes on (display times still increase by one period per frame)
//! but the pose clock stops short of the next `sync` sample and of the end of
//! the file, and the exit request at the end of the file waits too. Every
//! sample before the sync point is therefore seen, in the same frames relative
//! to the client's jobs, on any machine.

use openxr_sys as xr;

/// The extension's name.
pub const CLIENT_SYNC_EXTENSION_NAME: &str = "XR_RESECT_client_sync";
/// Its version.
pub const CLIENT_SYNC_SPEC_VERSION: u32 = 1;
/// The function's name for xrGetInstanceProcAddr.
pub const SET_CLIENT_BUSY_NAME: &str = "xrSetClientBusyRESECT";
/// The function's type.
pub type SetClientBusyRESECT =
    unsafe extern "system" fn(session: xr::Session, busy: xr::Bool32) -> xr::Result;
