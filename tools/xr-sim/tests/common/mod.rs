//! A test rig: the runtime in-process through openxr's entry, an instance with
//! Vulkan enable2, and a Vulkan device made through the runtime.
#![allow(dead_code)]

use std::ffi::c_void;

use ash::vk;
use ash::vk::Handle as _;
use openxr as xr;

pub struct Rig {
    pub entry: xr::Entry,
    pub instance: xr::Instance,
    pub system: xr::SystemId,
    pub vk_entry: ash::Entry,
    pub vk_instance: ash::Instance,
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    pub queue_family: u32,
}

pub fn entry() -> xr::Entry {
    // SAFETY: xr-sim's xrGetInstanceProcAddr yields functions with the specified semantics.
    unsafe { xr::Entry::from_get_instance_proc_addr(xr_sim::get_instance_proc_addr(), &()) }
        .expect("entry")
}

pub fn app_info() -> xr::ApplicationInfo<'static> {
    xr::ApplicationInfo {
        application_name: "xr-sim test",
        api_version: xr::Version::new(1, 0, 0),
        ..Default::default()
    }
}

pub fn instance(config: xr_sim::config::Config, mx_ink: bool) -> (xr::Entry, xr::Instance) {
    xr_sim::config::set_thread_config(Some(config));
    let entry = entry();
    let mut exts = xr::ExtensionSet::default();
    exts.khr_vulkan_enable2 = true;
    exts.khr_composition_layer_depth = true;
    exts.logitech_mx_ink_stylus_interaction = mx_ink;
    exts.other
        .push(format!("{}\0", xr_sim::ext::CLIENT_SYNC_EXTENSION_NAME).into_bytes());
    let instance = entry
        .create_instance(&app_info(), &exts, &[], &())
        .expect("instance");
    (entry, instance)
}

fn gipa(e: &ash::Entry) -> xr::sys::platform::VkGetInstanceProcAddr {
    // SAFETY: the same C signature.
    unsafe { std::mem::transmute(e.static_fn().get_instance_proc_addr) }
}

impl Rig {
    pub fn new(config: xr_sim::config::Config) -> Rig {
        Rig::with(config, false)
    }

    pub fn with(config: xr_sim::config::Config, mx_ink: bool) -> Rig {
        let (entry, instance) = instance(config, mx_ink);
        let system = instance
            .system(xr::FormFactor::HEAD_MOUNTED_DISPLAY)
            .expect("system");
        instance
            .graphics_requirements::<xr::Vulkan>(system)
            .expect("requirements");
        // SAFETY: loading the system's Vulkan loader.
        let vk_entry = unsafe { ash::Entry::load() }.expect("libvulkan");
        let app = vk::ApplicationInfo::default().api_version(vk::make_api_version(0, 1, 1, 0));
        let info = vk::InstanceCreateInfo::default().application_info(&app);
        // SAFETY: valid create infos; the runtime calls vkCreateInstance for us.
        let raw = unsafe {
            instance.create_vulkan_instance(
                system,
                gipa(&vk_entry),
                &info as *const _ as *const c_void,
            )
        }
        .expect("xr call")
        .expect("vkCreateInstance");
        // SAFETY: a live instance from this loader.
        let vk_instance = unsafe {
            ash::Instance::load(vk_entry.static_fn(), vk::Instance::from_raw(raw as u64))
        };
        // SAFETY: as above.
        let physical =
            unsafe { instance.vulkan_graphics_device(system, raw) }.expect("physical device");
        let physical = vk::PhysicalDevice::from_raw(physical as u64);
        // SAFETY: a live physical device.
        let families = unsafe { vk_instance.get_physical_device_queue_family_properties(physical) };
        let queue_family = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
            .expect("graphics queue") as u32;
        let priorities = [1.0];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let dinfo = vk::DeviceCreateInfo::default().queue_create_infos(&queues);
        // SAFETY: valid create infos on the runtime's physical device.
        let raw_device = unsafe {
            instance.create_vulkan_device(
                system,
                gipa(&vk_entry),
                physical.as_raw() as *const c_void,
                &dinfo as *const _ as *const c_void,
            )
        }
        .expect("xr call")
        .expect("vkCreateDevice");
        // SAFETY: a live device of this instance.
        let device = unsafe {
            ash::Device::load(
                vk_instance.fp_v1_0(),
                vk::Device::from_raw(raw_device as u64),
            )
        };
        Rig {
            entry,
            instance,
            system,
            vk_entry,
            vk_instance,
            physical,
            device,
            queue_family,
        }
    }

    pub fn session(
        &self,
    ) -> xr::Result<(
        xr::Session<xr::Vulkan>,
        xr::FrameWaiter,
        xr::FrameStream<xr::Vulkan>,
    )> {
        let info = xr::vulkan::SessionCreateInfo {
            instance: self.vk_instance.handle().as_raw() as *const c_void,
            physical_device: self.physical.as_raw() as *const c_void,
            device: self.device.handle().as_raw() as *const c_void,
            queue_family_index: self.queue_family,
            queue_index: 0,
        };
        // SAFETY: the handles are live and belong together.
        unsafe {
            self.instance
                .create_session::<xr::Vulkan>(self.system, &info)
        }
    }

    /// Every event waiting, as session states (other events as None).
    pub fn states(&self) -> Vec<xr::SessionState> {
        let mut buffer = xr::EventDataBuffer::new();
        let mut out = Vec::new();
        while let Some(event) = self.instance.poll_event(&mut buffer).expect("poll") {
            if let xr::Event::SessionStateChanged(s) = event {
                out.push(s.state());
            }
        }
        out
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        // SAFETY: the tests drop sessions and swapchains before the rig; the device is idle after the wait.
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device.destroy_device(None);
            self.vk_instance.destroy_instance(None);
        }
    }
}
