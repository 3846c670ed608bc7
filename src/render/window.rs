//! Desktop window mode: winit 0.30 + a Vulkan swapchain, on X11 or Wayland.
//!
//! winit picks the backend at run time (Wayland when `WAYLAND_DISPLAY` is set, else
//! X11; libwayland is dlopened, so there is no link dependency). The instance
//! extensions come from the event loop's display handle ([`surface_extensions`]:
//! `VK_KHR_surface` plus `VK_KHR_xlib_surface`, `_xcb_surface` or `_wayland_surface`),
//! and ash-window creates the matching surface.
//!
//! Frames are rendered into the offscreen target as usual and blitted into the
//! acquired swapchain image, so the window shows exactly what headless mode writes.
//! Two frames are in flight: the renderer's frame slots each own an acquire semaphore,
//! each swapchain image a "rendered" semaphore that its present waits on. The swapchain
//! is recreated on `Resized`, `SUBOPTIMAL` and `OUT_OF_DATE` (after waiting for the
//! GPU), so it survives resizes. On Wayland the swapchain uses MAILBOX where offered
//! ([`present_mode_inner`]): FIFO would block the loop while the window is hidden. A
//! minimised window (or a surface of zero extent) gets
//! no swapchain and no frames ([`frame_action_inner`]); the loop then polls its size
//! every [`MINIMIZED_POLL`] and recreates the swapchain once it has an area again.

use std::path::PathBuf;
use std::time::Duration;

use ash::vk;
use raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::platform::pump_events::{EventLoopExtPumpEvents, PumpStatus};
use winit::window::{Window, WindowId};

use super::{
    EyeView, Output, RenderError, Renderer, RendererOptions, Scene, ValidationReport, VkResultExt,
};

/// Options of a desktop window.
#[derive(Clone, Debug)]
pub struct WindowOptions {
    /// Window title.
    pub title: String,
    /// Initial inner size in pixels.
    pub width: u32,
    /// Initial inner height in pixels.
    pub height: u32,
    /// Device selection and validation.
    pub renderer: RendererOptions,
}

impl Default for WindowOptions {
    fn default() -> Self {
        WindowOptions {
            title: "resect".into(),
            width: 1280,
            height: 800,
            renderer: RendererOptions::default(),
        }
    }
}

/// What the scene provider learns about the frame it is asked for.
pub struct FrameInfo<'a> {
    /// Frame number, from 0.
    pub index: u64,
    /// Current swapchain size.
    pub width: u32,
    /// Current swapchain height.
    pub height: u32,
    /// The window (to request a size, set the title, read the scale factor).
    pub window: &'a Window,
}

/// Supplies the scene of each frame of [`run_window`] and sees the window's events.
pub trait SceneProvider {
    /// The scene to draw, or `None` to close the window and return from [`run_window`].
    fn next_frame(&mut self, info: &FrameInfo<'_>) -> Option<&Scene>;

    /// Called for every window event before the window handles it (mouse, keys).
    fn window_event(&mut self, _window: &Window, _event: &WindowEvent) {}

    /// Called instead of [`SceneProvider::next_frame`] while the window cannot be
    /// drawn (minimised or zero area), about every [`MINIMIZED_POLL`].
    fn skipped_frame(&mut self, _window: &Window) {}
}

/// Counters of a window's life.
#[derive(Clone, Debug, Default)]
pub struct WindowStats {
    /// Frames presented.
    pub frames: u64,
    /// Frames skipped because the window was minimised or had zero area.
    pub skipped: u64,
    /// Times the swapchain was (re)created, including the first.
    pub swapchains_created: u32,
    /// Size of the last swapchain.
    pub last_size: (u32, u32),
    /// The display kind winit chose: `"wayland"`, `"xlib"`, `"xcb"` or `"other"`.
    pub platform: &'static str,
    /// Validation messages (all zero unless the layer is on).
    pub validation: ValidationReport,
}

/// A desktop window driven frame by frame by its caller (the shared frame loop, or
/// [`run_window`]): [`DesktopWindow::pump`] takes the window's events,
/// [`DesktopWindow::begin_frame`] readies the swapchain and says whether the window
/// can be drawn, [`DesktopWindow::present`] draws a scene into it. The renderer is the
/// caller's, made with [`DesktopWindow::instance_extensions`] and `VK_KHR_swapchain`
/// (its own, or an OpenXR runtime's when the window mirrors an eye); the window must
/// be [closed](DesktopWindow::close) with the same renderer before that is dropped.
pub struct DesktopWindow {
    event_loop: EventLoop<()>,
    state: WindowState,
}

/// The window's side of the event loop.
struct WindowState {
    options: WindowOptions,
    display: raw_window_handle::RawDisplayHandle,
    extensions: &'static [*const std::ffi::c_char],
    window: Option<Window>,
    surface: Option<SurfaceState>,
    error: Option<RenderError>,
    stats: WindowStats,
    /// The swapchain is stale: a resize, `SUBOPTIMAL`, `OUT_OF_DATE` or a skipped frame.
    resized: bool,
    /// The last frame was skipped (minimised): the next pump waits a little.
    skipping: bool,
    /// Events since the last pump.
    events: Vec<WindowEvent>,
    /// The user closed the window (or the event loop ended).
    closed: bool,
}

/// The event loop's callbacks during one pump, with the renderer the surface is made on.
struct Pump<'a> {
    state: &'a mut WindowState,
    renderer: &'a mut Renderer,
}

impl DesktopWindow {
    /// Connects to the display (`WAYLAND_DISPLAY`, else `DISPLAY`). The window itself
    /// opens at the first [`DesktopWindow::pump`]. winit allows one event loop per
    /// process: open one window per process.
    pub fn connect(options: WindowOptions) -> Result<DesktopWindow, RenderError> {
        // X11's and Wayland's `with_any_thread` set the same flag; one call covers both.
        use winit::platform::x11::EventLoopBuilderExtX11;
        let event_loop = EventLoop::builder()
            .with_any_thread(true)
            .build()
            .map_err(|e| RenderError::Window {
                detail: format!("cannot open the display: {e}"),
            })?;
        let display = event_loop
            .display_handle()
            .map_err(|e| RenderError::Window {
                detail: format!("no display handle: {e}"),
            })?
            .as_raw();
        let extensions = surface_extensions(display)?;
        let platform = match display {
            raw_window_handle::RawDisplayHandle::Wayland(_) => "wayland",
            raw_window_handle::RawDisplayHandle::Xlib(_) => "xlib",
            raw_window_handle::RawDisplayHandle::Xcb(_) => "xcb",
            _ => "other",
        };
        Ok(DesktopWindow {
            event_loop,
            state: WindowState {
                options,
                display,
                extensions,
                window: None,
                surface: None,
                error: None,
                stats: WindowStats {
                    platform,
                    ..WindowStats::default()
                },
                resized: false,
                skipping: false,
                events: Vec::new(),
                closed: false,
            },
        })
    }

    /// The instance extensions the renderer needs for this window's surface.
    pub fn instance_extensions(&self) -> &'static [*const std::ffi::c_char] {
        self.state.extensions
    }

    /// A renderer of its own for this window.
    pub fn renderer(&self) -> Result<Renderer, RenderError> {
        Renderer::with_extensions(&self.state.options.renderer, self.state.extensions, true)
    }

    /// Handles the window's pending events (opening the window at the first call)
    /// and returns them. While the window is minimised this waits up to
    /// [`MINIMIZED_POLL`] for one, so a skipping caller does not spin.
    pub fn pump(&mut self, renderer: &mut Renderer) -> Result<Vec<WindowEvent>, RenderError> {
        let timeout = if self.state.skipping {
            MINIMIZED_POLL
        } else {
            Duration::ZERO
        };
        let mut pump = Pump {
            state: &mut self.state,
            renderer,
        };
        if let PumpStatus::Exit(_) = self.event_loop.pump_app_events(Some(timeout), &mut pump) {
            self.state.closed = true;
        }
        if let Some(e) = self.state.error.take() {
            return Err(e);
        }
        Ok(std::mem::take(&mut self.state.events))
    }

    /// Whether the user closed the window.
    pub fn closed(&self) -> bool {
        self.state.closed
    }

    /// The window, once open.
    pub fn window(&self) -> Option<&Window> {
        self.state.window.as_ref()
    }

    /// The counters so far.
    pub fn stats(&self) -> &WindowStats {
        &self.state.stats
    }

    /// Readies the swapchain for a frame: `Some(size)` to draw at, or `None` when the
    /// window cannot be drawn now (minimised, no area, not open yet; counted skipped).
    pub fn begin_frame(
        &mut self,
        renderer: &mut Renderer,
    ) -> Result<Option<(u32, u32)>, RenderError> {
        self.state.begin_frame(renderer)
    }

    /// Draws `scene` (with `views`, or its own camera at the window's aspect) into the
    /// window and presents it, after [`DesktopWindow::begin_frame`] gave a size.
    pub fn present(
        &mut self,
        renderer: &mut Renderer,
        scene: &Scene,
        views: Option<&[EyeView]>,
    ) -> Result<(), RenderError> {
        self.state.present(renderer, scene, views)
    }

    /// Destroys the surface (before the window and before `renderer`'s device) and
    /// returns the counters, with `renderer`'s validation report.
    pub fn close(mut self, renderer: &mut Renderer) -> WindowStats {
        self.state.destroy_surface(renderer);
        self.state.stats.validation = renderer.validation_report();
        self.state.stats.clone()
    }
}

/// Opens a window and draws `provider`'s scenes until it returns `None` or the window is
/// closed, on a renderer of its own. Needs a display (`DISPLAY` for X11). Once per
/// process (winit allows one event loop); it may run on any thread.
pub fn run_window(
    options: WindowOptions,
    provider: &mut dyn SceneProvider,
) -> Result<WindowStats, RenderError> {
    let mut window = DesktopWindow::connect(options)?;
    let mut renderer = window.renderer()?;
    let result = drive(&mut window, &mut renderer, provider);
    let stats = window.close(&mut renderer);
    result.map(|()| stats)
}

/// [`run_window`]'s frames.
fn drive(
    window: &mut DesktopWindow,
    renderer: &mut Renderer,
    provider: &mut dyn SceneProvider,
) -> Result<(), RenderError> {
    loop {
        let events = window.pump(renderer)?;
        if let Some(w) = window.window() {
            for e in &events {
                provider.window_event(w, e);
            }
        }
        if window.closed() {
            return Ok(());
        }
        let Some((width, height)) = window.begin_frame(renderer)? else {
            if let Some(w) = window.window() {
                provider.skipped_frame(w);
            }
            continue;
        };
        let Some(w) = window.window() else { continue };
        let info = FrameInfo {
            index: window.stats().frames,
            width,
            height,
            window: w,
        };
        let Some(scene) = provider.next_frame(&info) else {
            return Ok(());
        };
        window.present(renderer, scene, None)?;
    }
}

/// Instance extensions a surface on `display` needs: `VK_KHR_surface` and the
/// platform's surface extension (Xlib, XCB or Wayland). Other platforms are an error
/// that names the handle.
pub(crate) fn surface_extensions(
    display: raw_window_handle::RawDisplayHandle,
) -> Result<&'static [*const std::ffi::c_char], RenderError> {
    ash_window::enumerate_required_extensions(display).map_err(|e| RenderError::Window {
        detail: format!("no Vulkan surface extension for the display {display:?}: {e}"),
    })
}

/// The present mode for a swapchain on `platform` given the surface's `modes`. FIFO
/// (always offered) everywhere except Wayland, where a compositor sends no frame
/// callbacks to a minimised (hidden) window and Mesa's FIFO then blocks the present,
/// and with it the whole frame loop, until the window is shown again; MAILBOX never
/// blocks, so there it is preferred when offered.
pub(crate) fn present_mode_inner(
    platform: &str,
    modes: &[vk::PresentModeKHR],
) -> vk::PresentModeKHR {
    if platform == "wayland" && modes.contains(&vk::PresentModeKHR::MAILBOX) {
        vk::PresentModeKHR::MAILBOX
    } else {
        vk::PresentModeKHR::FIFO
    }
}

/// How often a minimised window checks whether it can draw again.
pub const MINIMIZED_POLL: Duration = Duration::from_millis(50);

/// What the window loop does at a redraw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FrameAction {
    /// Draw nothing: the window is minimised or has no area. No swapchain is created
    /// (a zero extent is invalid for one).
    Skip,
    /// (Re)create the swapchain at `extent`, then draw.
    Recreate,
    /// Draw into the current swapchain.
    Draw,
}

/// The decision behind [`FrameAction`], from plain values: the window's current
/// `extent` (zero when minimised), whether it reports being `minimized`, whether a
/// swapchain exists and whether it is `stale`.
pub(crate) fn frame_action_inner(
    extent: (u32, u32),
    minimized: bool,
    has_swapchain: bool,
    stale: bool,
) -> FrameAction {
    if minimized || extent.0 == 0 || extent.1 == 0 {
        FrameAction::Skip
    } else if !has_swapchain || stale {
        FrameAction::Recreate
    } else {
        FrameAction::Draw
    }
}

/// The window's surface and swapchain with their synchronisation objects.
struct SurfaceState {
    surface_loader: ash::khr::surface::Instance,
    swapchain_loader: ash::khr::swapchain::Device,
    surface: vk::SurfaceKHR,
    swapchain: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    extent: vk::Extent2D,
    /// The window's inner size the swapchain was made for. Wayland lets the client pick
    /// the extent and may apply `request_inner_size` without a `Resized` event, so a
    /// different inner size makes the swapchain stale too.
    made_for: (u32, u32),
    /// One per frame slot: signalled by acquire, waited by that slot's submit.
    acquired: Vec<vk::Semaphore>,
    /// One per swapchain image: signalled by the submit, waited by the present. Kept
    /// (and only grown) across recreations, since a present has no fence to wait on.
    rendered: Vec<vk::Semaphore>,
}

impl WindowState {
    /// Opens the window and its surface.
    fn open(
        &mut self,
        event_loop: &ActiveEventLoop,
        renderer: &Renderer,
    ) -> Result<(), RenderError> {
        let attributes = Window::default_attributes()
            .with_title(self.options.title.clone())
            .with_inner_size(winit::dpi::PhysicalSize::new(
                self.options.width.max(1),
                self.options.height.max(1),
            ));
        let window = event_loop
            .create_window(attributes)
            .map_err(|e| RenderError::Window {
                detail: format!("cannot create the window: {e}"),
            })?;
        self.surface = Some(self.create_surface(renderer, &window)?);
        self.window = Some(window);
        Ok(())
    }

    fn create_surface(
        &self,
        renderer: &Renderer,
        window: &Window,
    ) -> Result<SurfaceState, RenderError> {
        let gpu = &renderer.gpu;
        let window_handle = window
            .window_handle()
            .map_err(|e| RenderError::Window {
                detail: format!("no window handle: {e}"),
            })?
            .as_raw();
        // SAFETY: the display and window handles come from the live event loop and
        // window; the surface is destroyed (destroy_surface) before the window drops.
        let surface = unsafe {
            ash_window::create_surface(&gpu.entry, &gpu.instance, self.display, window_handle, None)
        }
        .vk("vkCreate*SurfaceKHR")?;
        let surface_loader = ash::khr::surface::Instance::new(&gpu.entry, &gpu.instance);
        let swapchain_loader = ash::khr::swapchain::Device::new(&gpu.instance, &gpu.device);
        let mut state = SurfaceState {
            surface_loader,
            swapchain_loader,
            surface,
            swapchain: vk::SwapchainKHR::null(),
            images: Vec::new(),
            extent: vk::Extent2D::default(),
            made_for: (0, 0),
            acquired: Vec::new(),
            rendered: Vec::new(),
        };
        // SAFETY: physical device and surface are live; the queue family is the
        // renderer's graphics family.
        let supported = unsafe {
            state.surface_loader.get_physical_device_surface_support(
                gpu.physical,
                gpu.queue_family,
                surface,
            )
        };
        let semaphores = (0..renderer.slots.len())
            .map(|_| {
                // SAFETY: plain semaphore creation on a live device.
                unsafe {
                    gpu.device
                        .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
                }
                .vk("vkCreateSemaphore")
            })
            .collect::<Result<Vec<_>, _>>();
        let checked = match (supported, semaphores) {
            (Ok(true), Ok(sems)) => {
                state.acquired = sems;
                Ok(())
            }
            (Ok(false), Ok(sems)) => {
                state.acquired = sems;
                Err(RenderError::Window {
                    detail: "the device's graphics queue cannot present to this window".into(),
                })
            }
            (Err(e), sems) => {
                state.acquired = sems.unwrap_or_default();
                Err(RenderError::Vulkan {
                    call: "vkGetPhysicalDeviceSurfaceSupportKHR",
                    result: e,
                })
            }
            (_, Err(e)) => Err(e),
        };
        if let Err(e) = checked {
            state.destroy(renderer);
            return Err(e);
        }
        Ok(state)
    }

    /// (Re)creates the swapchain at the window's current size. Returns false when the
    /// window has zero area (minimised): nothing to draw.
    fn recreate_swapchain(&mut self, renderer: &mut Renderer) -> Result<bool, RenderError> {
        let (Some(window), Some(state)) = (&self.window, &mut self.surface) else {
            return Ok(false);
        };
        let size = window.inner_size();
        if size.width == 0 || size.height == 0 {
            return Ok(false);
        }
        renderer.wait_idle()?;
        let gpu = &renderer.gpu;
        // SAFETY: live physical device and surface.
        let caps = unsafe {
            state
                .surface_loader
                .get_physical_device_surface_capabilities(gpu.physical, state.surface)
        }
        .vk("vkGetPhysicalDeviceSurfaceCapabilitiesKHR")?;
        // SAFETY: as above.
        let formats = unsafe {
            state
                .surface_loader
                .get_physical_device_surface_formats(gpu.physical, state.surface)
        }
        .vk("vkGetPhysicalDeviceSurfaceFormatsKHR")?;
        // The offscreen image is UNORM; a UNORM swapchain shows the same bytes.
        let format = formats
            .iter()
            .find(|f| f.format == vk::Format::B8G8R8A8_UNORM)
            .or_else(|| {
                formats
                    .iter()
                    .find(|f| f.format == vk::Format::R8G8B8A8_UNORM)
            })
            .or(formats.first())
            .copied()
            .ok_or_else(|| RenderError::Window {
                detail: "the surface offers no formats".into(),
            })?;
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST)
        {
            return Err(RenderError::Window {
                detail: "swapchain images cannot be blit targets (no TRANSFER_DST)".into(),
            });
        }
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: size
                    .width
                    .clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: size
                    .height
                    .clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 {
            return Ok(false);
        }
        // SAFETY: as above.
        let modes = unsafe {
            state
                .surface_loader
                .get_physical_device_surface_present_modes(gpu.physical, state.surface)
        }
        .vk("vkGetPhysicalDeviceSurfacePresentModesKHR")?;
        let present_mode = present_mode_inner(self.stats.platform, &modes);
        let mut image_count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            image_count = image_count.min(caps.max_image_count);
        }
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(state.surface)
            .min_image_count(image_count)
            .image_format(format.format)
            .image_color_space(format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(present_mode)
            .clipped(true)
            .old_swapchain(state.swapchain);
        // SAFETY: the device is idle, so the old swapchain's images are not in use;
        // info is valid for the surface's capabilities queried above.
        let swapchain = unsafe { state.swapchain_loader.create_swapchain(&info, None) }
            .vk("vkCreateSwapchainKHR")?;
        // SAFETY: idle device; the old swapchain was retired by the creation above.
        unsafe {
            state
                .swapchain_loader
                .destroy_swapchain(state.swapchain, None)
        };
        state.swapchain = swapchain;
        // SAFETY: swapchain is live.
        state.images = unsafe { state.swapchain_loader.get_swapchain_images(swapchain) }
            .vk("vkGetSwapchainImagesKHR")?;
        while state.rendered.len() < state.images.len() {
            // SAFETY: plain semaphore creation.
            let semaphore = unsafe {
                gpu.device
                    .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
            }
            .vk("vkCreateSemaphore")?;
            state.rendered.push(semaphore);
        }
        state.extent = extent;
        state.made_for = (size.width, size.height);
        self.stats.swapchains_created += 1;
        self.stats.last_size = (extent.width, extent.height);
        self.resized = false;
        Ok(true)
    }

    /// Notes a frame that drew nothing; the swapchain is recreated before the next
    /// frame that can draw (its extent may have changed meanwhile).
    fn skip(&mut self) {
        self.stats.skipped += 1;
        self.resized = true;
        self.skipping = true;
    }

    /// See [`DesktopWindow::begin_frame`].
    fn begin_frame(&mut self, renderer: &mut Renderer) -> Result<Option<(u32, u32)>, RenderError> {
        let (Some(window), Some(state)) = (&self.window, &self.surface) else {
            return Ok(None);
        };
        let size = window.inner_size();
        let action = frame_action_inner(
            (size.width, size.height),
            window.is_minimized() == Some(true),
            state.swapchain != vk::SwapchainKHR::null(),
            self.resized || state.made_for != (size.width, size.height),
        );
        match action {
            FrameAction::Skip => {
                self.skip();
                return Ok(None);
            }
            // The surface itself may still report a zero extent (minimised on some
            // platforms): then nothing is created and the frame is skipped too.
            FrameAction::Recreate if !self.recreate_swapchain(renderer)? => {
                self.skip();
                return Ok(None);
            }
            FrameAction::Recreate | FrameAction::Draw => self.skipping = false,
        }
        Ok(self
            .surface
            .as_ref()
            .map(|s| (s.extent.width, s.extent.height)))
    }

    /// See [`DesktopWindow::present`].
    fn present(
        &mut self,
        renderer: &mut Renderer,
        scene: &Scene,
        views: Option<&[EyeView]>,
    ) -> Result<(), RenderError> {
        let Some(state) = &self.surface else {
            return Ok(());
        };
        if state.swapchain == vk::SwapchainKHR::null() {
            return Ok(());
        }
        let extent = state.extent;
        // Upload and validate first: once an image is acquired it must be presented.
        let own = [scene
            .camera
            .eye_view(extent.width as f32 / extent.height as f32)];
        let views = views.unwrap_or(&own);
        let plan = renderer.prepare_frame_view(scene, extent.width, extent.height, views)?;
        let acquired = state.acquired[plan.slot_index];
        // SAFETY: the slot's fence was waited in prepare_frame, so the previous submit
        // that waited on `acquired` is complete and the semaphore is unsignalled.
        let acquire = unsafe {
            state.swapchain_loader.acquire_next_image(
                state.swapchain,
                u64::MAX,
                acquired,
                vk::Fence::null(),
            )
        };
        let image_index = match acquire {
            Ok((index, suboptimal)) => {
                self.resized |= suboptimal;
                index
            }
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.resized = true;
                renderer.abandon(plan);
                return Ok(());
            }
            Err(e) => {
                renderer.abandon(plan);
                return Err(RenderError::Vulkan {
                    call: "vkAcquireNextImageKHR",
                    result: e,
                });
            }
        };
        let image = state.images[image_index as usize];
        let rendered = state.rendered[image_index as usize];
        renderer.record(&plan, &Output::Present { image, extent })?;
        renderer.submit(
            &plan,
            Some((acquired, vk::PipelineStageFlags2::BLIT)),
            Some(rendered),
        )?;
        let swapchains = [state.swapchain];
        let indices = [image_index];
        let waits = [rendered];
        let present = vk::PresentInfoKHR::default()
            .wait_semaphores(&waits)
            .swapchains(&swapchains)
            .image_indices(&indices);
        // SAFETY: the image was acquired and its blit submitted, signalling `rendered`.
        let presented = unsafe {
            state
                .swapchain_loader
                .queue_present(renderer.gpu.queue, &present)
        };
        match presented {
            Ok(suboptimal) => self.resized |= suboptimal,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => self.resized = true,
            Err(e) => {
                return Err(RenderError::Vulkan {
                    call: "vkQueuePresentKHR",
                    result: e,
                })
            }
        }
        self.stats.frames += 1;
        Ok(())
    }

    fn destroy_surface(&mut self, renderer: &mut Renderer) {
        if let Some(state) = self.surface.take() {
            let _ = renderer.wait_idle();
            state.destroy(renderer);
        }
    }
}

impl SurfaceState {
    fn destroy(self, renderer: &Renderer) {
        let device = &renderer.gpu.device;
        // SAFETY: callers wait for the GPU first; each handle is destroyed once, the
        // swapchain before its surface; null handles are ignored.
        unsafe {
            let _ = device.device_wait_idle();
            for semaphore in self.acquired.iter().chain(&self.rendered) {
                device.destroy_semaphore(*semaphore, None);
            }
            self.swapchain_loader
                .destroy_swapchain(self.swapchain, None);
            self.surface_loader.destroy_surface(self.surface, None);
        }
    }
}

impl ApplicationHandler for Pump<'_> {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.state.window.is_some() || self.state.error.is_some() {
            return;
        }
        if let Err(e) = self.state.open(event_loop, self.renderer) {
            self.state.error = Some(e);
            event_loop.exit();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => {
                self.state.closed = true;
                event_loop.exit();
            }
            WindowEvent::Resized(_) => self.state.resized = true,
            _ => {}
        }
        self.state.events.push(event);
    }

    fn exiting(&mut self, _event_loop: &ActiveEventLoop) {
        // The surface must go before the window it was created from.
        self.state.destroy_surface(self.renderer);
    }
}

/// Takes a screenshot of the whole X display `display` (e.g. `:99`) into a PNG with
/// `xwd` and ImageMagick's `convert` (Debian packages x11-apps, imagemagick).
pub fn screenshot_x11(display: &str, path: &std::path::Path) -> Result<(), RenderError> {
    let fail = |detail: String| RenderError::Window { detail };
    let xwd = std::process::Command::new("xwd")
        .args(["-root", "-silent", "-display", display])
        .output()
        .map_err(|e| fail(format!("cannot run xwd (install x11-apps): {e}")))?;
    if !xwd.status.success() {
        return Err(fail(format!(
            "xwd failed: {}",
            String::from_utf8_lossy(&xwd.stderr)
        )));
    }
    let mut convert = std::process::Command::new("convert")
        .arg("xwd:-")
        .arg(PathBuf::from(path))
        .stdin(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| fail(format!("cannot run convert (install imagemagick): {e}")))?;
    use std::io::Write;
    convert
        .stdin
        .take()
        .expect("stdin was piped")
        .write_all(&xwd.stdout)
        .map_err(|e| fail(format!("writing to convert failed: {e}")))?;
    let status = convert
        .wait()
        .map_err(|e| fail(format!("convert failed: {e}")))?;
    if !status.success() {
        return Err(fail(format!("convert exited with {status}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use raw_window_handle::{
        RawDisplayHandle, WaylandDisplayHandle, XcbDisplayHandle, XlibDisplayHandle,
    };
    use std::ffi::CStr;
    use std::ptr::NonNull;

    fn names(display: RawDisplayHandle) -> Vec<String> {
        surface_extensions(display)
            .unwrap()
            .iter()
            // SAFETY: ash-window returns pointers to its static, NUL-terminated names.
            .map(|&p| unsafe { CStr::from_ptr(p) }.to_str().unwrap().to_owned())
            .collect()
    }

    #[test]
    fn each_display_asks_for_its_own_surface_extension() {
        // The handles are only inspected for their kind, never dereferenced.
        let dummy = NonNull::<std::ffi::c_void>::dangling();
        let wayland = RawDisplayHandle::Wayland(WaylandDisplayHandle::new(dummy));
        assert_eq!(names(wayland), ["VK_KHR_surface", "VK_KHR_wayland_surface"]);
        let xlib = RawDisplayHandle::Xlib(XlibDisplayHandle::new(Some(dummy), 0));
        assert_eq!(names(xlib), ["VK_KHR_surface", "VK_KHR_xlib_surface"]);
        let xcb = RawDisplayHandle::Xcb(XcbDisplayHandle::new(Some(dummy), 0));
        assert_eq!(names(xcb), ["VK_KHR_surface", "VK_KHR_xcb_surface"]);
        let web = RawDisplayHandle::Web(raw_window_handle::WebDisplayHandle::new());
        let err = surface_extensions(web).unwrap_err().to_string();
        assert!(err.contains("Web"), "{err}");
    }

    #[test]
    fn wayland_prefers_a_present_mode_that_cannot_block() {
        use vk::PresentModeKHR as M;
        let both = [M::FIFO, M::MAILBOX];
        assert_eq!(present_mode_inner("wayland", &both), M::MAILBOX);
        assert_eq!(present_mode_inner("wayland", &[M::FIFO]), M::FIFO);
        assert_eq!(present_mode_inner("xlib", &both), M::FIFO);
        assert_eq!(present_mode_inner("xcb", &both), M::FIFO);
    }

    #[test]
    fn a_minimised_or_empty_window_gets_no_swapchain() {
        use FrameAction::*;
        // Minimised: skip whatever the swapchain's state, never create one.
        assert_eq!(frame_action_inner((0, 0), false, true, false), Skip);
        assert_eq!(frame_action_inner((0, 0), false, false, true), Skip);
        assert_eq!(frame_action_inner((640, 0), false, true, true), Skip);
        assert_eq!(frame_action_inner((0, 480), false, false, false), Skip);
        assert_eq!(frame_action_inner((640, 480), true, true, false), Skip);
        // Restored: a stale or missing swapchain is recreated, else draw.
        assert_eq!(
            frame_action_inner((640, 480), false, false, false),
            Recreate
        );
        assert_eq!(frame_action_inner((640, 480), false, true, true), Recreate);
        assert_eq!(frame_action_inner((640, 480), false, true, false), Draw);
        assert_eq!(frame_action_inner((1, 1), false, true, false), Draw);
    }
}
