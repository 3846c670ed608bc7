//! The Vulkan renderer (ash): it draws plain triangle data and knows nothing of tets.
//!
//! Owns all `unsafe` Vulkan code of the crate. [`Renderer`] draws a [`Scene`] offscreen
//! into an RGBA8 image plus a region-id image (R32_UINT) and reads both back as a
//! [`Frame`]. Per frame:
//!
//! 0. panel pass (only with [`Scene::panel`]): egui draws the UI into its own RGBA8
//!    UNORM image (`panel.rs`), sampled on a quad in pass 2;
//! 1. id pass (1×): opaque surfaces write `region + 1` ([`encode_region_id`]), 0 stays
//!    background; then x-ray meshes ([`Scene::xray`]) write [`ID_XRAY`] with no depth
//!    test;
//! 2. opaque pass (MSAA 4× where supported): lit surfaces (headlight Lambert + ambient)
//!    and the unlit panel quad;
//! 3. ghost pass: translucent regions into weighted-blended OIT targets (McGuire &
//!    Bavoil 2013), depth-tested against the opaque depth, order-independent; x-ray
//!    meshes are ghosts where in front, and their hidden parts (depth GREATER) go into
//!    the same targets, fainter;
//! 4. composite pass: OIT targets blended over the resolved colour, then copy-back.
//!
//! Hidden regions are never rasterised. Meshes are cached by content and uploaded into
//! fresh buffers when they change; `buffers.rs` states the rule that keeps old buffers
//! alive until the fence of the last frame that used them. [`run_window`] shows the
//! same frames in a desktop window (winit, X11 swapchain).

#![deny(clippy::undocumented_unsafe_blocks, clippy::missing_safety_doc)]

mod buffers;
mod device;
mod external;
mod panel;
mod pipeline;
mod record;
mod target;
mod window;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use ash::vk;
use gpu_allocator::MemoryLocation;

pub use crate::view::{
    decode_region_id, encode_region_id, Camera, CameraError, DrawMode, EyeView, PanelQuad, PanelUi,
    RegionStyle, Scene, SurfaceMesh, DEFAULT_REGION_COLOR, ID_BACKGROUND, ID_EXTRA, ID_XRAY,
    PANEL_BACKGROUND, XRAY_ALPHA_FACTOR,
};
pub use device::{
    DeviceInfo, RendererOptions, Validation, ValidationReport, VulkanCreator, VulkanHandles,
};
/// The egui version panels are drawn with (egui-ash-renderer pins it).
pub use egui;
pub use external::{stereo_path, ExternalTarget, ExternalTestImages, StereoPath};
pub use window::{
    run_window, screenshot_x11, DesktopWindow, FrameInfo, SceneProvider, WindowOptions, WindowStats,
};
/// The winit version the window mode uses (for [`SceneProvider::window_event`]).
pub use winit;

use buffers::{as_bytes, GpuBuffer, MeshCache};
use device::{Gpu, OwnVulkan};
use panel::{PanelDraw, PanelPass, PanelPush, PanelStereoPush};
use pipeline::{
    Pipelines, PushConstants, StereoViewsGpu, StyleGpu, MODE_HIDDEN, PASS_GHOST, PASS_OPAQUE,
    PASS_XRAY, STEREO_VIEW_MASK,
};
use target::{all_layers, Image, Target};

/// Clear colour of the background (linear RGBA).
pub const BACKGROUND_COLOR: [f32; 4] = [0.08, 0.09, 0.11, 1.0];

/// Errors of the renderer. Each says what went wrong and, where it can, how to fix it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// No Vulkan loader or driver on this machine.
    #[error("no Vulkan driver available ({detail}); install the Debian packages mesa-vulkan-drivers libvulkan1")]
    NoVulkan {
        /// What failed.
        detail: String,
    },
    /// Devices exist, but none is Vulkan 1.3 with dynamic rendering (or matches `--gpu`).
    #[error("no suitable Vulkan 1.3 device{}; devices found: {available}", wanted.as_ref().map(|w| format!(" matching --gpu {w:?}")).unwrap_or_default())]
    NoSuitableDevice {
        /// The requested name substring, if any.
        wanted: Option<String>,
        /// Every device the loader reported.
        available: String,
    },
    /// A [`VulkanCreator`] step (an OpenXR runtime's, or the renderer's own) failed.
    #[error("{step} failed: {detail}")]
    Creator {
        /// Which step, e.g. `creating the Vulkan device (VulkanCreator::create_device)`.
        step: &'static str,
        /// The creator's message.
        detail: String,
    },
    /// The physical device a [`VulkanCreator`] named lacks what the renderer needs.
    #[error("the Vulkan device {name} named by the creator cannot be used: it lacks {missing}")]
    UnsuitableDevice {
        /// The device's name.
        name: String,
        /// What is missing, comma-separated (e.g. `the Vulkan 1.3 feature dynamicRendering`).
        missing: String,
    },
    /// Validation was required but the layer is not installed.
    #[error("the Vulkan validation layer VK_LAYER_KHRONOS_validation is not installed; install the Debian package vulkan-validationlayers (or unset RESECT_VALIDATION)")]
    ValidationLayerMissing,
    /// A Vulkan call failed.
    #[error("{call} failed: {result}")]
    Vulkan {
        /// The Vulkan function.
        call: &'static str,
        /// Its result code.
        result: vk::Result,
    },
    /// GPU memory allocation failed.
    #[error("GPU memory allocation for {what} failed: {source}")]
    Allocation {
        /// What was being allocated.
        what: String,
        /// The allocator's error.
        source: gpu_allocator::AllocationError,
    },
    /// A mesh handed to the renderer is malformed.
    #[error("invalid {what} mesh: {detail}")]
    InvalidMesh {
        /// Which mesh (`organ`, `extra 2`, ...).
        what: String,
        /// What is wrong with it.
        detail: String,
    },
    /// The requested image size is zero or above the device limit.
    #[error("image size {width}×{height} is not supported (each side must be 1..={max})")]
    InvalidSize {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
        /// Device limit per side.
        max: u32,
    },
    /// An offscreen frame of this size would take more memory than the device has
    /// to spare (see [`Renderer::check_offscreen_size`]).
    #[error(
        "image size {width}×{height} needs about {:.1} GB, more than the {:.1} GB allowed (half of the {:.1} GB of {memory})",
        *needed as f64 / 1e9, *allowed as f64 / 1e9, *total as f64 / 1e9
    )]
    TooLarge {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
        /// Estimated bytes of the frame's images and read-back buffers.
        needed: u64,
        /// The most one frame may take.
        allowed: u64,
        /// The memory frames come from.
        total: u64,
        /// What that memory is.
        memory: &'static str,
    },
    /// The embedded SPIR-V could not be used.
    #[error("shader error: {detail}")]
    Shader {
        /// What failed.
        detail: String,
    },
    /// The desktop window could not be opened or driven.
    #[error("window: {detail}")]
    Window {
        /// What failed.
        detail: String,
    },
    /// The UI panel could not be prepared or drawn (egui-ash-renderer failed).
    #[error("UI panel: {detail}")]
    Panel {
        /// What failed.
        detail: String,
    },
    /// Externally owned target images cannot be used as described.
    #[error("external target: {detail}")]
    External {
        /// What is wrong.
        detail: String,
    },
    /// Reading or writing a PNG file failed.
    #[error("PNG file {path}: {detail}")]
    Png {
        /// The file.
        path: String,
        /// What failed.
        detail: String,
    },
}

/// Maps a Vulkan result to [`RenderError::Vulkan`] naming the call.
pub(crate) trait VkResultExt<T> {
    fn vk(self, call: &'static str) -> Result<T, RenderError>;
}

impl<T> VkResultExt<T> for Result<T, vk::Result> {
    fn vk(self, call: &'static str) -> Result<T, RenderError> {
        self.map_err(|result| RenderError::Vulkan { call, result })
    }
}

/// A rendered, read-back image.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGBA8, row-major from the top-left pixel.
    pub rgba: Vec<u8>,
    /// Id buffer: per pixel [`ID_BACKGROUND`], `region + 1` of the nearest opaque
    /// organ surface, [`ID_EXTRA`], or [`ID_XRAY`] over all of these.
    pub ids: Vec<u32>,
}

impl Frame {
    /// RGBA of pixel (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = (y * self.width + x) as usize * 4;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    /// Id-buffer value of pixel (x, y).
    pub fn id(&self, x: u32, y: u32) -> u32 {
        self.ids[(y * self.width + x) as usize]
    }

    /// Pixel count per id-buffer value (0 = background, `r + 1` = region r).
    pub fn id_histogram(&self) -> BTreeMap<u32, usize> {
        let mut histogram = BTreeMap::new();
        for &id in &self.ids {
            *histogram.entry(id).or_insert(0) += 1;
        }
        histogram
    }

    /// Number of pixels whose nearest opaque surface belongs to organ region `region`.
    pub fn region_pixels(&self, region: u32) -> usize {
        let value = encode_region_id(region);
        self.ids.iter().filter(|&&id| id == value).count()
    }

    /// Writes the colour image as an 8-bit RGBA PNG.
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<(), RenderError> {
        let path = path.as_ref();
        let png_error = |detail: String| RenderError::Png {
            path: path.display().to_string(),
            detail,
        };
        let file = std::fs::File::create(path).map_err(|e| png_error(e.to_string()))?;
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .map_err(|e| png_error(e.to_string()))?;
        writer
            .write_image_data(&self.rgba)
            .map_err(|e| png_error(e.to_string()))?;
        writer.finish().map_err(|e| png_error(e.to_string()))
    }
}

/// Reads an 8-bit RGBA PNG (as written by [`Frame::save_png`]): `(width, height, rgba)`.
pub fn load_png_rgba(path: impl AsRef<Path>) -> Result<(u32, u32, Vec<u8>), RenderError> {
    let path = path.as_ref();
    let png_error = |detail: String| RenderError::Png {
        path: path.display().to_string(),
        detail,
    };
    let file = std::fs::File::open(path).map_err(|e| png_error(e.to_string()))?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .map_err(|e| png_error(e.to_string()))?;
    let mut data = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut data)
        .map_err(|e| png_error(e.to_string()))?;
    if info.color_type != png::ColorType::Rgba || info.bit_depth != png::BitDepth::Eight {
        return Err(png_error(format!(
            "expected 8-bit RGBA, found {:?} {:?}",
            info.color_type, info.bit_depth
        )));
    }
    data.truncate(info.buffer_size());
    Ok((info.width, info.height, data))
}

/// Where the CPU time of the last frame went, in milliseconds. Fence waits (the
/// GPU's time, on lavapipe other CPU threads) are counted apart, so
/// `prepare + record + submit` is the frame thread's own cost in wall-clock time;
/// `thread_cpu_ms` is the same span on the thread's CPU clock, which a busy machine's
/// preemption does not inflate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameCpuTimes {
    /// Mesh fingerprints, uploads of new meshes (expansion, staging writes), the style
    /// table and the panel's preparation; without fence waits.
    pub prepare_ms: f64,
    /// Command buffer recording.
    pub record_ms: f64,
    /// `vkQueueSubmit2`.
    pub submit_ms: f64,
    /// Waiting for fences (frame slots, or the frame itself before a read-back).
    pub wait_ms: f64,
    /// Copying the read-back buffers into the [`Frame`] (offscreen frames only).
    pub readback_ms: f64,
    /// CPU time the frame thread used from the start of prepare to the end of submit
    /// (`CLOCK_THREAD_CPUTIME_ID`; sleeping in fence waits does not count).
    pub thread_cpu_ms: f64,
}

/// The calling thread's CPU time in milliseconds.
fn thread_cpu_ms() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid, writable timespec; CLOCK_THREAD_CPUTIME_ID exists on
    // every Linux and BSD kernel, and on failure `t` keeps its zeros.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 * 1e3 + t.tv_nsec as f64 * 1e-6
}

/// GPU memory held by the renderer's allocator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MemoryReport {
    /// Bytes in live allocations.
    pub allocated_bytes: u64,
    /// Number of live allocations.
    pub allocations: usize,
    /// Bytes of device memory blocks (allocated or free).
    pub capacity_bytes: u64,
}

/// Per-frame-in-flight objects.
struct FrameSlot {
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
    /// Serial of the last frame submitted from this slot (0: none).
    serial: u64,
    styles: Option<GpuBuffer>,
    /// Both eyes' cameras for multiview frames (uniform, binding 3).
    views: Option<GpuBuffer>,
    set: vk::DescriptorSet,
}

const FRAMES_IN_FLIGHT: usize = 2;

/// The offscreen renderer. Not `Sync`: use it from one thread.
pub struct Renderer {
    slots: Vec<FrameSlot>,
    descriptor_pool: vk::DescriptorPool,
    pipelines: Pipelines,
    target: Option<Target>,
    meshes: MeshCache,
    /// The UI panel's pass, created by the first frame with a panel.
    panel: Option<PanelPass>,
    /// Serial of the last submitted frame.
    serial: u64,
    /// Highest serial known to be complete.
    completed: u64,
    /// CPU time of the frame being made (reset by `prepare_frame_view`).
    cpu: FrameCpuTimes,
    /// The thread's CPU clock when the frame being made started.
    cpu_clock_start: f64,
    /// Panel frames that had to wait for every frame in flight.
    panel_waits: u64,
    /// [`RendererOptions::two_pass_stereo`].
    two_pass_stereo: bool,
    // Dropped last: everything above is destroyed in Renderer::drop first.
    gpu: Gpu,
}

/// Where a recorded frame ends up.
pub(crate) enum Output {
    /// Copied into the target's host-visible buffers.
    Readback,
    /// Blitted into a (swapchain) image, left in `PRESENT_SRC_KHR`.
    Present {
        image: vk::Image,
        extent: vk::Extent2D,
    },
    /// Blitted into one array layer of an external image, left in
    /// `COLOR_ATTACHMENT_OPTIMAL`.
    /// (Every layer of a stereo target, from `layer` on.)
    Layer {
        image: vk::Image,
        layer: u32,
        extent: vk::Extent2D,
        /// An external depth image (same size, `D32_SFLOAT`) that gets the id pass's
        /// depth in the same layers, left in `DEPTH_STENCIL_ATTACHMENT_OPTIMAL`.
        depth: Option<vk::Image>,
    },
}

/// Everything `record` and `submit` need about one frame.
pub(crate) struct FramePlan {
    slot_index: usize,
    /// Mesh uploads to copy before drawing.
    copies: Vec<buffers::PendingCopy>,
    serial: u64,
    items: Vec<DrawItem>,
    push: PushConstants,
    has_opaque: bool,
    has_ghost: bool,
    has_xray: bool,
    /// 0 for one view, [`STEREO_VIEW_MASK`] for both eyes in one pass.
    view_mask: u32,
    /// The panel quad's push constants and the UI to draw into its image.
    panel: Option<(PanelDraw, std::sync::Arc<PanelUi>)>,
}

/// One mesh to draw in a frame.
struct DrawItem {
    key: u64,
    style_base: u32,
}

impl Renderer {
    /// Creates the device, pipelines and per-frame objects.
    pub fn new(options: RendererOptions) -> Result<Renderer, RenderError> {
        Renderer::with_extensions(&options, &[], false)
    }

    /// Like [`Renderer::new`] on an instance and device made by `creator` (an OpenXR
    /// runtime's, see [`VulkanCreator`]) from the renderer's create infos. The
    /// creator's physical device must offer what the renderer needs (Vulkan 1.3 with
    /// dynamic rendering and synchronization2, independent blending, a graphics queue):
    /// the error names what is missing. [`RendererOptions::gpu_name`] is not used.
    /// With `window`, the instance and device can also present to that window (its
    /// surface extensions and `VK_KHR_swapchain` are asked for).
    ///
    /// # Safety
    /// `creator` upholds the [`VulkanCreator`] contract.
    pub unsafe fn with_creator(
        options: RendererOptions,
        creator: &mut dyn VulkanCreator,
        window: Option<&DesktopWindow>,
    ) -> Result<Renderer, RenderError> {
        let extensions = window.map_or(&[][..], |w| w.instance_extensions());
        let gpu = Gpu::new(&options, extensions, window.is_some(), creator)?;
        Renderer::with_gpu(gpu, &options)
    }

    /// Like [`Renderer::new`], adding instance extensions (window surfaces) and, with
    /// `swapchain`, the device's `VK_KHR_swapchain`.
    pub(crate) fn with_extensions(
        options: &RendererOptions,
        instance_extensions: &[*const std::ffi::c_char],
        swapchain: bool,
    ) -> Result<Renderer, RenderError> {
        let mut own = OwnVulkan::new(options);
        let gpu = Gpu::new(options, instance_extensions, swapchain, &mut own)
            // The creator's own error says more than its text does.
            .map_err(|e| own.error.take().unwrap_or(e))?;
        Renderer::with_gpu(gpu, options)
    }

    /// Creates the pipelines and per-frame objects on `gpu`.
    fn with_gpu(gpu: Gpu, options: &RendererOptions) -> Result<Renderer, RenderError> {
        let samples = gpu.msaa_samples(pipeline::COLOR_FORMAT)
            & gpu.msaa_samples(pipeline::ACCUM_FORMAT)
            & gpu.msaa_samples(pipeline::REVEAL_FORMAT);
        let samples = if samples.is_empty() {
            vk::SampleCountFlags::TYPE_1
        } else {
            samples
        };
        let device = &gpu.device;
        let pipelines = Pipelines::new(device, samples)?;
        let pool_sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: FRAMES_IN_FLIGHT as u32,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::SAMPLED_IMAGE,
                descriptor_count: 2 * FRAMES_IN_FLIGHT as u32,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_BUFFER,
                descriptor_count: FRAMES_IN_FLIGHT as u32,
            },
        ];
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(FRAMES_IN_FLIGHT as u32)
            .pool_sizes(&pool_sizes);
        // SAFETY: pool_info is valid for the call.
        let descriptor_pool = unsafe { device.create_descriptor_pool(&pool_info, None) }
            .vk("vkCreateDescriptorPool")?;
        let mut renderer = Renderer {
            slots: Vec::new(),
            descriptor_pool,
            pipelines,
            target: None,
            meshes: MeshCache::default(),
            panel: None,
            serial: 0,
            completed: 0,
            cpu: FrameCpuTimes::default(),
            cpu_clock_start: 0.0,
            panel_waits: 0,
            two_pass_stereo: options.two_pass_stereo,
            gpu,
        };
        // On error, Drop destroys whatever was made so far.
        for _ in 0..FRAMES_IN_FLIGHT {
            let slot = renderer.new_slot()?;
            renderer.slots.push(slot);
        }
        Ok(renderer)
    }

    fn new_slot(&mut self) -> Result<FrameSlot, RenderError> {
        let device = &self.gpu.device;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(self.gpu.queue_family)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT);
        // SAFETY: valid create info for this device's queue family.
        let pool =
            unsafe { device.create_command_pool(&pool_info, None) }.vk("vkCreateCommandPool")?;
        let mut slot = FrameSlot {
            pool,
            cmd: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
            serial: 0,
            styles: None,
            views: None,
            set: vk::DescriptorSet::null(),
        };
        let result = (|| {
            let alloc = vk::CommandBufferAllocateInfo::default()
                .command_pool(pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            // SAFETY: pool is live.
            slot.cmd = unsafe { device.allocate_command_buffers(&alloc) }
                .vk("vkAllocateCommandBuffers")?[0];
            let fence_info = vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED);
            // SAFETY: valid create info.
            slot.fence = unsafe { device.create_fence(&fence_info, None) }.vk("vkCreateFence")?;
            let layouts = [self.pipelines.set_layout];
            let set_info = vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(self.descriptor_pool)
                .set_layouts(&layouts);
            // SAFETY: the pool was sized for one set per slot.
            slot.set = unsafe { device.allocate_descriptor_sets(&set_info) }
                .vk("vkAllocateDescriptorSets")?[0];
            slot.views = Some(GpuBuffer::new(
                device,
                &mut self.gpu.allocator,
                "stereo-views",
                std::mem::size_of::<StereoViewsGpu>() as u64,
                vk::BufferUsageFlags::UNIFORM_BUFFER,
                MemoryLocation::CpuToGpu,
            )?);
            Ok(())
        })();
        match result {
            Ok(()) => Ok(slot),
            Err(e) => {
                destroy_slot(&mut self.gpu, slot);
                Err(e)
            }
        }
    }

    /// The device in use.
    pub fn device_info(&self) -> &DeviceInfo {
        &self.gpu.info
    }

    /// The raw Vulkan handles (for `XrGraphicsBindingVulkanKHR`). The renderer keeps
    /// owning them; they live as long as the renderer.
    pub fn vulkan_handles(&self) -> VulkanHandles {
        self.gpu.handles()
    }

    /// Whether a raw VkFormat can be a colour target the renderer blits into (for
    /// choosing a swapchain format; see [`ExternalTarget`] on `_SRGB` formats).
    pub fn can_blit_into(&self, format: i32) -> bool {
        self.gpu.can_blit_into(vk::Format::from_raw(format))
    }

    /// MSAA sample count of the colour passes (1 or 4).
    pub fn msaa_samples(&self) -> u32 {
        self.pipelines.samples.as_raw()
    }

    /// Validation messages so far (all zero when the layer is off).
    pub fn validation_report(&self) -> ValidationReport {
        self.gpu.validation_report()
    }

    /// What the GPU allocator holds right now.
    pub fn memory_report(&self) -> MemoryReport {
        let report = self.gpu.allocator.generate_report();
        MemoryReport {
            allocated_bytes: report.total_allocated_bytes,
            allocations: report.allocations.len(),
            capacity_bytes: report.total_capacity_bytes,
        }
    }

    /// Meshes cached on the GPU and resources waiting for their last frame's fence.
    pub fn resident_meshes(&self) -> (usize, usize) {
        self.meshes.resident()
    }

    /// Panel frames so far that waited for every frame in flight (the first one, a new
    /// panel size, egui texture changes); other panel frames do not wait.
    pub fn panel_waits(&self) -> u64 {
        self.panel_waits
    }

    /// Number of mesh uploads so far (a mesh already cached is not uploaded again).
    pub fn mesh_uploads(&self) -> u64 {
        self.meshes.uploads
    }

    /// Draws `scene` into a `width`×`height` image and reads colour and ids back.
    ///
    /// Blocks until the GPU finished this frame (it must, to return the pixels).
    pub fn render_offscreen(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
    ) -> Result<Frame, RenderError> {
        let view = scene.camera.eye_view(width as f32 / height as f32);
        self.render_view_offscreen(scene, width, height, &view)
    }

    /// [`Renderer::render_offscreen`] seen through `view`.
    fn render_view_offscreen(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        view: &EyeView,
    ) -> Result<Frame, RenderError> {
        let mut frames = self.render_views_offscreen(scene, width, height, &[*view])?;
        Ok(frames.remove(0))
    }

    /// Draws `scene` once per view (two views: both eyes in one multiview pass, one
    /// layer each) and reads every layer back.
    fn render_views_offscreen(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        views: &[EyeView],
    ) -> Result<Vec<Frame>, RenderError> {
        // The memory estimate reads the system's figures: only for a new target size.
        let layers = views.len() as u32;
        let same_size = self
            .target
            .as_ref()
            .is_some_and(|t| (t.width, t.height, t.layers) == (width, height, layers));
        if same_size {
            self.check_size(width, height)?;
        } else {
            self.check_frame_memory(width, height, layers)?;
        }
        let plan = self.prepare_frame_view(scene, width, height, views)?;
        let slot_index = self.record_submit(plan, &Output::Readback)?;
        self.wait_slot(slot_index)?;
        Ok(self.read_back())
    }

    /// Records `plan` for `output` and submits it without semaphores; a plan that
    /// fails to record is given up. Returns the frame's slot.
    fn record_submit(&mut self, plan: FramePlan, output: &Output) -> Result<usize, RenderError> {
        if let Err(e) = self.record(&plan, output) {
            self.abandon(plan);
            return Err(e);
        }
        self.submit(&plan, None, None)?;
        Ok(plan.slot_index)
    }

    /// Draws `scene` once per eye (`views[0]` left, `views[1]` right; `scene.camera` is
    /// not used) into `width`×`height` images and reads both back, ids included.
    ///
    /// On a device with multiview both eyes are drawn in one pass into 2-layer images;
    /// otherwise (or with [`RendererOptions::two_pass_stereo`]) as two passes through
    /// the single-view pipelines, exactly like two [`Renderer::render_offscreen`] calls
    /// with those views ([`Renderer::stereo_path`]). The frames are what
    /// [`Renderer::render_external`] puts into layers 0 and 1.
    pub fn render_stereo_offscreen(
        &mut self,
        scene: &Scene,
        views: [EyeView; 2],
        width: u32,
        height: u32,
    ) -> Result<[Frame; 2], RenderError> {
        match self.stereo_path(scene, 2) {
            StereoPath::Multiview => {
                let mut frames = self.render_views_offscreen(scene, width, height, &views)?;
                let right = frames.pop().expect("two layers read back");
                let left = frames.pop().expect("two layers read back");
                Ok([left, right])
            }
            StereoPath::OnePassPerEye => Ok([
                self.render_view_offscreen(scene, width, height, &views[0])?,
                self.render_view_offscreen(scene, width, height, &views[1])?,
            ]),
        }
    }

    /// How `scene` with `layers` views is drawn on this renderer ([`stereo_path`] of
    /// the device's multiview, [`RendererOptions::two_pass_stereo`] and whether the
    /// scene has translucent surfaces).
    pub fn stereo_path(&self, scene: &Scene, layers: u32) -> StereoPath {
        let translucent = !scene.xray.is_empty()
            || scene.extra.iter().any(|(_, color)| color[3] < 1.0)
            || scene.styles.iter().any(|s| match s.mode {
                DrawMode::Ghost { .. } => true,
                DrawMode::Opaque | DrawMode::Hidden => false,
            });
        stereo_path(
            self.gpu.info.multiview,
            layers,
            self.two_pass_stereo,
            translucent,
        )
    }

    /// Draws `scene` into image `image_index` of `target` (images the renderer did not
    /// allocate, e.g. an OpenXR swapchain's), layer `k` seen through `views[k]`. One
    /// view per array layer is required.
    ///
    /// Two layers on a device with multiview are drawn in one pass ([`stereo_path`]),
    /// otherwise each layer in its own pass; each is blitted into its layer, the image
    /// left in `COLOR_ATTACHMENT_OPTIMAL` (what OpenXR expects at release) and the
    /// previous contents of the drawn layers are discarded. The work is submitted to
    /// the renderer's queue; this returns without waiting for it (a later submit on
    /// that queue, such as the runtime's, is ordered after it). The renderer creates
    /// no object from the images and never destroys them.
    pub fn render_external(
        &mut self,
        scene: &Scene,
        target: &ExternalTarget<'_>,
        image_index: usize,
        views: &[EyeView],
    ) -> Result<(), RenderError> {
        self.render_external_with_depth(scene, target, image_index, views, None)
    }

    /// [`Renderer::render_external`], also copying each layer's depth (of the opaque
    /// surfaces, `D32_SFLOAT`, 0 at the near plane and 1 at the far plane or where
    /// nothing is drawn) into image `depth.1` of `depth.0` (made by
    /// [`ExternalTarget::depth_from_raw`], the same size and layer count as `target`),
    /// for a compositor that reprojects with depth (OpenXR's
    /// `XR_KHR_composition_layer_depth`).
    pub fn render_external_with_depth(
        &mut self,
        scene: &Scene,
        target: &ExternalTarget<'_>,
        image_index: usize,
        views: &[EyeView],
        depth: Option<(&ExternalTarget<'_>, usize)>,
    ) -> Result<(), RenderError> {
        let image = target.image(image_index)?;
        let depth = match depth {
            Some((d, index)) => {
                if !d.depth || d.size() != target.size() || d.layers != target.layers {
                    return Err(RenderError::External {
                        detail: format!(
                            "a depth target of {:?}×{} layers (depth: {}) for a colour target of {:?}×{}",
                            d.size(),
                            d.layers,
                            d.depth,
                            target.size(),
                            target.layers
                        ),
                    });
                }
                Some(d.image(index)?)
            }
            None => None,
        };
        if target.depth {
            return Err(RenderError::External {
                detail: "a depth target given as the colour target".into(),
            });
        }
        if views.len() != target.layers as usize {
            return Err(RenderError::External {
                detail: format!(
                    "{} views for {} array layers (give one view per layer)",
                    views.len(),
                    target.layers
                ),
            });
        }
        let (width, height) = (target.width, target.height);
        self.check_size(width, height)?;
        let extent = vk::Extent2D { width, height };
        let passes: Vec<(u32, &[EyeView])> = match self.stereo_path(scene, target.layers) {
            StereoPath::Multiview => vec![(0, views)],
            StereoPath::OnePassPerEye => (0..views.len())
                .map(|k| (k as u32, &views[k..k + 1]))
                .collect(),
        };
        for (layer, pass_views) in passes {
            let plan = self.prepare_frame_view(scene, width, height, pass_views)?;
            let output = Output::Layer {
                image,
                layer,
                extent,
                depth,
            };
            self.record_submit(plan, &output)?;
        }
        Ok(())
    }

    fn check_size(&self, width: u32, height: u32) -> Result<(), RenderError> {
        let max = self.gpu.limits.max_image_dimension2_d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::InvalidSize { width, height, max });
        }
        Ok(())
    }

    /// The most memory one offscreen frame may take, in bytes (see
    /// [`Renderer::check_offscreen_size`]).
    pub fn frame_memory_allowed(&self) -> u64 {
        self.gpu.frame_memory().0 / 2
    }

    /// Whether an offscreen frame of `width`×`height` can be drawn: each side within
    /// the device's `maxImageDimension2D`, and the frame's images and read-back
    /// buffers (estimated from their formats: about 110 bytes per pixel at 4× MSAA)
    /// within half the memory frames come from (the largest device-local heap; on a
    /// CPU device the system memory available now). The other half is left to the
    /// meshes, the driver and everything else running.
    pub fn check_offscreen_size(&self, width: u32, height: u32) -> Result<(), RenderError> {
        self.check_frame_memory(width, height, 1)
    }

    /// [`Renderer::check_offscreen_size`] for a target of `layers` layers.
    fn check_frame_memory(&self, width: u32, height: u32, layers: u32) -> Result<(), RenderError> {
        self.check_size(width, height)?;
        let samples = self.pipelines.samples.as_raw();
        let needed = target::estimated_bytes(width, height, samples) * u64::from(layers);
        let (total, memory) = self.gpu.frame_memory();
        let allowed = total / 2;
        if needed > allowed {
            return Err(RenderError::TooLarge {
                width,
                height,
                needed,
                allowed,
                total,
                memory,
            });
        }
        Ok(())
    }

    /// Waits for the next slot, (re)creates the target, uploads meshes and styles; the
    /// frame is seen through `views` (not `scene.camera`): one view, or two drawn in one
    /// multiview pass into a 2-layer target (the device must have multiview).
    pub(crate) fn prepare_frame_view(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        views: &[EyeView],
    ) -> Result<FramePlan, RenderError> {
        let start = std::time::Instant::now();
        self.cpu = FrameCpuTimes::default();
        self.cpu_clock_start = thread_cpu_ms();
        let plan = self.prepare_frame_inner(scene, (width, height), views);
        self.cpu.prepare_ms = ms_since(start) - self.cpu.wait_ms;
        plan
    }

    fn prepare_frame_inner(
        &mut self,
        scene: &Scene,
        (width, height): (u32, u32),
        views: &[EyeView],
    ) -> Result<FramePlan, RenderError> {
        let (view, stereo) = match views {
            [view] => (view, None),
            [left, right] => (left, Some([left, right])),
            _ => unreachable!("callers pass one view or two (one per layer)"),
        };
        let layers = views.len() as u32;
        let serial = self.serial + 1;
        let slot_index = (serial % FRAMES_IN_FLIGHT as u64) as usize;
        self.wait_slot(slot_index)?;
        if stereo.is_some() {
            self.pipelines.ensure_multiview(&self.gpu.device)?;
        }

        if self
            .target
            .as_ref()
            .is_none_or(|t| (t.width, t.height, t.layers) != (width, height, layers))
        {
            // A size change is rare: wait for all frames instead of double-buffering
            // the targets.
            self.wait_idle()?;
            if let Some(old) = self.target.take() {
                old.destroy(&self.gpu.device, &mut self.gpu.allocator);
            }
            let target = Target::new(
                &self.gpu.device,
                &mut self.gpu.allocator,
                (width, height, layers),
                self.pipelines.samples,
            )?;
            self.target = Some(target);
        }

        let clip_from_world = view.clip_from_world.to_cols_array_2d();
        let panel = match &scene.panel {
            Some(quad) => {
                self.prepare_panel(quad)?;
                let draw = panel_draw(quad, view, stereo, (width, height));
                Some((draw, quad.ui.clone()))
            }
            None => None,
        };
        let (items, styles) = self.prepare_scene(scene, serial)?;
        self.write_styles(slot_index, &styles)?;
        let eyes = stereo.unwrap_or([view, view]);
        let stereo_views = StereoViewsGpu {
            clip_from_world: eyes.map(|v| v.clip_from_world.to_cols_array_2d()),
            eye: eyes.map(|v| v.eye.extend(1.0).into()),
        };
        let slot = &mut self.slots[slot_index];
        let buffer = slot.views.as_mut().expect("every slot has a views buffer");
        buffer.write(as_bytes(std::slice::from_ref(&stereo_views)));
        let push = PushConstants {
            clip_from_world,
            eye: view.eye.extend(1.0).into(),
            style_base: 0,
            pass_mode: PASS_OPAQUE,
            ghost_pull: pipeline::GHOST_PULL,
            _pad: 0,
        };
        Ok(FramePlan {
            slot_index,
            copies: self.meshes.take_pending_copies(),
            serial,
            items,
            push,
            has_opaque: styles.iter().any(|s| s.mode == PASS_OPAQUE),
            has_ghost: styles
                .iter()
                .any(|s| s.mode == PASS_GHOST || s.mode == PASS_XRAY),
            has_xray: styles.iter().any(|s| s.mode == PASS_XRAY),
            view_mask: if stereo.is_some() {
                STEREO_VIEW_MASK
            } else {
                0
            },
            panel,
        })
    }

    /// Creates the panel pass on first use and prepares its image and textures,
    /// waiting for every frame in flight only when the image or egui's textures change
    /// (`panel.rs` explains why the rest is double-buffered).
    fn prepare_panel(&mut self, quad: &PanelQuad) -> Result<(), RenderError> {
        let (width, height) = quad.pixels;
        let max = self.gpu.limits.max_image_dimension2_d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::InvalidSize { width, height, max });
        }
        if self.panel.is_none() {
            self.panel = Some(PanelPass::new(&self.gpu, self.pipelines.samples)?);
        }
        let pass = self.panel.as_ref().expect("created above");
        if pass.needs_idle(quad.pixels, &quad.ui) {
            self.wait_idle()?;
            self.panel_waits += 1;
        }
        let pass = self.panel.as_mut().expect("created above");
        pass.prepare(&mut self.gpu, quad.pixels, &quad.ui)
    }

    /// Gives up a prepared frame without recording it: its uploads carry over to the
    /// next frame (their staging buffers retire with that frame's serial, which equals
    /// this one's because nothing was submitted).
    fn abandon(&mut self, plan: FramePlan) {
        self.meshes.restore_pending_copies(plan.copies);
    }

    /// Waits for the slot's last frame and frees resources that frame released.
    fn wait_slot(&mut self, slot_index: usize) -> Result<(), RenderError> {
        let slot = &self.slots[slot_index];
        let start = std::time::Instant::now();
        // SAFETY: the fence is live; waiting has no other requirement.
        unsafe {
            self.gpu
                .device
                .wait_for_fences(&[slot.fence], true, u64::MAX)
        }
        .vk("vkWaitForFences")?;
        self.cpu.wait_ms += ms_since(start);
        self.completed = self.completed.max(slot.serial);
        self.meshes
            .collect(&self.gpu.device, &mut self.gpu.allocator, self.completed);
        Ok(())
    }

    /// Waits until the GPU has finished every frame submitted so far (e.g. before the
    /// owner of an [`ExternalTarget`]'s images destroys them).
    pub fn wait_idle(&mut self) -> Result<(), RenderError> {
        for i in 0..self.slots.len() {
            self.wait_slot(i)?;
        }
        Ok(())
    }

    /// Uploads new meshes, retires unused ones and builds the style table.
    fn prepare_scene(
        &mut self,
        scene: &Scene,
        serial: u64,
    ) -> Result<(Vec<DrawItem>, Vec<StyleGpu>), RenderError> {
        let device = &self.gpu.device;
        let allocator = &mut self.gpu.allocator;
        let mut items = Vec::new();
        let mut styles = Vec::new();
        let by_id: HashMap<u32, &RegionStyle> = scene.styles.iter().map(|s| (s.id, s)).collect();
        if let Some(key) = self
            .meshes
            .prepare(device, allocator, &scene.organ, "organ", serial)?
        {
            items.push(DrawItem { key, style_base: 0 });
            for &region in &self.meshes.get(key).regions {
                let (color, mode, counts_as) = match by_id.get(&region) {
                    Some(style) => (style.color, style.mode, style.counts_as),
                    None => (DEFAULT_REGION_COLOR, DrawMode::Opaque, None),
                };
                let id = counts_as.unwrap_or(region);
                styles.push(style_gpu(color, mode, encode_region_id(id)));
            }
        }
        for (k, (mesh, color)) in scene.extra.iter().enumerate() {
            let what = format!("extra {k}");
            if let Some(key) = self
                .meshes
                .prepare(device, allocator, mesh, &what, serial)?
            {
                let mode = if color[3] >= 1.0 {
                    DrawMode::Opaque
                } else {
                    DrawMode::Ghost { alpha: color[3] }
                };
                items.push(DrawItem {
                    key,
                    style_base: styles.len() as u32,
                });
                for _ in 0..self.meshes.get(key).regions.len() {
                    styles.push(style_gpu(*color, mode, ID_EXTRA));
                }
            }
        }
        for (k, (mesh, color)) in scene.xray.iter().enumerate() {
            let what = format!("x-ray {k}");
            if let Some(key) = self
                .meshes
                .prepare(device, allocator, mesh, &what, serial)?
            {
                // Drawn twice: as a ghost where in front, as an x-ray where hidden.
                let alpha = color[3].clamp(0.0, 1.0);
                let xray = StyleGpu {
                    color: [color[0], color[1], color[2], alpha * XRAY_ALPHA_FACTOR],
                    mode: PASS_XRAY,
                    id_value: ID_XRAY,
                    _pad: [0; 2],
                };
                let regions = self.meshes.get(key).regions.len();
                for style in [style_gpu(*color, DrawMode::Ghost { alpha }, ID_XRAY), xray] {
                    items.push(DrawItem {
                        key,
                        style_base: styles.len() as u32,
                    });
                    styles.extend(std::iter::repeat_n(style, regions));
                }
            }
        }
        self.meshes.retire_unused(serial);
        if styles.is_empty() {
            // Keep the storage buffer non-empty; nothing references this entry.
            styles.push(StyleGpu {
                mode: MODE_HIDDEN,
                ..Default::default()
            });
        }
        Ok((items, styles))
    }

    /// Writes the style table into the slot's buffer (growing it) and updates the set.
    fn write_styles(&mut self, slot_index: usize, styles: &[StyleGpu]) -> Result<(), RenderError> {
        let bytes = as_bytes(styles);
        let slot = &mut self.slots[slot_index];
        if slot
            .styles
            .as_ref()
            .is_none_or(|b| b.size < bytes.len() as u64)
        {
            if let Some(old) = slot.styles.take() {
                self.meshes.retire_buffer(old, slot.serial);
            }
            let capacity = (bytes.len() as u64).next_power_of_two().max(1024);
            slot.styles = Some(GpuBuffer::new(
                &self.gpu.device,
                &mut self.gpu.allocator,
                "styles",
                capacity,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::CpuToGpu,
            )?);
        }
        let buffer = slot.styles.as_mut().expect("allocated above");
        buffer.write(bytes);
        let target = self.target.as_ref().expect("target created before styles");
        let buffer_info = [vk::DescriptorBufferInfo {
            buffer: buffer.buffer,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }];
        let accum_info = [vk::DescriptorImageInfo {
            sampler: vk::Sampler::null(),
            image_view: target.accum.view,
            image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        }];
        let reveal_info = [vk::DescriptorImageInfo {
            sampler: vk::Sampler::null(),
            image_view: target.reveal.view,
            image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        }];
        let views = slot.views.as_ref().expect("every slot has a views buffer");
        let views_info = [vk::DescriptorBufferInfo {
            buffer: views.buffer,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }];
        let writes = [
            vk::WriteDescriptorSet::default()
                .dst_set(slot.set)
                .dst_binding(0)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .buffer_info(&buffer_info),
            vk::WriteDescriptorSet::default()
                .dst_set(slot.set)
                .dst_binding(1)
                .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                .image_info(&accum_info),
            vk::WriteDescriptorSet::default()
                .dst_set(slot.set)
                .dst_binding(2)
                .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                .image_info(&reveal_info),
            vk::WriteDescriptorSet::default()
                .dst_set(slot.set)
                .dst_binding(3)
                .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                .buffer_info(&views_info),
        ];
        // SAFETY: the slot's fence was waited, so no pending command buffer uses the
        // set; the buffer and views are live.
        unsafe { self.gpu.device.update_descriptor_sets(&writes, &[]) };
        Ok(())
    }

    /// Submits the plan's command buffer, optionally waiting for a semaphore at a stage
    /// and signalling another when done.
    fn submit(
        &mut self,
        plan: &FramePlan,
        wait: Option<(vk::Semaphore, vk::PipelineStageFlags2)>,
        signal: Option<vk::Semaphore>,
    ) -> Result<(), RenderError> {
        let start = std::time::Instant::now();
        let result = self.submit_inner(plan, wait, signal);
        self.cpu.submit_ms = ms_since(start);
        self.cpu.thread_cpu_ms = thread_cpu_ms() - self.cpu_clock_start;
        result
    }

    fn submit_inner(
        &mut self,
        plan: &FramePlan,
        wait: Option<(vk::Semaphore, vk::PipelineStageFlags2)>,
        signal: Option<vk::Semaphore>,
    ) -> Result<(), RenderError> {
        let (slot_index, serial) = (plan.slot_index, plan.serial);
        let device = &self.gpu.device;
        let slot = &mut self.slots[slot_index];
        let cmd_infos = [vk::CommandBufferSubmitInfo::default().command_buffer(slot.cmd)];
        let waits: Vec<vk::SemaphoreSubmitInfo> = wait
            .iter()
            .map(|&(semaphore, stage)| {
                vk::SemaphoreSubmitInfo::default()
                    .semaphore(semaphore)
                    .stage_mask(stage)
            })
            .collect();
        let signals: Vec<vk::SemaphoreSubmitInfo> = signal
            .iter()
            .map(|&semaphore| {
                vk::SemaphoreSubmitInfo::default()
                    .semaphore(semaphore)
                    .stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            })
            .collect();
        let submit = vk::SubmitInfo2::default()
            .command_buffer_infos(&cmd_infos)
            .wait_semaphore_infos(&waits)
            .signal_semaphore_infos(&signals);
        // SAFETY: the fence was waited (so it is signalled and unused) and the command
        // buffer is fully recorded; the queue is used from this thread only.
        unsafe {
            device.reset_fences(&[slot.fence]).vk("vkResetFences")?;
            device
                .queue_submit2(self.gpu.queue, &[submit], slot.fence)
                .vk("vkQueueSubmit2")?;
        }
        slot.serial = serial;
        self.serial = serial;
        Ok(())
    }

    /// CPU time of the last frame (see [`FrameCpuTimes`]).
    pub fn last_frame_cpu(&self) -> FrameCpuTimes {
        self.cpu
    }

    /// The read-back frames, one per target layer.
    fn read_back(&mut self) -> Vec<Frame> {
        let start = std::time::Instant::now();
        let frames = self.read_back_inner();
        self.cpu.readback_ms = ms_since(start);
        frames
    }

    fn read_back_inner(&self) -> Vec<Frame> {
        let target = self.target.as_ref().expect("target exists after a frame");
        let layer_bytes = target.width as usize * target.height as usize * 4;
        let rgba = target
            .color_readback
            .as_ref()
            .expect("read-back buffer exists")
            .read();
        let id_bytes = target
            .id_readback
            .as_ref()
            .expect("read-back buffer exists")
            .read();
        rgba.chunks_exact(layer_bytes)
            .zip(id_bytes.chunks_exact(layer_bytes))
            .map(|(rgba, ids)| Frame {
                width: target.width,
                height: target.height,
                rgba: rgba.to_vec(),
                ids: ids
                    .chunks_exact(4)
                    .map(|b| u32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
                    .collect(),
            })
            .collect()
    }
}

fn ms_since(start: std::time::Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// The panel quad's push constants: world corners and the camera for one view (or the
/// window rectangle of a docked panel, in a `target`-pixel image); for both eyes in one
/// pass, each eye's clip-space corners.
fn panel_draw(
    quad: &PanelQuad,
    view: &EyeView,
    stereo: Option<[&EyeView; 2]>,
    target: (u32, u32),
) -> PanelDraw {
    let world = quad.corners.map(|p| glam::Vec4::new(p[0], p[1], p[2], 1.0));
    match stereo {
        None => PanelDraw::Mono(PanelPush::of(
            quad,
            view.clip_from_world.to_cols_array_2d(),
            target,
        )),
        Some([left, right]) => {
            let clip = |eye: &EyeView| world.map(|p| (eye.clip_from_world * p).into());
            PanelDraw::Stereo(PanelStereoPush {
                left: clip(left),
                right: clip(right),
            })
        }
    }
}

fn style_gpu(color: [f32; 4], mode: DrawMode, id_value: u32) -> StyleGpu {
    let (mode, alpha) = match mode {
        DrawMode::Opaque => (PASS_OPAQUE, 1.0),
        DrawMode::Ghost { alpha } => (PASS_GHOST, alpha.clamp(0.0, 1.0)),
        DrawMode::Hidden => (MODE_HIDDEN, 0.0),
    };
    StyleGpu {
        color: [color[0], color[1], color[2], alpha],
        mode,
        id_value,
        _pad: [0; 2],
    }
}

fn image_barrier<'a>(
    image: &Image,
    aspect: vk::ImageAspectFlags,
    src: (vk::PipelineStageFlags2, vk::AccessFlags2),
    dst: (vk::PipelineStageFlags2, vk::AccessFlags2),
    old: vk::ImageLayout,
    new: vk::ImageLayout,
) -> vk::ImageMemoryBarrier2<'a> {
    raw_image_barrier(image.image, all_layers(aspect), src, dst, old, new)
}

/// A layout transition of `range` of any image (also ones the renderer does not own).
pub(crate) fn raw_image_barrier<'a>(
    image: vk::Image,
    range: vk::ImageSubresourceRange,
    src: (vk::PipelineStageFlags2, vk::AccessFlags2),
    dst: (vk::PipelineStageFlags2, vk::AccessFlags2),
    old: vk::ImageLayout,
    new: vk::ImageLayout,
) -> vk::ImageMemoryBarrier2<'a> {
    vk::ImageMemoryBarrier2::default()
        .src_stage_mask(src.0)
        .src_access_mask(src.1)
        .dst_stage_mask(dst.0)
        .dst_access_mask(dst.1)
        .old_layout(old)
        .new_layout(new)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(range)
}

fn color_attachment<'a>(
    image: &Image,
    resolve: Option<&Image>,
    clear: vk::ClearColorValue,
    load: vk::AttachmentLoadOp,
    store: vk::AttachmentStoreOp,
) -> vk::RenderingAttachmentInfo<'a> {
    let info = vk::RenderingAttachmentInfo::default()
        .image_view(image.view)
        .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
        .load_op(load)
        .store_op(store)
        .clear_value(vk::ClearValue { color: clear });
    match resolve {
        Some(target) => info
            .resolve_mode(vk::ResolveModeFlags::AVERAGE)
            .resolve_image_view(target.view)
            .resolve_image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL),
        None => info,
    }
}

fn depth_attachment<'a>(
    image: &Image,
    load: vk::AttachmentLoadOp,
    store: vk::AttachmentStoreOp,
) -> vk::RenderingAttachmentInfo<'a> {
    vk::RenderingAttachmentInfo::default()
        .image_view(image.view)
        .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
        .load_op(load)
        .store_op(store)
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        })
}

fn destroy_slot(gpu: &mut Gpu, mut slot: FrameSlot) {
    // SAFETY: the caller waited for the slot's fence (or never submitted from it);
    // destroying the pool frees its command buffer; null handles are ignored. The
    // descriptor set is freed with its pool.
    unsafe {
        gpu.device.destroy_fence(slot.fence, None);
        gpu.device.destroy_command_pool(slot.pool, None);
    }
    for buffer in [slot.styles.take(), slot.views.take()]
        .into_iter()
        .flatten()
    {
        buffer.destroy(&gpu.device, &mut gpu.allocator);
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // SAFETY: waiting for idle has no preconditions; afterwards nothing is pending.
        let _ = unsafe { self.gpu.device.device_wait_idle() };
        for slot in std::mem::take(&mut self.slots) {
            destroy_slot(&mut self.gpu, slot);
        }
        if let Some(panel) = self.panel.take() {
            panel.destroy(&mut self.gpu);
        }
        if let Some(target) = self.target.take() {
            target.destroy(&self.gpu.device, &mut self.gpu.allocator);
        }
        self.meshes
            .destroy_all(&self.gpu.device, &mut self.gpu.allocator);
        self.pipelines.destroy(&self.gpu.device);
        // SAFETY: the GPU is idle and the sets allocated from the pool are unused.
        unsafe {
            self.gpu
                .device
                .destroy_descriptor_pool(self.descriptor_pool, None)
        };
        // self.gpu drops next: allocator, device, messenger, instance.
    }
}

#[cfg(test)]
mod tests {
    use super::thread_cpu_ms;

    /// The thread clock advances with work and never runs ahead of the wall clock.
    #[test]
    fn thread_cpu_clock_counts_this_threads_work() {
        let (wall, cpu) = (std::time::Instant::now(), thread_cpu_ms());
        let mut x = 0u64;
        while wall.elapsed().as_millis() < 30 {
            x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(7));
        }
        let used = thread_cpu_ms() - cpu;
        let elapsed = wall.elapsed().as_secs_f64() * 1e3;
        assert!(used > 1.0, "busy loop used {used} ms of CPU");
        assert!(used <= elapsed + 1.0, "{used} ms CPU in {elapsed} ms");
        // Sleeping uses (almost) none.
        let before = thread_cpu_ms();
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert!(thread_cpu_ms() - before < 5.0);
    }
}
