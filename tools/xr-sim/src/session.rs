//! Sessions: creation on the application's Vulkan device, the lifecycle and its
//! events, the frame loop with its deterministic clock, and the fault knobs.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use ash::vk;
use ash::vk::Handle as _;
use glam::{Quat, Vec3};
use openxr_sys as xr;
use xr::Handle;

use crate::actions::SessionInput;
use crate::gpu::Gpu;
use crate::instance::{self, system_id, Event, Ext, Instance};
use crate::lifecycle::{FrameOrder, Lifecycle};
use crate::poses::{self, Devices, Pose};
use crate::registry;
use crate::util::{self, XrResult, INVALID};

/// Display time of frame 0 (nanoseconds) and the frame period (90 Hz).
pub const T0: i64 = 1_000_000_000;
pub const PERIOD: i64 = 11_111_111;
/// How long xrWaitFrame waits for the previous frame's xrBeginFrame (from another
/// thread) before it calls the order invalid: a real runtime would block forever.
pub const WAIT_FOR_BEGIN: Duration = Duration::from_secs(2);

/// An XrSession.
pub(crate) struct Session {
    pub handle: u64,
    pub instance: Arc<Instance>,
    pub gpu: Arc<Gpu>,
    /// `stage_from_local`: LOCAL is the first head position, yaw only, at floor-free height.
    pub stage_from_local: Pose,
    state: Mutex<State>,
    /// Signalled when a frame is begun (a second xrWaitFrame waits for it).
    frame_begun: Condvar,
}

/// Everything of a session that changes.
pub(crate) struct State {
    pub life: Lifecycle,
    pub frames: FrameOrder,
    pub timeline: Timeline,
    /// The client said it has work in flight (XR_RESECT_client_sync).
    pub busy: bool,
    pub input: SessionInput,
}

/// Maps display times to pose-file times. They run together except while the
/// client is busy at a `sync` sample: then the pose clock holds just before it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timeline {
    /// (display time ns, pose time s) of each waited frame.
    anchors: Vec<(i64, f64)>,
    /// (display time ns, pose time s) of moments between frames handed out as
    /// `lastChangeTime` (see [`Timeline::mark`]).
    marks: Vec<(i64, f64)>,
}

impl Timeline {
    /// Records the next frame's display time; `hold_before` is the time the pose
    /// clock must not reach (the next sync sample while the client is busy).
    pub fn advance(&mut self, display: i64, hold_before: impl FnOnce(f64) -> Option<f64>) -> f64 {
        let pose = match self.anchors.last() {
            None => 0.0,
            Some(&(d, p)) => {
                let next = p + (display - d) as f64 * 1e-9;
                match hold_before(p) {
                    Some(limit) if next >= limit => p,
                    _ => next,
                }
            }
        };
        self.anchors.push((display, pose));
        pose
    }

    /// The display time of pose time `pose` (at or before the latest frame's), for a
    /// button change's `lastChangeTime`. The pair is remembered, so a space located
    /// at that display time is sampled at exactly `pose`: the pen where it was
    /// when the button changed, as in the pose file.
    pub fn mark(&mut self, pose: f64) -> i64 {
        let Some(&(d, p)) = self.anchors.last() else {
            return T0;
        };
        let display = d - ((p - pose).max(0.0) * 1e9).round() as i64;
        self.marks.push((display, pose));
        display
    }

    /// The pose time for a display time: a marked moment's own, else from the
    /// latest frame at or before it, never past the next frame's pose time.
    pub fn pose_time(&self, display: i64) -> f64 {
        if let Some(&(_, p)) = self.marks.iter().rev().find(|m| m.0 == display) {
            return p;
        }
        let i = self.anchors.partition_point(|a| a.0 <= display);
        if i == 0 {
            let first = self.anchors.first().map_or(T0, |a| a.0);
            return (display - first) as f64 * 1e-9;
        }
        let (d, p) = self.anchors[i - 1];
        let t = p + (display - d) as f64 * 1e-9;
        self.anchors.get(i).map_or(t, |&(_, next)| t.min(next))
    }
}

fn lock(s: &Session) -> MutexGuard<'_, State> {
    s.state.lock().unwrap_or_else(|e| e.into_inner())
}

impl Session {
    pub fn state(&self) -> MutexGuard<'_, State> {
        lock(self)
    }

    fn push(&self, states: Vec<xr::SessionState>, time: i64) {
        for state in states {
            self.instance.push_event(Event::SessionState {
                session: self.handle,
                state,
                time,
            });
        }
    }

    /// The devices at display time `t`.
    pub fn devices_at(&self, state: &State, t: i64) -> Devices {
        match &self.instance.poses {
            Some(file) => file.at(state.timeline.pose_time(t)),
            None => poses::still_devices(),
        }
    }

    /// Fails with XR_ERROR_SESSION_LOST once the session is lost.
    pub fn check_alive(state: &State) -> Result<(), xr::Result> {
        if state.life.lost() {
            Err(xr::Result::ERROR_SESSION_LOST)
        } else {
            Ok(())
        }
    }
}

/// The session behind a handle.
pub(crate) fn get(session: xr::Session) -> Result<Arc<Session>, xr::Result> {
    registry::get::<Session>(session.into_raw())
}

fn local_from(devices: &Devices) -> Pose {
    let head = devices.head.unwrap_or(Pose::IDENTITY);
    let forward = head.q * Vec3::NEG_Z;
    let yaw = (-forward.x).atan2(-forward.z);
    Pose {
        q: Quat::from_rotation_y(yaw),
        p: head.p,
    }
}

/// The session's Vulkan binding from `next`, checked against the physical device
/// this runtime picked.
///
/// # Safety
/// `next` is null or the head of a chain of readable OpenXR structures.
unsafe fn vulkan_binding<'a>(
    i: &Instance,
    next: *const std::ffi::c_void,
) -> Result<
    (
        &'a xr::GraphicsBindingVulkanKHR,
        vk::Instance,
        vk::PhysicalDevice,
    ),
    xr::Result,
> {
    if !i.has(Ext::VulkanEnable) && !i.has(Ext::VulkanEnable2) {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    }
    // SAFETY: forwarded contract.
    let chain = unsafe { util::chain(next, &[xr::StructureType::GRAPHICS_BINDING_VULKAN_KHR])? };
    let [(_, binding)] = chain[..] else {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    };
    // SAFETY: the chain walk checked the type of this structure.
    let binding = unsafe { &*(binding as *const xr::GraphicsBindingVulkanKHR) };
    let (vk_instance, physical) = {
        let v = i.vulkan.lock().unwrap_or_else(|e| e.into_inner());
        if !v.requirements_queried {
            return Err(xr::Result::ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING);
        }
        v.physical
            .ok_or(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID)?
    };
    if vk_instance.as_raw() != binding.instance as u64
        || physical.as_raw() != binding.physical_device as u64
        || binding.device.is_null()
    {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    }
    Ok((binding, vk_instance, physical))
}

/// # Safety
/// Pointers as the specification requires for xrCreateSession.
pub(crate) unsafe fn create_session(
    instance: xr::Instance,
    info: *const xr::SessionCreateInfo,
    out: *mut xr::Session,
) -> XrResult {
    let i = instance::get(instance)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::SESSION_CREATE_INFO)? };
    if info.system_id != system_id() {
        return Err(xr::Result::ERROR_SYSTEM_INVALID);
    }
    if info.create_flags != xr::SessionCreateFlags::EMPTY || out.is_null() {
        return Err(INVALID);
    }
    // SAFETY: the chain belongs to `info`.
    let (binding, vk_instance, physical) = unsafe { vulkan_binding(&i, info.next)? };
    if i.config.fail_session {
        eprintln!("xr-sim: XRSIM_FAIL_SESSION is set: xrCreateSession fails");
        return Err(xr::Result::ERROR_RUNTIME_FAILURE);
    }
    // Reserve the instance's one session, then make the Vulkan objects with no
    // lock held (they go through the application's Vulkan loader and layers).
    let handle = registry::fresh();
    {
        let mut slot = i.session.lock().unwrap_or_else(|e| e.into_inner());
        if slot.is_some() {
            return Err(xr::Result::ERROR_LIMIT_REACHED);
        }
        *slot = Some(handle);
    }
    let release = || *i.session.lock().unwrap_or_else(|e| e.into_inner()) = None;
    let gipa = crate::vulkan::get_instance_proc_addr(&i).inspect_err(|_| release())?;
    // SAFETY: the binding names the application's live instance, the physical
    // device this runtime picked on it, and a device of that physical device
    // with the given queue (the specification's rules for the binding).
    let gpu = unsafe {
        Gpu::new(
            gipa,
            vk_instance,
            physical,
            vk::Device::from_raw(binding.device as u64),
            binding.queue_family_index,
            binding.queue_index,
        )
    }
    .map_err(|_| {
        release();
        xr::Result::ERROR_RUNTIME_FAILURE
    })?;
    let first = match &i.poses {
        Some(f) => f.at(0.0),
        None => poses::still_devices(),
    };
    let session = Arc::new(Session {
        handle,
        instance: i.clone(),
        gpu: Arc::new(gpu),
        stage_from_local: local_from(&first),
        frame_begun: Condvar::new(),
        state: Mutex::new(State {
            life: Lifecycle::new(),
            frames: FrameOrder::new(T0, PERIOD),
            timeline: Timeline::default(),
            busy: false,
            input: SessionInput::default(),
        }),
    });
    registry::insert(handle, session.clone(), &[i.handle]);
    session.push(Lifecycle::initial_events(), T0);
    // SAFETY: checked non-null; writable by contract.
    unsafe { util::put(out, xr::Session::from_raw(handle))? };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn destroy_session(session: xr::Session) -> XrResult {
    let s = get(session)?;
    let doomed = registry::remove::<Session>(s.handle)?;
    *s.instance.session.lock().unwrap_or_else(|e| e.into_inner()) = None;
    drop(doomed);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrBeginSession.
pub(crate) unsafe fn begin_session(
    session: xr::Session,
    info: *const xr::SessionBeginInfo,
) -> XrResult {
    let s = get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::SESSION_BEGIN_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    if info.primary_view_configuration_type != xr::ViewConfigurationType::PRIMARY_STEREO {
        return Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED);
    }
    let mut st = s.state();
    Session::check_alive(&st)?;
    let events = st.life.begin()?;
    let t = st.frames.last_display_time();
    drop(st);
    s.push(events, t);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn end_session(session: xr::Session) -> XrResult {
    let s = get(session)?;
    let mut st = s.state();
    Session::check_alive(&st)?;
    let events = st.life.end()?;
    st.frames.reset();
    s.frame_begun.notify_all();
    let t = st.frames.last_display_time();
    drop(st);
    s.push(events, t);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn request_exit_session(session: xr::Session) -> XrResult {
    let s = get(session)?;
    let mut st = s.state();
    Session::check_alive(&st)?;
    let events = st.life.request_exit()?;
    let t = st.frames.last_display_time();
    drop(st);
    s.push(events, t);
    Ok(xr::Result::SUCCESS)
}

/// Waits (up to [`WAIT_FOR_BEGIN`]) until no waited frame is left unbegun,
/// checking meanwhile that the session still runs.
fn wait_for_begin<'a>(
    s: &'a Session,
    mut st: MutexGuard<'a, State>,
) -> Result<MutexGuard<'a, State>, xr::Result> {
    let deadline = Instant::now() + WAIT_FOR_BEGIN;
    loop {
        Session::check_alive(&st)?;
        if !st.life.running() {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        if !st.frames.pending() {
            break;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            eprintln!("xr-sim: xrWaitFrame: the previous frame was not begun within {WAIT_FOR_BEGIN:?} (called twice on one thread?)");
            return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
        }
        st = s
            .frame_begun
            .wait_timeout(st, left)
            .unwrap_or_else(|e| e.into_inner())
            .0;
    }
    Ok(st)
}

/// # Safety
/// Pointers as the specification requires for xrWaitFrame.
pub(crate) unsafe fn wait_frame(
    session: xr::Session,
    info: *const xr::FrameWaitInfo,
    out: *mut xr::FrameState,
) -> XrResult {
    let s = get(session)?;
    if !info.is_null() {
        // SAFETY: forwarded contract.
        let info = unsafe { util::input(info, xr::StructureType::FRAME_WAIT_INFO)? };
        // SAFETY: the chain belongs to `info`.
        unsafe { util::chain(info.next, &[])? };
    }
    // SAFETY: forwarded contract.
    let out = unsafe { util::output(out, xr::StructureType::FRAME_STATE)? };
    // SAFETY: the chain belongs to `out`.
    unsafe { util::chain(out.next, &[])? };
    let mut st = s.state();
    st = wait_for_begin(&s, st)?;
    let (index, time) = st.frames.wait()?;
    let busy = st.busy;
    let file = s.instance.poses.clone();
    let pose_t = st.timeline.advance(time, |now| {
        let file = file.as_ref().filter(|_| busy)?;
        Some(
            file.next_sync_after(now)
                .unwrap_or(f64::INFINITY)
                .min(file.end() + 1e-9),
        )
    });
    let events = frame_events(
        &s.instance.config,
        &mut st,
        index,
        pose_t,
        s.instance.poses.as_ref().map(|f| f.end()),
    );
    let should_render = st.life.visible();
    drop(st);
    s.push(events, time);
    out.predicted_display_time = xr::Time::from_nanos(time);
    out.predicted_display_period = xr::Duration::from_nanos(PERIOD);
    out.should_render = should_render.into();
    Ok(xr::Result::SUCCESS)
}

/// The state changes frame `index` brings: the fault knobs and the exit request.
fn frame_events(
    config: &crate::config::Config,
    st: &mut State,
    index: u64,
    pose_t: f64,
    end: Option<f64>,
) -> Vec<xr::SessionState> {
    let mut events = Vec::new();
    if config.lose_at == Some(index) {
        return st.life.lose();
    }
    if let Some((from, to)) = config.unfocus {
        if index == from {
            events.extend(st.life.set_focus(false));
        }
        if index == to {
            events.extend(st.life.set_focus(true));
        }
    }
    let file_done = end.is_some_and(|end| pose_t > end && !st.busy);
    let frames_done = config.exit_after.is_some_and(|n| index >= n);
    if file_done || frames_done {
        events.extend(st.life.request_exit().unwrap_or_default());
    }
    events
}

/// # Safety
/// Pointers as the specification requires for xrBeginFrame.
pub(crate) unsafe fn begin_frame(
    session: xr::Session,
    info: *const xr::FrameBeginInfo,
) -> XrResult {
    let s = get(session)?;
    if !info.is_null() {
        // SAFETY: forwarded contract.
        let info = unsafe { util::input(info, xr::StructureType::FRAME_BEGIN_INFO)? };
        // SAFETY: the chain belongs to `info`.
        unsafe { util::chain(info.next, &[])? };
    }
    let mut st = s.state();
    Session::check_alive(&st)?;
    if !st.life.running() {
        return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
    }
    let code = st.frames.begin()?;
    s.frame_begun.notify_all();
    Ok(code)
}

/// # Safety
/// Pointers as the specification requires for xrEndFrame.
pub(crate) unsafe fn end_frame(session: xr::Session, info: *const xr::FrameEndInfo) -> XrResult {
    let s = get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::FRAME_END_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    let (frame, display) = {
        let st = s.state();
        Session::check_alive(&st)?;
        if !st.life.running() {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        st.frames.check_end(info.display_time.as_nanos())?;
        (st.frames.frames() - 1, info.display_time.as_nanos())
    };
    if info.environment_blend_mode != xr::EnvironmentBlendMode::OPAQUE {
        return Err(xr::Result::ERROR_ENVIRONMENT_BLEND_MODE_UNSUPPORTED);
    }
    if info.layer_count > instance::MAX_LAYERS {
        return Err(xr::Result::ERROR_LAYER_LIMIT_EXCEEDED);
    }
    // SAFETY: the specification makes `layers` `layer_count` pointers.
    let layers = unsafe { util::slice(info.layers, info.layer_count)? };
    // SAFETY: each pointer is a composition layer by the specification.
    let views = unsafe { crate::compositor::check_layers(&s, layers)? };
    s.state().frames.end(display)?;
    crate::compositor::dump(&s, frame, &views);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn set_client_busy(session: xr::Session, busy: xr::Bool32) -> XrResult {
    let s = get(session)?;
    if !s.instance.has(Ext::ClientSync) {
        return Err(xr::Result::ERROR_FUNCTION_UNSUPPORTED);
    }
    let mut st = s.state();
    Session::check_alive(&st)?;
    st.busy = busy.into();
    Ok(xr::Result::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timeline_holds_before_a_sync_sample_while_busy() {
        let mut t = Timeline::default();
        let step = 100_000_000; // 0.1 s
        assert_eq!(t.advance(T0, |_| None), 0.0);
        let p1 = t.advance(T0 + step, |_| Some(0.15));
        assert!((p1 - 0.1).abs() < 1e-12);
        // The next step would reach the sync sample at 0.15: held.
        assert_eq!(t.advance(T0 + 2 * step, |_| Some(0.15)), p1);
        assert_eq!(t.advance(T0 + 3 * step, |_| Some(0.15)), p1);
        // Released: time goes on from where it held.
        let p4 = t.advance(T0 + 4 * step, |_| None);
        assert!((p4 - 0.2).abs() < 1e-12);
        // Sampling between frames interpolates, capped by the next frame.
        assert!((t.pose_time(T0 + step / 2) - 0.05).abs() < 1e-12);
        assert_eq!(t.pose_time(T0 + 2 * step + step / 2), p1);
    }
}
