//! Shader modules, the shared descriptor/pipeline layout and the six graphics pipelines,
//! once for one view and, on devices with multiview, once for single-pass stereo.
//!
//! All pipelines use dynamic rendering (no render pass objects) and one pipeline layout:
//! set 0 holds the per-frame style table (binding 0), the OIT accumulation and
//! revealage images (bindings 1, 2) read by the composite pass and both eyes' cameras
//! (binding 3, read by the multiview shaders); push constants carry the camera (one
//! view) and the current mesh's style base and pass. The multiview set renders with view
//! mask 0b11 into 2-layer images (`*_multiview.spv`, see build.rs).

use ash::vk;

use super::buffers::{Vertex, VERTEX_STRIDE};
use super::{RenderError, VkResultExt};

/// Colour formats of the targets, fixed so pipelines can be built once.
pub(crate) const COLOR_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;
pub(crate) const ID_FORMAT: vk::Format = vk::Format::R32_UINT;
pub(crate) const ACCUM_FORMAT: vk::Format = vk::Format::R16G16B16A16_SFLOAT;
pub(crate) const REVEAL_FORMAT: vk::Format = vk::Format::R16_SFLOAT;
pub(crate) const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

/// Which triangles a draw emits; matches `MODE_*` in `shaders/surface.wgsl`.
pub(crate) const PASS_OPAQUE: u32 = 0;
pub(crate) const PASS_GHOST: u32 = 1;
/// Style mode of hidden regions: never equals a pass, so they are never rasterised.
pub(crate) const MODE_HIDDEN: u32 = 2;
/// X-ray meshes' second draw: their ids over everything, and their parts hidden behind
/// opaque surfaces into the OIT targets.
pub(crate) const PASS_XRAY: u32 = 3;

/// Push constants of `surface.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub(crate) struct PushConstants {
    pub clip_from_world: [[f32; 4]; 4],
    pub eye: [f32; 4],
    pub style_base: u32,
    pub pass_mode: u32,
    /// The ghost pass draws every vertex this fraction of its distance nearer the eye
    /// (see [`GHOST_PULL`]).
    pub ghost_pull: f32,
    pub _pad: u32,
}

/// How much nearer the eye the ghost pass draws translucent surfaces, as a fraction
/// of their distance (0.4 %, about 2 mm at half a metre). A translucent surface on an
/// opaque one, such as a plane's gizmo on its own cut face, then lies evenly in front
/// of it: without the pull the two triangulations' depths, rounded differently and
/// apart by the snapping of cut vertices (which stay where they were, within a tenth
/// of an edge of the plane), let the face poke through in patches. The pull moves
/// along the ray to the eye, so nothing shifts on screen; it is relative, so it works
/// in any unit and at any distance.
pub(crate) const GHOST_PULL: f32 = 0.004;

/// One entry of the style table (`Style` in `surface.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct StyleGpu {
    pub color: [f32; 4],
    pub mode: u32,
    pub id_value: u32,
    pub _pad: [u32; 2],
}

/// Both eyes' cameras for the multiview shaders (`Views` in `surface.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct StereoViewsGpu {
    pub clip_from_world: [[[f32; 4]; 4]; 2],
    pub eye: [[f32; 4]; 2],
}

/// View mask of single-pass stereo: views 0 and 1 draw array layers 0 and 1.
pub(crate) const STEREO_VIEW_MASK: u32 = 0b11;

static SURFACE_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/surface.spv"));
static COMPOSITE_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/composite.spv"));
static SURFACE_MULTIVIEW_SPV: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/surface_multiview.spv"));
static COMPOSITE_MULTIVIEW_SPV: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/composite_multiview.spv"));

/// The layouts and both pipeline sets.
pub(crate) struct Pipelines {
    pub set_layout: vk::DescriptorSetLayout,
    pub layout: vk::PipelineLayout,
    /// One view (mono frames, and stereo one pass per eye).
    pub mono: PipelineSet,
    /// Single-pass stereo, made by [`Pipelines::ensure_multiview`] on first use.
    pub multiview: Option<PipelineSet>,
    pub samples: vk::SampleCountFlags,
}

/// The six pipelines of a frame, for one view mask.
#[derive(Clone, Copy)]
pub(crate) struct PipelineSet {
    /// Region ids into R32_UINT, 1×, depth test and write.
    pub id: vk::Pipeline,
    /// Lit opaque surfaces into RGBA8, MSAA, depth test and write.
    pub opaque: vk::Pipeline,
    /// Ghosted surfaces into accumulation + revealage, MSAA, depth test only.
    pub ghost: vk::Pipeline,
    /// Full-screen OIT composite over the resolved colour, 1×.
    pub composite: vk::Pipeline,
    /// X-ray ids into R32_UINT, 1×, no depth test: over every opaque surface.
    pub xray_id: vk::Pipeline,
    /// X-ray parts behind the opaque depth into the OIT targets (depth test GREATER,
    /// the complement of the ghost pass's LESS: each fragment lands in one of them).
    pub xray: vk::Pipeline,
}

pub(crate) fn shader_module(
    device: &ash::Device,
    bytes: &[u8],
) -> Result<vk::ShaderModule, RenderError> {
    let words =
        ash::util::read_spv(&mut std::io::Cursor::new(bytes)).map_err(|e| RenderError::Shader {
            detail: format!("embedded SPIR-V is malformed: {e}"),
        })?;
    let info = vk::ShaderModuleCreateInfo::default().code(&words);
    // SAFETY: words is SPIR-V produced and validated by naga in build.rs.
    unsafe { device.create_shader_module(&info, None) }.vk("vkCreateShaderModule")
}

pub(crate) struct PipelineDesc<'a> {
    pub vs: (vk::ShaderModule, &'a std::ffi::CStr),
    pub fs: (vk::ShaderModule, &'a std::ffi::CStr),
    pub vertex_input: bool,
    pub color_formats: &'a [vk::Format],
    pub blends: &'a [vk::PipelineColorBlendAttachmentState],
    pub depth: Option<(bool, vk::CompareOp)>,
    pub samples: vk::SampleCountFlags,
    /// 0 for one view, [`STEREO_VIEW_MASK`] for single-pass stereo.
    pub view_mask: u32,
}

pub(crate) fn build(
    device: &ash::Device,
    layout: vk::PipelineLayout,
    desc: &PipelineDesc<'_>,
) -> Result<vk::Pipeline, RenderError> {
    let stages = [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(desc.vs.0)
            .name(desc.vs.1),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(desc.fs.0)
            .name(desc.fs.1),
    ];
    let bindings = [vk::VertexInputBindingDescription {
        binding: 0,
        stride: VERTEX_STRIDE,
        input_rate: vk::VertexInputRate::VERTEX,
    }];
    let attributes = [
        vk::VertexInputAttributeDescription {
            location: 0,
            binding: 0,
            format: vk::Format::R32G32B32_SFLOAT,
            offset: std::mem::offset_of!(Vertex, position) as u32,
        },
        vk::VertexInputAttributeDescription {
            location: 1,
            binding: 0,
            format: vk::Format::R32G32B32_SFLOAT,
            offset: std::mem::offset_of!(Vertex, normal) as u32,
        },
        vk::VertexInputAttributeDescription {
            location: 2,
            binding: 0,
            format: vk::Format::R32_UINT,
            offset: std::mem::offset_of!(Vertex, style_index) as u32,
        },
    ];
    let vertex_input = if desc.vertex_input {
        vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attributes)
    } else {
        vk::PipelineVertexInputStateCreateInfo::default()
    };
    let input_assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    // Interfaces are seen from both sides and ghosts show their back faces: no culling.
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample =
        vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(desc.samples);
    let depth = match desc.depth {
        Some((write, op)) => vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(true)
            .depth_write_enable(write)
            .depth_compare_op(op),
        None => vk::PipelineDepthStencilStateCreateInfo::default(),
    };
    let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(desc.blends);
    let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .view_mask(desc.view_mask)
        .color_attachment_formats(desc.color_formats)
        .depth_attachment_format(if desc.depth.is_some() {
            DEPTH_FORMAT
        } else {
            vk::Format::UNDEFINED
        });
    let info = vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&input_assembly)
        .viewport_state(&viewport)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .depth_stencil_state(&depth)
        .color_blend_state(&blend)
        .dynamic_state(&dynamic)
        .layout(layout)
        .push_next(&mut rendering);
    // SAFETY: every struct info points to lives until the call returns; the modules
    // and layout are live.
    let pipelines =
        unsafe { device.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None) };
    match pipelines {
        Ok(p) => Ok(p[0]),
        Err((_, result)) => Err(RenderError::Vulkan {
            call: "vkCreateGraphicsPipelines",
            result,
        }),
    }
}

pub(crate) const WRITE_ALL: vk::ColorComponentFlags = vk::ColorComponentFlags::RGBA;

/// Blend states of the passes (see [`PipelineSet::new`]).
struct Blends {
    none: vk::PipelineColorBlendAttachmentState,
    accum: vk::PipelineColorBlendAttachmentState,
    reveal: vk::PipelineColorBlendAttachmentState,
    over: vk::PipelineColorBlendAttachmentState,
}

fn blends() -> Blends {
    let none = vk::PipelineColorBlendAttachmentState::default().color_write_mask(WRITE_ALL);
    let accum = vk::PipelineColorBlendAttachmentState::default()
        .blend_enable(true)
        .src_color_blend_factor(vk::BlendFactor::ONE)
        .dst_color_blend_factor(vk::BlendFactor::ONE)
        .color_blend_op(vk::BlendOp::ADD)
        .src_alpha_blend_factor(vk::BlendFactor::ONE)
        .dst_alpha_blend_factor(vk::BlendFactor::ONE)
        .alpha_blend_op(vk::BlendOp::ADD)
        .color_write_mask(WRITE_ALL);
    // revealage *= (1 - alpha)
    let reveal = vk::PipelineColorBlendAttachmentState::default()
        .blend_enable(true)
        .src_color_blend_factor(vk::BlendFactor::ZERO)
        .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_COLOR)
        .color_blend_op(vk::BlendOp::ADD)
        .src_alpha_blend_factor(vk::BlendFactor::ZERO)
        .dst_alpha_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
        .alpha_blend_op(vk::BlendOp::ADD)
        .color_write_mask(vk::ColorComponentFlags::R);
    let over = vk::PipelineColorBlendAttachmentState::default()
        .blend_enable(true)
        .src_color_blend_factor(vk::BlendFactor::SRC_ALPHA)
        .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
        .color_blend_op(vk::BlendOp::ADD)
        .src_alpha_blend_factor(vk::BlendFactor::ZERO)
        .dst_alpha_blend_factor(vk::BlendFactor::ONE)
        .alpha_blend_op(vk::BlendOp::ADD)
        .color_write_mask(WRITE_ALL);
    Blends {
        none,
        accum,
        reveal,
        over,
    }
}

impl PipelineSet {
    /// Builds the six pipelines from the surface and composite SPIR-V for `view_mask`.
    fn new(
        device: &ash::Device,
        layout: vk::PipelineLayout,
        samples: vk::SampleCountFlags,
        (surface_spv, composite_spv): (&[u8], &[u8]),
        view_mask: u32,
    ) -> Result<PipelineSet, RenderError> {
        let surface = shader_module(device, surface_spv)?;
        let composite = match shader_module(device, composite_spv) {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: the module is unused.
                unsafe { device.destroy_shader_module(surface, None) };
                return Err(e);
            }
        };
        let result =
            PipelineSet::build_all(device, layout, samples, (surface, composite), view_mask);
        // SAFETY: pipelines keep no reference to their shader modules after creation.
        unsafe {
            device.destroy_shader_module(surface, None);
            device.destroy_shader_module(composite, None);
        }
        result
    }

    fn build_all(
        device: &ash::Device,
        layout: vk::PipelineLayout,
        samples: vk::SampleCountFlags,
        (surface, composite): (vk::ShaderModule, vk::ShaderModule),
        view_mask: u32,
    ) -> Result<PipelineSet, RenderError> {
        let b = blends();
        let surface_desc = |fs, color_formats, blends, depth, samples| PipelineDesc {
            vs: (surface, c"vs_main"),
            fs: (surface, fs),
            vertex_input: true,
            color_formats,
            blends,
            depth: Some(depth),
            samples,
            view_mask,
        };
        let one = vk::SampleCountFlags::TYPE_1;
        let oit_formats = [ACCUM_FORMAT, REVEAL_FORMAT];
        let oit_blends = [b.accum, b.reveal];
        let no_blend = [b.none];
        // Region ids and OIT surfaces each come in two depth tests: the normal pass and
        // the x-ray pass. (Pipelines built before a failing one leak; creation only
        // fails when the device is lost.)
        let ids = |depth| {
            build(
                device,
                layout,
                &surface_desc(c"fs_id", &[ID_FORMAT], &no_blend, depth, one),
            )
        };
        let oit = |depth| {
            build(
                device,
                layout,
                &surface_desc(c"fs_oit", &oit_formats, &oit_blends, depth, samples),
            )
        };
        let lit = (true, vk::CompareOp::LESS);
        let opaque = surface_desc(c"fs_lit", &[COLOR_FORMAT], &no_blend, lit, samples);
        let composite_desc = PipelineDesc {
            vs: (composite, c"vs_fullscreen"),
            fs: (composite, c"fs_composite"),
            vertex_input: false,
            color_formats: &[COLOR_FORMAT],
            blends: &[b.over],
            depth: None,
            samples: one,
            view_mask,
        };
        Ok(PipelineSet {
            id: ids((true, vk::CompareOp::LESS))?,
            opaque: build(device, layout, &opaque)?,
            ghost: oit((false, vk::CompareOp::LESS))?,
            composite: build(device, layout, &composite_desc)?,
            xray_id: ids((false, vk::CompareOp::ALWAYS))?,
            xray: oit((false, vk::CompareOp::GREATER))?,
        })
    }

    fn destroy(&self, device: &ash::Device) {
        // SAFETY: the caller guarantees no command buffer using them is pending.
        unsafe {
            for p in [
                self.id,
                self.opaque,
                self.ghost,
                self.composite,
                self.xray_id,
                self.xray,
            ] {
                device.destroy_pipeline(p, None);
            }
        }
    }
}

impl Pipelines {
    pub fn new(device: &ash::Device, samples: vk::SampleCountFlags) -> Result<Self, RenderError> {
        let vertex_fragment = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        let binding = |binding, ty, stages| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(binding)
                .descriptor_type(ty)
                .descriptor_count(1)
                .stage_flags(stages)
        };
        let sampled = vk::DescriptorType::SAMPLED_IMAGE;
        let fragment = vk::ShaderStageFlags::FRAGMENT;
        let bindings = [
            binding(0, vk::DescriptorType::STORAGE_BUFFER, vertex_fragment),
            binding(1, sampled, fragment),
            binding(2, sampled, fragment),
            binding(3, vk::DescriptorType::UNIFORM_BUFFER, vertex_fragment),
        ];
        let set_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: set_info is valid for the call.
        let set_layout = unsafe { device.create_descriptor_set_layout(&set_info, None) }
            .vk("vkCreateDescriptorSetLayout")?;
        let ranges = [vk::PushConstantRange {
            stage_flags: vertex_fragment,
            offset: 0,
            size: std::mem::size_of::<PushConstants>() as u32,
        }];
        let set_layouts = [set_layout];
        let layout_info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&set_layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: layout_info and the set layout are valid.
        let layout = match unsafe { device.create_pipeline_layout(&layout_info, None) } {
            Ok(layout) => layout,
            Err(result) => {
                // SAFETY: nothing uses the set layout yet.
                unsafe { device.destroy_descriptor_set_layout(set_layout, None) };
                return Err(RenderError::Vulkan {
                    call: "vkCreatePipelineLayout",
                    result,
                });
            }
        };
        let spv = (SURFACE_SPV, COMPOSITE_SPV);
        match PipelineSet::new(device, layout, samples, spv, 0) {
            Ok(mono) => Ok(Pipelines {
                set_layout,
                layout,
                mono,
                multiview: None,
                samples,
            }),
            Err(e) => {
                // SAFETY: nothing uses the layouts yet.
                unsafe {
                    device.destroy_pipeline_layout(layout, None);
                    device.destroy_descriptor_set_layout(set_layout, None);
                }
                Err(e)
            }
        }
    }

    /// The single-pass stereo pipelines, built on first use. The device must have
    /// multiview enabled.
    pub fn ensure_multiview(&mut self, device: &ash::Device) -> Result<PipelineSet, RenderError> {
        if let Some(set) = self.multiview {
            return Ok(set);
        }
        let spv = (SURFACE_MULTIVIEW_SPV, COMPOSITE_MULTIVIEW_SPV);
        let set = PipelineSet::new(device, self.layout, self.samples, spv, STEREO_VIEW_MASK)?;
        self.multiview = Some(set);
        Ok(set)
    }

    /// Destroys the pipelines and layouts. The GPU must be idle.
    pub fn destroy(&self, device: &ash::Device) {
        self.mono.destroy(device);
        if let Some(set) = &self.multiview {
            set.destroy(device);
        }
        // SAFETY: the caller guarantees no command buffer using them is pending.
        unsafe {
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}
