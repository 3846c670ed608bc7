//! The entry points: xrNegotiateLoaderRuntimeInterface, xrGetInstanceProcAddr
//! and one `extern "system"` wrapper per function, each catching panics.

use std::ffi::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};

use openxr_sys as xr;
use xr::Handle;

use crate::instance::Ext;
use crate::util::{self, XrResult};
use crate::{actions, instance, registry, session, space, swapchain, vulkan};

/// Runs an entry point's body: a panic becomes XR_ERROR_RUNTIME_FAILURE.
fn guard(name: &str, body: impl FnOnce() -> XrResult) -> xr::Result {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(code)) => code,
        Ok(Err(code)) => {
            if std::env::var_os("XRSIM_LOG").is_some_and(|v| v == "1") {
                eprintln!("xr-sim: {name} -> {code:?}");
            }
            code
        }
        Err(_) => {
            eprintln!("xr-sim: {name} panicked; returning XR_ERROR_RUNTIME_FAILURE");
            xr::Result::ERROR_RUNTIME_FAILURE
        }
    }
}

/// The functions that may be looked up with a null instance.
const GLOBAL: [&str; 4] = [
    "xrEnumerateInstanceExtensionProperties",
    "xrEnumerateApiLayerProperties",
    "xrCreateInstance",
    "xrGetInstanceProcAddr",
];

macro_rules! entry_points {
    ($( $name:literal $([$ext:ident])? => $pfn:ident = $($inner:ident)::+ ( $($arg:ident : $ty:ty),* ); )*) => {
        #[allow(non_snake_case)]
        mod wrappers {
            use super::*;
            $(
                /// The exported form of the function named by the string below.
                ///
                /// # Safety
                /// The arguments are valid as the OpenXR specification requires for the function.
                pub(super) unsafe extern "system" fn $pfn($($arg: $ty),*) -> xr::Result {
                    // SAFETY: the caller's contract is the inner function's.
                    guard($name, || unsafe { $($inner)::+($($arg),*) })
                }
            )*
        }

        /// The function called `name`, and the extension it needs.
        fn lookup(name: &str) -> Option<(Option<Ext>, xr::pfn::VoidFunction)> {
            match name {
                $(
                    $name => {
                        let f: xr::pfn::$pfn = wrappers::$pfn;
                        // SAFETY: function pointers all have the same size; the
                        // application casts it back to the function's type.
                        let f = unsafe { std::mem::transmute::<xr::pfn::$pfn, xr::pfn::VoidFunction>(f) };
                        Some((entry_points!(@ext $($ext)?), f))
                    }
                )*
                crate::ext::SET_CLIENT_BUSY_NAME => {
                    let f: crate::ext::SetClientBusyRESECT = set_client_busy;
                    // SAFETY: as above.
                    Some((Some(Ext::ClientSync), unsafe { std::mem::transmute::<crate::ext::SetClientBusyRESECT, xr::pfn::VoidFunction>(f) }))
                }
                _ => None,
            }
        }
    };
    (@ext) => { None };
    (@ext $ext:ident) => { Some(Ext::$ext) };
}

/// xrSetClientBusyRESECT (see [`crate::ext`]).
///
/// # Safety
/// None beyond a handle value.
unsafe extern "system" fn set_client_busy(session: xr::Session, busy: xr::Bool32) -> xr::Result {
    // SAFETY: plain values only.
    guard(crate::ext::SET_CLIENT_BUSY_NAME, || unsafe {
        session::set_client_busy(session, busy)
    })
}

entry_points! {
    "xrGetInstanceProcAddr" => GetInstanceProcAddr = get_instance_proc_addr_inner(instance: xr::Instance, name: *const c_char, function: *mut Option<xr::pfn::VoidFunction>);
    "xrEnumerateInstanceExtensionProperties" => EnumerateInstanceExtensionProperties = instance::enumerate_instance_extension_properties(layer_name: *const c_char, capacity: u32, count: *mut u32, properties: *mut xr::ExtensionProperties);
    "xrEnumerateApiLayerProperties" => EnumerateApiLayerProperties = instance::enumerate_api_layer_properties(capacity: u32, count: *mut u32, properties: *mut xr::ApiLayerProperties);
    "xrCreateInstance" => CreateInstance = instance::create_instance(info: *const xr::InstanceCreateInfo, out: *mut xr::Instance);
    "xrDestroyInstance" => DestroyInstance = instance::destroy_instance(instance: xr::Instance);
    "xrGetInstanceProperties" => GetInstanceProperties = instance::get_instance_properties(instance: xr::Instance, props: *mut xr::InstanceProperties);
    "xrPollEvent" => PollEvent = instance::poll_event(instance: xr::Instance, buffer: *mut xr::EventDataBuffer);
    "xrResultToString" => ResultToString = instance::result_to_string(instance: xr::Instance, value: xr::Result, buffer: *mut c_char);
    "xrStructureTypeToString" => StructureTypeToString = instance::structure_type_to_string(instance: xr::Instance, value: xr::StructureType, buffer: *mut c_char);
    "xrGetSystem" => GetSystem = instance::get_system(instance: xr::Instance, info: *const xr::SystemGetInfo, out: *mut xr::SystemId);
    "xrGetSystemProperties" => GetSystemProperties = instance::get_system_properties(instance: xr::Instance, system: xr::SystemId, props: *mut xr::SystemProperties);
    "xrEnumerateEnvironmentBlendModes" => EnumerateEnvironmentBlendModes = instance::enumerate_environment_blend_modes(instance: xr::Instance, system: xr::SystemId, ty: xr::ViewConfigurationType, capacity: u32, count: *mut u32, modes: *mut xr::EnvironmentBlendMode);
    "xrEnumerateViewConfigurations" => EnumerateViewConfigurations = instance::enumerate_view_configurations(instance: xr::Instance, system: xr::SystemId, capacity: u32, count: *mut u32, types: *mut xr::ViewConfigurationType);
    "xrGetViewConfigurationProperties" => GetViewConfigurationProperties = instance::get_view_configuration_properties(instance: xr::Instance, system: xr::SystemId, ty: xr::ViewConfigurationType, props: *mut xr::ViewConfigurationProperties);
    "xrEnumerateViewConfigurationViews" => EnumerateViewConfigurationViews = instance::enumerate_view_configuration_views(instance: xr::Instance, system: xr::SystemId, ty: xr::ViewConfigurationType, capacity: u32, count: *mut u32, views: *mut xr::ViewConfigurationView);
    "xrStringToPath" => StringToPath = instance::string_to_path(instance: xr::Instance, name: *const c_char, out: *mut xr::Path);
    "xrPathToString" => PathToString = instance::path_to_string(instance: xr::Instance, path: xr::Path, capacity: u32, count: *mut u32, buffer: *mut c_char);
    "xrCreateSession" => CreateSession = session::create_session(instance: xr::Instance, info: *const xr::SessionCreateInfo, out: *mut xr::Session);
    "xrDestroySession" => DestroySession = session::destroy_session(session: xr::Session);
    "xrBeginSession" => BeginSession = session::begin_session(session: xr::Session, info: *const xr::SessionBeginInfo);
    "xrEndSession" => EndSession = session::end_session(session: xr::Session);
    "xrRequestExitSession" => RequestExitSession = session::request_exit_session(session: xr::Session);
    "xrWaitFrame" => WaitFrame = session::wait_frame(session: xr::Session, info: *const xr::FrameWaitInfo, out: *mut xr::FrameState);
    "xrBeginFrame" => BeginFrame = session::begin_frame(session: xr::Session, info: *const xr::FrameBeginInfo);
    "xrEndFrame" => EndFrame = session::end_frame(session: xr::Session, info: *const xr::FrameEndInfo);
    "xrEnumerateReferenceSpaces" => EnumerateReferenceSpaces = space::enumerate_reference_spaces(session: xr::Session, capacity: u32, count: *mut u32, out: *mut xr::ReferenceSpaceType);
    "xrCreateReferenceSpace" => CreateReferenceSpace = space::create_reference_space(session: xr::Session, info: *const xr::ReferenceSpaceCreateInfo, out: *mut xr::Space);
    "xrGetReferenceSpaceBoundsRect" => GetReferenceSpaceBoundsRect = space::get_reference_space_bounds_rect(session: xr::Session, ty: xr::ReferenceSpaceType, out: *mut xr::Extent2Df);
    "xrCreateActionSpace" => CreateActionSpace = actions::create_action_space(session: xr::Session, info: *const xr::ActionSpaceCreateInfo, out: *mut xr::Space);
    "xrLocateSpace" => LocateSpace = space::locate_space(space: xr::Space, base: xr::Space, time: xr::Time, out: *mut xr::SpaceLocation);
    "xrDestroySpace" => DestroySpace = space::destroy_space(space: xr::Space);
    "xrLocateViews" => LocateViews = space::locate_views(session: xr::Session, info: *const xr::ViewLocateInfo, state: *mut xr::ViewState, capacity: u32, count: *mut u32, views: *mut xr::View);
    "xrEnumerateSwapchainFormats" => EnumerateSwapchainFormats = swapchain::enumerate_swapchain_formats(session: xr::Session, capacity: u32, count: *mut u32, out: *mut i64);
    "xrCreateSwapchain" => CreateSwapchain = swapchain::create_swapchain(session: xr::Session, info: *const xr::SwapchainCreateInfo, out: *mut xr::Swapchain);
    "xrDestroySwapchain" => DestroySwapchain = swapchain::destroy_swapchain(swapchain: xr::Swapchain);
    "xrEnumerateSwapchainImages" => EnumerateSwapchainImages = swapchain::enumerate_swapchain_images(swapchain: xr::Swapchain, capacity: u32, count: *mut u32, out: *mut xr::SwapchainImageBaseHeader);
    "xrAcquireSwapchainImage" => AcquireSwapchainImage = swapchain::acquire_swapchain_image(swapchain: xr::Swapchain, info: *const xr::SwapchainImageAcquireInfo, index: *mut u32);
    "xrWaitSwapchainImage" => WaitSwapchainImage = swapchain::wait_swapchain_image(swapchain: xr::Swapchain, info: *const xr::SwapchainImageWaitInfo);
    "xrReleaseSwapchainImage" => ReleaseSwapchainImage = swapchain::release_swapchain_image(swapchain: xr::Swapchain, info: *const xr::SwapchainImageReleaseInfo);
    "xrCreateActionSet" => CreateActionSet = actions::create_action_set(instance: xr::Instance, info: *const xr::ActionSetCreateInfo, out: *mut xr::ActionSet);
    "xrDestroyActionSet" => DestroyActionSet = actions::destroy_action_set(set: xr::ActionSet);
    "xrCreateAction" => CreateAction = actions::create_action(set: xr::ActionSet, info: *const xr::ActionCreateInfo, out: *mut xr::Action);
    "xrDestroyAction" => DestroyAction = actions::destroy_action(action: xr::Action);
    "xrSuggestInteractionProfileBindings" => SuggestInteractionProfileBindings = actions::suggest_bindings(instance: xr::Instance, info: *const xr::InteractionProfileSuggestedBinding);
    "xrAttachSessionActionSets" => AttachSessionActionSets = actions::attach_action_sets(session: xr::Session, info: *const xr::SessionActionSetsAttachInfo);
    "xrGetCurrentInteractionProfile" => GetCurrentInteractionProfile = actions::get_current_interaction_profile(session: xr::Session, user: xr::Path, out: *mut xr::InteractionProfileState);
    "xrSyncActions" => SyncActions = actions::sync_actions(session: xr::Session, info: *const xr::ActionsSyncInfo);
    "xrGetActionStateBoolean" => GetActionStateBoolean = actions::get_action_state_boolean(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStateBoolean);
    "xrGetActionStateFloat" => GetActionStateFloat = actions::get_action_state_float(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStateFloat);
    "xrGetActionStateVector2f" => GetActionStateVector2f = actions::get_action_state_vector2f(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStateVector2f);
    "xrGetActionStatePose" => GetActionStatePose = actions::get_action_state_pose(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStatePose);
    "xrEnumerateBoundSourcesForAction" => EnumerateBoundSourcesForAction = actions::enumerate_bound_sources(session: xr::Session, info: *const xr::BoundSourcesForActionEnumerateInfo, capacity: u32, count: *mut u32, out: *mut xr::Path);
    "xrGetInputSourceLocalizedName" => GetInputSourceLocalizedName = actions::get_input_source_localized_name(session: xr::Session, info: *const xr::InputSourceLocalizedNameGetInfo, capacity: u32, count: *mut u32, buffer: *mut c_char);
    "xrApplyHapticFeedback" => ApplyHapticFeedback = actions::apply_haptic_feedback(session: xr::Session, info: *const xr::HapticActionInfo, feedback: *const xr::HapticBaseHeader);
    "xrStopHapticFeedback" => StopHapticFeedback = actions::stop_haptic_feedback(session: xr::Session, info: *const xr::HapticActionInfo);
    "xrGetVulkanGraphicsRequirements2KHR" [VulkanEnable2] => GetVulkanGraphicsRequirements2KHR = vulkan::get_graphics_requirements2(instance: xr::Instance, system: xr::SystemId, out: *mut xr::GraphicsRequirementsVulkanKHR);
    "xrCreateVulkanInstanceKHR" [VulkanEnable2] => CreateVulkanInstanceKHR = vulkan::create_vulkan_instance(instance: xr::Instance, info: *const xr::VulkanInstanceCreateInfoKHR, vk_instance: *mut xr::platform::VkInstance, vk_result: *mut xr::platform::VkResult);
    "xrGetVulkanGraphicsDevice2KHR" [VulkanEnable2] => GetVulkanGraphicsDevice2KHR = vulkan::get_graphics_device2(instance: xr::Instance, info: *const xr::VulkanGraphicsDeviceGetInfoKHR, out: *mut xr::platform::VkPhysicalDevice);
    "xrCreateVulkanDeviceKHR" [VulkanEnable2] => CreateVulkanDeviceKHR = vulkan::create_vulkan_device(instance: xr::Instance, info: *const xr::VulkanDeviceCreateInfoKHR, vk_device: *mut xr::platform::VkDevice, vk_result: *mut xr::platform::VkResult);
    "xrGetVulkanGraphicsRequirementsKHR" [VulkanEnable] => GetVulkanGraphicsRequirementsKHR = vulkan::get_graphics_requirements(instance: xr::Instance, system: xr::SystemId, out: *mut xr::GraphicsRequirementsVulkanKHR);
    "xrGetVulkanInstanceExtensionsKHR" [VulkanEnable] => GetVulkanInstanceExtensionsKHR = vulkan::get_instance_extensions(instance: xr::Instance, system: xr::SystemId, capacity: u32, count: *mut u32, buffer: *mut c_char);
    "xrGetVulkanDeviceExtensionsKHR" [VulkanEnable] => GetVulkanDeviceExtensionsKHR = vulkan::get_device_extensions(instance: xr::Instance, system: xr::SystemId, capacity: u32, count: *mut u32, buffer: *mut c_char);
    "xrGetVulkanGraphicsDeviceKHR" [VulkanEnable] => GetVulkanGraphicsDeviceKHR = vulkan::get_graphics_device(instance: xr::Instance, system: xr::SystemId, vk_instance: xr::platform::VkInstance, out: *mut xr::platform::VkPhysicalDevice);
}

/// # Safety
/// `name` is a NUL-terminated string; `function` is writable.
unsafe fn get_instance_proc_addr_inner(
    instance: xr::Instance,
    name: *const c_char,
    function: *mut Option<xr::pfn::VoidFunction>,
) -> XrResult {
    if function.is_null() {
        return Err(util::INVALID);
    }
    // SAFETY: checked non-null; writable by contract.
    unsafe { function.write(None) };
    // SAFETY: forwarded contract.
    let name = unsafe { util::c_str(name)? };
    let enabled = if instance == xr::Instance::NULL {
        if !GLOBAL.contains(&name) {
            return Err(xr::Result::ERROR_HANDLE_INVALID);
        }
        Vec::new()
    } else {
        registry::get::<instance::Instance>(instance.into_raw())?
            .extensions
            .clone()
    };
    let (ext, f) = lookup(name).ok_or(xr::Result::ERROR_FUNCTION_UNSUPPORTED)?;
    if ext.is_some_and(|e| !enabled.contains(&e)) {
        return Err(xr::Result::ERROR_FUNCTION_UNSUPPORTED);
    }
    // SAFETY: checked non-null; writable by contract.
    unsafe { function.write(Some(f)) };
    Ok(xr::Result::SUCCESS)
}

/// The runtime's xrGetInstanceProcAddr, for `openxr::Entry::from_get_instance_proc_addr`.
pub fn get_instance_proc_addr() -> xr::pfn::GetInstanceProcAddr {
    wrappers::GetInstanceProcAddr
}

/// The newest 1.0 patch version this runtime claims.
const API_VERSION: xr::Version = xr::Version::new(1, 0, 34);

/// # Safety
/// `info` and `request` are null or point to the loader's structures.
unsafe fn negotiate(
    info: *const xr::NegotiateLoaderInfo,
    request: *mut xr::NegotiateRuntimeRequest,
) -> XrResult {
    use xr::{NegotiateLoaderInfo as Info, NegotiateRuntimeRequest as Request};
    if info.is_null() || request.is_null() {
        return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
    }
    // SAFETY: non-null, the loader's structure.
    let info = unsafe { &*info };
    let info_ok = info.struct_type == Info::TYPE
        && info.struct_version == Info::VERSION
        && info.struct_size == std::mem::size_of::<Info>();
    let interface_ok = info.min_interface_version <= 1 && info.max_interface_version >= 1;
    let api_ok = info.min_api_version <= API_VERSION
        && (info.max_api_version.major(), info.max_api_version.minor()) >= (1, 0);
    // SAFETY: non-null, the loader's writable structure.
    let request = unsafe { &mut *request };
    let request_ok = request.struct_type == Request::TYPE
        && request.struct_version == Request::VERSION
        && request.struct_size == std::mem::size_of::<Request>();
    if !(info_ok && interface_ok && api_ok && request_ok) {
        return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
    }
    let max = info.max_api_version;
    request.runtime_interface_version = 1;
    request.runtime_api_version = if (max.major(), max.minor()) == (1, 0) && max < API_VERSION {
        max
    } else {
        API_VERSION
    };
    request.get_instance_proc_addr = Some(wrappers::GetInstanceProcAddr);
    Ok(xr::Result::SUCCESS)
}

/// The loader's first call into the runtime.
///
/// # Safety
/// `info` and `request` are null or point to the loader's negotiation structures.
#[no_mangle]
pub unsafe extern "system" fn xrNegotiateLoaderRuntimeInterface(
    info: *const xr::NegotiateLoaderInfo,
    request: *mut xr::NegotiateRuntimeRequest,
) -> xr::Result {
    // SAFETY: forwarded contract.
    guard("xrNegotiateLoaderRuntimeInterface", || unsafe {
        negotiate(info, request)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_runtime_failure_and_errors_pass_through() {
        assert_eq!(
            guard("xrTest", || panic!("deliberate")),
            xr::Result::ERROR_RUNTIME_FAILURE
        );
        assert_eq!(
            guard("xrTest", || Err(xr::Result::ERROR_HANDLE_INVALID)),
            xr::Result::ERROR_HANDLE_INVALID
        );
        assert_eq!(
            guard("xrTest", || Ok(xr::Result::SESSION_NOT_FOCUSED)),
            xr::Result::SESSION_NOT_FOCUSED
        );
    }

    #[test]
    fn every_core_function_is_found_and_unknown_names_are_not() {
        for name in GLOBAL {
            assert!(matches!(lookup(name), Some((None, _))), "{name}");
        }
        assert!(matches!(
            lookup("xrCreateVulkanDeviceKHR"),
            Some((Some(Ext::VulkanEnable2), _))
        ));
        assert!(lookup("xrLocateSpaces").is_none());
    }
}
