//! Vulkan instance, device, queue and memory allocator.
//!
//! [`Gpu`] owns every object here and destroys them in one ordered `Drop`: the allocator
//! before the device (gpu-allocator frees its blocks through the device), the device
//! before the debug messenger, the messenger before the instance. Everything created from
//! a `Gpu` must be destroyed before it is dropped.
//!
//! Who creates the instance and device is a [`VulkanCreator`]: the renderer's own
//! ([`OwnVulkan`]) or an OpenXR runtime's (`XR_KHR_vulkan_enable2` creates both from the
//! renderer's create infos, adding what it needs, and names the physical device). Either
//! way the create infos, the validation layer, the feature check and the clean-up on
//! failure are the ones in [`Gpu::new`]; the creator only makes the three calls.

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

/// Who makes the renderer's Vulkan instance and device (the renderer itself, or an
/// OpenXR runtime).
///
/// The renderer calls the three steps in order, each at most once: `create_instance`
/// with its instance create info (Vulkan 1.3, the validation layer and its messenger
/// chained when enabled), `physical_device` on that instance (the renderer then checks
/// the device has what it needs and says which feature is missing), and `create_device`
/// with its device create info. An `Err` stops the construction; the renderer destroys
/// whatever it already owns and reports the text with the step that failed. The
/// vkGetInstanceProcAddr to hand a runtime is `entry.static_fn().get_instance_proc_addr`.
///
/// # Safety
/// Implementors must return: from `create_instance`, an instance created from `info`
/// (extensions and layers may be added, none removed) through `entry`'s
/// vkGetInstanceProcAddr; from `physical_device`, a physical device of that instance;
/// from `create_device`, a device created on `physical` from `info` (extensions/features
/// may be added, none removed). The renderer owns and destroys what they return.
pub unsafe trait VulkanCreator {
    /// Creates the instance from `info` (which must be passed on, possibly extended).
    fn create_instance(
        &mut self,
        entry: &ash::Entry,
        info: &vk::InstanceCreateInfo<'_>,
    ) -> Result<vk::Instance, String>;
    /// Names the physical device of `instance` the renderer must use.
    fn physical_device(
        &mut self,
        entry: &ash::Entry,
        instance: vk::Instance,
    ) -> Result<vk::PhysicalDevice, String>;
    /// Creates the device on `physical` from `info` (which must be passed on, possibly
    /// extended).
    fn create_device(
        &mut self,
        entry: &ash::Entry,
        instance: vk::Instance,
        physical: vk::PhysicalDevice,
        info: &vk::DeviceCreateInfo<'_>,
    ) -> Result<vk::Device, String>;
}

/// The raw handles an OpenXR session is created with (XrGraphicsBindingVulkanKHR).
#[derive(Clone, Copy, Debug)]
pub struct VulkanHandles {
    /// The renderer's instance.
    pub instance: vk::Instance,
    /// The physical device the device was created on.
    pub physical_device: vk::PhysicalDevice,
    /// The renderer's device.
    pub device: vk::Device,
    /// Family of the one queue the renderer submits to.
    pub queue_family_index: u32,
    /// Index of that queue in its family.
    pub queue_index: u32,
}

/// Options for picking and creating the Vulkan device.
#[derive(Clone, Debug, Default)]
pub struct RendererOptions {
    /// Case-insensitive substring of the device name to use (the `--gpu NAME` flag);
    /// `None` prefers a discrete GPU, then an integrated one, then a CPU device. Only
    /// the renderer's own creator reads it (an OpenXR runtime names the device).
    pub gpu_name: Option<String>,
    /// Validation layer policy.
    pub validation: Validation,
    /// Path of the Vulkan loader library; `None` uses the system's `libvulkan.so.1`.
    pub vulkan_library: Option<std::path::PathBuf>,
    /// Draw stereo one pass per eye even where single-pass multiview is available (for
    /// comparing the two paths, or to work around a driver).
    pub two_pass_stereo: bool,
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
    /// Whether the device offers multiview (Vulkan 1.1 `multiview`, then enabled).
    pub multiview: bool,
}

/// Instance, device and allocator; see the module docs for the drop order.
pub(crate) struct Gpu {
    /// Keeps the loader library loaded; window surfaces are created through it.
    #[allow(dead_code)]
    pub entry: ash::Entry,
    pub instance: ash::Instance,
    debug: Option<Messenger>,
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
    /// Creates a Vulkan 1.3 instance and device with dynamic rendering, synchronization2,
    /// independent blending and, where the device offers it, multiview, through
    /// `creator` (which may add extensions and layers, see [`VulkanCreator`]).
    /// `instance_extensions` are added for window surfaces; `swapchain` enables
    /// `VK_KHR_swapchain` on the device. A failure destroys whatever was made.
    pub fn new(
        options: &RendererOptions,
        instance_extensions: &[*const c_char],
        swapchain: bool,
        creator: &mut dyn VulkanCreator,
    ) -> Result<Gpu, RenderError> {
        let entry = load_entry(options)?;
        let validation = validation_wanted(&entry, options.validation)?;

        let counter = Arc::new(MessageCounter::default());
        let mut messenger_info = messenger_info(&counter);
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
        let raw_instance = creator
            .create_instance(&entry, &instance_info)
            .map_err(|detail| creator_failed(CREATE_INSTANCE, detail))?;
        // SAFETY: by the VulkanCreator contract the handle is a live instance created
        // through this entry's vkGetInstanceProcAddr, now owned by the renderer.
        let instance = unsafe { ash::Instance::load(entry.static_fn(), raw_instance) };
        let debug = if validation {
            match create_messenger(&entry, &instance, &messenger_info) {
                Ok(debug) => Some(debug),
                Err(e) => {
                    // SAFETY: nothing else was created from this instance yet.
                    unsafe { instance.destroy_instance(None) };
                    return Err(e);
                }
            }
        } else {
            None
        };

        // From here on, a failure must destroy the instance (and messenger): wrap them.
        let mut partial = PartialInstance {
            instance: &instance,
            debug: &debug,
            armed: true,
        };
        let physical = creator
            .physical_device(&entry, raw_instance)
            .map_err(|detail| creator_failed(NAME_PHYSICAL_DEVICE, detail))?;
        let (support, props) = DeviceSupport::query(&instance, physical);
        let info = device_info(&props, support.multiview);
        let missing = support.missing();
        let Some(queue_family) = support.graphics_family.filter(|_| missing.is_empty()) else {
            return Err(RenderError::UnsuitableDevice {
                name: info.name,
                missing: missing.join(", "),
            });
        };
        let device = create_device(
            &entry,
            &instance,
            (physical, queue_family),
            support.multiview,
            swapchain,
            creator,
        )?;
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
            limits: props.limits,
        })
    }

    /// The raw handles (for an OpenXR session's graphics binding).
    pub fn handles(&self) -> VulkanHandles {
        VulkanHandles {
            instance: self.instance.handle(),
            physical_device: self.physical,
            device: self.device.handle(),
            queue_family_index: self.queue_family,
            queue_index: 0,
        }
    }

    /// Whether images of `format` with optimal tiling can be blit destinations.
    pub fn can_blit_into(&self, format: vk::Format) -> bool {
        // SAFETY: a query on the live physical device of this instance.
        let props = unsafe {
            self.instance
                .get_physical_device_format_properties(self.physical, format)
        };
        props
            .optimal_tiling_features
            .contains(vk::FormatFeatureFlags::BLIT_DST)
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
    debug: &'a Option<Messenger>,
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

const CREATE_INSTANCE: &str = "creating the Vulkan instance (VulkanCreator::create_instance)";
const NAME_PHYSICAL_DEVICE: &str = "choosing the physical device (VulkanCreator::physical_device)";
const CREATE_DEVICE: &str = "creating the Vulkan device (VulkanCreator::create_device)";

fn creator_failed(step: &'static str, detail: String) -> RenderError {
    RenderError::Creator { step, detail }
}

fn load_entry(options: &RendererOptions) -> Result<ash::Entry, RenderError> {
    // SAFETY: loading the Vulkan loader runs its library initialisers; we trust the
    // system's (or the explicitly given) libvulkan, as every Vulkan program must.
    unsafe {
        match &options.vulkan_library {
            Some(path) => ash::Entry::load_from(path),
            None => ash::Entry::load(),
        }
    }
    .map_err(|e| RenderError::NoVulkan {
        detail: format!("cannot load the Vulkan loader: {e}"),
    })
}

/// Whether to load the validation layer; an error if it is required but missing.
fn validation_wanted(entry: &ash::Entry, policy: Validation) -> Result<bool, RenderError> {
    if !policy.wanted() {
        return Ok(false);
    }
    // SAFETY: entry is a loaded Vulkan entry point table.
    let layers = unsafe { entry.enumerate_instance_layer_properties() }
        .vk("vkEnumerateInstanceLayerProperties")?;
    let has_layer = layers
        .iter()
        .any(|l| l.layer_name_as_c_str().ok() == Some(VALIDATION_LAYER));
    if !has_layer {
        return Err(RenderError::ValidationLayerMissing);
    }
    Ok(true)
}

/// The messenger that counts into `counter` (also chained into the instance create
/// info, so instance creation and destruction are covered).
fn messenger_info(counter: &Arc<MessageCounter>) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
    vk::DebugUtilsMessengerCreateInfoEXT::default()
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
        .user_data(Arc::as_ptr(counter) as *mut c_void)
}

type Messenger = (ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT);

fn create_messenger(
    entry: &ash::Entry,
    instance: &ash::Instance,
    info: &vk::DebugUtilsMessengerCreateInfoEXT<'_>,
) -> Result<Messenger, RenderError> {
    let loader = ash::ext::debug_utils::Instance::new(entry, instance);
    // SAFETY: the instance enabled VK_EXT_debug_utils; the callback and its user data
    // stay valid (the Gpu keeps the counter until after the messenger is destroyed).
    let messenger = unsafe { loader.create_debug_utils_messenger(info, None) }
        .vk("vkCreateDebugUtilsMessengerEXT")?;
    Ok((loader, messenger))
}

/// What a physical device offers of what the renderer needs, as plain values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct DeviceSupport {
    /// The device's Vulkan API version (`vk::make_api_version` form).
    pub api_version: u32,
    /// The first queue family with graphics.
    pub graphics_family: Option<u32>,
    pub dynamic_rendering: bool,
    pub synchronization2: bool,
    pub independent_blend: bool,
    /// Optional: single-pass stereo when offered.
    pub multiview: bool,
}

impl DeviceSupport {
    fn query(
        instance: &ash::Instance,
        physical: vk::PhysicalDevice,
    ) -> (DeviceSupport, vk::PhysicalDeviceProperties) {
        // SAFETY: physical is a physical device of this live instance (callers get it
        // from enumerate_physical_devices or from the creator's contract).
        let props = unsafe { instance.get_physical_device_properties(physical) };
        // SAFETY: as above.
        let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
        let graphics_family = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
            .map(|f| f as u32);
        let mut support = DeviceSupport {
            api_version: props.api_version,
            graphics_family,
            ..DeviceSupport::default()
        };
        if props.api_version < vk::API_VERSION_1_3 {
            // The 1.1/1.3 feature structs must not be chained on older devices.
            return (support, props);
        }
        let mut v11 = vk::PhysicalDeviceVulkan11Features::default();
        let mut v13 = vk::PhysicalDeviceVulkan13Features::default();
        let mut features = vk::PhysicalDeviceFeatures2::default()
            .push_next(&mut v11)
            .push_next(&mut v13);
        // SAFETY: as above; the chain holds valid Vulkan 1.1 and 1.3 feature structs.
        unsafe { instance.get_physical_device_features2(physical, &mut features) };
        support.independent_blend = features.features.independent_blend == vk::TRUE;
        support.dynamic_rendering = v13.dynamic_rendering == vk::TRUE;
        support.synchronization2 = v13.synchronization2 == vk::TRUE;
        support.multiview = v11.multiview == vk::TRUE;
        (support, props)
    }

    /// What the renderer needs and the device lacks, in words; empty when usable.
    pub fn missing(&self) -> Vec<&'static str> {
        let needs = [
            (self.api_version >= vk::API_VERSION_1_3, "Vulkan 1.3"),
            (self.graphics_family.is_some(), "a graphics queue"),
            (
                self.dynamic_rendering,
                "the Vulkan 1.3 feature dynamicRendering",
            ),
            (
                self.synchronization2,
                "the Vulkan 1.3 feature synchronization2",
            ),
            (self.independent_blend, "the feature independentBlend"),
        ];
        needs
            .into_iter()
            .filter(|(has, _)| !has)
            .map(|(_, what)| what)
            .collect()
    }
}

fn device_info(props: &vk::PhysicalDeviceProperties, multiview: bool) -> DeviceInfo {
    DeviceInfo {
        name: props
            .device_name_as_c_str()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        kind: kind_name(props.device_type).to_owned(),
        api_version: version_string(props.api_version),
        multiview,
    }
}

/// Builds the renderer's device create info and has `creator` make the device.
fn create_device(
    entry: &ash::Entry,
    instance: &ash::Instance,
    (physical, queue_family): (vk::PhysicalDevice, u32),
    multiview: bool,
    swapchain: bool,
    creator: &mut dyn VulkanCreator,
) -> Result<ash::Device, RenderError> {
    let priorities = [1.0f32];
    let queue_infos = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(queue_family)
        .queue_priorities(&priorities)];
    let mut v11 = vk::PhysicalDeviceVulkan11Features::default().multiview(multiview);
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
        .push_next(&mut v11)
        .push_next(&mut v13);
    let raw = creator
        .create_device(entry, instance.handle(), physical, &info)
        .map_err(|detail| creator_failed(CREATE_DEVICE, detail))?;
    // SAFETY: by the VulkanCreator contract the handle is a live device created on
    // `physical` of this instance from `info`, now owned by the renderer.
    Ok(unsafe { ash::Device::load(instance.fp_v1_0(), raw) })
}

/// The renderer's own [`VulkanCreator`]: creates the instance and device from the
/// renderer's create infos unchanged and picks the physical device by
/// [`RendererOptions::gpu_name`] and kind (discrete, integrated, virtual, CPU).
pub(crate) struct OwnVulkan {
    gpu_name: Option<String>,
    /// The failed step's full error (the trait carries only its text).
    pub error: Option<RenderError>,
}

impl OwnVulkan {
    pub fn new(options: &RendererOptions) -> OwnVulkan {
        OwnVulkan {
            gpu_name: options.gpu_name.clone(),
            error: None,
        }
    }

    fn fail(&mut self, error: RenderError) -> String {
        let text = error.to_string();
        self.error = Some(error);
        text
    }
}

// SAFETY: the instance and device are created from the given infos unchanged through
// the given entry, and the physical device is one `enumerate_physical_devices` of that
// instance returned; nothing is kept or destroyed here.
unsafe impl VulkanCreator for OwnVulkan {
    fn create_instance(
        &mut self,
        entry: &ash::Entry,
        info: &vk::InstanceCreateInfo<'_>,
    ) -> Result<vk::Instance, String> {
        // SAFETY: the renderer's create info and everything it points to are valid.
        match unsafe { entry.create_instance(info, None) } {
            Ok(instance) => Ok(instance.handle()),
            Err(e) => Err(self.fail(RenderError::NoVulkan {
                detail: format!(
                    "vkCreateInstance failed ({e}); is a Vulkan driver (ICD) installed?"
                ),
            })),
        }
    }

    fn physical_device(
        &mut self,
        entry: &ash::Entry,
        instance: vk::Instance,
    ) -> Result<vk::PhysicalDevice, String> {
        // SAFETY: the renderer hands over the live instance create_instance returned.
        let instance = unsafe { ash::Instance::load(entry.static_fn(), instance) };
        pick_device(&instance, self.gpu_name.as_deref()).map_err(|e| self.fail(e))
    }

    fn create_device(
        &mut self,
        entry: &ash::Entry,
        instance: vk::Instance,
        physical: vk::PhysicalDevice,
        info: &vk::DeviceCreateInfo<'_>,
    ) -> Result<vk::Device, String> {
        // SAFETY: as in physical_device.
        let instance = unsafe { ash::Instance::load(entry.static_fn(), instance) };
        // SAFETY: physical belongs to instance and supports the requested features
        // (the renderer checked them); info and its chain live until the call returns.
        match unsafe { instance.create_device(physical, info, None) } {
            Ok(device) => Ok(device.handle()),
            Err(result) => Err(self.fail(RenderError::Vulkan {
                call: "vkCreateDevice",
                result,
            })),
        }
    }
}

/// The best usable device whose name contains `wanted` (case-insensitive), by kind.
fn pick_device(
    instance: &ash::Instance,
    wanted: Option<&str>,
) -> Result<vk::PhysicalDevice, RenderError> {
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
        let (support, props) = DeviceSupport::query(instance, physical);
        let info = device_info(&props, support.multiview);
        seen.push(format!(
            "{} ({}, Vulkan {})",
            info.name, info.kind, info.api_version
        ));
        let name_matches =
            wanted.is_none_or(|w| info.name.to_lowercase().contains(&w.to_lowercase()));
        if name_matches && support.missing().is_empty() {
            candidates.push((kind_rank(props.device_type), physical));
        }
    }
    candidates.sort_by_key(|c| c.0);
    match candidates.first() {
        Some(&(_, physical)) => Ok(physical),
        None => Err(RenderError::NoSuitableDevice {
            wanted: wanted.map(str::to_owned),
            available: seen.join("; "),
        }),
    }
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

    fn full_support() -> DeviceSupport {
        DeviceSupport {
            api_version: vk::API_VERSION_1_3,
            graphics_family: Some(0),
            dynamic_rendering: true,
            synchronization2: true,
            independent_blend: true,
            multiview: false,
        }
    }

    /// A device with everything is usable (multiview is optional); each missing need
    /// is named, and several are all named.
    #[test]
    fn requirements_check_names_each_missing_need() {
        assert!(full_support().missing().is_empty());
        type Lack = fn(&mut DeviceSupport);
        let cases: [(Lack, &str); 5] = [
            (|s| s.api_version = vk::API_VERSION_1_2, "Vulkan 1.3"),
            (|s| s.graphics_family = None, "a graphics queue"),
            (|s| s.dynamic_rendering = false, "dynamicRendering"),
            (|s| s.synchronization2 = false, "synchronization2"),
            (|s| s.independent_blend = false, "independentBlend"),
        ];
        for (lack, word) in cases {
            let mut support = full_support();
            lack(&mut support);
            let missing = support.missing();
            assert_eq!(missing.len(), 1, "{missing:?}");
            assert!(missing[0].contains(word), "{missing:?} should name {word}");
        }
        let bare = DeviceSupport {
            multiview: true,
            ..DeviceSupport::default()
        };
        assert_eq!(bare.missing().len(), 5, "{:?}", bare.missing());
    }

    /// The validation counters are live: a deliberate misuse is counted. Without it a
    /// zero count in the GPU tests would prove nothing.
    #[test]
    fn validation_layer_counts_a_deliberate_error() {
        let options = RendererOptions {
            validation: Validation::Required,
            ..Default::default()
        };
        let gpu = match Gpu::new(&options, &[], false, &mut OwnVulkan::new(&options)) {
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
