//! The renderer on a Vulkan instance and device made by someone else, the way an OpenXR
//! runtime makes them with `XR_KHR_vulkan_enable2`: from the renderer's create infos
//! with an extension added, on the physical device the runtime names. The frames equal
//! those of `Renderer::new`; a creator failing at any step gives a named error, and the
//! instance the renderer already owned is destroyed cleanly.
//!
//! "Destroyed" is checked two ways: the validation layer's leak report at
//! `vkDestroyInstance` reaches a messenger the creator chains into the instance (and a
//! deliberate leak shows it does), and the loader unloads the layer's library once the
//! last instance is gone. The tests of this binary run one at a time for the latter.

mod support;

use std::ffi::{c_char, c_void, CStr};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use ash::vk;
use resect::render::{RenderError, Renderer, RendererOptions, Validation, VulkanCreator};
use support::*;

const W: u32 = 160;
const H: u32 = 120;

/// Added to the instance and device as a runtime adds what it needs (lavapipe has both;
/// OpenXR runtimes ask for exactly these to share images).
const EXTRA_INSTANCE_EXTENSION: &CStr = c"VK_KHR_external_memory_capabilities";
const EXTRA_DEVICE_EXTENSION: &CStr = c"VK_KHR_external_memory_fd";

/// Held by every test: no other instance lives while one is checked for.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Mappings of the validation layer's library in this process: non-zero exactly while
/// an instance with the layer exists (the loader loads it per instance).
fn layer_mappings() -> usize {
    std::fs::read_to_string("/proc/self/maps")
        .expect("Linux /proc/self/maps")
        .lines()
        .filter(|l| l.contains("VkLayer_khronos_validation"))
        .count()
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Step {
    Instance,
    PhysicalDevice,
    Device,
}

/// Validation messages seen by the creator's own messenger, which it chains into the
/// instance create info: it also sees what the layer reports at `vkDestroyInstance`
/// (objects left alive), after the renderer's own counter is gone.
#[derive(Default)]
struct Seen {
    errors: AtomicU32,
    warnings: AtomicU32,
}

impl Seen {
    /// (errors, warnings) so far.
    fn counts(&self) -> (u32, u32) {
        (
            self.errors.load(Ordering::Relaxed),
            self.warnings.load(Ordering::Relaxed),
        )
    }
}

/// # Safety
/// Called by the loader with a valid callback-data pointer and `user_data` pointing to
/// the `Seen` that the test keeps alive longer than every instance it created.
unsafe extern "system" fn count_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: see the function's contract.
    let seen = unsafe { &*(user_data as *const Seen) };
    // SAFETY: the message, when present, is a NUL-terminated string for this call.
    let text = unsafe { (*data).message_as_c_str() }
        .map(|m| m.to_string_lossy().into_owned())
        .unwrap_or_default();
    if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        seen.errors.fetch_add(1, Ordering::Relaxed);
        eprintln!("[creator's messenger] error: {text}");
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        seen.warnings.fetch_add(1, Ordering::Relaxed);
        eprintln!("[creator's messenger] warning: {text}");
    }
    vk::FALSE
}

/// Makes instance and device itself through the entry, as a runtime would: it adds an
/// extension to each create info and its own messenger to the instance's chain, and
/// names the physical device by name. Optionally fails at one step.
struct RuntimeLike {
    device_name: String,
    fail_at: Option<Step>,
    /// Each step called, with the layer's mappings at that moment.
    steps: Vec<(Step, usize)>,
    seen: Arc<Seen>,
}

impl RuntimeLike {
    fn new(device_name: &str, fail_at: Option<Step>) -> RuntimeLike {
        RuntimeLike {
            device_name: device_name.to_owned(),
            fail_at,
            steps: Vec::new(),
            seen: Arc::default(),
        }
    }

    fn step(&mut self, step: Step) -> Result<(), String> {
        self.steps.push((step, layer_mappings()));
        match self.fail_at {
            Some(fail) if fail == step => Err(format!("the test runtime refuses {step:?}")),
            _ => Ok(()),
        }
    }
}

/// `names` plus `extra`, as a new pointer list.
fn with_extra(names: *const *const c_char, count: u32, extra: &CStr) -> Vec<*const c_char> {
    let mut list: Vec<*const c_char> = if count == 0 {
        Vec::new()
    } else {
        // SAFETY: the create info's list has `count` valid pointers.
        unsafe { std::slice::from_raw_parts(names, count as usize) }.to_vec()
    };
    list.push(extra.as_ptr());
    list
}

// SAFETY: instance and device are created from the given infos with one extension (and
// a messenger on the instance chain) added, through the given entry; the physical
// device is one the instance enumerates. Nothing is destroyed here.
unsafe impl VulkanCreator for RuntimeLike {
    fn create_instance(
        &mut self,
        entry: &ash::Entry,
        info: &vk::InstanceCreateInfo<'_>,
    ) -> Result<vk::Instance, String> {
        self.step(Step::Instance)?;
        let extensions = with_extra(
            info.pp_enabled_extension_names,
            info.enabled_extension_count,
            EXTRA_INSTANCE_EXTENSION,
        );
        let mut messenger = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                    | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION,
            )
            .pfn_user_callback(Some(count_message))
            .user_data(Arc::as_ptr(&self.seen) as *mut c_void);
        messenger.p_next = info.p_next;
        let mut ours = *info;
        ours.p_next = (&messenger as *const vk::DebugUtilsMessengerCreateInfoEXT).cast();
        ours.enabled_extension_count = extensions.len() as u32;
        ours.pp_enabled_extension_names = extensions.as_ptr();
        // SAFETY: `ours` is the renderer's valid info with a valid extension list and
        // one more valid struct in front of its chain, all alive for the call.
        unsafe { entry.create_instance(&ours, None) }
            .map(|i| i.handle())
            .map_err(|e| format!("vkCreateInstance: {e}"))
    }

    fn physical_device(
        &mut self,
        entry: &ash::Entry,
        instance: vk::Instance,
    ) -> Result<vk::PhysicalDevice, String> {
        self.step(Step::PhysicalDevice)?;
        // SAFETY: the live instance create_instance returned.
        let instance = unsafe { ash::Instance::load(entry.static_fn(), instance) };
        // SAFETY: as above.
        let devices =
            unsafe { instance.enumerate_physical_devices() }.map_err(|e| e.to_string())?;
        devices
            .into_iter()
            .find(|&d| {
                // SAFETY: d is a physical device of this instance.
                let props = unsafe { instance.get_physical_device_properties(d) };
                props
                    .device_name_as_c_str()
                    .ok()
                    .map(|n| n.to_string_lossy())
                    == Some(self.device_name.as_str().into())
            })
            .ok_or_else(|| format!("no device named {}", self.device_name))
    }

    fn create_device(
        &mut self,
        entry: &ash::Entry,
        instance: vk::Instance,
        physical: vk::PhysicalDevice,
        info: &vk::DeviceCreateInfo<'_>,
    ) -> Result<vk::Device, String> {
        self.step(Step::Device)?;
        // SAFETY: the live instance create_instance returned.
        let instance = unsafe { ash::Instance::load(entry.static_fn(), instance) };
        let extensions = with_extra(
            info.pp_enabled_extension_names,
            info.enabled_extension_count,
            EXTRA_DEVICE_EXTENSION,
        );
        let mut ours = *info;
        ours.enabled_extension_count = extensions.len() as u32;
        ours.pp_enabled_extension_names = extensions.as_ptr();
        // SAFETY: the renderer's valid info with a valid extension list, alive for
        // the call; physical is a device of this instance.
        unsafe { instance.create_device(physical, &ours, None) }
            .map(|d| d.handle())
            .map_err(|e| format!("vkCreateDevice: {e}"))
    }
}

fn options() -> RendererOptions {
    RendererOptions {
        validation: Validation::Required,
        ..Default::default()
    }
}

/// The cut phantom, its ghosted lobe drawn through the OIT passes.
fn phantom() -> resect::render::Scene {
    cut_phantom_scene(5_000).0
}

/// The renderer's own frame of the phantom, and the name of its device (which the
/// creator will name).
fn own_frame() -> Option<(resect::render::Frame, String)> {
    let mut own = renderer()?;
    let (scene, [outside, inside]) = cut_phantom_scene(5_000);
    let frame = own.render_offscreen(&scene, W, H).unwrap();
    assert!(
        frame.region_pixels(outside) > 500,
        "the opaque lobe is drawn"
    );
    assert_eq!(frame.region_pixels(inside), 0, "the ghosted lobe is no id");
    assert_validation_clean(&own);
    Some((frame, own.device_info().name.clone()))
}

#[test]
fn renderer_on_a_runtimes_instance_and_device_draws_what_its_own_draws() {
    let _alone = one_at_a_time();
    let Some((expected, name)) = own_frame() else {
        return;
    };
    let mut creator = RuntimeLike::new(&name, None);
    // SAFETY: RuntimeLike upholds the VulkanCreator contract (see its impl).
    let mut renderer = unsafe { Renderer::with_creator(options(), &mut creator, None) }.unwrap();
    let steps: Vec<Step> = creator.steps.iter().map(|s| s.0).collect();
    assert_eq!(steps, [Step::Instance, Step::PhysicalDevice, Step::Device]);
    assert_eq!(renderer.device_info().name, name);
    let handles = renderer.vulkan_handles();
    assert_ne!(handles.instance, vk::Instance::null());
    assert_ne!(handles.physical_device, vk::PhysicalDevice::null());
    assert_ne!(handles.device, vk::Device::null());
    assert_eq!(handles.queue_index, 0);
    assert!(renderer.can_blit_into(vk::Format::R8G8B8A8_UNORM.as_raw()));
    assert!(!renderer.can_blit_into(vk::Format::BC1_RGB_UNORM_BLOCK.as_raw()));

    assert!(
        layer_mappings() > 0,
        "the layer is loaded while the renderer lives"
    );
    let frame = renderer.render_offscreen(&phantom(), W, H).unwrap();
    assert_eq!(frame.ids, expected.ids);
    assert_eq!(frame.rgba, expected.rgba);
    assert_validation_clean(&renderer);
    drop(renderer);
    assert_eq!(
        layer_mappings(),
        0,
        "the renderer destroyed the creator's instance"
    );
    // The renderer destroyed everything before the instance (the layer reports leaks
    // at vkDestroyInstance to the creator's messenger too).
    assert_eq!(creator.seen.counts(), (0, 0));
}

#[test]
fn a_creator_failing_at_each_step_gives_a_named_error_and_leaves_nothing() {
    let _alone = one_at_a_time();
    let Some((_, name)) = own_frame() else {
        return;
    };
    let cases = [
        (Step::Instance, "creating the Vulkan instance"),
        (Step::PhysicalDevice, "choosing the physical device"),
        (Step::Device, "creating the Vulkan device"),
    ];
    for (fail_at, words) in cases {
        let mut creator = RuntimeLike::new(&name, Some(fail_at));
        // SAFETY: RuntimeLike upholds the VulkanCreator contract (see its impl).
        let error = unsafe { Renderer::with_creator(options(), &mut creator, None) }
            .err()
            .expect("the creator failed");
        let message = error.to_string();
        eprintln!("{fail_at:?}: {message}");
        assert!(matches!(error, RenderError::Creator { .. }), "{error:?}");
        assert!(
            message.contains(words) && message.contains(&format!("refuses {fail_at:?}")),
            "{message}"
        );
        let (last, mapped_then) = *creator.steps.last().expect("a step ran");
        assert_eq!(last, fail_at, "stops at the failure");
        // Past the first step the instance (with the layer) existed; now it is gone.
        assert_eq!(
            mapped_then > 0,
            fail_at != Step::Instance,
            "{:?}",
            creator.steps
        );
        assert_eq!(
            layer_mappings(),
            0,
            "{fail_at:?}: the instance was destroyed"
        );
        // The renderer destroyed its messenger before the instance, and nothing else
        // was left on it: the layer's leak check at vkDestroyInstance is silent.
        assert_eq!(creator.seen.counts(), (0, 0), "{fail_at:?}");
    }
}

/// The creator's messenger does see what the layer reports at `vkDestroyInstance`: an
/// instance destroyed with its messenger still alive is reported. Without this, the
/// silence above would prove nothing.
#[test]
fn the_creators_messenger_sees_a_deliberate_leak_at_instance_destruction() {
    let _alone = one_at_a_time();
    if renderer().is_none() {
        return;
    }
    // SAFETY: loading the system's Vulkan loader, as the renderer does.
    let entry = unsafe { ash::Entry::load() }.unwrap();
    let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
    let extensions = [ash::ext::debug_utils::NAME.as_ptr()];
    let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
    let info = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&extensions);
    let mut creator = RuntimeLike::new("", None);
    let raw = creator.create_instance(&entry, &info).unwrap();
    // SAFETY: the live instance just created through this entry.
    let instance = unsafe { ash::Instance::load(entry.static_fn(), raw) };
    let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
    let leaked = vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR)
        .message_type(vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION)
        .pfn_user_callback(Some(count_message))
        .user_data(Arc::as_ptr(&creator.seen) as *mut c_void);
    // SAFETY: valid info; the callback's user data outlives the instance. The
    // messenger is deliberately not destroyed before the instance (the misuse tested).
    unsafe {
        loader.create_debug_utils_messenger(&leaked, None).unwrap();
        instance.destroy_instance(None);
    }
    assert!(creator.seen.counts().0 >= 1, "the leak is reported");
}
