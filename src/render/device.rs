//! Vulkan instance, device, queue and memory allocator.
//!
//! [`Gpu`] owns every object here and destroys them in one ordered `Drop`: the allocator
//! before the device (gpu-allocator frees its blocks through the device), the device
//! before the debug messenger, the messenger before the instance. Everything created from
//! a `Gpu` must be destroyed before it is dropped.

use std::ffi::{c_char, c_void, CStr};
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

use super::{RenderError, VkResultExt};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Whether to load the Khronos validation layer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Validation {
    /// On when the environment variable `RESECT_VALIDATION=1` is set.
    #[default]
    FromEnv,
    /// Never.
    Off,
    /// Always; creating the renderer fails if the layer is not installed.
    Required,
}

impl Validation {
    fn wanted(self) -> bool {
        match self {
            Validation::FromEnv => std::env::var("RESECT_VALIDATION").is_ok_and(|v| v == "1"),
            Validation::Off => false,
            Validation::Required => true,
        }
    }
}

/// Options for picking and creating the Vulkan device.
#[derive(Clone, Debug, Default)]
pub struct RendererOptions {
    /// Case-insensitive substring of the device name to use (the `--gpu NAME` flag);
    /// `None` prefers a discrete GPU, then an integrated one, then a CPU device.
    pub gpu_name: Option<String>,
    /// Validation layer policy.
    pub validation: Validation,
    /// Path of the Vulkan loader library; `None` uses the system's `libvulkan.so.1`.
    pub vulkan_library: Option<std::path::PathBuf>,
}

/// Messages the validation layer reported since the device was created.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ValidationReport {
    /// Whether the validation layer is loaded (counts are always zero otherwise).
    pub enabled: bool,
    /// Number of error messages.
    pub errors: u32,
    /// Number of warning messages.
    pub warnings: u32,
    /// The text of the first error and warning messages (at most 32).
    pub messages: Vec<String>,
}

#[derive(Default)]
struct MessageCounter {
    errors: AtomicU32,
    warnings: AtomicU32,
    messages: Mutex<Vec<String>>,
}

/// The chosen physical device's identity.
#[derive(Clone, Debug)]
pub struct DeviceInfo {
    /// Driver-reported device name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// Discrete, integrated, virtual or CPU.
    pub kind: String,
    /// Vulkan API version the device reports, as `major.minor.patch`.
    pub api_version: String,
}

/// Instance, device and allocator; see the module docs for the drop order.
pub(crate) struct Gpu {
    /// Keeps the loader library loaded; window surfaces are created through it.
    #[allow(dead_code)]
    pub entry: ash::Entry,
    pub instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    counter: Arc<MessageCounter>,
    /// Needed for surface and swapchain queries of the window mode.
    #[allow(dead_code)]
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    pub queue: vk::Queue,
    pub queue_family: u32,
    pub allocator: ManuallyDrop<Allocator>,
    pub info: DeviceInfo,
    pub limits: vk::PhysicalDeviceLimits,
}

fn kind_rank(kind: vk::PhysicalDeviceType) -> u32 {
    match kind {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

fn kind_name(kind: vk::PhysicalDeviceType) -> &'static str {
    match kind {
        vk::PhysicalDeviceType::DISCRETE_GPU => "discrete",
        vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated",
        vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual",
        vk::PhysicalDeviceType::CPU => "cpu",
        _ => "other",
    }
}

/// `MemAvailable` of `/proc/meminfo` in bytes (Linux), or `None`.
fn available_system_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn version_string(v: u32) -> String {
    format!(
        "{}.{}.{}",
        vk::api_version_major(v),
        vk::api_version_minor(v),
        vk::api_version_patch(v)
    )
}

/// Counts and records validation messages. Runs on whatever thread the driver calls from.
///
/// # Safety
/// Called by the Vulkan loader with a valid callback-data pointer and the `user_data`
/// given at messenger creation, which points to the `MessageCounter` that [`Gpu`] keeps
/// alive until after the messenger (and the instance) are destroyed.
unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut c_void,
) -> vk::Bool32 {
    if user_data.is_null() {
        return vk::FALSE;
    }
    // SAFETY: user_data is the Arc<MessageCounter> pointer registered in Gpu::new, alive
    // for the messenger's whole lifetime (see the function's safety contract).
    let counter = unsafe { &*(user_data as *const MessageCounter) };
    let is_error = severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR);
    let is_warning = severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING);
    if !is_error && !is_warning {
        return vk::FALSE;
    }
    let text = if data.is_null() {
        "(no message)".to_owned()
    } else {
        // SAFETY: the loader passes a valid callback-data struct whose message, when not
        // null, is a NUL-terminated string valid for the duration of the call.
        unsafe { (*data).message_as_c_str() }
            .map(|m| m.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let label = if is_error {
        counter.errors.fetch_add(1, Ordering::Relaxed);
        "error"
    } else {
        counter.warnings.fetch_add(1, Ordering::Relaxed);
        "warning"
    };
    eprintln!("[vulkan validation {label}] {text}");
    if let Ok(mut messages) = counter.messages.lock() {
        if messages.len() < 32 {
            messages.push(format!("{label}: {text}"));
        }
    }
    vk::FALSE
}

impl Gpu {
    /// Creates a Vulkan 1.3 instance and device with dynamic rendering,
    /// synchronization2 and independent blending. `instance_extensions` are added for window surfaces;
    /// `swapchain` enables `VK_KHR_swapchain` on the device.
    pub fn new(
        options: &RendererOptions,
        instance_extensions: &[*const c_char],
        swapchain: bool,
    ) -> Result<Gpu, RenderError> {
        let no_vulkan = |detail: String| RenderError::NoVulkan { detail };
        // SAFETY: loading the Vulkan loader runs its library initialisers; we trust the
        // system's (or the explicitly given) libvulkan, as every Vulkan program must.
        let entry = unsafe {
            match &options.vulkan_library {
                Some(path) => ash::Entry::load_from(path),
                None => ash::Entry::load(),
            }
        }
        .map_err(|e| no_vulkan(format!("cannot load the Vulkan loader: {e}")))?;

        // SAFETY: entry is a loaded Vulkan entry point table.
        let layers = unsafe { entry.enumerate_instance_layer_properties() }
            .vk("vkEnumerateInstanceLayerProperties")?;
        let has_layer = layers
            .iter()
            .any(|l| l.layer_name_as_c_str().ok() == Some(VALIDATION_LAYER));
        let validation = options.validation.wanted();
        if validation && !has_layer {
            return Err(RenderError::ValidationLayerMissing);
        }

        let counter = Arc::new(MessageCounter::default());
        let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                    | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                    | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
            )
            .pfn_user_callback(Some(debug_callback))
            .user_data(Arc::as_ptr(&counter) as *mut c_void);
        let enabled_validation = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut validation_features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_validation);

        let app_info = vk::ApplicationInfo::default()
            .application_name(c"resect")
            .engine_name(c"resect")
            .api_version(vk::API_VERSION_1_3);
        let mut extensions: Vec<*const c_char> = instance_extensions.to_vec();
        let mut layer_names: Vec<*const c_char> = Vec::new();
        if validation {
            extensions.push(ash::ext::debug_utils::NAME.as_ptr());
            layer_names.push(VALIDATION_LAYER.as_ptr());
        }
        let mut instance_info = vk::InstanceCreateInfo::default()
            .application_info(&app_info)
            .enabled_extension_names(&extensions)
            .enabled_layer_names(&layer_names);
        if validation {
            instance_info = instance_info
                .push_next(&mut messenger_info)
                .push_next(&mut validation_features);
        }
        // SAFETY: instance_info and everything it points to live until the call returns.
        let instance = unsafe { entry.create_instance(&instance_info, None) }.map_err(|e| {
            no_vulkan(format!(
                "vkCreateInstance failed ({e}); is a Vulkan driver (ICD) installed?"
            ))
        })?;

        let debug = if validation {
            let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
            // SAFETY: messenger_info's callback and user data stay valid (the counter is
            // kept by the Gpu until after the messenger is destroyed).
            match unsafe { loader.create_debug_utils_messenger(&messenger_info, None) } {
                Ok(messenger) => Some((loader, messenger)),
                Err(e) => {
                    // SAFETY: nothing else was created from this instance yet.
                    unsafe { instance.destroy_instance(None) };
                    return Err(RenderError::Vulkan {
                        call: "vkCreateDebugUtilsMessengerEXT",
                        result: e,
                    });
                }
            }
        } else {
            None
        };

        // From here on, a failure must destroy the instance (and messenger): wrap them.
        let partial = PartialInstance {
            instance: &instance,
            debug: &debug,
            armed: true,
        };
        let (physical, queue_family, info, limits) = pick_device(&instance, options)?;
        let device = create_device(&instance, physical, queue_family, swapchain)?;
        // SAFETY: queue family/index 0 were requested at device creation.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        });
        let allocator = match allocator {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the device has no child objects yet.
                unsafe { device.destroy_device(None) };
                return Err(RenderError::Allocation {
                    what: "creating the allocator".into(),
                    source: e,
                });
            }
        };
        let mut partial = partial;
        partial.armed = false;
        drop(partial);
        Ok(Gpu {
            entry,
            instance,
            debug,
            counter,
            physical,
            device,
            queue,
            queue_family,
            allocator: ManuallyDrop::new(allocator),
            info,
            limits,
        })
    }

    /// The memory frames are allocated from, in bytes, and what it is: the largest
    /// device-local heap, or on a CPU device (lavapipe) the system memory available
    /// now, which is where it allocates (its heap size is nominal and not enforced).
    pub fn frame_memory(&self) -> (u64, &'static str) {
        if self.info.kind == kind_name(vk::PhysicalDeviceType::CPU) {
            if let Some(bytes) = available_system_memory() {
                return (bytes, "available system memory");
            }
        }
        (self.largest_device_heap(), "device-local memory")
    }

    /// Size in bytes of the largest device-local memory heap.
    fn largest_device_heap(&self) -> u64 {
        // SAFETY: a query on the live physical device of this instance.
        let props = unsafe {
            self.instance
                .get_physical_device_memory_properties(self.physical)
        };
        props.memory_heaps[..props.memory_heap_count as usize]
            .iter()
            .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
            .map(|h| h.size)
            .max()
            .unwrap_or(0)
    }

    /// Whether the validation layer is loaded.
    pub fn validation_enabled(&self) -> bool {
        self.debug.is_some()
    }

    /// Counts of validation messages so far.
    pub fn validation_report(&self) -> ValidationReport {
        ValidationReport {
            enabled: self.validation_enabled(),
            errors: self.counter.errors.load(Ordering::Relaxed),
            warnings: self.counter.warnings.load(Ordering::Relaxed),
            messages: self
                .counter
                .messages
                .lock()
                .map(|m| m.clone())
                .unwrap_or_default(),
        }
    }

    /// Largest sample count in `1, 4` that colour attachments of `format` (and depth)
    /// support, following what lavapipe offers (1× and 4× only).
    pub fn msaa_samples(&self, format: vk::Format) -> vk::SampleCountFlags {
        let limits = &self.limits;
        let is_integer = matches!(format, vk::Format::R32_UINT | vk::Format::R32_SINT);
        let color_counts = if is_integer {
            // Integer attachments are governed by a separate (often 1×-only) limit.
            vk::SampleCountFlags::TYPE_1
        } else {
            limits.framebuffer_color_sample_counts
        };
        let usable = color_counts & limits.framebuffer_depth_sample_counts;
        if usable.contains(vk::SampleCountFlags::TYPE_4) {
            vk::SampleCountFlags::TYPE_4
        } else {
            vk::SampleCountFlags::TYPE_1
        }
    }
}

/// Destroys the instance (and messenger) when device set-up fails half-way.
struct PartialInstance<'a> {
    instance: &'a ash::Instance,
    debug: &'a Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    armed: bool,
}

impl Drop for PartialInstance<'_> {
    fn drop(&mut self) {
        if !self.armed {
            return;
        }
        // SAFETY: armed only while no device exists; the messenger and instance have no
        // other users and are destroyed child first.
        unsafe {
            if let Some((loader, messenger)) = self.debug {
                loader.destroy_debug_utils_messenger(*messenger, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

fn pick_device(
    instance: &ash::Instance,
    options: &RendererOptions,
) -> Result<
    (
        vk::PhysicalDevice,
        u32,
        DeviceInfo,
        vk::PhysicalDeviceLimits,
    ),
    RenderError,
> {
    // SAFETY: instance is a live instance.
    let devices =
        unsafe { instance.enumerate_physical_devices() }.vk("vkEnumeratePhysicalDevices")?;
    if devices.is_empty() {
        return Err(RenderError::NoVulkan {
            detail: "the Vulkan loader found no device".into(),
        });
    }
    let mut candidates = Vec::new();
    let mut seen = Vec::new();
    for physical in devices {
        // SAFETY: physical comes from enumerate_physical_devices of this instance.
        let props = unsafe { instance.get_physical_device_properties(physical) };
        let name = props
            .device_name_as_c_str()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        seen.push(format!(
            "{name} ({}, Vulkan {})",
            kind_name(props.device_type),
            version_string(props.api_version)
        ));
        if props.api_version < vk::API_VERSION_1_3 {
            continue;
        }
        if let Some(wanted) = &options.gpu_name {
            if !name.to_lowercase().contains(&wanted.to_lowercase()) {
                continue;
            }
        }
        // SAFETY: as above.
        let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
        let Some(family) = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
        else {
            continue;
        };
        let mut v13 = vk::PhysicalDeviceVulkan13Features::default();
        let mut features = vk::PhysicalDeviceFeatures2::default().push_next(&mut v13);
        // SAFETY: features chains a valid Vulkan13 features struct.
        unsafe { instance.get_physical_device_features2(physical, &mut features) };
        let independent_blend = features.features.independent_blend;
        if v13.dynamic_rendering == vk::FALSE
            || v13.synchronization2 == vk::FALSE
            || independent_blend == vk::FALSE
        {
            continue;
        }
        let info = DeviceInfo {
            name,
            kind: kind_name(props.device_type).to_owned(),
            api_version: version_string(props.api_version),
        };
        candidates.push((
            kind_rank(props.device_type),
            physical,
            family as u32,
            info,
            props.limits,
        ));
    }
    candidates.sort_by_key(|c| c.0);
    match candidates.into_iter().next() {
        Some((_, physical, family, info, limits)) => Ok((physical, family, info, limits)),
        None => Err(RenderError::NoSuitableDevice {
            wanted: options.gpu_name.clone(),
            available: seen.join("; "),
        }),
    }
}

fn create_device(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    queue_family: u32,
    swapchain: bool,
) -> Result<ash::Device, RenderError> {
    let priorities = [1.0f32];
    let queue_infos = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(queue_family)
        .queue_priorities(&priorities)];
    let mut v13 = vk::PhysicalDeviceVulkan13Features::default()
        .dynamic_rendering(true)
        .synchronization2(true);
    let mut extensions: Vec<*const c_char> = Vec::new();
    if swapchain {
        extensions.push(ash::khr::swapchain::NAME.as_ptr());
    }
    // The OIT pass blends its two targets differently (sum vs. product).
    let features = vk::PhysicalDeviceFeatures::default().independent_blend(true);
    let info = vk::DeviceCreateInfo::default()
        .queue_create_infos(&queue_infos)
        .enabled_features(&features)
        .enabled_extension_names(&extensions)
        .push_next(&mut v13);
    // SAFETY: physical belongs to instance and supports the requested features (checked
    // in pick_device); info and its chain live until the call returns.
    unsafe { instance.create_device(physical, &info, None) }.vk("vkCreateDevice")
}

impl Drop for Gpu {
    fn drop(&mut self) {
        // SAFETY: the owner destroyed every object created from this device before
        // dropping the Gpu (module invariant); the allocator goes before the device and
        // the messenger before the instance, each exactly once.
        unsafe {
            let _ = self.device.device_wait_idle();
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_device(None);
            if let Some((loader, messenger)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(messenger, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The validation counters are live: a deliberate misuse is counted. Without it a
    /// zero count in the GPU tests would prove nothing.
    #[test]
    fn validation_layer_counts_a_deliberate_error() {
        let options = RendererOptions {
            validation: Validation::Required,
            ..Default::default()
        };
        let gpu = match Gpu::new(&options, &[], false) {
            Ok(gpu) => gpu,
            Err(e) if std::env::var("RESECT_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
                panic!("RESECT_REQUIRE_GPU=1 but no usable Vulkan device: {e}")
            }
            Err(e) => return eprintln!("SKIPPED: no usable Vulkan device ({e})"),
        };
        assert_eq!(gpu.validation_report().errors, 0);
        let info = vk::BufferCreateInfo::default()
            .size(0)
            .usage(vk::BufferUsageFlags::VERTEX_BUFFER);
        // SAFETY: deliberately invalid (size 0) to provoke a validation error; lavapipe
        // accepts it, and a buffer that is created is destroyed right away.
        unsafe {
            if let Ok(buffer) = gpu.device.create_buffer(&info, None) {
                gpu.device.destroy_buffer(buffer, None);
            }
        }
        let report = gpu.validation_report();
        assert!(report.errors >= 1, "{report:?}");
        assert!(report.messages[0].contains("size"), "{report:?}");
    }
}
