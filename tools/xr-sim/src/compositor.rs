//! xrEndFrame's layers: strict checks, and XRSIM_DUMP's read-back of the
//! projection layer's views to PNG files.

use std::path::Path;
use std::sync::Arc;

use ash::vk;
use openxr_sys as xr;
use xr::Handle;

use crate::instance::Ext;
use crate::registry;
use crate::session::Session;
use crate::space::Space;
use crate::swapchain::{self, Swapchain};
use crate::util::{self, INVALID};

/// One projection view as submitted: its swapchain, image, layer and rectangle, and
/// the depth chained to it.
pub(crate) struct SubmittedView {
    swapchain: Arc<Swapchain>,
    image: usize,
    layer: u32,
    rect: vk::Rect2D,
    depth: Option<Box<SubmittedDepth>>,
}

/// A view's `XrCompositionLayerDepthInfoKHR`: its depth image and range.
struct SubmittedDepth {
    view: SubmittedView,
    /// `nearZ`, `farZ` (metres).
    near_far: (f32, f32),
}

fn check_space(s: &Session, space: xr::Space) -> Result<(), xr::Result> {
    let space = registry::get::<Space>(space.into_raw())?;
    if space.session != s.handle {
        return Err(INVALID);
    }
    Ok(())
}

fn check_sub_image(s: &Session, sub: &xr::SwapchainSubImage) -> Result<SubmittedView, xr::Result> {
    let c = swapchain::get(sub.swapchain)?;
    if c.session != s.handle {
        return Err(INVALID);
    }
    let image = c.released().ok_or(xr::Result::ERROR_LAYER_INVALID)?;
    if sub.image_array_index >= c.spec.layers {
        return Err(INVALID);
    }
    let r = sub.image_rect;
    let inside = r.offset.x >= 0
        && r.offset.y >= 0
        && r.extent.width > 0
        && r.extent.height > 0
        && (r.offset.x as i64 + r.extent.width as i64) <= c.spec.width as i64
        && (r.offset.y as i64 + r.extent.height as i64) <= c.spec.height as i64;
    if !inside {
        return Err(xr::Result::ERROR_SWAPCHAIN_RECT_INVALID);
    }
    let rect = vk::Rect2D {
        offset: vk::Offset2D {
            x: r.offset.x,
            y: r.offset.y,
        },
        extent: vk::Extent2D {
            width: r.extent.width as u32,
            height: r.extent.height as u32,
        },
    };
    Ok(SubmittedView {
        swapchain: c,
        image,
        layer: sub.image_array_index,
        rect,
        depth: None,
    })
}

/// Checks every layer; returns the projection layer's views (the first one's).
///
/// # Safety
/// Each non-null pointer is a composition layer structure, as the specification requires.
pub(crate) unsafe fn check_layers(
    s: &Session,
    layers: &[*const xr::CompositionLayerBaseHeader],
) -> Result<Vec<SubmittedView>, xr::Result> {
    let mut projection = Vec::new();
    for &layer in layers {
        if layer.is_null() {
            return Err(xr::Result::ERROR_LAYER_INVALID);
        }
        // SAFETY: non-null, a layer structure by contract.
        let ty = unsafe { (*layer).ty };
        match ty {
            xr::StructureType::COMPOSITION_LAYER_PROJECTION => {
                // SAFETY: the type says which structure it is.
                let views = unsafe {
                    check_projection(s, &*(layer as *const xr::CompositionLayerProjection))?
                };
                if projection.is_empty() {
                    projection = views;
                }
            }
            xr::StructureType::COMPOSITION_LAYER_QUAD => {
                // SAFETY: the type says which structure it is.
                let quad = unsafe { &*(layer as *const xr::CompositionLayerQuad) };
                // SAFETY: the chain belongs to the layer.
                unsafe { util::chain(quad.next, &[])? };
                check_space(s, quad.space)?;
                if !util::pose_valid(&quad.pose) {
                    return Err(xr::Result::ERROR_POSE_INVALID);
                }
                check_sub_image(s, &quad.sub_image)?;
            }
            _ => return Err(xr::Result::ERROR_LAYER_INVALID),
        }
    }
    Ok(projection)
}

/// # Safety
/// `layer.views` points to `layer.view_count` projection views with valid chains.
unsafe fn check_projection(
    s: &Session,
    layer: &xr::CompositionLayerProjection,
) -> Result<Vec<SubmittedView>, xr::Result> {
    // SAFETY: the chain belongs to the layer.
    unsafe { util::chain(layer.next, &[])? };
    check_space(s, layer.space)?;
    if layer.view_count != 2 {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: by contract.
    let views = unsafe { util::slice(layer.views, layer.view_count)? };
    let depth_allowed: &[xr::StructureType] = if s.instance.has(Ext::CompositionLayerDepth) {
        &[xr::StructureType::COMPOSITION_LAYER_DEPTH_INFO_KHR]
    } else {
        &[]
    };
    let mut out = Vec::new();
    for v in views {
        let mut depth_view = None;
        if v.ty != xr::StructureType::COMPOSITION_LAYER_PROJECTION_VIEW {
            return Err(INVALID);
        }
        if !util::pose_valid(&v.pose) {
            return Err(xr::Result::ERROR_POSE_INVALID);
        }
        // SAFETY: the chain belongs to the view.
        for (_, depth) in unsafe { util::chain(v.next, depth_allowed)? } {
            // SAFETY: the chain walk checked the type.
            let depth = unsafe { &*(depth as *const xr::CompositionLayerDepthInfoKHR) };
            let d = check_sub_image(s, &depth.sub_image)?;
            let range_ok = (0.0..=1.0).contains(&depth.min_depth)
                && (0.0..=1.0).contains(&depth.max_depth)
                && depth.min_depth <= depth.max_depth;
            if !range_ok || !d.swapchain.spec.depth || depth.near_z == depth.far_z {
                return Err(INVALID);
            }
            depth_view = Some(Box::new(SubmittedDepth {
                view: d,
                near_far: (depth.near_z, depth.far_z),
            }));
        }
        let mut view = check_sub_image(s, &v.sub_image)?;
        if view.swapchain.spec.depth {
            return Err(INVALID);
        }
        view.depth = depth_view;
        out.push(view);
    }
    Ok(out)
}

/// Writes frame `frame`'s projection views as `DIR/frame_NNNNNN_eyeK.png` when
/// XRSIM_DUMP is set and the frame is one of every XRSIM_DUMP_EVERY, and each view's
/// depth, when one is chained, as `DIR/frame_NNNNNN_eyeK.depth` (little-endian: width
/// and height as u32, nearZ and farZ as f32, then the depth values as f32, rows from
/// the top).
pub(crate) fn dump(s: &Session, frame: u64, views: &[SubmittedView]) {
    let config = &s.instance.config;
    let Some(dir) = &config.dump else { return };
    if !frame.is_multiple_of(config.dump_every) {
        return;
    }
    for (eye, v) in views.iter().enumerate() {
        let path = dir.join(format!("frame_{frame:06}_eye{eye}.png"));
        if let Err(e) = dump_view(s, v, &path) {
            eprintln!("xr-sim: XRSIM_DUMP: {}: {e}", path.display());
        }
        if let Some(d) = &v.depth {
            let path = path.with_extension("depth");
            if let Err(e) = dump_depth(s, d, &path) {
                eprintln!("xr-sim: XRSIM_DUMP: {}: {e}", path.display());
            }
        }
    }
}

fn dump_view(s: &Session, v: &SubmittedView, path: &Path) -> Result<(), String> {
    let spec = &v.swapchain.spec;
    let bgra = match spec.format {
        vk::Format::R8G8B8A8_UNORM | vk::Format::R8G8B8A8_SRGB => false,
        vk::Format::B8G8R8A8_UNORM | vk::Format::B8G8R8A8_SRGB => true,
        other => return Err(format!("format {other:?} is not dumped")),
    };
    if spec.samples != vk::SampleCountFlags::TYPE_1 {
        return Err("multisampled images are not dumped".into());
    }
    let image = v.swapchain.images[v.image].image;
    // SAFETY: the image was released (the application's work on it is
    // submitted), the queue is the runtime's to use during xrEndFrame, and the
    // rectangle was checked to lie inside the image.
    let mut bytes = unsafe { s.gpu.read_back(image, spec, v.layer, v.rect) }
        .map_err(|e| format!("read-back failed: {e}"))?;
    if bgra {
        bytes.chunks_exact_mut(4).for_each(|p| p.swap(0, 2));
    }
    std::fs::create_dir_all(path.parent().unwrap_or(Path::new("."))).map_err(|e| e.to_string())?;
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut encoder = png::Encoder::new(
        std::io::BufWriter::new(file),
        v.rect.extent.width,
        v.rect.extent.height,
    );
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(&bytes).map_err(|e| e.to_string())
}

fn dump_depth(s: &Session, d: &SubmittedDepth, path: &Path) -> Result<(), String> {
    let v = &d.view;
    let spec = &v.swapchain.spec;
    if spec.format != vk::Format::D32_SFLOAT || spec.samples != vk::SampleCountFlags::TYPE_1 {
        return Err(format!("depth format {:?} is not dumped", spec.format));
    }
    let image = v.swapchain.images[v.image].image;
    // SAFETY: as for colour in dump_view: released, the runtime's queue, a checked
    // rectangle.
    let values = unsafe { s.gpu.read_back(image, spec, v.layer, v.rect) }
        .map_err(|e| format!("read-back failed: {e}"))?;
    let mut bytes = Vec::with_capacity(16 + values.len());
    bytes.extend_from_slice(&v.rect.extent.width.to_le_bytes());
    bytes.extend_from_slice(&v.rect.extent.height.to_le_bytes());
    bytes.extend_from_slice(&d.near_far.0.to_le_bytes());
    bytes.extend_from_slice(&d.near_far.1.to_le_bytes());
    // D32_SFLOAT texels are native-endian f32: little-endian on every target here.
    bytes.extend_from_slice(&values);
    std::fs::write(path, bytes).map_err(|e| e.to_string())
}
