//! XR_KHR_vulkan_enable2 and XR_KHR_vulkan_enable: graphics requirements, the
//! application's Vulkan instance and device, the physical device to use.

use std::ffi::{c_char, c_void};
use std::sync::{Arc, OnceLock};

use ash::vk;
use ash::vk::Handle as _;
use openxr_sys as xr;

use crate::instance::{self, system_id, Ext, Instance};
use crate::util::{self, XrResult, INVALID};

/// What an instance knows about the application's Vulkan objects.
#[derive(Default)]
pub(crate) struct VulkanState {
    /// xrGetVulkanGraphicsRequirements(2)KHR was called (required before a session).
    pub requirements_queried: bool,
    /// The application's vkGetInstanceProcAddr (enable2), else the loader's.
    pub get_instance_proc_addr: Option<vk::PFN_vkGetInstanceProcAddr>,
    /// The Vulkan instance the runtime picked a physical device for, and that device.
    pub physical: Option<(vk::Instance, vk::PhysicalDevice)>,
}

fn lock(i: &Instance) -> std::sync::MutexGuard<'_, VulkanState> {
    i.vulkan.lock().unwrap_or_else(|e| e.into_inner())
}

/// The system's Vulkan loader, for XR_KHR_vulkan_enable where the application
/// does not hand over its vkGetInstanceProcAddr.
fn loader() -> Result<vk::PFN_vkGetInstanceProcAddr, xr::Result> {
    static ENTRY: OnceLock<Option<ash::Entry>> = OnceLock::new();
    // SAFETY: loading libvulkan runs its initialisers, which are sound to run once.
    let entry = ENTRY.get_or_init(|| unsafe { ash::Entry::load() }.ok());
    entry
        .as_ref()
        .map(|e| e.static_fn().get_instance_proc_addr)
        .ok_or(xr::Result::ERROR_RUNTIME_FAILURE)
}

/// The vkGetInstanceProcAddr to use for this instance's Vulkan objects.
pub(crate) fn get_instance_proc_addr(
    i: &Instance,
) -> Result<vk::PFN_vkGetInstanceProcAddr, xr::Result> {
    match lock(i).get_instance_proc_addr {
        Some(f) => Ok(f),
        None => loader(),
    }
}

fn instance_with(
    instance: xr::Instance,
    ext: Ext,
    system: xr::SystemId,
) -> Result<Arc<Instance>, xr::Result> {
    let i = instance::get(instance)?;
    if !i.has(ext) {
        return Err(xr::Result::ERROR_FUNCTION_UNSUPPORTED);
    }
    if system != system_id() {
        return Err(xr::Result::ERROR_SYSTEM_INVALID);
    }
    Ok(i)
}

/// # Safety
/// Pointers as the specification requires for xrGetVulkanGraphicsRequirements2KHR.
pub(crate) unsafe fn get_graphics_requirements2(
    instance: xr::Instance,
    system: xr::SystemId,
    out: *mut xr::GraphicsRequirementsVulkanKHR,
) -> XrResult {
    let i = instance_with(instance, Ext::VulkanEnable2, system)?;
    // SAFETY: forwarded contract.
    unsafe { fill_requirements(&i, out) }
}

/// # Safety
/// Pointers as the specification requires for xrGetVulkanGraphicsRequirementsKHR.
pub(crate) unsafe fn get_graphics_requirements(
    instance: xr::Instance,
    system: xr::SystemId,
    out: *mut xr::GraphicsRequirementsVulkanKHR,
) -> XrResult {
    let i = instance_with(instance, Ext::VulkanEnable, system)?;
    // SAFETY: forwarded contract.
    unsafe { fill_requirements(&i, out) }
}

/// # Safety
/// `out` as the specification requires.
unsafe fn fill_requirements(i: &Instance, out: *mut xr::GraphicsRequirementsVulkanKHR) -> XrResult {
    // SAFETY: forwarded contract.
    let out = unsafe { util::output(out, xr::StructureType::GRAPHICS_REQUIREMENTS_VULKAN_KHR)? };
    out.min_api_version_supported = xr::Version::new(1, 1, 0);
    out.max_api_version_supported = xr::Version::new(1, 3, 0);
    lock(i).requirements_queried = true;
    Ok(xr::Result::SUCCESS)
}

/// The application's vkGetInstanceProcAddr, as ash types it.
fn app_gipa(
    f: Option<xr::platform::VkGetInstanceProcAddr>,
) -> Result<vk::PFN_vkGetInstanceProcAddr, xr::Result> {
    let f = f.ok_or(INVALID)?;
    // SAFETY: both are the C signature of vkGetInstanceProcAddr
    // (VkInstance, const char*) -> PFN_vkVoidFunction.
    Ok(unsafe {
        std::mem::transmute::<xr::platform::VkGetInstanceProcAddr, vk::PFN_vkGetInstanceProcAddr>(f)
    })
}

/// # Safety
/// `gipa` is a vkGetInstanceProcAddr; `name` a NUL-terminated command name.
unsafe fn lookup(
    gipa: vk::PFN_vkGetInstanceProcAddr,
    instance: vk::Instance,
    name: &std::ffi::CStr,
) -> Result<unsafe extern "system" fn(), xr::Result> {
    // SAFETY: forwarded contract.
    unsafe { gipa(instance, name.as_ptr()) }.ok_or(xr::Result::ERROR_RUNTIME_FAILURE)
}

/// # Safety
/// Pointers as the specification requires for xrCreateVulkanInstanceKHR.
pub(crate) unsafe fn create_vulkan_instance(
    instance: xr::Instance,
    info: *const xr::VulkanInstanceCreateInfoKHR,
    vk_instance: *mut xr::platform::VkInstance,
    vk_result: *mut xr::platform::VkResult,
) -> XrResult {
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::VULKAN_INSTANCE_CREATE_INFO_KHR)? };
    let i = instance_with(instance, Ext::VulkanEnable2, info.system_id)?;
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    if info.create_flags != xr::VulkanInstanceCreateFlagsKHR::EMPTY
        || info.vulkan_create_info.is_null()
        || vk_instance.is_null()
        || vk_result.is_null()
    {
        return Err(INVALID);
    }
    if !lock(&i).requirements_queried {
        return Err(xr::Result::ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING);
    }
    let gipa = app_gipa(info.pfn_get_instance_proc_addr)?;
    // SAFETY: the application's vkGetInstanceProcAddr with a global command name.
    let create = unsafe { lookup(gipa, vk::Instance::null(), c"vkCreateInstance")? };
    // SAFETY: vkCreateInstance has this signature.
    let create: vk::PFN_vkCreateInstance = unsafe { std::mem::transmute(create) };
    let mut made = vk::Instance::null();
    // SAFETY: the application's create info and allocator are valid by the
    // specification; no lock of this runtime is held during the call.
    let r = unsafe {
        create(
            info.vulkan_create_info as *const vk::InstanceCreateInfo,
            info.vulkan_allocator as *const vk::AllocationCallbacks,
            &mut made,
        )
    };
    // SAFETY: checked non-null; writable by contract.
    unsafe {
        *vk_result = r.as_raw();
        *vk_instance = made.as_raw() as *const c_void;
    }
    if r != vk::Result::SUCCESS {
        return Err(xr::Result::ERROR_RUNTIME_FAILURE);
    }
    lock(&i).get_instance_proc_addr = Some(gipa);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetVulkanGraphicsDevice2KHR.
pub(crate) unsafe fn get_graphics_device2(
    instance: xr::Instance,
    info: *const xr::VulkanGraphicsDeviceGetInfoKHR,
    out: *mut xr::platform::VkPhysicalDevice,
) -> XrResult {
    // SAFETY: forwarded contract.
    let info =
        unsafe { util::input(info, xr::StructureType::VULKAN_GRAPHICS_DEVICE_GET_INFO_KHR)? };
    let i = instance_with(instance, Ext::VulkanEnable2, info.system_id)?;
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    // SAFETY: forwarded contract.
    unsafe { pick_device(&i, info.vulkan_instance, out) }
}

/// # Safety
/// Pointers as the specification requires for xrGetVulkanGraphicsDeviceKHR.
pub(crate) unsafe fn get_graphics_device(
    instance: xr::Instance,
    system: xr::SystemId,
    vk_instance: xr::platform::VkInstance,
    out: *mut xr::platform::VkPhysicalDevice,
) -> XrResult {
    let i = instance_with(instance, Ext::VulkanEnable, system)?;
    // SAFETY: forwarded contract.
    unsafe { pick_device(&i, vk_instance, out) }
}

/// Picks the first physical device of the application's Vulkan instance.
///
/// # Safety
/// `vk_instance` is a live VkInstance; `out` writable.
unsafe fn pick_device(
    i: &Instance,
    vk_instance: xr::platform::VkInstance,
    out: *mut xr::platform::VkPhysicalDevice,
) -> XrResult {
    if vk_instance.is_null() || out.is_null() {
        return Err(INVALID);
    }
    if !lock(i).requirements_queried {
        return Err(xr::Result::ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING);
    }
    let gipa = get_instance_proc_addr(i)?;
    let handle = vk::Instance::from_raw(vk_instance as u64);
    // SAFETY: a live instance made through this loader (the caller's contract).
    let vulkan = unsafe {
        ash::Instance::load(
            &ash::StaticFn {
                get_instance_proc_addr: gipa,
            },
            handle,
        )
    };
    // SAFETY: as above.
    let devices = unsafe { vulkan.enumerate_physical_devices() }
        .map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)?;
    let physical = *devices.first().ok_or(xr::Result::ERROR_RUNTIME_FAILURE)?;
    lock(i).physical = Some((handle, physical));
    // SAFETY: checked non-null; writable by contract.
    unsafe { *out = physical.as_raw() as *const c_void };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrCreateVulkanDeviceKHR.
pub(crate) unsafe fn create_vulkan_device(
    instance: xr::Instance,
    info: *const xr::VulkanDeviceCreateInfoKHR,
    vk_device: *mut xr::platform::VkDevice,
    vk_result: *mut xr::platform::VkResult,
) -> XrResult {
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::VULKAN_DEVICE_CREATE_INFO_KHR)? };
    let i = instance_with(instance, Ext::VulkanEnable2, info.system_id)?;
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    if info.create_flags != xr::VulkanDeviceCreateFlagsKHR::EMPTY
        || info.vulkan_create_info.is_null()
        || vk_device.is_null()
        || vk_result.is_null()
    {
        return Err(INVALID);
    }
    let physical = vk::PhysicalDevice::from_raw(info.vulkan_physical_device as u64);
    let Some((vk_instance, picked)) = lock(&i).physical else {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    };
    if picked != physical {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    }
    let gipa = app_gipa(info.pfn_get_instance_proc_addr)?;
    // SAFETY: the application's loader and its live instance.
    let create = unsafe { lookup(gipa, vk_instance, c"vkCreateDevice")? };
    // SAFETY: vkCreateDevice has this signature.
    let create: vk::PFN_vkCreateDevice = unsafe { std::mem::transmute(create) };
    let mut made = vk::Device::null();
    // SAFETY: the application's create info and allocator are valid by the
    // specification; no lock of this runtime is held during the call.
    let r = unsafe {
        create(
            physical,
            info.vulkan_create_info as *const vk::DeviceCreateInfo,
            info.vulkan_allocator as *const vk::AllocationCallbacks,
            &mut made,
        )
    };
    // SAFETY: checked non-null; writable by contract.
    unsafe {
        *vk_result = r.as_raw();
        *vk_device = made.as_raw() as *const c_void;
    }
    if r != vk::Result::SUCCESS {
        return Err(xr::Result::ERROR_RUNTIME_FAILURE);
    }
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetVulkanInstanceExtensionsKHR.
pub(crate) unsafe fn get_instance_extensions(
    instance: xr::Instance,
    system: xr::SystemId,
    capacity: u32,
    count: *mut u32,
    buffer: *mut c_char,
) -> XrResult {
    instance_with(instance, Ext::VulkanEnable, system)?;
    // SAFETY: forwarded contract. The runtime needs no Vulkan extensions.
    unsafe { util::fill_str(capacity, count, buffer, "") }
}

/// # Safety
/// Pointers as the specification requires for xrGetVulkanDeviceExtensionsKHR.
pub(crate) unsafe fn get_device_extensions(
    instance: xr::Instance,
    system: xr::SystemId,
    capacity: u32,
    count: *mut u32,
    buffer: *mut c_char,
) -> XrResult {
    instance_with(instance, Ext::VulkanEnable, system)?;
    // SAFETY: forwarded contract.
    unsafe { util::fill_str(capacity, count, buffer, "") }
}
