//! Recording a frame's command buffer: one `unsafe fn` per pass, each stating what it
//! needs of the command buffer and the target's layouts, in the order
//! [`Renderer::record_inner`] calls them (module docs of `render` list the passes).
//!
//! Every pass records into the slot's command buffer between `begin` and `end`, on the
//! target of the frame's size and layer count; the handles it records stay alive until
//! the frame's fence (the caller's part of each contract).

use ash::vk;

use super::buffers::{as_bytes, PendingCopy};
use super::pipeline::{PipelineSet, PushConstants, PASS_GHOST, PASS_OPAQUE, PASS_XRAY};
use super::target::{layer_copy, subresource, Target};
use super::{
    color_attachment, depth_attachment, image_barrier, ms_since, raw_image_barrier, DrawItem,
    FramePlan, Output, RenderError, Renderer, VkResultExt, BACKGROUND_COLOR, ID_BACKGROUND,
};

/// What every pass of one frame draws with.
struct Pass<'a> {
    cmd: vk::CommandBuffer,
    target: &'a Target,
    pipelines: PipelineSet,
    /// The slot's descriptor set (styles, OIT images, stereo views).
    set: vk::DescriptorSet,
    items: &'a [DrawItem],
    push: PushConstants,
    area: vk::Rect2D,
    /// 0 for one view, 0b11 for both eyes in one pass.
    view_mask: u32,
}

impl Pass<'_> {
    /// The rendering info of a pass over the whole target.
    fn rendering<'b>(
        &self,
        colors: &'b [vk::RenderingAttachmentInfo<'b>],
        depth: Option<&'b vk::RenderingAttachmentInfo<'b>>,
    ) -> vk::RenderingInfo<'b> {
        let info = vk::RenderingInfo::default()
            .render_area(self.area)
            .layer_count(1)
            .view_mask(self.view_mask)
            .color_attachments(colors);
        match depth {
            Some(depth) => info.depth_attachment(depth),
            None => info,
        }
    }
}

const DEPTH_TESTS: vk::PipelineStageFlags2 = vk::PipelineStageFlags2::from_raw(
    vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS.as_raw()
        | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS.as_raw(),
);

impl Renderer {
    pub(super) fn record(&mut self, plan: &FramePlan, output: &Output) -> Result<(), RenderError> {
        let start = std::time::Instant::now();
        let result = self.record_inner(plan, output);
        self.cpu.record_ms = ms_since(start);
        result
    }

    fn record_inner(&mut self, plan: &FramePlan, output: &Output) -> Result<(), RenderError> {
        let slot = &self.slots[plan.slot_index];
        let (cmd, pool, set) = (slot.cmd, slot.pool, slot.set);
        let device = &self.gpu.device;
        // SAFETY: the slot's fence was waited, so the pool's command buffer is not
        // pending.
        unsafe {
            device
                .reset_command_pool(pool, vk::CommandPoolResetFlags::empty())
                .vk("vkResetCommandPool")?;
            device
                .begin_command_buffer(
                    cmd,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )
                .vk("vkBeginCommandBuffer")?;
        }
        let target = self.target.as_ref().expect("target exists while recording");
        // SAFETY: cmd is recording; the target, the copies' buffers and the panel's
        // objects live until this frame's fence (prepare_frame made and retired them).
        unsafe {
            self.record_frame_start(cmd, target, &plan.copies);
            // 0. The UI panel into its own image (egui sets its own viewport/scissor).
            if let Some((_, ui)) = &plan.panel {
                let pass = self.panel.as_mut().expect("prepare_frame made the pass");
                pass.record_ui(&self.gpu.device, cmd, ui)?;
            }
        }
        let pipelines = if plan.view_mask == 0 {
            self.pipelines.mono
        } else {
            self.pipelines
                .multiview
                .expect("prepare_frame made the multiview pipelines")
        };
        let pass = Pass {
            cmd,
            target,
            pipelines,
            set,
            items: &plan.items,
            push: plan.push,
            area: vk::Rect2D {
                offset: vk::Offset2D { x: 0, y: 0 },
                extent: vk::Extent2D {
                    width: target.width,
                    height: target.height,
                },
            },
            view_mask: plan.view_mask,
        };
        // SAFETY: cmd is recording after record_frame_start (every attachment in its
        // attachment layout) and the panel's UI pass; the pipelines were built for the
        // plan's view mask and the target has its layer count; every handle lives until
        // this frame's fence.
        unsafe {
            self.record_viewport(&pass);
            // The id pass's depth is kept only for an external depth target.
            let keep_depth = matches!(output, Output::Layer { depth: Some(_), .. });
            self.record_id_pass(&pass, plan, keep_depth);
            self.record_opaque_pass(&pass, plan);
            if plan.has_ghost {
                self.record_ghost_pass(&pass, plan.has_xray);
                self.record_composite_pass(&pass);
            }
            self.record_output(cmd, target, output);
            device.end_command_buffer(cmd).vk("vkEndCommandBuffer")?;
        }
        Ok(())
    }

    /// Discards the previous frame's attachments (every one starts `UNDEFINED`, after
    /// all earlier work on it) and copies new meshes from staging to device-local
    /// buffers, visible to vertex input.
    ///
    /// # Safety
    /// `cmd` is recording; the target and the copies' buffers live until the frame's
    /// fence.
    unsafe fn record_frame_start(
        &self,
        cmd: vk::CommandBuffer,
        target: &Target,
        copies: &[PendingCopy],
    ) {
        let device = &self.gpu.device;
        let start: Vec<vk::ImageMemoryBarrier2> = target
            .attachments()
            .into_iter()
            .map(|(image, aspect)| {
                let (to, layout) = if aspect == vk::ImageAspectFlags::DEPTH {
                    (
                        (
                            DEPTH_TESTS,
                            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ
                                | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
                        ),
                        vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
                    )
                } else {
                    (
                        (
                            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                            vk::AccessFlags2::COLOR_ATTACHMENT_READ
                                | vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                        ),
                        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                    )
                };
                let from = (
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    vk::AccessFlags2::NONE,
                );
                image_barrier(image, aspect, from, to, vk::ImageLayout::UNDEFINED, layout)
            })
            .collect();
        let uploaded = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::COPY)
            .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::VERTEX_ATTRIBUTE_INPUT)
            .dst_access_mask(vk::AccessFlags2::VERTEX_ATTRIBUTE_READ)];
        let mut dependency = vk::DependencyInfo::default().image_memory_barriers(&start);
        if !copies.is_empty() {
            dependency = dependency.memory_barriers(&uploaded);
        }
        // SAFETY: see the function's contract.
        unsafe {
            for copy in copies {
                device.cmd_copy_buffer(
                    cmd,
                    copy.src,
                    copy.dst,
                    &[vk::BufferCopy {
                        src_offset: 0,
                        dst_offset: 0,
                        size: copy.size,
                    }],
                );
            }
            device.cmd_pipeline_barrier2(cmd, &dependency);
        }
    }

    /// Sets the viewport and scissor to the whole target.
    ///
    /// # Safety
    /// `pass.cmd` is recording.
    unsafe fn record_viewport(&self, pass: &Pass<'_>) {
        let extent = pass.area.extent;
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: extent.width as f32,
            height: extent.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        // SAFETY: see the function's contract.
        unsafe {
            self.gpu.device.cmd_set_viewport(pass.cmd, 0, &[viewport]);
            self.gpu.device.cmd_set_scissor(pass.cmd, 0, &[pass.area]);
        }
    }

    /// Draws every item with `pipeline` in `pass_mode` (triangles of other passes are
    /// clipped away in the vertex shader).
    ///
    /// # Safety
    /// `pass.cmd` is inside a rendering scope whose formats, sample count and view mask
    /// match `pipeline`, with viewport and scissor set; the items' meshes are uploaded
    /// (or their copies recorded before) and the slot's set is written for this frame.
    unsafe fn record_items(&self, pass: &Pass<'_>, pipeline: vk::Pipeline, pass_mode: u32) {
        let device = &self.gpu.device;
        let (cmd, layout) = (pass.cmd, self.pipelines.layout);
        let stages = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        // SAFETY: see the function's contract.
        unsafe {
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                layout,
                0,
                &[pass.set],
                &[],
            );
            for item in pass.items {
                let mesh = self.meshes.get(item.key);
                let constants = PushConstants {
                    style_base: item.style_base,
                    pass_mode,
                    ..pass.push
                };
                let bytes = as_bytes(std::slice::from_ref(&constants));
                device.cmd_push_constants(cmd, layout, stages, 0, bytes);
                device.cmd_bind_vertex_buffers(cmd, 0, &[mesh.vertices.buffer], &[0]);
                device.cmd_draw(cmd, mesh.vertex_count, 1, 0, 0);
            }
        }
    }

    /// Pass 1, region ids (1×): opaque surfaces, then x-ray meshes over everything.
    /// Its depth is stored with `keep_depth` (for [`Renderer::record_depth_copy`]),
    /// else discarded.
    ///
    /// # Safety
    /// As [`Renderer::record_items`], outside any rendering scope: the id image and its
    /// depth are in their attachment layouts.
    unsafe fn record_id_pass(&self, pass: &Pass<'_>, plan: &FramePlan, keep_depth: bool) {
        let target = pass.target;
        let colors = [color_attachment(
            &target.ids,
            None,
            vk::ClearColorValue {
                uint32: [ID_BACKGROUND, 0, 0, 0],
            },
            vk::AttachmentLoadOp::CLEAR,
            vk::AttachmentStoreOp::STORE,
        )];
        // Stored only when an external depth target copies it (record_depth_copy).
        let store = if keep_depth {
            vk::AttachmentStoreOp::STORE
        } else {
            vk::AttachmentStoreOp::DONT_CARE
        };
        let depth = depth_attachment(&target.id_depth, vk::AttachmentLoadOp::CLEAR, store);
        let device = &self.gpu.device;
        // SAFETY: see the function's contract; the scope begun here is ended here.
        unsafe {
            device.cmd_begin_rendering(pass.cmd, &pass.rendering(&colors, Some(&depth)));
            if plan.has_opaque {
                self.record_items(pass, pass.pipelines.id, PASS_OPAQUE);
            }
            if plan.has_xray {
                self.record_items(pass, pass.pipelines.xray_id, PASS_XRAY);
            }
            device.cmd_end_rendering(pass.cmd);
        }
    }

    /// Pass 2, lit opaque surfaces and the panel quad (MSAA, resolved into `color`); the
    /// depth is kept for the ghost pass.
    ///
    /// # Safety
    /// As [`Renderer::record_id_pass`] for the colour and depth images; with a panel,
    /// after its UI pass in the same command buffer.
    unsafe fn record_opaque_pass(&self, pass: &Pass<'_>, plan: &FramePlan) {
        let target = pass.target;
        let (color, color_resolve) = target.color_pair();
        let colors = [color_attachment(
            color,
            color_resolve,
            vk::ClearColorValue {
                float32: BACKGROUND_COLOR,
            },
            vk::AttachmentLoadOp::CLEAR,
            if color_resolve.is_some() {
                vk::AttachmentStoreOp::DONT_CARE
            } else {
                vk::AttachmentStoreOp::STORE
            },
        )];
        let depth = depth_attachment(
            &target.depth,
            vk::AttachmentLoadOp::CLEAR,
            if plan.has_ghost {
                vk::AttachmentStoreOp::STORE
            } else {
                vk::AttachmentStoreOp::DONT_CARE
            },
        );
        let device = &self.gpu.device;
        // SAFETY: see the function's contract; the scope begun here is ended here, and
        // the panel quad's pipeline matches its formats and view mask (PanelDraw).
        unsafe {
            device.cmd_begin_rendering(pass.cmd, &pass.rendering(&colors, Some(&depth)));
            if plan.has_opaque {
                self.record_items(pass, pass.pipelines.opaque, PASS_OPAQUE);
            }
            if let (Some((draw, _)), Some(panel)) = (&plan.panel, &self.panel) {
                panel.record_quad(device, pass.cmd, draw);
            }
            device.cmd_end_rendering(pass.cmd);
        }
    }

    /// Pass 3, ghosts (and x-ray parts hidden behind opaque surfaces) into the OIT targets,
    /// tested against the opaque depth.
    ///
    /// # Safety
    /// As [`Renderer::record_items`], after [`Renderer::record_opaque_pass`] stored the
    /// depth; the OIT images are in `COLOR_ATTACHMENT_OPTIMAL`.
    unsafe fn record_ghost_pass(&self, pass: &Pass<'_>, has_xray: bool) {
        let target = pass.target;
        let depth_ready = [image_barrier(
            &target.depth,
            vk::ImageAspectFlags::DEPTH,
            (
                DEPTH_TESTS,
                vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
            ),
            (DEPTH_TESTS, vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ),
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
        )];
        let (accum, accum_resolve) = target.accum_pair();
        let (reveal, reveal_resolve) = target.reveal_pair();
        let store = if accum_resolve.is_some() {
            vk::AttachmentStoreOp::DONT_CARE
        } else {
            vk::AttachmentStoreOp::STORE
        };
        let clear = vk::AttachmentLoadOp::CLEAR;
        let colors = [
            color_attachment(
                accum,
                accum_resolve,
                vk::ClearColorValue { float32: [0.0; 4] },
                clear,
                store,
            ),
            color_attachment(
                reveal,
                reveal_resolve,
                vk::ClearColorValue {
                    float32: [1.0, 0.0, 0.0, 0.0],
                },
                clear,
                store,
            ),
        ];
        let depth = depth_attachment(
            &target.depth,
            vk::AttachmentLoadOp::LOAD,
            vk::AttachmentStoreOp::DONT_CARE,
        );
        let device = &self.gpu.device;
        // SAFETY: see the function's contract; the scope begun here is ended here.
        unsafe {
            device.cmd_pipeline_barrier2(
                pass.cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&depth_ready),
            );
            device.cmd_begin_rendering(pass.cmd, &pass.rendering(&colors, Some(&depth)));
            self.record_items(pass, pass.pipelines.ghost, PASS_GHOST);
            if has_xray {
                self.record_items(pass, pass.pipelines.xray, PASS_XRAY);
            }
            device.cmd_end_rendering(pass.cmd);
        }
    }

    /// Pass 4, the OIT targets blended over the resolved colour (one full-screen triangle).
    ///
    /// # Safety
    /// `pass.cmd` is recording outside a rendering scope, right after
    /// [`Renderer::record_ghost_pass`]; the slot's set points at this target's OIT
    /// images.
    unsafe fn record_composite_pass(&self, pass: &Pass<'_>) {
        let target = pass.target;
        let attachment_written = (
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
        );
        let sampled = (
            vk::PipelineStageFlags2::FRAGMENT_SHADER,
            vk::AccessFlags2::SHADER_SAMPLED_READ,
        );
        let color_aspect = vk::ImageAspectFlags::COLOR;
        let attachment = vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL;
        let read_only = vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL;
        let to_composite = [
            image_barrier(
                &target.accum,
                color_aspect,
                attachment_written,
                sampled,
                attachment,
                read_only,
            ),
            image_barrier(
                &target.reveal,
                color_aspect,
                attachment_written,
                sampled,
                attachment,
                read_only,
            ),
            image_barrier(
                &target.color,
                color_aspect,
                attachment_written,
                (
                    vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                    vk::AccessFlags2::COLOR_ATTACHMENT_READ
                        | vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                ),
                attachment,
                attachment,
            ),
        ];
        let colors = [color_attachment(
            &target.color,
            None,
            vk::ClearColorValue { float32: [0.0; 4] },
            vk::AttachmentLoadOp::LOAD,
            vk::AttachmentStoreOp::STORE,
        )];
        let device = &self.gpu.device;
        let cmd = pass.cmd;
        // SAFETY: see the function's contract; the scope begun here is ended here.
        unsafe {
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&to_composite),
            );
            device.cmd_begin_rendering(cmd, &pass.rendering(&colors, None));
            let graphics = vk::PipelineBindPoint::GRAPHICS;
            device.cmd_bind_pipeline(cmd, graphics, pass.pipelines.composite);
            let layout = self.pipelines.layout;
            device.cmd_bind_descriptor_sets(cmd, graphics, layout, 0, &[pass.set], &[]);
            device.cmd_draw(cmd, 3, 1, 0, 0);
            device.cmd_end_rendering(cmd);
        }
    }

    /// Last, the frame's colour (and ids) to where `output` says.
    ///
    /// # Safety
    /// As [`Renderer::record_readback`] and, for a swapchain or external image,
    /// [`Renderer::record_blit`].
    unsafe fn record_output(&self, cmd: vk::CommandBuffer, target: &Target, output: &Output) {
        // SAFETY: see the function's contract.
        unsafe {
            match output {
                Output::Readback => self.record_readback(cmd, target),
                Output::Present { image, extent } => self.record_blit(
                    cmd,
                    target,
                    (*image, 0),
                    *extent,
                    vk::ImageLayout::PRESENT_SRC_KHR,
                ),
                Output::Layer {
                    image,
                    layer,
                    extent,
                    depth,
                } => {
                    self.record_blit(
                        cmd,
                        target,
                        (*image, *layer),
                        *extent,
                        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                    );
                    if let Some(depth) = depth {
                        self.record_depth_copy(cmd, target, (*depth, *layer));
                    }
                }
            }
        }
    }

    /// Copies colour and ids into the host-visible read-back buffers.
    ///
    /// # Safety
    /// `cmd` is recording, and `target`'s colour and id images are in
    /// `COLOR_ATTACHMENT_OPTIMAL` with their last writes in colour-attachment output.
    unsafe fn record_readback(&self, cmd: vk::CommandBuffer, target: &Target) {
        let device = &self.gpu.device;
        // SAFETY: see the function's contract; the buffers and images are live until
        // this frame's fence.
        unsafe {
            let copy_src = (
                vk::PipelineStageFlags2::COPY,
                vk::AccessFlags2::TRANSFER_READ,
            );
            let written = (
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
            );
            let to_copy = [
                image_barrier(
                    &target.color,
                    vk::ImageAspectFlags::COLOR,
                    written,
                    copy_src,
                    vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                ),
                image_barrier(
                    &target.ids,
                    vk::ImageAspectFlags::COLOR,
                    written,
                    copy_src,
                    vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                ),
            ];
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&to_copy),
            );
            // Layer after layer, each 4 bytes per pixel (RGBA8 and R32_UINT alike).
            let layer_bytes = u64::from(target.width) * u64::from(target.height) * 4;
            let regions: Vec<vk::BufferImageCopy> = (0..target.layers)
                .map(|l| layer_copy(target.width, target.height, l, u64::from(l) * layer_bytes))
                .collect();
            let readbacks = [
                (&target.color, target.color_readback.as_ref()),
                (&target.ids, target.id_readback.as_ref()),
            ];
            let mut host_barriers = Vec::new();
            for (image, buffer) in readbacks {
                let buffer = buffer.expect("targets always have read-back buffers");
                device.cmd_copy_image_to_buffer(
                    cmd,
                    image.image,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    buffer.buffer,
                    &regions,
                );
                host_barriers.push(
                    vk::BufferMemoryBarrier2::default()
                        .src_stage_mask(vk::PipelineStageFlags2::COPY)
                        .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                        .dst_stage_mask(vk::PipelineStageFlags2::HOST)
                        .dst_access_mask(vk::AccessFlags2::HOST_READ)
                        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                        .buffer(buffer.buffer)
                        .offset(0)
                        .size(vk::WHOLE_SIZE),
                );
            }
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().buffer_memory_barriers(&host_barriers),
            );
        }
    }

    /// Blits the final colour's layers (one, or both eyes of a stereo target) into array
    /// layers `dst.1..` of image `dst.0` (a swapchain or external image) and leaves them
    /// in `final_layout` (`PRESENT_SRC_KHR` or `COLOR_ATTACHMENT_OPTIMAL`). The layers'
    /// previous contents are discarded.
    ///
    /// # Safety
    /// `cmd` is recording; `target.color` is in `COLOR_ATTACHMENT_OPTIMAL` with its last
    /// writes in colour-attachment output; the image supports `TRANSFER_DST` and
    /// blitting into its format, has `extent` and the layers, and is waited for (a
    /// swapchain's acquire semaphore) at the `BLIT` stage or earlier.
    unsafe fn record_blit(
        &self,
        cmd: vk::CommandBuffer,
        target: &Target,
        dst: (vk::Image, u32),
        extent: vk::Extent2D,
        final_layout: vk::ImageLayout,
    ) {
        let device = &self.gpu.device;
        let (image, layer) = dst;
        let color = vk::ImageAspectFlags::COLOR;
        let blit_stage = vk::PipelineStageFlags2::BLIT;
        let range = vk::ImageSubresourceRange {
            base_array_layer: layer,
            layer_count: target.layers,
            ..subresource(color)
        };
        let swap_barrier = |src, dst, old, new| {
            let (src_stage, dst_stage) = if new == vk::ImageLayout::PRESENT_SRC_KHR {
                (blit_stage, vk::PipelineStageFlags2::NONE)
            } else if new == vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL {
                // Handed back to its owner, whose next use we do not know.
                (blit_stage, vk::PipelineStageFlags2::ALL_COMMANDS)
            } else if old == vk::ImageLayout::UNDEFINED {
                // Whatever used the image before (e.g. an earlier frame) comes first.
                (vk::PipelineStageFlags2::ALL_COMMANDS, blit_stage)
            } else {
                (blit_stage, blit_stage)
            };
            raw_image_barrier(image, range, (src_stage, src), (dst_stage, dst), old, new)
        };
        let before = [
            image_barrier(
                &target.color,
                color,
                (
                    vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                    vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                ),
                (blit_stage, vk::AccessFlags2::TRANSFER_READ),
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            ),
            // The acquire semaphore is waited at BLIT: this barrier chains after it.
            swap_barrier(
                vk::AccessFlags2::NONE,
                vk::AccessFlags2::TRANSFER_WRITE,
                vk::ImageLayout::UNDEFINED,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            ),
        ];
        let src_layers = vk::ImageSubresourceLayers {
            aspect_mask: color,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: target.layers,
        };
        let dst_layers = vk::ImageSubresourceLayers {
            base_array_layer: layer,
            ..src_layers
        };
        let corner = |w: u32, h: u32| vk::Offset3D {
            x: w as i32,
            y: h as i32,
            z: 1,
        };
        let blit = vk::ImageBlit {
            src_subresource: src_layers,
            src_offsets: [vk::Offset3D::default(), corner(target.width, target.height)],
            dst_subresource: dst_layers,
            dst_offsets: [vk::Offset3D::default(), corner(extent.width, extent.height)],
        };
        let after = [swap_barrier(
            vk::AccessFlags2::TRANSFER_WRITE,
            if final_layout == vk::ImageLayout::PRESENT_SRC_KHR {
                vk::AccessFlags2::NONE
            } else {
                vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE
            },
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            final_layout,
        )];
        // SAFETY: see the function's contract.
        unsafe {
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&before),
            );
            device.cmd_blit_image(
                cmd,
                target.color.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[blit],
                vk::Filter::NEAREST,
            );
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&after),
            );
        }
    }

    /// Copies the id pass's depth (every layer of the target) into layers `dst.1..` of
    /// the external depth image `dst.0` and leaves them in
    /// `DEPTH_STENCIL_ATTACHMENT_OPTIMAL`; their previous contents are discarded.
    ///
    /// # Safety
    /// `cmd` is recording after the id pass (its depth stored, in
    /// `DEPTH_ATTACHMENT_OPTIMAL`); the image is `D32_SFLOAT` with the target's size,
    /// has the layers, supports `TRANSFER_DST`, and is waited for before this frame.
    unsafe fn record_depth_copy(
        &self,
        cmd: vk::CommandBuffer,
        target: &Target,
        dst: (vk::Image, u32),
    ) {
        let depth = vk::ImageAspectFlags::DEPTH;
        let copy = vk::PipelineStageFlags2::COPY;
        let (image, layer) = dst;
        let range = vk::ImageSubresourceRange {
            base_array_layer: layer,
            layer_count: target.layers,
            ..subresource(depth)
        };
        let tests = vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
            | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS;
        let before = [
            image_barrier(
                &target.id_depth,
                depth,
                (tests, vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE),
                (copy, vk::AccessFlags2::TRANSFER_READ),
                vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            ),
            raw_image_barrier(
                image,
                range,
                (
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    vk::AccessFlags2::NONE,
                ),
                (copy, vk::AccessFlags2::TRANSFER_WRITE),
                vk::ImageLayout::UNDEFINED,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            ),
        ];
        let src_layers = vk::ImageSubresourceLayers {
            aspect_mask: depth,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: target.layers,
        };
        let region = vk::ImageCopy {
            src_subresource: src_layers,
            src_offset: vk::Offset3D::default(),
            dst_subresource: vk::ImageSubresourceLayers {
                base_array_layer: layer,
                ..src_layers
            },
            dst_offset: vk::Offset3D::default(),
            extent: vk::Extent3D {
                width: target.width,
                height: target.height,
                depth: 1,
            },
        };
        // Handed back to its owner, whose next use we do not know.
        let after = [raw_image_barrier(
            image,
            range,
            (copy, vk::AccessFlags2::TRANSFER_WRITE),
            (
                vk::PipelineStageFlags2::ALL_COMMANDS,
                vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE,
            ),
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        )];
        let device = &self.gpu.device;
        // SAFETY: see the function's contract; both images live until this frame's fence.
        unsafe {
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&before),
            );
            device.cmd_copy_image(
                cmd,
                target.id_depth.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
            );
            device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&after),
            );
        }
    }
}
