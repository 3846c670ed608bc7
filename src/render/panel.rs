//! The UI panel: egui (through egui-ash-renderer) draws into a 2D RGBA8 UNORM image,
//! which the opaque pass samples on a quad ([`PanelQuad`](super::PanelQuad)).
//!
//! egui-ash-renderer renders one view. It keeps one set of vertex/index buffers per
//! frame in flight and takes them round-robin, one per panel frame: a panel frame's
//! buffers were last used two panel frames earlier, which is at least two frames
//! earlier and so complete once this frame's slot has been waited for. The panel
//! image is written by each panel frame after the previous frame's reads in queue
//! order (a barrier, no CPU wait), and the descriptor set always points at it. What
//! egui rewrites in place — textures it sets or frees — and a new panel image need
//! every frame in flight finished first: only those panel frames wait
//! ([`PanelPass::needs_idle`], `Renderer::prepare_panel`). The pass is created on the
//! first panel frame, so renderers that never show a panel pay nothing.
//!
//! Drop order: the egui renderer before its allocator (an `Arc<Mutex<_>>` of its own,
//! next to the renderer's), both before the device; [`PanelPass::destroy`] does this.

use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

use super::buffers::as_bytes;
use super::device::Gpu;
use super::pipeline::{self, PipelineDesc, COLOR_FORMAT, WRITE_ALL};
use super::target::Image;
use super::{image_barrier, PanelQuad, PanelUi, RenderError, VkResultExt, PANEL_BACKGROUND};

/// Format of the panel image: UNORM, because egui-ash-renderer's sRGB path makes text
/// nearly invisible (NOTES.md) and the colour target is UNORM too.
pub(crate) const PANEL_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;

static PANEL_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/panel.spv"));
static PANEL_MULTIVIEW_SPV: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/panel_multiview.spv"));

/// Push constants of `shaders/panel.wgsl` (128 bytes, the guaranteed minimum).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub(crate) struct PanelPush {
    pub clip_from_world: [[f32; 4]; 4],
    pub corners: [[f32; 4]; 4],
}

/// Push constants of the multiview `shaders/panel.wgsl`: each eye's corners already in
/// its clip space (128 bytes too).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub(crate) struct PanelStereoPush {
    pub left: [[f32; 4]; 4],
    pub right: [[f32; 4]; 4],
}

/// How a frame draws the panel quad: one view, or both eyes in one multiview pass.
#[derive(Clone, Copy, Debug)]
pub(crate) enum PanelDraw {
    Mono(PanelPush),
    Stereo(PanelStereoPush),
}

impl PanelPush {
    /// The push constants drawing `quad` into a target of `target` pixels: its world
    /// corners through `clip_from_world`, or, for a quad on the window, its rectangle
    /// straight in clip space at depth 0 (nearest, so it covers the scene).
    pub fn of(quad: &PanelQuad, clip_from_world: [[f32; 4]; 4], target: (u32, u32)) -> PanelPush {
        match quad.window_rect {
            None => PanelPush {
                clip_from_world,
                corners: quad.corners.map(|p| [p[0], p[1], p[2], 1.0]),
            },
            Some([x0, y0, x1, y1]) => {
                // Vulkan's clip space: x and y from −1 at the target's left and top.
                let ndc_x = |x: f32| 2.0 * x / target.0.max(1) as f32 - 1.0;
                let ndc_y = |y: f32| 2.0 * y / target.1.max(1) as f32 - 1.0;
                let (l, r, t, b) = (ndc_x(x0), ndc_x(x1), ndc_y(y0), ndc_y(y1));
                PanelPush {
                    clip_from_world: glam::Mat4::IDENTITY.to_cols_array_2d(),
                    corners: [
                        [l, b, 0.0, 1.0],
                        [r, b, 0.0, 1.0],
                        [r, t, 0.0, 1.0],
                        [l, t, 0.0, 1.0],
                    ],
                }
            }
        }
    }
}

fn egui_error(what: &str, e: egui_ash_renderer::RendererError) -> RenderError {
    RenderError::Panel {
        detail: format!("{what}: {e}"),
    }
}

pub(crate) struct PanelPass {
    egui: Option<egui_ash_renderer::Renderer<egui_ash_renderer::allocator::GpuAllocator>>,
    egui_allocator: Option<Arc<Mutex<Allocator>>>,
    /// Command pool egui-ash-renderer allocates its texture-upload buffers from.
    upload_pool: vk::CommandPool,
    image: Option<Image>,
    pixels: (u32, u32),
    sampler: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    /// The quad for single-pass stereo (view mask 0b11), on devices with multiview.
    pipeline_multiview: vk::Pipeline,
    descriptor_pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    /// Textures egui asked to free after a frame that may still be in flight.
    pending_free: Vec<egui::TextureId>,
}

impl PanelPass {
    /// Creates the pass; its quad pipeline matches the opaque pass (`samples`, colour
    /// and depth formats).
    pub fn new(gpu: &Gpu, samples: vk::SampleCountFlags) -> Result<PanelPass, RenderError> {
        let device = &gpu.device;
        let mut pass = PanelPass {
            egui: None,
            egui_allocator: None,
            upload_pool: vk::CommandPool::null(),
            image: None,
            pixels: (0, 0),
            sampler: vk::Sampler::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            pipeline_multiview: vk::Pipeline::null(),
            descriptor_pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            pending_free: Vec::new(),
        };
        // On error, destroy() releases what was made (null handles are ignored).
        match pass.init(gpu, samples) {
            Ok(()) => Ok(pass),
            Err(e) => {
                pass.destroy_objects(device);
                Err(e)
            }
        }
    }

    fn init(&mut self, gpu: &Gpu, samples: vk::SampleCountFlags) -> Result<(), RenderError> {
        let device = &gpu.device;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(gpu.queue_family)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT);
        // SAFETY: valid create info for this device's queue family.
        self.upload_pool =
            unsafe { device.create_command_pool(&pool_info, None) }.vk("vkCreateCommandPool")?;
        let sampler_info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::LINEAR)
            .min_filter(vk::Filter::LINEAR)
            .mipmap_mode(vk::SamplerMipmapMode::NEAREST)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .max_lod(0.0);
        // SAFETY: valid create info.
        self.sampler =
            unsafe { device.create_sampler(&sampler_info, None) }.vk("vkCreateSampler")?;
        let bindings = [
            vk::DescriptorSetLayoutBinding::default()
                .binding(0)
                .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
            vk::DescriptorSetLayoutBinding::default()
                .binding(1)
                .descriptor_type(vk::DescriptorType::SAMPLER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
        ];
        let set_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: valid create info.
        self.set_layout = unsafe { device.create_descriptor_set_layout(&set_info, None) }
            .vk("vkCreateDescriptorSetLayout")?;
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX,
            offset: 0,
            size: std::mem::size_of::<PanelPush>() as u32,
        }];
        let set_layouts = [self.set_layout];
        let layout_info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&set_layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: valid create info; the set layout is live.
        self.layout = unsafe { device.create_pipeline_layout(&layout_info, None) }
            .vk("vkCreatePipelineLayout")?;
        let pool_sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::SAMPLED_IMAGE,
                descriptor_count: 1,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::SAMPLER,
                descriptor_count: 1,
            },
        ];
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&pool_sizes);
        // SAFETY: valid create info.
        self.descriptor_pool = unsafe { device.create_descriptor_pool(&pool_info, None) }
            .vk("vkCreateDescriptorPool")?;
        let set_info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.descriptor_pool)
            .set_layouts(&set_layouts);
        // SAFETY: the pool was sized for this one set.
        self.set = unsafe { device.allocate_descriptor_sets(&set_info) }
            .vk("vkAllocateDescriptorSets")?[0];

        self.pipeline = self.quad_pipeline(device, samples, PANEL_SPV, 0)?;
        if gpu.info.multiview {
            let mask = pipeline::STEREO_VIEW_MASK;
            self.pipeline_multiview =
                self.quad_pipeline(device, samples, PANEL_MULTIVIEW_SPV, mask)?;
        }

        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: gpu.instance.clone(),
            device: device.clone(),
            physical_device: gpu.physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })
        .map_err(|source| RenderError::Allocation {
            what: "creating the panel's allocator".into(),
            source,
        })?;
        let allocator = Arc::new(Mutex::new(allocator));
        self.egui_allocator = Some(allocator.clone());
        let egui = egui_ash_renderer::Renderer::with_gpu_allocator(
            allocator,
            device.clone(),
            egui_ash_renderer::RenderMode::DynamicRendering(egui_ash_renderer::DynamicRendering {
                color_attachment_format: PANEL_FORMAT,
                depth_attachment_format: None,
                stencil_attachment_format: None,
            }),
            egui_ash_renderer::Options {
                // One buffer set per frame in flight (module docs).
                in_flight_frames: super::FRAMES_IN_FLIGHT,
                enable_depth_test: false,
                enable_depth_write: false,
                srgb_framebuffer: false,
            },
        )
        .map_err(|e| egui_error("creating the egui renderer", e))?;
        self.egui = Some(egui);
        Ok(())
    }

    /// The quad pipeline from `spv` for `view_mask`, matching the opaque pass.
    fn quad_pipeline(
        &self,
        device: &ash::Device,
        samples: vk::SampleCountFlags,
        spv: &[u8],
        view_mask: u32,
    ) -> Result<vk::Pipeline, RenderError> {
        let module = pipeline::shader_module(device, spv)?;
        let no_blend = vk::PipelineColorBlendAttachmentState::default().color_write_mask(WRITE_ALL);
        let built = pipeline::build(
            device,
            self.layout,
            &PipelineDesc {
                vs: (module, c"vs_panel"),
                fs: (module, c"fs_panel"),
                vertex_input: false,
                color_formats: &[COLOR_FORMAT],
                blends: &[no_blend],
                depth: Some((true, vk::CompareOp::LESS)),
                samples,
                view_mask,
            },
        );
        // SAFETY: the pipeline keeps no reference to its module after creation.
        unsafe { device.destroy_shader_module(module, None) };
        built
    }

    /// Whether preparing a panel of `pixels` for `ui` changes something a frame in
    /// flight may still use: the image (first frame, new size) or egui's textures.
    pub fn needs_idle(&self, pixels: (u32, u32), ui: &PanelUi) -> bool {
        self.image.is_none()
            || self.pixels != pixels
            || !ui.textures_set.is_empty()
            || !self.pending_free.is_empty()
    }

    /// Prepares a frame's panel: (re)creates the image and points the descriptor set at
    /// it, frees the textures the previous panel frame released and applies `ui`'s
    /// texture changes.
    ///
    /// The caller has waited for this frame's slot and, when [`PanelPass::needs_idle`]
    /// says so, for every frame in flight.
    pub fn prepare(
        &mut self,
        gpu: &mut Gpu,
        pixels: (u32, u32),
        ui: &PanelUi,
    ) -> Result<(), RenderError> {
        if self.image.is_none() || self.pixels != pixels {
            if let Some(mut old) = self.image.take() {
                old.destroy(&gpu.device, &mut gpu.allocator);
            }
            self.image = Some(Image::new(
                &gpu.device,
                &mut gpu.allocator,
                "panel",
                (pixels.0, pixels.1, 1),
                PANEL_FORMAT,
                vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
                vk::SampleCountFlags::TYPE_1,
            )?);
            self.pixels = pixels;
            self.write_set(gpu);
        }
        let egui = self.egui.as_mut().expect("created in new");
        for id in self.pending_free.drain(..) {
            egui.free_texture(id)
                .map_err(|e| egui_error("freeing a panel texture", e))?;
        }
        for (id, delta) in &ui.textures_set {
            egui.set_texture(gpu.queue, self.upload_pool, *id, delta)
                .map_err(|e| egui_error("uploading a panel texture", e))?;
        }
        self.pending_free.extend(ui.textures_free.iter().copied());
        Ok(())
    }

    /// Points the descriptor set at the panel image and the sampler.
    fn write_set(&self, gpu: &Gpu) {
        let image_info = [vk::DescriptorImageInfo {
            sampler: vk::Sampler::null(),
            image_view: self.image.as_ref().expect("image exists").view,
            image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        }];
        let sampler_info = [vk::DescriptorImageInfo {
            sampler: self.sampler,
            image_view: vk::ImageView::null(),
            image_layout: vk::ImageLayout::UNDEFINED,
        }];
        let writes = [
            vk::WriteDescriptorSet::default()
                .dst_set(self.set)
                .dst_binding(0)
                .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                .image_info(&image_info),
            vk::WriteDescriptorSet::default()
                .dst_set(self.set)
                .dst_binding(1)
                .descriptor_type(vk::DescriptorType::SAMPLER)
                .image_info(&sampler_info),
        ];
        // SAFETY: called right after the image was made, when nothing pending uses
        // the set (prepare's contract with needs_idle); view and sampler are live.
        unsafe { gpu.device.update_descriptor_sets(&writes, &[]) };
    }

    /// Records the egui pass into the panel image and leaves the image ready to be
    /// sampled by fragment shaders.
    ///
    /// # Safety
    /// `cmd` is recording outside a rendering scope, [`PanelPass::prepare`] ran for this
    /// frame with the same `ui`, and pending work that uses the panel image was
    /// submitted earlier to the same queue (the first barrier orders this pass after
    /// it).
    pub unsafe fn record_ui(
        &mut self,
        device: &ash::Device,
        cmd: vk::CommandBuffer,
        ui: &PanelUi,
    ) -> Result<(), RenderError> {
        let image = self.image.as_ref().expect("prepared before recording");
        let (width, height) = self.pixels;
        let extent = vk::Extent2D { width, height };
        let color = vk::ImageAspectFlags::COLOR;
        let to_attachment = [image_barrier(
            image,
            color,
            (
                vk::PipelineStageFlags2::ALL_COMMANDS,
                vk::AccessFlags2::NONE,
            ),
            (
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_READ | vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
            ),
            vk::ImageLayout::UNDEFINED,
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        )];
        let attachments = [vk::RenderingAttachmentInfo::default()
            .image_view(image.view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                color: vk::ClearColorValue {
                    float32: PANEL_BACKGROUND,
                },
            })];
        let to_sampled = [image_barrier(
            image,
            color,
            (
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
            ),
            (
                vk::PipelineStageFlags2::FRAGMENT_SHADER,
                vk::AccessFlags2::SHADER_SAMPLED_READ,
            ),
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        )];
        let egui = self.egui.as_mut().expect("created in new");
        // SAFETY: see the function's contract; the image and egui's objects live until
        // this frame's fence (recreating or rewriting them waits for it: needs_idle).
        unsafe {
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&to_attachment),
            );
            device.cmd_begin_rendering(
                cmd,
                &vk::RenderingInfo::default()
                    .render_area(vk::Rect2D {
                        offset: vk::Offset2D { x: 0, y: 0 },
                        extent,
                    })
                    .layer_count(1)
                    .color_attachments(&attachments),
            );
        }
        let drawn = egui.cmd_draw(cmd, extent, ui.pixels_per_point, &ui.primitives);
        // SAFETY: as above; the rendering scope begun above is ended exactly once.
        unsafe {
            device.cmd_end_rendering(cmd);
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&to_sampled),
            );
        }
        drawn.map_err(|e| egui_error("recording the egui pass", e))
    }

    /// Draws the panel quad.
    ///
    /// # Safety
    /// `cmd` is inside the opaque pass's rendering scope (colour `COLOR_FORMAT` and
    /// depth, the sample count given to [`PanelPass::new`], view mask 0 for
    /// [`PanelDraw::Mono`] and 0b11 for [`PanelDraw::Stereo`], which needs a device with
    /// multiview), after
    /// [`PanelPass::record_ui`] in the same command buffer; the viewport and scissor are
    /// set.
    pub unsafe fn record_quad(
        &self,
        device: &ash::Device,
        cmd: vk::CommandBuffer,
        draw: &PanelDraw,
    ) {
        let (pipeline, bytes) = match draw {
            PanelDraw::Mono(push) => (self.pipeline, as_bytes(std::slice::from_ref(push))),
            PanelDraw::Stereo(push) => (
                self.pipeline_multiview,
                as_bytes(std::slice::from_ref(push)),
            ),
        };
        // SAFETY: see the function's contract; the set points at the panel image, which
        // record_ui left in SHADER_READ_ONLY_OPTIMAL.
        unsafe {
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                self.layout,
                0,
                &[self.set],
                &[],
            );
            device.cmd_push_constants(cmd, self.layout, vk::ShaderStageFlags::VERTEX, 0, bytes);
            device.cmd_draw(cmd, 6, 1, 0, 0);
        }
    }

    /// Destroys the Vulkan objects other than the image (null handles are ignored) and
    /// drops egui's renderer before its allocator.
    fn destroy_objects(&mut self, device: &ash::Device) {
        // egui's textures and buffers go through its own allocator, which must outlive it.
        self.egui = None;
        self.egui_allocator = None;
        // SAFETY: the caller guarantees the GPU no longer uses these objects; the set is
        // freed with its pool; null handles are ignored.
        unsafe {
            device.destroy_pipeline(self.pipeline, None);
            device.destroy_pipeline(self.pipeline_multiview, None);
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_pool(self.descriptor_pool, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
            device.destroy_sampler(self.sampler, None);
            device.destroy_command_pool(self.upload_pool, None);
        }
    }

    /// Releases everything. The GPU must be idle.
    pub fn destroy(mut self, gpu: &mut Gpu) {
        if let Some(mut image) = self.image.take() {
            image.destroy(&gpu.device, &mut gpu.allocator);
        }
        self.destroy_objects(&gpu.device);
    }
}
