//! The offscreen render target: the images of one frame and the read-back buffers.
//!
//! Colour (RGBA8), OIT accumulation (RGBA16F) and revealage (R16F) are rendered with
//! MSAA when the device offers 4× and resolved into 1× images; the region-id image
//! (R32_UINT) and its depth buffer are always 1×, because integer attachments often
//! support only one sample (`framebufferIntegerColorSampleCounts`).

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme, Allocator};
use gpu_allocator::MemoryLocation;

use super::buffers::GpuBuffer;
use super::pipeline::{ACCUM_FORMAT, COLOR_FORMAT, DEPTH_FORMAT, ID_FORMAT, REVEAL_FORMAT};
use super::{RenderError, VkResultExt};

/// An image with one view and its memory. Must be released with [`Image::destroy`].
pub(crate) struct Image {
    pub image: vk::Image,
    pub view: vk::ImageView,
    allocation: Option<Allocation>,
}

impl Image {
    pub(crate) fn new(
        device: &ash::Device,
        allocator: &mut Allocator,
        name: &str,
        (width, height, layers): (u32, u32, u32),
        format: vk::Format,
        usage: vk::ImageUsageFlags,
        samples: vk::SampleCountFlags,
    ) -> Result<Image, RenderError> {
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width,
                height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(layers)
            .samples(samples)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: info is a valid 2D image description.
        let image = unsafe { device.create_image(&info, None) }.vk("vkCreateImage")?;
        // SAFETY: image was just created from device.
        let requirements = unsafe { device.get_image_memory_requirements(image) };
        let allocation = match allocator.allocate(&AllocationCreateDesc {
            name,
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        }) {
            Ok(a) => a,
            Err(source) => {
                // SAFETY: the image has no memory and is unused.
                unsafe { device.destroy_image(image, None) };
                return Err(RenderError::Allocation {
                    what: format!("{name} ({width}×{height})"),
                    source,
                });
            }
        };
        let mut result = Image {
            image,
            view: vk::ImageView::null(),
            allocation: Some(allocation),
        };
        let allocation = result.allocation.as_ref().expect("just set");
        // SAFETY: memory from the image's own requirements, bound once.
        let bound =
            unsafe { device.bind_image_memory(image, allocation.memory(), allocation.offset()) };
        if let Err(e) = bound {
            result.destroy(device, allocator);
            return Err(RenderError::Vulkan {
                call: "vkBindImageMemory",
                result: e,
            });
        }
        let aspect = if format == DEPTH_FORMAT {
            vk::ImageAspectFlags::DEPTH
        } else {
            vk::ImageAspectFlags::COLOR
        };
        // A stereo target's images are 2D arrays, one layer per eye (multiview).
        let view_type = if layers > 1 {
            vk::ImageViewType::TYPE_2D_ARRAY
        } else {
            vk::ImageViewType::TYPE_2D
        };
        let view_info = vk::ImageViewCreateInfo::default()
            .image(image)
            .view_type(view_type)
            .format(format)
            .subresource_range(vk::ImageSubresourceRange {
                layer_count: layers,
                ..subresource(aspect)
            });
        // SAFETY: the image is bound to memory and the view matches its format.
        match unsafe { device.create_image_view(&view_info, None) } {
            Ok(view) => result.view = view,
            Err(e) => {
                result.destroy(device, allocator);
                return Err(RenderError::Vulkan {
                    call: "vkCreateImageView",
                    result: e,
                });
            }
        }
        Ok(result)
    }

    pub(crate) fn destroy(&mut self, device: &ash::Device, allocator: &mut Allocator) {
        // SAFETY: the caller guarantees the GPU no longer uses the image; null handles
        // are ignored by vkDestroy*.
        unsafe {
            device.destroy_image_view(self.view, None);
            device.destroy_image(self.image, None);
        }
        if let Some(allocation) = self.allocation.take() {
            if let Err(e) = allocator.free(allocation) {
                eprintln!("resect render: freeing an image failed: {e}");
            }
        }
    }
}

pub(crate) fn subresource(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: aspect,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// Every array layer of `aspect` (barriers on whole target images).
pub(crate) fn all_layers(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        layer_count: vk::REMAINING_ARRAY_LAYERS,
        ..subresource(aspect)
    }
}

/// A whole-image copy of colour array layer `layer` to or from a tightly packed buffer,
/// starting `buffer_offset` bytes into it.
pub(crate) fn layer_copy(
    width: u32,
    height: u32,
    layer: u32,
    buffer_offset: u64,
) -> vk::BufferImageCopy {
    vk::BufferImageCopy {
        buffer_offset,
        buffer_row_length: 0,
        buffer_image_height: 0,
        image_subresource: vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: layer,
            layer_count: 1,
        },
        image_offset: vk::Offset3D::default(),
        image_extent: vk::Extent3D {
            width,
            height,
            depth: 1,
        },
    }
}

/// All images of an offscreen frame of one size and layer count (1, or 2 for
/// single-pass stereo: every image is a 2-layer array, one layer per eye).
pub(crate) struct Target {
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    /// Final colour, 1× (resolve target, composite target, copy source).
    pub color: Image,
    /// Multisampled colour, when `samples` > 1.
    pub color_ms: Option<Image>,
    /// Depth for the colour and OIT passes, `samples`.
    pub depth: Image,
    /// Region ids, 1×, and their own depth buffer.
    pub ids: Image,
    pub id_depth: Image,
    /// OIT accumulation and revealage, 1× (sampled by the composite), plus MSAA copies.
    pub accum: Image,
    pub accum_ms: Option<Image>,
    pub reveal: Image,
    pub reveal_ms: Option<Image>,
    /// Host-visible copies of `color` and `ids`, layer after layer.
    pub color_readback: Option<GpuBuffer>,
    pub id_readback: Option<GpuBuffer>,
}

/// Bytes per pixel of `format` (the formats [`Target`] uses).
fn texel_bytes(format: vk::Format) -> u64 {
    match format {
        f if f == COLOR_FORMAT || f == ID_FORMAT || f == DEPTH_FORMAT => 4,
        f if f == ACCUM_FORMAT => 8,
        f if f == REVEAL_FORMAT => 2,
        _ => unreachable!("a target format without a size: {format:?}"),
    }
}

/// An estimate of the memory a `width`×`height` offscreen frame takes with `samples`
/// MSAA samples: every image [`Target::new`] makes (multisampled images `samples`
/// times), the two read-back buffers, and the colour and ids copied to the host.
/// About 110 bytes per pixel at 4×, which is what lavapipe was measured to take.
pub(crate) fn estimated_bytes(width: u32, height: u32, samples: u32) -> u64 {
    let s = u64::from(samples.max(1));
    let multi = u64::from(s > 1);
    let per_pixel = texel_bytes(COLOR_FORMAT) * (1 + multi * s)
        + texel_bytes(DEPTH_FORMAT) * s
        + texel_bytes(ID_FORMAT)
        + texel_bytes(DEPTH_FORMAT)
        + texel_bytes(ACCUM_FORMAT) * (1 + multi * s)
        + texel_bytes(REVEAL_FORMAT) * (1 + multi * s)
        + 2 * 4 // read-back buffers
        + 2 * 4; // host copies (Frame::rgba, Frame::ids)
    u64::from(width) * u64::from(height) * per_pixel
}

impl Target {
    pub fn new(
        device: &ash::Device,
        allocator: &mut Allocator,
        (width, height, layers): (u32, u32, u32),
        samples: vk::SampleCountFlags,
    ) -> Result<Target, RenderError> {
        use vk::ImageUsageFlags as U;
        let extent = (width, height, layers);
        let one = vk::SampleCountFlags::TYPE_1;
        let multi = samples != one;
        let mut made: Vec<Image> = Vec::new();
        let mut make = |name: &str, format, usage, samples| -> Result<usize, RenderError> {
            made.push(Image::new(
                device, allocator, name, extent, format, usage, samples,
            )?);
            Ok(made.len() - 1)
        };
        let result = (|| {
            let color = make(
                "color",
                COLOR_FORMAT,
                U::COLOR_ATTACHMENT | U::TRANSFER_SRC,
                one,
            )?;
            let color_ms = multi
                .then(|| {
                    make(
                        "color-ms",
                        COLOR_FORMAT,
                        U::COLOR_ATTACHMENT | U::TRANSIENT_ATTACHMENT,
                        samples,
                    )
                })
                .transpose()?;
            let depth = make("depth", DEPTH_FORMAT, U::DEPTH_STENCIL_ATTACHMENT, samples)?;
            let ids = make("ids", ID_FORMAT, U::COLOR_ATTACHMENT | U::TRANSFER_SRC, one)?;
            let id_depth = make(
                "id-depth",
                DEPTH_FORMAT,
                U::DEPTH_STENCIL_ATTACHMENT | U::TRANSFER_SRC,
                one,
            )?;
            let accum = make(
                "oit-accum",
                ACCUM_FORMAT,
                U::COLOR_ATTACHMENT | U::SAMPLED,
                one,
            )?;
            let accum_ms = multi
                .then(|| {
                    make(
                        "oit-accum-ms",
                        ACCUM_FORMAT,
                        U::COLOR_ATTACHMENT | U::TRANSIENT_ATTACHMENT,
                        samples,
                    )
                })
                .transpose()?;
            let reveal = make(
                "oit-reveal",
                REVEAL_FORMAT,
                U::COLOR_ATTACHMENT | U::SAMPLED,
                one,
            )?;
            let reveal_ms = multi
                .then(|| {
                    make(
                        "oit-reveal-ms",
                        REVEAL_FORMAT,
                        U::COLOR_ATTACHMENT | U::TRANSIENT_ATTACHMENT,
                        samples,
                    )
                })
                .transpose()?;
            Ok::<_, RenderError>([
                Some(color),
                color_ms,
                Some(depth),
                Some(ids),
                Some(id_depth),
                Some(accum),
                accum_ms,
                Some(reveal),
                reveal_ms,
            ])
        })();
        let slots = match result {
            Ok(slots) => slots,
            Err(e) => {
                for mut image in made {
                    image.destroy(device, allocator);
                }
                return Err(e);
            }
        };
        let mut images: Vec<Option<Image>> = made.into_iter().map(Some).collect();
        let mut take =
            |slot: Option<usize>| slot.map(|i| images[i].take().expect("each image taken once"));
        let mut target = Target {
            width,
            height,
            layers,
            color: take(slots[0]).expect("colour exists"),
            color_ms: take(slots[1]),
            depth: take(slots[2]).expect("depth exists"),
            ids: take(slots[3]).expect("ids exist"),
            id_depth: take(slots[4]).expect("id depth exists"),
            accum: take(slots[5]).expect("accum exists"),
            accum_ms: take(slots[6]),
            reveal: take(slots[7]).expect("reveal exists"),
            reveal_ms: take(slots[8]),
            color_readback: None,
            id_readback: None,
        };
        let bytes = u64::from(width) * u64::from(height) * 4 * u64::from(layers);
        let readbacks = GpuBuffer::new(
            device,
            allocator,
            "color-readback",
            bytes,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )
        .and_then(|c| {
            target.color_readback = Some(c);
            GpuBuffer::new(
                device,
                allocator,
                "id-readback",
                bytes,
                vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuToCpu,
            )
        });
        match readbacks {
            Ok(ids) => target.id_readback = Some(ids),
            Err(e) => {
                target.destroy(device, allocator);
                return Err(e);
            }
        }
        Ok(target)
    }

    /// The image each pass renders into and, with MSAA, the one it resolves to.
    pub fn color_pair(&self) -> (&Image, Option<&Image>) {
        match &self.color_ms {
            Some(ms) => (ms, Some(&self.color)),
            None => (&self.color, None),
        }
    }

    pub fn accum_pair(&self) -> (&Image, Option<&Image>) {
        match &self.accum_ms {
            Some(ms) => (ms, Some(&self.accum)),
            None => (&self.accum, None),
        }
    }

    pub fn reveal_pair(&self) -> (&Image, Option<&Image>) {
        match &self.reveal_ms {
            Some(ms) => (ms, Some(&self.reveal)),
            None => (&self.reveal, None),
        }
    }

    /// Every image with its aspect, for layout transitions at the start of a frame.
    pub fn attachments(&self) -> Vec<(&Image, vk::ImageAspectFlags)> {
        let color = vk::ImageAspectFlags::COLOR;
        let depth = vk::ImageAspectFlags::DEPTH;
        let mut list = vec![
            (&self.color, color),
            (&self.depth, depth),
            (&self.ids, color),
            (&self.id_depth, depth),
            (&self.accum, color),
            (&self.reveal, color),
        ];
        for ms in [&self.color_ms, &self.accum_ms, &self.reveal_ms]
            .into_iter()
            .flatten()
        {
            list.push((ms, color));
        }
        list
    }

    /// Frees every image and buffer. The GPU must be done with the target.
    pub fn destroy(mut self, device: &ash::Device, allocator: &mut Allocator) {
        for image in [
            Some(&mut self.color),
            self.color_ms.as_mut(),
            Some(&mut self.depth),
            Some(&mut self.ids),
            Some(&mut self.id_depth),
            Some(&mut self.accum),
            self.accum_ms.as_mut(),
            Some(&mut self.reveal),
            self.reveal_ms.as_mut(),
        ]
        .into_iter()
        .flatten()
        {
            image.destroy(device, allocator);
        }
        for buffer in [self.color_readback.take(), self.id_readback.take()]
            .into_iter()
            .flatten()
        {
            buffer.destroy(device, allocator);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_memory_estimate_matches_what_lavapipe_took() {
        // Measured on lavapipe with 4× MSAA: 4096² took 1.9 GB, 8192² 7.3 GB.
        let gb = |w: u32| estimated_bytes(w, w, 4) as f64 / 1e9;
        assert!((1.7..2.1).contains(&gb(4096)), "{}", gb(4096));
        assert!((6.8..8.0).contains(&gb(8192)), "{}", gb(8192));
        assert!(estimated_bytes(100, 100, 1) < estimated_bytes(100, 100, 4));
    }
}
