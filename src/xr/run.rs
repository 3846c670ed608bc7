//! The session: instance, system, renderer, swapchain and the frame loop.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use openxr as xr;
use serde::Serialize;

use super::input::{pose_of, seconds, Pulse, XrInput};
use super::lifecycle::{Leave, Lifecycle, State, Step};
use super::profiles::Hands;
use super::views::{eye_view, fov_for_aspect, fov_usable, Fov, FAR_M, NEAR_M};
use super::vulkan::{Enable, XrVulkan};
use super::{xr_call, XrError};
use crate::app::client::{Client, FrameOut};
use crate::app::frames::{run_frames, FrameTarget, FrameTimes, Tick};
use crate::app::replay::region_counts;
use crate::interact::InputFrame;
use crate::render::{
    DesktopWindow, ExternalTarget, EyeView, Frame, Renderer, RendererOptions, WindowOptions,
};

const VIEW_TYPE: xr::ViewConfigurationType = xr::ViewConfigurationType::PRIMARY_STEREO;
/// The vendor extension of the client-sync handshake (see tools/xr-sim).
const CLIENT_SYNC_EXTENSION: &str = "XR_RESECT_client_sync";

/// How to run the head-mounted mode.
#[derive(Clone, Debug, Default)]
pub struct XrOptions {
    /// Which hand holds the pen.
    pub hands: Hands,
    /// Ask the runtime to end the session after this many frames.
    pub frames: Option<u64>,
    /// Read back every N-th submitted frame (and the last) into this folder.
    pub dump: Option<(PathBuf, u64)>,
    /// The renderer's options (GPU choice is the runtime's; validation applies).
    pub renderer: RendererOptions,
    /// Show the left eye in a desktop window (`--mirror`).
    pub mirror: bool,
}

/// What the desktop mirror of the left eye showed.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MirrorOutcome {
    /// The display kind (`xlib`, `xcb`, `wayland`).
    pub platform: String,
    /// Frames presented in the window.
    pub frames: u64,
    /// Frames the window could not show (minimised).
    pub skipped: u64,
    /// The window's last size.
    pub size: (u32, u32),
}

/// One eye of a dumped frame.
#[derive(Clone, Debug, Serialize)]
pub struct EyeDump {
    /// PNG written (relative to the dump folder): the image submitted to the runtime.
    pub file: String,
    /// Pixels of each region (by name) in this eye's id buffer.
    pub region_pixels: BTreeMap<String, usize>,
    /// Regions hidden in the view.
    pub hidden: Vec<String>,
    /// Pixels of the tool being placed.
    pub tool_pixels: usize,
}

/// A frame read back from the swapchain.
#[derive(Clone, Debug, Serialize)]
pub struct XrDumpedFrame {
    /// Frame index (from the first xrWaitFrame).
    pub frame: u64,
    /// Predicted display time (s).
    pub t: f64,
    /// Left, then right.
    pub eyes: Vec<EyeDump>,
}

/// What a session did.
#[derive(Clone, Debug, Serialize)]
pub struct XrOutcome {
    /// Runtime name and version.
    pub runtime: String,
    /// The system's name.
    pub system: String,
    /// `XR_KHR_vulkan_enable2` or `XR_KHR_vulkan_enable`.
    pub vulkan: String,
    /// Instance extensions enabled.
    pub extensions: Vec<String>,
    /// Interaction profile of the pen hand, once known.
    pub profile: Option<String>,
    /// Swapchain format (raw VkFormat) and size per eye.
    pub swapchain: (i64, u32, u32),
    /// Frames waited for.
    pub frames: u64,
    /// Frames with input (FOCUSED).
    pub focused_frames: u64,
    /// Frames drawn and submitted.
    pub rendered_frames: u64,
    /// Client frame times (ms), by whether a job was running.
    pub frame_times_ms: FrameTimes,
    /// How the session ended.
    pub ended: String,
    /// Frames read back (`--dump`).
    pub dumped: Vec<XrDumpedFrame>,
    /// Vulkan validation messages (errors, warnings) when the layer is on.
    pub validation: (u32, u32),
    /// The first validation messages.
    pub validation_messages: Vec<String>,
    /// The desktop mirror (`--mirror`).
    pub mirror: Option<MirrorOutcome>,
    /// Depth was submitted with each eye (`XR_KHR_composition_layer_depth`).
    pub depth_layer: bool,
}

type SetClientBusy =
    unsafe extern "system" fn(xr::sys::Session, xr::sys::Bool32) -> xr::sys::Result;

/// The swapchain of both eyes (one image, two layers).
struct Swapchain {
    target: ExternalTarget<'static>,
    handle: xr::Swapchain<xr::Vulkan>,
    format: i64,
    width: u32,
    height: u32,
    /// The depth swapchain (same size and layers) when the runtime takes depth.
    depth: Option<DepthSwapchain>,
}

/// Depth images submitted with `XR_KHR_composition_layer_depth`.
struct DepthSwapchain {
    target: ExternalTarget<'static>,
    handle: xr::Swapchain<xr::Vulkan>,
}

/// `VK_FORMAT_D32_SFLOAT`, the renderer's depth format.
const DEPTH_FORMAT: u32 = 126;

/// Everything of a running session, declared in the order it must be destroyed:
/// swapchain and spaces before the session, the session before the renderer's
/// Vulkan device, that before the OpenXR instance.
struct Xr {
    swapchain: Option<Swapchain>,
    /// The desktop window showing the left eye; closed (its surface destroyed) in
    /// Drop, before the renderer's device.
    mirror: Option<DesktopWindow>,
    input: XrInput,
    stream: xr::FrameStream<xr::Vulkan>,
    waiter: xr::FrameWaiter,
    session: xr::Session<xr::Vulkan>,
    renderer: Renderer,
    instance: xr::Instance,
    system: xr::SystemId,
    blend: xr::EnvironmentBlendMode,
    set_busy: Option<SetClientBusy>,
    busy: Option<bool>,
    outcome: XrOutcome,
}

impl Drop for Xr {
    fn drop(&mut self) {
        // The swapchain's images must be idle before the runtime destroys them.
        let _ = self.renderer.wait_idle();
        if let Some(w) = self.mirror.take() {
            w.close(&mut self.renderer);
        }
    }
}

/// Runs `client` in an OpenXR session until the runtime ends it (or `--frames`),
/// then waits for the client's jobs. The plan is the client's throughout: an error
/// or a lost session leaves it as it was.
pub fn run(client: &mut Client, opts: &XrOptions) -> Result<XrOutcome, XrError> {
    let mut xr = Xr::start(opts)?;
    let result = xr.frame_loop(client, opts);
    if let Some(w) = &xr.mirror {
        let stats = w.stats();
        xr.outcome.mirror = Some(MirrorOutcome {
            platform: stats.platform.into(),
            frames: stats.frames,
            skipped: stats.skipped,
            size: stats.last_size,
        });
    }
    let mut outcome = xr.outcome.clone();
    let _ = xr.renderer.wait_idle();
    let v = xr.renderer.validation_report();
    outcome.validation = (v.errors, v.warnings);
    outcome.validation_messages = v.messages;
    drop(xr);
    let leave = result?;
    outcome.ended = leave.message().into();
    settle(client)?;
    Ok(outcome)
}

/// Waits until every job the session started has finished.
fn settle(client: &mut Client) -> Result<(), XrError> {
    let max = Duration::from_secs(600);
    let start = Instant::now();
    while !client.poll_settled() {
        if start.elapsed() > max {
            return Err(XrError::JobTimeout(max.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(4));
    }
    Ok(())
}

/// resect as OpenXR sees it; API version 1.0 (Debian's loader 1.0.20 refuses 1.1).
pub(super) const APP: xr::ApplicationInfo<'static> = xr::ApplicationInfo {
    application_name: "resect",
    application_version: 1,
    engine_name: "resect",
    engine_version: 1,
    api_version: xr::Version::new(1, 0, 0),
};

/// The Khronos loader (libopenxr_loader.so.1).
fn loader() -> Result<xr::Entry, XrError> {
    // SAFETY: the Khronos loader conforms to the specification; loading it runs its
    // initialisers, as in every OpenXR application.
    unsafe { xr::Entry::load(&()) }
        .map_err(|e| XrError::NoRuntime(format!("the OpenXR loader could not be loaded ({e})")))
}

/// The instance on `entry`, with the extensions resect uses that the runtime offers.
fn create_instance(entry: &xr::Entry) -> Result<(xr::Instance, Enable, Vec<String>), XrError> {
    let offered = entry.enumerate_extensions().map_err(|e| {
        XrError::NoRuntime(format!(
            "xrEnumerateInstanceExtensionProperties failed: {e}"
        ))
    })?;
    let mut wanted = xr::ExtensionSet::default();
    let enable = if offered.khr_vulkan_enable2 {
        wanted.khr_vulkan_enable2 = true;
        Enable::Two
    } else if offered.khr_vulkan_enable {
        wanted.khr_vulkan_enable = true;
        Enable::One
    } else {
        return Err(XrError::Unsupported(
            "it offers neither XR_KHR_vulkan_enable2 nor XR_KHR_vulkan_enable".into(),
        ));
    };
    wanted.logitech_mx_ink_stylus_interaction = offered.logitech_mx_ink_stylus_interaction;
    wanted.khr_composition_layer_depth = offered.khr_composition_layer_depth;
    let sync = offered
        .other
        .iter()
        .find(|n| n.strip_suffix(&[0]).unwrap_or(n) == CLIENT_SYNC_EXTENSION.as_bytes());
    if let Some(name) = sync {
        wanted.other.push(name.clone());
    }
    let names: Vec<String> = wanted
        .names()
        .iter()
        .map(|n| String::from_utf8_lossy(n.strip_suffix(&[0]).unwrap_or(n)).into_owned())
        .collect();
    let instance = entry
        .create_instance(&APP, &wanted, &[], &())
        .map_err(|e| match e {
            xr::sys::Result::ERROR_RUNTIME_UNAVAILABLE | xr::sys::Result::ERROR_RUNTIME_FAILURE => {
                XrError::NoRuntime(format!("xrCreateInstance failed: {e}"))
            }
            result => XrError::Call {
                call: "xrCreateInstance",
                result,
            },
        })?;
    Ok((instance, enable, names))
}

/// Looks up `xrSetClientBusyRESECT` when its extension is enabled.
fn client_sync(instance: &xr::Instance, enabled: &[String]) -> Option<SetClientBusy> {
    if !enabled.iter().any(|e| e == CLIENT_SYNC_EXTENSION) {
        return None;
    }
    let mut f: Option<xr::sys::pfn::VoidFunction> = None;
    // SAFETY: a live instance, a NUL-terminated name and a valid out pointer.
    let r = unsafe {
        (instance.entry().fp().get_instance_proc_addr)(
            instance.as_raw(),
            c"xrSetClientBusyRESECT".as_ptr(),
            &mut f,
        )
    };
    if r != xr::sys::Result::SUCCESS {
        tracing::warn!("xrGetInstanceProcAddr(xrSetClientBusyRESECT): {r}");
        return None;
    }
    // SAFETY: the extension (enabled on this instance) gives the function this type.
    f.map(|f| unsafe { std::mem::transmute::<xr::sys::pfn::VoidFunction, SetClientBusy>(f) })
}

impl Xr {
    fn start(opts: &XrOptions) -> Result<Xr, XrError> {
        let (instance, enable, extensions) = create_instance(&loader()?)?;
        let props = xr_call("xrGetInstanceProperties", instance.properties())?;
        let runtime = format!("{} {}", props.runtime_name, props.runtime_version);
        let system = xr_call(
            "xrGetSystem",
            instance.system(xr::FormFactor::HEAD_MOUNTED_DISPLAY),
        )?;
        let system_name =
            xr_call("xrGetSystemProperties", instance.system_properties(system))?.system_name;
        tracing::info!(
            "OpenXR runtime {runtime}, system {system_name}, extensions {}",
            extensions.join(" ")
        );
        let blend = pick_blend(&instance, system)?;
        check_vulkan_version(&instance, system)?;
        let mirror = match opts.mirror {
            true => Some(DesktopWindow::connect(WindowOptions {
                title: "resect — left eye of the headset".into(),
                width: 960,
                height: 600,
                renderer: opts.renderer.clone(),
            })?),
            false => None,
        };
        let mut creator = XrVulkan {
            instance: &instance,
            system,
            enable,
        };
        // SAFETY: XrVulkan upholds VulkanCreator's contract (see its impl).
        let renderer = unsafe {
            Renderer::with_creator(opts.renderer.clone(), &mut creator, mirror.as_ref())
        }?;
        let h = renderer.vulkan_handles();
        let info = xr::vulkan::SessionCreateInfo {
            instance: raw_ptr(h.instance),
            physical_device: raw_ptr(h.physical_device),
            device: raw_ptr(h.device),
            queue_family_index: h.queue_family_index,
            queue_index: h.queue_index,
        };
        // SAFETY: the handles are the renderer's live instance, physical device and
        // device (made as the runtime asked), and its queue; the renderer outlives
        // the session (field order of Xr) and submits to that queue only from this
        // thread, as the session's frame calls are made.
        let (session, waiter, stream) = xr_call("xrCreateSession", unsafe {
            instance.create_session::<xr::Vulkan>(system, &info)
        })?;
        let names: Vec<&str> = extensions.iter().map(String::as_str).collect();
        let input = XrInput::new(&instance, &session, opts.hands, &names)?;
        let set_busy = client_sync(&instance, &extensions);
        let outcome = XrOutcome {
            runtime,
            system: system_name,
            vulkan: match enable {
                Enable::Two => "XR_KHR_vulkan_enable2",
                Enable::One => "XR_KHR_vulkan_enable",
            }
            .into(),
            extensions,
            profile: None,
            swapchain: (0, 0, 0),
            frames: 0,
            focused_frames: 0,
            rendered_frames: 0,
            frame_times_ms: FrameTimes::default(),
            ended: String::new(),
            dumped: Vec::new(),
            validation: (0, 0),
            validation_messages: Vec::new(),
            mirror: None,
            depth_layer: false,
        };
        Ok(Xr {
            swapchain: None,
            mirror,
            input,
            stream,
            waiter,
            session,
            renderer,
            instance,
            system,
            blend,
            set_busy,
            busy: None,
            outcome,
        })
    }
}

/// A dispatchable Vulkan handle as the pointer OpenXR's headers declare.
fn raw_ptr<H: ash::vk::Handle>(h: H) -> *const std::ffi::c_void {
    h.as_raw() as usize as *const std::ffi::c_void
}

/// Opaque when offered, else the runtime's first blend mode.
fn pick_blend(
    instance: &xr::Instance,
    system: xr::SystemId,
) -> Result<xr::EnvironmentBlendMode, XrError> {
    let modes = xr_call(
        "xrEnumerateEnvironmentBlendModes",
        instance.enumerate_environment_blend_modes(system, VIEW_TYPE),
    )?;
    if modes.contains(&xr::EnvironmentBlendMode::OPAQUE) {
        return Ok(xr::EnvironmentBlendMode::OPAQUE);
    }
    modes
        .first()
        .copied()
        .ok_or_else(|| XrError::Unsupported("no environment blend mode for stereo views".into()))
}

/// The renderer needs Vulkan 1.3: within the runtime's supported range.
fn check_vulkan_version(instance: &xr::Instance, system: xr::SystemId) -> Result<(), XrError> {
    let req = xr_call(
        "xrGetVulkanGraphicsRequirements(2)KHR",
        instance.graphics_requirements::<xr::Vulkan>(system),
    )?;
    let want = xr::Version::new(1, 3, 0);
    if want < req.min_api_version_supported || want.major() > req.max_api_version_supported.major()
    {
        return Err(XrError::Unsupported(format!(
            "it supports Vulkan {} to {}, resect draws with Vulkan 1.3",
            req.min_api_version_supported, req.max_api_version_supported
        )));
    }
    Ok(())
}

/// Asks the runtime to end the session (it may have stopped running already).
fn request_exit(session: &xr::Session<xr::Vulkan>) -> Result<(), XrError> {
    match session.request_exit() {
        Ok(()) | Err(xr::sys::Result::ERROR_SESSION_NOT_RUNNING) => Ok(()),
        Err(result) => Err(XrError::Call {
            call: "xrRequestExitSession",
            result,
        }),
    }
}

/// Maps a frame call's loss results to leaving the loop; other errors stay errors.
fn frame_call<T>(call: &'static str, r: xr::Result<T>) -> Result<Result<T, Leave>, XrError> {
    match r {
        Ok(v) => Ok(Ok(v)),
        Err(xr::sys::Result::ERROR_SESSION_LOST) => Ok(Err(Leave::SessionLost)),
        Err(xr::sys::Result::ERROR_INSTANCE_LOST) => Ok(Err(Leave::InstanceLost)),
        Err(result) => Err(XrError::Call { call, result }),
    }
}

/// `?` for [`frame_call`]: returns the leave reason from the enclosing function.
macro_rules! frame_try {
    ($call:expr, $e:expr) => {
        match frame_call($call, $e)? {
            Ok(v) => v,
            Err(leave) => return Ok(Some(leave)),
        }
    };
}

/// A running session as the shared loop's frame target: `xrWaitFrame` paces the
/// frames, the OpenXR actions are the pose source, the swapchain shows the frames.
struct XrTarget<'a> {
    xr: &'a mut Xr,
    opts: &'a XrOptions,
    life: Lifecycle,
    events: xr::EventDataBuffer,
    exit_asked: bool,
    /// The frame begun by `next`: its predicted display time and index.
    begun: Option<(xr::FrameState, u64)>,
    /// Why the session ended, once it has.
    leave: Option<Leave>,
}

impl FrameTarget for XrTarget<'_> {
    type Source = XrInput;
    type Error = XrError;

    fn next(&mut self, client: &mut Client) -> Result<Tick, XrError> {
        if self.leave.is_none() {
            self.leave = self.begin_frame(client)?.err();
        }
        Ok(match (&self.leave, &self.begun) {
            (Some(_), _) => Tick::End,
            (None, Some((state, _))) => Tick::Frame {
                t: seconds(state.predicted_display_time),
                draw: state.should_render,
            },
            (None, None) => Tick::Wait,
        })
    }

    fn source(&mut self) -> &mut XrInput {
        &mut self.xr.input
    }

    fn show(
        &mut self,
        client: &Client,
        _input: &InputFrame,
        out: &FrameOut,
    ) -> Result<(), XrError> {
        let (state, index) = self.begun.take().expect("show follows a begun frame");
        self.leave = self.xr.end_frame(client, out, self.opts, state, index)?;
        Ok(())
    }
}

impl XrTarget<'_> {
    /// Polls events, follows the lifecycle and, while frames are due, waits for and
    /// begins the next one (`self.begun`). `Err(leave)` when the session ends.
    fn begin_frame(&mut self, client: &Client) -> Result<Result<(), Leave>, XrError> {
        let xr = &mut *self.xr;
        if let Some(leave) = xr.poll_events(&mut self.life, &mut self.events)? {
            return Ok(Err(leave));
        }
        xr.input.focused = self.life.input();
        if !self.life.frames() {
            std::thread::sleep(Duration::from_millis(5));
            return Ok(Ok(()));
        }
        if !self.exit_asked && self.opts.frames.is_some_and(|n| xr.outcome.frames >= n) {
            self.exit_asked = true;
            request_exit(&xr.session)?;
        }
        xr.report_busy(client);
        let state = match frame_call("xrWaitFrame", xr.waiter.wait())? {
            Ok(s) => s,
            Err(leave) => return Ok(Err(leave)),
        };
        if let Err(leave) = frame_call("xrBeginFrame", xr.stream.begin())? {
            return Ok(Err(leave));
        }
        let index = xr.outcome.frames;
        xr.outcome.frames += 1;
        self.begun = Some((state, index));
        Ok(Ok(()))
    }
}

impl Xr {
    /// Runs the shared frame loop on this session until it ends.
    fn frame_loop(&mut self, client: &mut Client, opts: &XrOptions) -> Result<Leave, XrError> {
        let mut target = XrTarget {
            xr: self,
            opts,
            life: Lifecycle::default(),
            events: xr::EventDataBuffer::new(),
            exit_asked: false,
            begun: None,
            leave: None,
        };
        let stats = run_frames(client, &mut target, &mut |_, _| {})?;
        let leave = target
            .leave
            .take()
            .expect("the loop ends when the session does");
        self.outcome.frame_times_ms = stats.times();
        Ok(leave)
    }

    /// Takes every pending event; returns why to leave, if one says so.
    fn poll_events(
        &mut self,
        life: &mut Lifecycle,
        events: &mut xr::EventDataBuffer,
    ) -> Result<Option<Leave>, XrError> {
        while let Some(event) = xr_call("xrPollEvent", self.instance.poll_event(events))? {
            let step = match event {
                xr::Event::SessionStateChanged(e) => {
                    let state = State::from_raw(e.state().into_raw());
                    tracing::info!("XR session state {state:?}");
                    life.on_state(state)
                }
                xr::Event::InstanceLossPending(_) => life.on_instance_loss(),
                xr::Event::EventsLost(e) => {
                    tracing::warn!("the runtime lost {} events", e.lost_event_count());
                    Step::None
                }
                // Other events (profile changes, space changes) need no action here.
                _ => Step::None,
            };
            match step {
                Step::None => {}
                Step::Begin => {
                    if let Err(leave) = frame_call("xrBeginSession", self.session.begin(VIEW_TYPE))?
                    {
                        return Ok(Some(leave));
                    }
                }
                Step::End => {
                    if let Err(leave) = frame_call("xrEndSession", self.session.end())? {
                        return Ok(Some(leave));
                    }
                }
                Step::Leave(leave) => return Ok(Some(leave)),
            }
        }
        Ok(None)
    }

    /// Tells the runtime whether jobs are in flight (only on change).
    fn report_busy(&mut self, client: &Client) {
        let busy = !(client.jobs_pending() == 0 && client.up_to_date());
        if self.busy == Some(busy) {
            return;
        }
        self.busy = Some(busy);
        if let Some(f) = self.set_busy {
            // SAFETY: the function of the enabled extension, on this instance's live session.
            let r = unsafe { f(self.session.as_raw(), busy.into()) };
            if r != xr::sys::Result::SUCCESS {
                tracing::warn!("xrSetClientBusyRESECT: {r}");
            }
        }
    }

    /// Ends a begun frame: counts it, sends the pulses the client asked for, draws
    /// both eyes when the runtime wants them, and submits.
    fn end_frame(
        &mut self,
        client: &Client,
        out: &FrameOut,
        opts: &XrOptions,
        state: xr::FrameState,
        index: u64,
    ) -> Result<Option<Leave>, XrError> {
        let time = state.predicted_display_time;
        if self.input.focused {
            self.outcome.focused_frames += 1;
            if self.outcome.profile.is_none() {
                self.outcome.profile = self.input.profile(&self.instance, opts.hands);
            }
        }
        for p in pulses(out) {
            self.input.pulse(p);
        }
        let views = if state.should_render {
            self.eye_views(client, time)?
        } else {
            None
        };
        let Some((eyes, xr_views)) = views else {
            frame_try!("xrEndFrame", self.stream.end(time, self.blend, &[]));
            return Ok(None);
        };
        let dump = opts
            .dump
            .as_ref()
            .filter(|(_, every)| *every > 0 && index.is_multiple_of(*every));
        if let Some(leave) = self.draw(
            client,
            out,
            &eyes,
            dump.map(|d| (&d.0, index, seconds(time))),
        )? {
            return Ok(Some(leave));
        }
        let sc = self.swapchain.as_ref().expect("drawn into the swapchain");
        let rect = xr::Rect2Di {
            offset: xr::Offset2Di { x: 0, y: 0 },
            extent: xr::Extent2Di {
                width: sc.width as i32,
                height: sc.height as i32,
            },
        };
        // Each eye's depth (same rectangle, its layer), chained to its view; they
        // outlive xrEndFrame below.
        let depth_infos: Vec<xr::sys::CompositionLayerDepthInfoKHR> = match &sc.depth {
            Some(d) => (0..2).map(|i| depth_info(d, i, rect)).collect(),
            None => Vec::new(),
        };
        let projection_views: Vec<_> = (0..2)
            .map(|i| {
                let view = xr::CompositionLayerProjectionView::new()
                    .pose(xr_views[i].pose)
                    .fov(xr_views[i].fov)
                    .sub_image(
                        xr::SwapchainSubImage::new()
                            .swapchain(&sc.handle)
                            .image_array_index(i as u32)
                            .image_rect(rect),
                    );
                match depth_infos.get(i) {
                    None => view,
                    Some(info) => {
                        let mut raw = view.into_raw();
                        raw.next = info as *const _ as *const std::ffi::c_void;
                        // SAFETY: the raw view is the builder's own with `next` set to
                        // a depth info of the enabled extension, which lives in
                        // `depth_infos` until after xrEndFrame; the swapchains it names
                        // outlive the call too.
                        unsafe { xr::CompositionLayerProjectionView::from_raw(raw) }
                    }
                }
            })
            .collect();
        let layer = xr::CompositionLayerProjection::new()
            .space(&self.input.stage)
            .views(&projection_views);
        frame_try!("xrEndFrame", self.stream.end(time, self.blend, &[&layer]));
        self.outcome.rendered_frames += 1;
        self.show_mirror(client, out, &xr_views[0])?;
        Ok(None)
    }

    /// Shows the left eye's view in the desktop mirror (after the frame went to the
    /// runtime, so the headset never waits for it), at the window's shape. Closing
    /// the window asks the runtime to end the session.
    fn show_mirror(
        &mut self,
        client: &Client,
        out: &FrameOut,
        left: &xr::View,
    ) -> Result<(), XrError> {
        let Some(window) = &mut self.mirror else {
            return Ok(());
        };
        let was_open = !window.closed();
        window.pump(&mut self.renderer)?;
        if window.closed() {
            if was_open {
                tracing::info!("the mirror window was closed: ending the session");
                request_exit(&self.session)?;
            }
            return Ok(());
        }
        let Some((width, height)) = window.begin_frame(&mut self.renderer)? else {
            return Ok(());
        };
        let eye = Fov {
            left: left.fov.angle_left,
            right: left.fov.angle_right,
            up: left.fov.angle_up,
            down: left.fov.angle_down,
        };
        let fov = fov_for_aspect(eye, width as f32 / height as f32);
        let view = eye_view(&pose_of(&left.pose), fov, &client.world_from_mesh());
        window.present(&mut self.renderer, &out.scene, Some(&[view]))?;
        Ok(())
    }

    /// Both eyes' views at `time`, or none when the runtime gives no usable views
    /// (e.g. the head is not tracked).
    fn eye_views(&self, client: &Client, time: xr::Time) -> Result<Option<EyeViews>, XrError> {
        let (flags, views) = match self
            .session
            .locate_views(VIEW_TYPE, time, &self.input.stage)
        {
            Ok(v) => v,
            Err(xr::sys::Result::ERROR_SESSION_LOST) => return Ok(None),
            Err(result) => {
                return Err(XrError::Call {
                    call: "xrLocateViews",
                    result,
                })
            }
        };
        let need = xr::ViewStateFlags::POSITION_VALID | xr::ViewStateFlags::ORIENTATION_VALID;
        if views.len() != 2 || !flags.contains(need) {
            return Ok(None);
        }
        let wfm = client.world_from_mesh();
        let mut eyes = [EyeView {
            clip_from_world: glam::Mat4::IDENTITY,
            eye: glam::Vec3::ZERO,
        }; 2];
        for (eye, v) in eyes.iter_mut().zip(&views) {
            let fov = Fov {
                left: v.fov.angle_left,
                right: v.fov.angle_right,
                up: v.fov.angle_up,
                down: v.fov.angle_down,
            };
            if !fov_usable(&fov) {
                return Ok(None);
            }
            *eye = eye_view(&pose_of(&v.pose), fov, &wfm);
        }
        Ok(Some((eyes, views)))
    }
}

/// Eye `eye`'s depth sub-image: the renderer's depth is 0 at [`NEAR_M`] and 1 at
/// [`FAR_M`] (and where nothing is drawn).
fn depth_info(
    d: &DepthSwapchain,
    eye: usize,
    rect: xr::Rect2Di,
) -> xr::sys::CompositionLayerDepthInfoKHR {
    xr::sys::CompositionLayerDepthInfoKHR {
        ty: xr::sys::CompositionLayerDepthInfoKHR::TYPE,
        next: std::ptr::null(),
        sub_image: xr::sys::SwapchainSubImage {
            swapchain: d.handle.as_raw(),
            image_rect: rect,
            image_array_index: eye as u32,
        },
        min_depth: 0.0,
        max_depth: 1.0,
        near_z: NEAR_M,
        far_z: FAR_M,
    }
}

/// Both eyes as the renderer and as the runtime see them.
type EyeViews = ([EyeView; 2], Vec<xr::View>);

/// The pulses a frame asks for.
fn pulses(out: &FrameOut) -> Vec<Pulse> {
    let mut p = Vec::new();
    if out.grab_began {
        p.push(Pulse::Grab);
    }
    if out.panel_clicked {
        p.push(Pulse::PanelClick);
    }
    p
}

/// Swapchain formats resect prefers: UNORM (the renderer writes display-ready values).
const PREFERRED_FORMATS: [u32; 2] = [
    37, // VK_FORMAT_R8G8B8A8_UNORM
    44, // VK_FORMAT_B8G8R8A8_UNORM
];

/// sRGB formats the renderer can also fill (values would be encoded twice: too bright).
const SRGB_FORMATS: [u32; 2] = [43, 50];

impl Xr {
    /// The swapchain, made at the first drawn frame.
    fn swapchain(&mut self) -> Result<&Swapchain, XrError> {
        if self.swapchain.is_none() {
            self.swapchain = Some(self.make_swapchain()?);
        }
        Ok(self.swapchain.as_ref().expect("just made"))
    }

    fn make_swapchain(&mut self) -> Result<Swapchain, XrError> {
        let formats = xr_call(
            "xrEnumerateSwapchainFormats",
            self.session.enumerate_swapchain_formats(),
        )?;
        let usable = |f: &&u32| self.renderer.can_blit_into(**f as i32);
        let format = PREFERRED_FORMATS
            .iter()
            .find(|f| formats.contains(f))
            .filter(usable)
            .or_else(|| SRGB_FORMATS.iter().find(|f| formats.contains(f)).filter(usable))
            .copied()
            .ok_or_else(|| {
                XrError::Unsupported(format!(
                    "none of its swapchain formats {formats:?} is an 8-bit RGBA format the renderer can fill"
                ))
            })?;
        if SRGB_FORMATS.contains(&format) {
            tracing::warn!("the runtime offers only an sRGB swapchain (VkFormat {format}): colours will look too bright");
        }
        let views = xr_call(
            "xrEnumerateViewConfigurationViews",
            self.instance
                .enumerate_view_configuration_views(self.system, VIEW_TYPE),
        )?;
        let (width, height) = match views.first() {
            Some(v) if views.len() == 2 => (
                v.recommended_image_rect_width,
                v.recommended_image_rect_height,
            ),
            _ => {
                return Err(XrError::Unsupported(format!(
                    "{} views in the stereo configuration",
                    views.len()
                )))
            }
        };
        let usage = xr::SwapchainUsageFlags::COLOR_ATTACHMENT
            | xr::SwapchainUsageFlags::TRANSFER_DST
            | xr::SwapchainUsageFlags::TRANSFER_SRC;
        let handle = self.create_swapchain(format, usage, (width, height))?;
        let images = xr_call("xrEnumerateSwapchainImages", handle.enumerate_images())?;
        // SAFETY: the images are the swapchain's, made by the runtime on the renderer's
        // device with the size, format, two layers and usages asked for above; they
        // live as long as `handle`, which is kept beside the target and dropped after
        // the renderer went idle (Xr's Drop).
        let target = unsafe {
            ExternalTarget::from_raw(&self.renderer, &images, format as i32, width, height, 2)
        }?;
        tracing::info!(
            "swapchain: {} images of {width}×{height}×2, VkFormat {format}",
            images.len()
        );
        self.outcome.swapchain = (i64::from(format), width, height);
        let depth = self.make_depth_swapchain(&formats, (width, height))?;
        self.outcome.depth_layer = depth.is_some();
        Ok(Swapchain {
            target,
            handle,
            format: i64::from(format),
            width,
            height,
            depth,
        })
    }

    /// A stereo swapchain of `format` and `size`.
    fn create_swapchain(
        &self,
        format: u32,
        usage_flags: xr::SwapchainUsageFlags,
        (width, height): (u32, u32),
    ) -> Result<xr::Swapchain<xr::Vulkan>, XrError> {
        xr_call(
            "xrCreateSwapchain",
            self.session.create_swapchain(&xr::SwapchainCreateInfo {
                create_flags: xr::SwapchainCreateFlags::EMPTY,
                usage_flags,
                format,
                sample_count: 1,
                width,
                height,
                face_count: 1,
                array_size: 2,
                mip_count: 1,
            }),
        )
    }

    /// The depth swapchain, when the runtime takes depth layers
    /// (`XR_KHR_composition_layer_depth` enabled) in the renderer's depth format.
    fn make_depth_swapchain(
        &self,
        formats: &[u32],
        size: (u32, u32),
    ) -> Result<Option<DepthSwapchain>, XrError> {
        let enabled = self
            .outcome
            .extensions
            .iter()
            .any(|e| e == "XR_KHR_composition_layer_depth");
        if !enabled || !formats.contains(&DEPTH_FORMAT) {
            return Ok(None);
        }
        let usage = xr::SwapchainUsageFlags::DEPTH_STENCIL_ATTACHMENT
            | xr::SwapchainUsageFlags::TRANSFER_DST;
        let handle = self.create_swapchain(DEPTH_FORMAT, usage, size)?;
        let images = xr_call("xrEnumerateSwapchainImages", handle.enumerate_images())?;
        // SAFETY: as for the colour swapchain: the runtime's images on the renderer's
        // device, D32_SFLOAT, of this size with two layers and TRANSFER_DST usage,
        // kept alive beside `handle` until the renderer went idle.
        let target = unsafe {
            ExternalTarget::depth_from_raw(&images, DEPTH_FORMAT as i32, size.0, size.1, 2)
        }?;
        tracing::info!("depth swapchain: {} images, D32_SFLOAT", images.len());
        Ok(Some(DepthSwapchain { target, handle }))
    }

    /// Acquires an image, draws both eyes into it (and reads it back when dumping),
    /// and releases it.
    fn draw(
        &mut self,
        client: &Client,
        out: &FrameOut,
        eyes: &[EyeView; 2],
        dump: Option<(&PathBuf, u64, f64)>,
    ) -> Result<Option<Leave>, XrError> {
        self.swapchain()?;
        let sc = self.swapchain.as_mut().expect("made above");
        let index = frame_try!("xrAcquireSwapchainImage", sc.handle.acquire_image());
        frame_try!(
            "xrWaitSwapchainImage",
            sc.handle.wait_image(xr::Duration::INFINITE)
        );
        let depth_index = match &mut sc.depth {
            Some(d) => {
                let i = frame_try!("xrAcquireSwapchainImage", d.handle.acquire_image());
                frame_try!(
                    "xrWaitSwapchainImage",
                    d.handle.wait_image(xr::Duration::INFINITE)
                );
                Some(i as usize)
            }
            None => None,
        };
        let depth = sc
            .depth
            .as_ref()
            .zip(depth_index)
            .map(|(d, i)| (&d.target, i));
        let drawn = self
            .renderer
            .render_external_with_depth(&out.scene, &sc.target, index as usize, eyes, depth)
            .map_err(XrError::from);
        let dumped = match (&drawn, dump) {
            (Ok(()), Some((dir, frame, t))) => Some(dump_frame(
                &mut self.renderer,
                sc,
                index as usize,
                client,
                out,
                eyes,
                (dir, frame, t),
            )),
            _ => None,
        };
        // Released even when drawing failed: the runtime's image order must hold.
        frame_try!("xrReleaseSwapchainImage", sc.handle.release_image());
        if let Some(d) = &mut sc.depth {
            frame_try!("xrReleaseSwapchainImage", d.handle.release_image());
        }
        drawn?;
        if let Some(d) = dumped {
            self.outcome.dumped.push(d?);
        }
        Ok(None)
    }
}

/// Reads both layers of the image just drawn, writes them as PNG, and counts each
/// eye's region pixels in an id buffer drawn with the same views.
fn dump_frame(
    renderer: &mut Renderer,
    sc: &Swapchain,
    index: usize,
    client: &Client,
    out: &FrameOut,
    eyes: &[EyeView; 2],
    (dir, frame, t): (&PathBuf, u64, f64),
) -> Result<XrDumpedFrame, XrError> {
    let ids = renderer.render_stereo_offscreen(&out.scene, *eyes, sc.width, sc.height)?;
    let mut dumped = Vec::new();
    for (layer, id_frame) in ids.into_iter().enumerate() {
        let mut rgba = sc.target.read_layer(renderer, index, layer as u32)?;
        if sc.format == 44 || sc.format == 50 {
            // BGRA: the PNG wants RGBA.
            for px in rgba.chunks_exact_mut(4) {
                px.swap(0, 2);
            }
        }
        let name = format!("xr_{frame:05}_{}.png", ["left", "right"][layer]);
        let submitted = Frame {
            width: sc.width,
            height: sc.height,
            rgba,
            ids: Vec::new(),
        };
        let path = dir.join(&name);
        submitted.save_png(&path)?;
        let counts = region_counts(client, &id_frame);
        dumped.push(EyeDump {
            file: name,
            region_pixels: counts.region_pixels,
            hidden: counts.hidden,
            tool_pixels: counts.tool_pixels,
        });
    }
    Ok(XrDumpedFrame {
        frame,
        t,
        eyes: dumped,
    })
}

/// Whether an OpenXR runtime is active with a headset: `Ok(runtime name and
/// version)`, or why not. Creates and destroys an instance; starts no session.
pub fn probe() -> Result<String, String> {
    let entry = loader().map_err(|e| e.to_string())?;
    let instance = entry
        .create_instance(&APP, &xr::ExtensionSet::default(), &[], &())
        .map_err(|e| format!("xrCreateInstance: {e}"))?;
    let props = instance
        .properties()
        .map_err(|e| format!("xrGetInstanceProperties: {e}"))?;
    instance
        .system(xr::FormFactor::HEAD_MOUNTED_DISPLAY)
        .map_err(|e| format!("{}: no headset ({e})", props.runtime_name))?;
    Ok(format!("{} {}", props.runtime_name, props.runtime_version))
}

/// In-process tests on the strict test runtime (tools/xr-sim linked in, no loader).
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_instance_takes_every_extension_resect_uses_that_the_runtime_offers() {
        // SAFETY: xr-sim's xrGetInstanceProcAddr follows the specification.
        let entry = unsafe {
            xr::Entry::from_get_instance_proc_addr(xr_sim::get_instance_proc_addr(), &())
        }
        .unwrap();
        let (instance, enable, names) = create_instance(&entry).unwrap();
        assert_eq!(enable, Enable::Two, "enable2 is preferred when offered");
        for wanted in [
            "XR_KHR_vulkan_enable2",
            "XR_KHR_composition_layer_depth",
            "XR_LOGITECH_mx_ink_stylus_interaction",
            CLIENT_SYNC_EXTENSION,
        ] {
            assert!(
                names.iter().any(|n| n == wanted),
                "{wanted} not in {names:?}"
            );
        }
        assert!(
            !names.iter().any(|n| n == "XR_KHR_vulkan_enable"),
            "{names:?}"
        );
        // The handshake's function is found on that instance, and only when enabled.
        assert!(client_sync(&instance, &names).is_some());
        assert!(client_sync(&instance, &[]).is_none());
    }
}
