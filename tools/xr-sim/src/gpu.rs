//! The Vulkan objects the runtime makes on the application's device: swapchain
//! images, and the one-shot command buffers for their first layout and for
//! reading submitted images back (XRSIM_DUMP).

use ash::vk;

/// The application's Vulkan device as a session sees it (from its graphics binding).
pub(crate) struct Gpu {
    pub instance: ash::Instance,
    pub device: ash::Device,
    pub physical: vk::PhysicalDevice,
    pub queue: vk::Queue,
    pool: vk::CommandPool,
    /// The pool and the queue are used by one call at a time.
    pool_lock: std::sync::Mutex<()>,
}

/// One swapchain image and its memory.
pub(crate) struct Image {
    pub image: vk::Image,
    memory: vk::DeviceMemory,
}

/// What a swapchain's images are.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ImageSpec {
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    pub samples: vk::SampleCountFlags,
    pub usage: vk::ImageUsageFlags,
    pub mutable: bool,
    pub depth: bool,
}

impl ImageSpec {
    /// The layout the application finds an acquired image in.
    pub fn layout(&self) -> vk::ImageLayout {
        if self
            .usage
            .contains(vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT)
        {
            vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL
        } else if self.usage.contains(vk::ImageUsageFlags::COLOR_ATTACHMENT) {
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL
        } else {
            vk::ImageLayout::GENERAL
        }
    }

    fn aspect(&self) -> vk::ImageAspectFlags {
        if self.depth {
            vk::ImageAspectFlags::DEPTH
        } else {
            vk::ImageAspectFlags::COLOR
        }
    }
}

impl Gpu {
    /// Wraps the application's device.
    ///
    /// # Safety
    /// `get_instance_proc_addr` is the Vulkan loader's; `instance`, `physical`
    /// and `device` are live handles made from it, `physical` being `device`'s,
    /// and `queue_family`/`queue_index` name a queue `device` was created with.
    /// They outlive the returned value.
    pub unsafe fn new(
        get_instance_proc_addr: vk::PFN_vkGetInstanceProcAddr,
        instance: vk::Instance,
        physical: vk::PhysicalDevice,
        device: vk::Device,
        queue_family: u32,
        queue_index: u32,
    ) -> Result<Gpu, vk::Result> {
        let static_fn = ash::StaticFn {
            get_instance_proc_addr,
        };
        // SAFETY: the caller promises live handles from this loader.
        let instance = unsafe { ash::Instance::load(&static_fn, instance) };
        // SAFETY: as above; `device` was made from `instance`.
        let device = unsafe { ash::Device::load(instance.fp_v1_0(), device) };
        // SAFETY: the caller promises the device has this queue.
        let queue = unsafe { device.get_device_queue(queue_family, queue_index) };
        let info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT);
        // SAFETY: a valid create info on a live device.
        let pool = unsafe { device.create_command_pool(&info, None)? };
        Ok(Gpu {
            instance,
            device,
            physical,
            queue,
            pool,
            pool_lock: std::sync::Mutex::new(()),
        })
    }

    fn memory_type(&self, bits: u32, want: vk::MemoryPropertyFlags) -> Option<u32> {
        // SAFETY: `physical` is live (contract of `new`).
        let props = unsafe {
            self.instance
                .get_physical_device_memory_properties(self.physical)
        };
        (0..props.memory_type_count).find(|&i| {
            bits & (1 << i) != 0 && props.memory_types[i as usize].property_flags.contains(want)
        })
    }

    fn allocate(
        &self,
        req: vk::MemoryRequirements,
        want: vk::MemoryPropertyFlags,
    ) -> Result<vk::DeviceMemory, vk::Result> {
        let index = self
            .memory_type(req.memory_type_bits, want)
            .ok_or(vk::Result::ERROR_OUT_OF_DEVICE_MEMORY)?;
        let info = vk::MemoryAllocateInfo::default()
            .allocation_size(req.size)
            .memory_type_index(index);
        // SAFETY: a valid allocate info on a live device.
        unsafe { self.device.allocate_memory(&info, None) }
    }

    /// Whether the device can make images of `spec` (format and usage).
    pub fn supports(&self, spec: &ImageSpec) -> bool {
        // SAFETY: `physical` is live.
        let props = unsafe {
            self.instance.get_physical_device_image_format_properties(
                self.physical,
                spec.format,
                vk::ImageType::TYPE_2D,
                vk::ImageTiling::OPTIMAL,
                spec.usage,
                self.image_flags(spec),
            )
        };
        match props {
            Ok(p) => {
                p.max_array_layers >= spec.layers
                    && p.max_extent.width >= spec.width
                    && p.max_extent.height >= spec.height
                    && p.sample_counts.contains(spec.samples)
            }
            Err(_) => false,
        }
    }

    fn image_flags(&self, spec: &ImageSpec) -> vk::ImageCreateFlags {
        if spec.mutable {
            vk::ImageCreateFlags::MUTABLE_FORMAT
        } else {
            vk::ImageCreateFlags::empty()
        }
    }

    /// Makes one image of `spec` with its own device-local memory.
    pub fn create_image(&self, spec: &ImageSpec) -> Result<Image, vk::Result> {
        let info = vk::ImageCreateInfo::default()
            .flags(self.image_flags(spec))
            .image_type(vk::ImageType::TYPE_2D)
            .format(spec.format)
            .extent(vk::Extent3D {
                width: spec.width,
                height: spec.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(spec.layers)
            .samples(spec.samples)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(spec.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: a valid create info (format support checked by `supports`).
        let image = unsafe { self.device.create_image(&info, None)? };
        // SAFETY: `image` was just made on this device.
        let req = unsafe { self.device.get_image_memory_requirements(image) };
        let memory = match self.allocate(req, vk::MemoryPropertyFlags::DEVICE_LOCAL) {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: unused and unbound.
                unsafe { self.device.destroy_image(image, None) };
                return Err(e);
            }
        };
        // SAFETY: fresh memory of the image's requirements, bound once.
        if let Err(e) = unsafe { self.device.bind_image_memory(image, memory, 0) } {
            // SAFETY: neither is in use.
            unsafe {
                self.device.destroy_image(image, None);
                self.device.free_memory(memory, None);
            }
            return Err(e);
        }
        Ok(Image { image, memory })
    }

    /// Frees an image made by [`Gpu::create_image`].
    ///
    /// # Safety
    /// The device no longer uses the image (the application waited for its work).
    pub unsafe fn destroy_image(&self, image: &Image) {
        // SAFETY: the caller promises the image is idle.
        unsafe {
            self.device.destroy_image(image.image, None);
            self.device.free_memory(image.memory, None);
        }
    }

    /// Records `record` into a one-shot command buffer, submits it on the
    /// application's queue and waits for it.
    ///
    /// # Safety
    /// The application does not use the queue meanwhile (OpenXR lets the
    /// runtime use it during frame and swapchain calls), and `record` records
    /// valid commands.
    pub unsafe fn run_once(
        &self,
        record: impl FnOnce(vk::CommandBuffer),
    ) -> Result<(), vk::Result> {
        let _one_at_a_time = self.pool_lock.lock().unwrap_or_else(|e| e.into_inner());
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is ours and used by one call at a time (`pool_lock`).
        let cmd = unsafe { self.device.allocate_command_buffers(&info)?[0] };
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: a fresh command buffer; the fence is waited before both are freed.
        let result = unsafe {
            (|| {
                self.device.begin_command_buffer(cmd, &begin)?;
                record(cmd);
                self.device.end_command_buffer(cmd)?;
                let fence = self
                    .device
                    .create_fence(&vk::FenceCreateInfo::default(), None)?;
                let cmds = [cmd];
                let submit = vk::SubmitInfo::default().command_buffers(&cmds);
                let r = self
                    .device
                    .queue_submit(self.queue, &[submit], fence)
                    .and_then(|_| self.device.wait_for_fences(&[fence], true, u64::MAX));
                self.device.destroy_fence(fence, None);
                r
            })()
        };
        // SAFETY: the submission finished (or never started).
        unsafe { self.device.free_command_buffers(self.pool, &[cmd]) };
        result
    }

    /// Records a layout change of all layers of `image`.
    ///
    /// # Safety
    /// `cmd` is recording; `image` has `spec` and is in layout `from`.
    pub unsafe fn barrier(
        &self,
        cmd: vk::CommandBuffer,
        image: vk::Image,
        spec: &ImageSpec,
        from: vk::ImageLayout,
        to: vk::ImageLayout,
    ) {
        let range = vk::ImageSubresourceRange::default()
            .aspect_mask(spec.aspect())
            .level_count(1)
            .layer_count(spec.layers);
        let barrier = vk::ImageMemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::MEMORY_WRITE)
            .dst_access_mask(vk::AccessFlags::MEMORY_READ | vk::AccessFlags::MEMORY_WRITE)
            .old_layout(from)
            .new_layout(to)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image)
            .subresource_range(range);
        // SAFETY: the caller promises a recording buffer and the image's layout.
        unsafe {
            self.device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::ALL_COMMANDS,
                vk::PipelineStageFlags::ALL_COMMANDS,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier],
            )
        };
    }

    /// Reads one layer's rectangle of an image of 4 bytes per texel (RGBA8 colour or
    /// D32 depth) back to the host.
    ///
    /// # Safety
    /// As [`Gpu::run_once`]; the image has `spec`, is idle and in `spec.layout()`,
    /// and the rectangle lies inside it.
    pub unsafe fn read_back(
        &self,
        image: vk::Image,
        spec: &ImageSpec,
        layer: u32,
        rect: vk::Rect2D,
    ) -> Result<Vec<u8>, vk::Result> {
        let size = rect.extent.width as u64 * rect.extent.height as u64 * 4;
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(vk::BufferUsageFlags::TRANSFER_DST);
        // SAFETY: a valid create info.
        let buffer = unsafe { self.device.create_buffer(&info, None)? };
        // SAFETY: `buffer` is ours.
        let req = unsafe { self.device.get_buffer_memory_requirements(buffer) };
        let memory = self.allocate(
            req,
            vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT,
        );
        let memory = match memory {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: unused.
                unsafe { self.device.destroy_buffer(buffer, None) };
                return Err(e);
            }
        };
        // SAFETY: fresh memory and buffer, the copy stays inside both, the
        // layout is restored before the image is handed back.
        let result = unsafe {
            (|| {
                self.device.bind_buffer_memory(buffer, memory, 0)?;
                let layout = spec.layout();
                self.run_once(|cmd| {
                    self.barrier(
                        cmd,
                        image,
                        spec,
                        layout,
                        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    );
                    let region = vk::BufferImageCopy::default()
                        .image_subresource(vk::ImageSubresourceLayers {
                            aspect_mask: spec.aspect(),
                            mip_level: 0,
                            base_array_layer: layer,
                            layer_count: 1,
                        })
                        .image_offset(vk::Offset3D {
                            x: rect.offset.x,
                            y: rect.offset.y,
                            z: 0,
                        })
                        .image_extent(vk::Extent3D {
                            width: rect.extent.width,
                            height: rect.extent.height,
                            depth: 1,
                        });
                    self.device.cmd_copy_image_to_buffer(
                        cmd,
                        image,
                        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                        buffer,
                        &[region],
                    );
                    self.barrier(
                        cmd,
                        image,
                        spec,
                        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                        layout,
                    );
                })?;
                let ptr = self
                    .device
                    .map_memory(memory, 0, size, vk::MemoryMapFlags::empty())?;
                let bytes = std::slice::from_raw_parts(ptr as *const u8, size as usize).to_vec();
                self.device.unmap_memory(memory);
                Ok(bytes)
            })()
        };
        // SAFETY: the copy has finished (run_once waits).
        unsafe {
            self.device.destroy_buffer(buffer, None);
            self.device.free_memory(memory, None);
        }
        result
    }
}

impl Drop for Gpu {
    fn drop(&mut self) {
        // SAFETY: the pool's command buffers are all freed (run_once frees its own).
        unsafe { self.device.destroy_command_pool(self.pool, None) };
    }
}
