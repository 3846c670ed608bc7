//! Target images the renderer does not own: an OpenXR swapchain's images (a later
//! issue), or [`ExternalTestImages`] allocated "as if external" for tests.
//!
//! Invariant: the renderer creates nothing from an [`ExternalTarget`] (no views, no
//! memory) and never destroys its images; it only records barriers on and blits into
//! them ([`Renderer::render_external`](super::Renderer::render_external)). The owner
//! frees them, after the GPU is done (e.g. after `Renderer::wait_idle`).
//!
//! Stereo uses one array layer per eye. On a device with multiview, a 2-layer target is
//! drawn in one pass with view mask 0b11 into 2-layer intermediate images (ids, opaque,
//! panel quad; the OIT ghost and composite passes exist for multiview too), and both
//! layers are blitted at once;
//! otherwise, for scenes with translucent surfaces (see [`stereo_path`]), or with
//! [`RendererOptions::two_pass_stereo`](super::RendererOptions), each layer is drawn in
//! its own pass through the single-view pipelines and blitted
//! into its layer ([`stereo_path`]).

use std::marker::PhantomData;

use ash::vk::{self, Handle};

use super::buffers::GpuBuffer;
use super::target::layer_copy;
use super::{raw_image_barrier, RenderError, Renderer, VkResultExt};

/// A target of `images` after checking they exist and have an area.
fn checked_images<'a>(
    images: &[u64],
    width: u32,
    height: u32,
    layers: u32,
    depth: bool,
) -> Result<ExternalTarget<'a>, RenderError> {
    if images.is_empty() || layers == 0 || width == 0 || height == 0 {
        return Err(RenderError::External {
            detail: format!(
                "{} images of {width}×{height}, {layers} layers: need at least one non-empty image",
                images.len()
            ),
        });
    }
    Ok(ExternalTarget {
        images: images.iter().map(|&h| vk::Image::from_raw(h)).collect(),
        width,
        height,
        layers,
        depth,
        owner: PhantomData,
    })
}

/// How a stereo frame is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StereoPath {
    /// Both eyes in one pass (view mask 0b11) into 2-layer images.
    Multiview,
    /// One pass per eye (layer) through the single-view pipelines.
    OnePassPerEye,
}

/// The path for `layers` views: multiview when the device offers it, there are exactly
/// two layers, two passes are not forced and the scene has nothing translucent.
///
/// Translucent scenes (ghosts, x-ray) go one pass per eye for now: on lavapipe the
/// multiview OIT passes accumulate about one translucent layer more than the per-eye
/// passes do (found by `multiview_frames_equal_one_pass_per_eye_frames`, not explained
/// yet), while opaque surfaces, ids and the panel come out bit-identical.
pub fn stereo_path(
    multiview: bool,
    layers: u32,
    forced_two_pass: bool,
    translucent: bool,
) -> StereoPath {
    if multiview && layers == 2 && !forced_two_pass && !translucent {
        StereoPath::Multiview
    } else {
        StereoPath::OnePassPerEye
    }
}

/// Images of one size, format and layer count that the renderer draws into but does not
/// own. They must be 2D, one mip level, single-sampled, created with
/// `TRANSFER_DST` usage on the renderer's device, and in `COLOR_ATTACHMENT_OPTIMAL`
/// or `UNDEFINED` layout whenever a frame is recorded into them (a layer's contents
/// are discarded; the image is left in `COLOR_ATTACHMENT_OPTIMAL`). The lifetime ties
/// the target to whatever keeps the images alive.
///
/// The renderer's colour is UNORM with display-ready values; a blit into an `_SRGB`
/// format encodes it once more (too bright), so pick a UNORM swapchain format.
#[derive(Clone, Debug)]
pub struct ExternalTarget<'a> {
    pub(crate) images: Vec<vk::Image>,
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) layers: u32,
    /// Depth images (`D32_SFLOAT`) that get the frame's depth, not colour.
    pub(crate) depth: bool,
    owner: PhantomData<&'a ()>,
}

impl<'a> ExternalTarget<'a> {
    /// Wraps raw `VkImage` handles (as OpenXR's `XrSwapchainImageVulkanKHR::image`
    /// gives them) of `format` (a raw `VkFormat`), `width`×`height` pixels and
    /// `layers` array layers. Fails if the device cannot blit into `format`.
    ///
    /// # Safety
    /// Every handle is a live image of `renderer`'s device with the described format,
    /// size, layer count and the properties listed on [`ExternalTarget`], and stays
    /// alive for `'a` and until the GPU has finished every frame rendered into it.
    pub unsafe fn from_raw(
        renderer: &Renderer,
        images: &[u64],
        format: i32,
        width: u32,
        height: u32,
        layers: u32,
    ) -> Result<ExternalTarget<'a>, RenderError> {
        let format = vk::Format::from_raw(format);
        if !renderer.gpu.can_blit_into(format) {
            return Err(RenderError::External {
                detail: format!("the device cannot blit into {format:?} images"),
            });
        }
        checked_images(images, width, height, layers, false)
    }

    /// Wraps raw depth images to receive a frame's depth
    /// ([`Renderer::render_external_with_depth`]): as [`ExternalTarget::from_raw`], but
    /// of `D32_SFLOAT` (the renderer's depth format; the raw `format` must be it),
    /// created with `TRANSFER_DST` usage and in `DEPTH_STENCIL_ATTACHMENT_OPTIMAL` or
    /// `UNDEFINED` layout when a frame is recorded (they are left in
    /// `DEPTH_STENCIL_ATTACHMENT_OPTIMAL`).
    ///
    /// # Safety
    /// As [`ExternalTarget::from_raw`], for depth images.
    pub unsafe fn depth_from_raw(
        images: &[u64],
        format: i32,
        width: u32,
        height: u32,
        layers: u32,
    ) -> Result<ExternalTarget<'a>, RenderError> {
        let format = vk::Format::from_raw(format);
        if format != super::pipeline::DEPTH_FORMAT {
            return Err(RenderError::External {
                detail: format!(
                    "depth images of {format:?}: the renderer copies its depth as {:?}",
                    super::pipeline::DEPTH_FORMAT
                ),
            });
        }
        checked_images(images, width, height, layers, true)
    }

    /// Image `index`, or an error naming the count.
    pub(crate) fn image(&self, index: usize) -> Result<vk::Image, RenderError> {
        self.images
            .get(index)
            .copied()
            .ok_or_else(|| RenderError::External {
                detail: format!(
                    "image {index} requested, the target has {}",
                    self.images.len()
                ),
            })
    }

    /// Number of images (swapchain length).
    pub fn image_count(&self) -> usize {
        self.images.len()
    }

    /// Array layers per image (2 for a stereo swapchain).
    pub fn layers(&self) -> u32 {
        self.layers
    }

    /// Size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Waits for the GPU, then reads layer `layer` of image `index` back as RGBA8 rows
    /// from the top-left pixel (a 4-byte format such as `R8G8B8A8_UNORM`; the bytes
    /// are the format's own order). The image must have been rendered into by
    /// [`Renderer::render_external`] and not yet handed back to its owner (for an
    /// OpenXR swapchain: before xrReleaseSwapchainImage); it was created with
    /// `TRANSFER_SRC` usage.
    pub fn read_layer(
        &self,
        renderer: &mut Renderer,
        index: usize,
        layer: u32,
    ) -> Result<Vec<u8>, RenderError> {
        let image = self.image(index)?;
        if self.depth {
            return Err(RenderError::External {
                detail: "depth images are not read back as colour".into(),
            });
        }
        if layer >= self.layers {
            return Err(RenderError::External {
                detail: format!("layer {layer} read, the target has {}", self.layers),
            });
        }
        read_image_layer(renderer, image, self.width, self.height, layer)
    }
}

/// Images allocated the way an OpenXR runtime would (RGBA8 UNORM array images with
/// colour-attachment and transfer usage, raw `vkAllocateMemory`, not the renderer's
/// allocator), for tests of [`Renderer::render_external`](super::Renderer::render_external).
/// The test wraps them ([`ExternalTestImages::target`]), renders, reads layers back and
/// frees them with [`ExternalTestImages::destroy`] before the renderer is dropped.
#[must_use = "destroy the images with ExternalTestImages::destroy"]
pub struct ExternalTestImages {
    images: Vec<(vk::Image, vk::DeviceMemory)>,
    width: u32,
    height: u32,
    layers: u32,
}

/// Allocates device-local memory for `image` with raw `vkAllocateMemory` and binds it.
fn bind_device_local(
    gpu: &super::device::Gpu,
    image: vk::Image,
) -> Result<vk::DeviceMemory, RenderError> {
    let device = &gpu.device;
    // SAFETY: the image is a live image of this device.
    let requirements = unsafe { device.get_image_memory_requirements(image) };
    // SAFETY: a query on the live physical device.
    let memory_props = unsafe {
        gpu.instance
            .get_physical_device_memory_properties(gpu.physical)
    };
    let memory_type = (0..memory_props.memory_type_count)
        .find(|&i| {
            requirements.memory_type_bits & (1 << i) != 0
                && memory_props.memory_types[i as usize]
                    .property_flags
                    .contains(vk::MemoryPropertyFlags::DEVICE_LOCAL)
        })
        .ok_or_else(|| RenderError::External {
            detail: "no device-local memory type fits the test image".into(),
        })?;
    let alloc = vk::MemoryAllocateInfo::default()
        .allocation_size(requirements.size)
        .memory_type_index(memory_type);
    // SAFETY: size and type come from the image's requirements.
    let memory = unsafe { device.allocate_memory(&alloc, None) }.vk("vkAllocateMemory")?;
    // SAFETY: fresh memory of the image's own requirements, bound once at offset 0.
    if let Err(e) = unsafe { device.bind_image_memory(image, memory, 0) } {
        // SAFETY: the memory is bound to nothing.
        unsafe { device.free_memory(memory, None) };
        return Err(RenderError::Vulkan {
            call: "vkBindImageMemory",
            result: e,
        });
    }
    Ok(memory)
}

/// Format of [`ExternalTestImages`] (the renderer's colour format, so blits copy bytes).
const TEST_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;

impl ExternalTestImages {
    /// Creates `count` images of `width`×`height` with `layers` array layers.
    pub fn allocate(
        renderer: &Renderer,
        count: usize,
        width: u32,
        height: u32,
        layers: u32,
    ) -> Result<ExternalTestImages, RenderError> {
        let mut made = ExternalTestImages {
            images: Vec::new(),
            width,
            height,
            layers,
        };
        for _ in 0..count {
            match made.allocate_one(renderer) {
                Ok(pair) => made.images.push(pair),
                Err(e) => {
                    made.destroy(renderer);
                    return Err(e);
                }
            }
        }
        Ok(made)
    }

    fn allocate_one(
        &self,
        renderer: &Renderer,
    ) -> Result<(vk::Image, vk::DeviceMemory), RenderError> {
        let gpu = &renderer.gpu;
        let device = &gpu.device;
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(TEST_FORMAT)
            .extent(vk::Extent3D {
                width: self.width,
                height: self.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(self.layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(
                vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::TRANSFER_DST
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::SAMPLED,
            )
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: a valid 2D array image description.
        let image = unsafe { device.create_image(&info, None) }.vk("vkCreateImage")?;
        match bind_device_local(gpu, image) {
            Ok(memory) => Ok((image, memory)),
            Err(e) => {
                // SAFETY: the image has no memory bound and is unused.
                unsafe { device.destroy_image(image, None) };
                Err(e)
            }
        }
    }

    /// The images as an [`ExternalTarget`], which cannot outlive them.
    pub fn target(&self, renderer: &Renderer) -> Result<ExternalTarget<'_>, RenderError> {
        let handles: Vec<u64> = self.images.iter().map(|(i, _)| i.as_raw()).collect();
        // SAFETY: the handles are live images of the renderer's device with this
        // format, size and layer count and TRANSFER_DST usage; the returned target
        // borrows `self`, so it cannot outlive them, and `destroy` waits for the GPU.
        unsafe {
            ExternalTarget::from_raw(
                renderer,
                &handles,
                TEST_FORMAT.as_raw(),
                self.width,
                self.height,
                self.layers,
            )
        }
    }

    /// Waits for the GPU, then reads array layer `layer` of image `index` back as RGBA8
    /// rows from the top-left pixel. The image must have been rendered into (it is in
    /// `COLOR_ATTACHMENT_OPTIMAL`) and is left that way.
    pub fn read_layer(
        &self,
        renderer: &mut Renderer,
        index: usize,
        layer: u32,
    ) -> Result<Vec<u8>, RenderError> {
        assert!(layer < self.layers, "layer {layer} of {}", self.layers);
        let (image, _) = self.images[index];
        read_image_layer(renderer, image, self.width, self.height, layer)
    }

    /// Waits for the GPU and frees the images and their memory.
    pub fn destroy(self, renderer: &Renderer) {
        let device = &renderer.gpu.device;
        // SAFETY: after the wait nothing uses the images; each is destroyed once,
        // before its memory is freed.
        unsafe {
            let _ = device.device_wait_idle();
            for &(image, memory) in &self.images {
                device.destroy_image(image, None);
                device.free_memory(memory, None);
            }
        }
    }
}

/// Waits for the GPU, then reads one layer of a `width`×`height` RGBA8-sized colour
/// image of the renderer's device (in `COLOR_ATTACHMENT_OPTIMAL`, left so) back as
/// rows from the top-left pixel.
fn read_image_layer(
    renderer: &mut Renderer,
    image: vk::Image,
    width: u32,
    height: u32,
    layer: u32,
) -> Result<Vec<u8>, RenderError> {
    renderer.wait_idle()?;
    let bytes = u64::from(width) * u64::from(height) * 4;
    let gpu = &mut renderer.gpu;
    let buffer = GpuBuffer::new(
        &gpu.device,
        &mut gpu.allocator,
        "external-readback",
        bytes,
        vk::BufferUsageFlags::TRANSFER_DST,
        gpu_allocator::MemoryLocation::GpuToCpu,
    )?;
    let result = copy_layer(
        &gpu.device,
        gpu.queue,
        gpu.queue_family,
        image,
        (width, height),
        layer,
        &buffer,
    );
    let pixels = result.map(|()| buffer.read().to_vec());
    buffer.destroy(&gpu.device, &mut gpu.allocator);
    pixels
}

/// Records, submits and waits for a copy of one layer into `buffer`.
#[allow(clippy::too_many_arguments)]
fn copy_layer(
    device: &ash::Device,
    queue: vk::Queue,
    queue_family: u32,
    image: vk::Image,
    (width, height): (u32, u32),
    layer: u32,
    buffer: &GpuBuffer,
) -> Result<(), RenderError> {
    let pool_info = vk::CommandPoolCreateInfo::default().queue_family_index(queue_family);
    // SAFETY: valid create info for the renderer's queue family.
    let pool = unsafe { device.create_command_pool(&pool_info, None) }.vk("vkCreateCommandPool")?;
    let mut fence = vk::Fence::null();
    // SAFETY: the pool and fence are live and only used here; the renderer's GPU
    // work is finished (read_layer waited), so the image is idle in
    // COLOR_ATTACHMENT_OPTIMAL; the queue is used from this thread only.
    let result = unsafe {
        (|| {
            fence = device
                .create_fence(&vk::FenceCreateInfo::default(), None)
                .vk("vkCreateFence")?;
            let alloc = vk::CommandBufferAllocateInfo::default()
                .command_pool(pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            let cmd = device
                .allocate_command_buffers(&alloc)
                .vk("vkAllocateCommandBuffers")?[0];
            device
                .begin_command_buffer(
                    cmd,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )
                .vk("vkBeginCommandBuffer")?;
            let range = vk::ImageSubresourceRange {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                base_mip_level: 0,
                level_count: 1,
                base_array_layer: layer,
                layer_count: 1,
            };
            let barrier = |src, dst, old, new| raw_image_barrier(image, range, src, dst, old, new);
            let copy = (
                vk::PipelineStageFlags2::COPY,
                vk::AccessFlags2::TRANSFER_READ,
            );
            let anything = (
                vk::PipelineStageFlags2::ALL_COMMANDS,
                vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE,
            );
            let to_copy = [barrier(
                anything,
                copy,
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            )];
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&to_copy),
            );
            let region = layer_copy(width, height, layer, 0);
            device.cmd_copy_image_to_buffer(
                cmd,
                image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                buffer.buffer,
                &[region],
            );
            let back = [barrier(
                copy,
                anything,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            )];
            let to_host = [vk::MemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::COPY)
                .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                .dst_stage_mask(vk::PipelineStageFlags2::HOST)
                .dst_access_mask(vk::AccessFlags2::HOST_READ)];
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default()
                    .image_memory_barriers(&back)
                    .memory_barriers(&to_host),
            );
            device.end_command_buffer(cmd).vk("vkEndCommandBuffer")?;
            let cmds = [vk::CommandBufferSubmitInfo::default().command_buffer(cmd)];
            let submit = vk::SubmitInfo2::default().command_buffer_infos(&cmds);
            device
                .queue_submit2(queue, &[submit], fence)
                .vk("vkQueueSubmit2")?;
            device
                .wait_for_fences(&[fence], true, u64::MAX)
                .vk("vkWaitForFences")
        })()
    };
    // SAFETY: the submit finished (or never happened); a failed wait leaves the
    // device lost, where destroying is still allowed; a null fence is ignored.
    unsafe {
        if result.is_err() {
            let _ = device.device_wait_idle();
        }
        device.destroy_fence(fence, None);
        device.destroy_command_pool(pool, None);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::{stereo_path, StereoPath};

    #[test]
    fn multiview_only_for_two_layers_on_a_multiview_device_unless_forced() {
        use StereoPath::{Multiview, OnePassPerEye};
        let cases = [
            ((true, 2, false, false), Multiview),
            ((true, 2, true, false), OnePassPerEye),
            ((true, 2, false, true), OnePassPerEye),
            ((false, 2, false, false), OnePassPerEye),
            ((true, 1, false, false), OnePassPerEye),
            ((true, 3, false, false), OnePassPerEye),
            ((false, 1, true, true), OnePassPerEye),
        ];
        for ((multiview, layers, forced, translucent), expected) in cases {
            assert_eq!(
                stereo_path(multiview, layers, forced, translucent),
                expected,
                "multiview {multiview}, {layers} layers, forced {forced}, translucent {translucent}"
            );
        }
    }
}
