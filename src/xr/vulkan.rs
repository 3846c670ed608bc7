//! The renderer's Vulkan instance and device, made the way the runtime asks:
//! through the runtime with `XR_KHR_vulkan_enable2`, or by the renderer with the
//! runtime's extension lists and physical device with `XR_KHR_vulkan_enable`.

use std::ffi::{c_char, CString};

use ash::vk::{self, Handle};
use openxr as xr;

use crate::render::VulkanCreator;

/// Which Vulkan extension of OpenXR is in use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Enable {
    /// `XR_KHR_vulkan_enable2`: the runtime creates instance and device.
    Two,
    /// `XR_KHR_vulkan_enable`: the application creates them with the runtime's lists.
    One,
}

/// Makes the renderer's instance and device for an OpenXR system.
pub struct XrVulkan<'a> {
    /// The OpenXR instance.
    pub instance: &'a xr::Instance,
    /// The system the session will run on.
    pub system: xr::SystemId,
    /// The extension in use.
    pub enable: Enable,
}

fn xr_err(what: &str, e: xr::sys::Result) -> String {
    format!("{what} failed: {e}")
}

/// Space-separated extension names as C strings.
fn name_list(names: &str) -> Vec<CString> {
    names
        .split_whitespace()
        .filter_map(|n| CString::new(n).ok())
        .collect()
}

/// `base` plus the names in `extra` that it lacks.
///
/// # Safety
/// `base` points to `count` valid NUL-terminated strings (or `count` is 0), as in a
/// Vulkan create info, and they outlive the returned list.
unsafe fn merged(base: *const *const c_char, count: u32, extra: &[CString]) -> Vec<*const c_char> {
    let mut out: Vec<*const c_char> = if count == 0 || base.is_null() {
        Vec::new()
    } else {
        // SAFETY: the caller's contract: `count` pointers at `base`.
        unsafe { std::slice::from_raw_parts(base, count as usize) }.to_vec()
    };
    for e in extra {
        let present = out.iter().any(|&p| {
            // SAFETY: every pointer in `out` is a C string of the caller's list.
            let name = unsafe { std::ffi::CStr::from_ptr(p) };
            name == e.as_c_str()
        });
        if !present {
            out.push(e.as_ptr());
        }
    }
    out
}

// SAFETY: with enable2 the runtime creates instance and device from our create infos
// (it may only add to them, as the extension specifies) through the entry's
// vkGetInstanceProcAddr; with enable we create them ourselves from the infos plus the
// runtime's required extensions. The physical device is the one the runtime names for
// that instance. The renderer owns the results and destroys them after the session.
unsafe impl VulkanCreator for XrVulkan<'_> {
    fn create_instance(
        &mut self,
        entry: &ash::Entry,
        info: &vk::InstanceCreateInfo<'_>,
    ) -> Result<vk::Instance, String> {
        match self.enable {
            Enable::Two => {
                let gipa = entry.static_fn().get_instance_proc_addr;
                // SAFETY: `info` is a valid create info for the duration of the call;
                // the function pointer is the loader's vkGetInstanceProcAddr, whose
                // signature matches the one OpenXR declares.
                let made = unsafe {
                    self.instance.create_vulkan_instance(
                        self.system,
                        std::mem::transmute::<
                            vk::PFN_vkGetInstanceProcAddr,
                            xr::sys::platform::VkGetInstanceProcAddr,
                        >(gipa),
                        info as *const vk::InstanceCreateInfo<'_> as *const _,
                    )
                };
                match made {
                    Ok(Ok(raw)) => Ok(vk::Instance::from_raw(raw as u64)),
                    Ok(Err(vk_result)) => Err(format!(
                        "xrCreateVulkanInstanceKHR: vkCreateInstance failed ({})",
                        vk::Result::from_raw(vk_result)
                    )),
                    Err(e) => Err(xr_err("xrCreateVulkanInstanceKHR", e)),
                }
            }
            Enable::One => {
                let wanted = self
                    .instance
                    .vulkan_legacy_instance_extensions(self.system)
                    .map_err(|e| xr_err("xrGetVulkanInstanceExtensionsKHR", e))?;
                let extra = name_list(&wanted);
                // SAFETY: the create info's own extension list.
                let names = unsafe {
                    merged(
                        info.pp_enabled_extension_names,
                        info.enabled_extension_count,
                        &extra,
                    )
                };
                let mut info = *info;
                info.enabled_extension_count = names.len() as u32;
                info.pp_enabled_extension_names = names.as_ptr();
                // SAFETY: `info` and the names it points to live until the call returns.
                unsafe { entry.create_instance(&info, None) }
                    .map(|i| i.handle())
                    .map_err(|e| format!("vkCreateInstance failed ({e})"))
            }
        }
    }

    fn physical_device(
        &mut self,
        _entry: &ash::Entry,
        instance: vk::Instance,
    ) -> Result<vk::PhysicalDevice, String> {
        // SAFETY: `instance` is live; with enable2 it came from xrCreateVulkanInstanceKHR.
        let raw = unsafe {
            self.instance
                .vulkan_graphics_device(self.system, instance.as_raw() as usize as _)
        }
        .map_err(|e| xr_err("xrGetVulkanGraphicsDevice(2)KHR", e))?;
        Ok(vk::PhysicalDevice::from_raw(raw as u64))
    }

    fn create_device(
        &mut self,
        entry: &ash::Entry,
        instance: vk::Instance,
        physical: vk::PhysicalDevice,
        info: &vk::DeviceCreateInfo<'_>,
    ) -> Result<vk::Device, String> {
        match self.enable {
            Enable::Two => {
                let gipa = entry.static_fn().get_instance_proc_addr;
                // SAFETY: as in create_instance; `physical` is the device the runtime named.
                let made = unsafe {
                    self.instance.create_vulkan_device(
                        self.system,
                        std::mem::transmute::<
                            vk::PFN_vkGetInstanceProcAddr,
                            xr::sys::platform::VkGetInstanceProcAddr,
                        >(gipa),
                        physical.as_raw() as usize as _,
                        info as *const vk::DeviceCreateInfo<'_> as *const _,
                    )
                };
                match made {
                    Ok(Ok(raw)) => Ok(vk::Device::from_raw(raw as u64)),
                    Ok(Err(vk_result)) => Err(format!(
                        "xrCreateVulkanDeviceKHR: vkCreateDevice failed ({})",
                        vk::Result::from_raw(vk_result)
                    )),
                    Err(e) => Err(xr_err("xrCreateVulkanDeviceKHR", e)),
                }
            }
            Enable::One => {
                let wanted = self
                    .instance
                    .vulkan_legacy_device_extensions(self.system)
                    .map_err(|e| xr_err("xrGetVulkanDeviceExtensionsKHR", e))?;
                let extra = name_list(&wanted);
                // SAFETY: the create info's own extension list.
                let names = unsafe {
                    merged(
                        info.pp_enabled_extension_names,
                        info.enabled_extension_count,
                        &extra,
                    )
                };
                let mut info = *info;
                info.enabled_extension_count = names.len() as u32;
                info.pp_enabled_extension_names = names.as_ptr();
                // SAFETY: `instance` is live; the wrapper only loads its function table.
                let ash_instance = unsafe { ash::Instance::load(entry.static_fn(), instance) };
                // SAFETY: `physical` belongs to `instance`; `info` and its names live
                // until the call returns.
                unsafe { ash_instance.create_device(physical, &info, None) }
                    .map(|d| d.handle())
                    .map_err(|e| format!("vkCreateDevice failed ({e})"))
            }
        }
    }
}
