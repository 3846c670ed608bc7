//! Instance, system, view configuration, paths, strings and the event queue.

use std::collections::{HashMap, VecDeque};
use std::ffi::c_char;
use std::sync::{Arc, Mutex, MutexGuard};

use openxr_sys as xr;
use xr::Handle;

use crate::config::Config;
use crate::poses::PoseFile;
use crate::registry;
use crate::util::{self, XrResult, INVALID};
use crate::vulkan::VulkanState;

/// The one system this runtime has.
pub(crate) fn system_id() -> xr::SystemId {
    xr::SystemId::from_raw(1)
}

/// The instance extensions offered, with their spec versions.
pub(crate) const EXTENSIONS: [(&str, u32); 5] = [
    ("XR_KHR_vulkan_enable", 8),
    ("XR_KHR_vulkan_enable2", 2),
    ("XR_KHR_composition_layer_depth", 6),
    ("XR_LOGITECH_mx_ink_stylus_interaction", 1),
    (
        crate::ext::CLIENT_SYNC_EXTENSION_NAME,
        crate::ext::CLIENT_SYNC_SPEC_VERSION,
    ),
];

/// An instance extension this runtime offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Ext {
    VulkanEnable,
    VulkanEnable2,
    CompositionLayerDepth,
    MxInk,
    ClientSync,
}

impl Ext {
    const ALL: [Ext; 5] = [
        Ext::VulkanEnable,
        Ext::VulkanEnable2,
        Ext::CompositionLayerDepth,
        Ext::MxInk,
        Ext::ClientSync,
    ];

    fn name(self) -> &'static str {
        let i = match self {
            Ext::VulkanEnable => 0,
            Ext::VulkanEnable2 => 1,
            Ext::CompositionLayerDepth => 2,
            Ext::MxInk => 3,
            Ext::ClientSync => 4,
        };
        EXTENSIONS[i].0
    }
}

/// Eyes of the simulated headset: half the interpupillary distance, and the
/// field of view of the left eye (the right one is its mirror image).
pub(crate) const HALF_IPD: f32 = 0.0315;
pub(crate) const LEFT_FOV: xr::Fovf = xr::Fovf {
    angle_left: -0.82,
    angle_right: 0.73,
    angle_up: 0.78,
    angle_down: -0.86,
};
/// Recommended and largest per-eye image sizes.
pub(crate) const VIEW_SIZE: u32 = 640;
pub(crate) const MAX_VIEW_SIZE: u32 = 2048;
pub(crate) const MAX_LAYERS: u32 = 16;

/// An event waiting for xrPollEvent.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Event {
    SessionState {
        session: u64,
        state: xr::SessionState,
        time: i64,
    },
    ProfileChanged {
        session: u64,
    },
}

/// An XrInstance.
pub(crate) struct Instance {
    pub handle: u64,
    pub extensions: Vec<Ext>,
    pub config: Config,
    pub poses: Option<Arc<PoseFile>>,
    paths: Mutex<Paths>,
    events: Mutex<VecDeque<Event>>,
    /// Suggested bindings: interaction profile path → (action handle, binding path).
    pub bindings: Mutex<HashMap<u64, Vec<(u64, u64)>>>,
    pub vulkan: Mutex<VulkanState>,
    /// The instance's session, if one exists (one at a time).
    pub session: Mutex<Option<u64>>,
}

#[derive(Default)]
struct Paths {
    by_name: HashMap<String, u64>,
    names: Vec<String>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Instance {
    pub fn has(&self, ext: Ext) -> bool {
        self.extensions.contains(&ext)
    }

    pub fn push_event(&self, event: Event) {
        lock(&self.events).push_back(event);
    }

    /// The path for `name`, interning it (`name` must be well formed).
    pub fn path(&self, name: &str) -> Result<u64, xr::Result> {
        if !path_well_formed(name) {
            return Err(xr::Result::ERROR_PATH_FORMAT_INVALID);
        }
        let mut paths = lock(&self.paths);
        if let Some(&p) = paths.by_name.get(name) {
            return Ok(p);
        }
        paths.names.push(name.to_string());
        let p = paths.names.len() as u64;
        paths.by_name.insert(name.to_string(), p);
        Ok(p)
    }

    /// The string of a path made by [`Instance::path`], or XR_ERROR_PATH_INVALID.
    pub fn path_name(&self, path: u64) -> Result<String, xr::Result> {
        let paths = lock(&self.paths);
        let i = usize::try_from(path).map_err(|_| xr::Result::ERROR_PATH_INVALID)?;
        i.checked_sub(1)
            .and_then(|i| paths.names.get(i))
            .cloned()
            .ok_or(xr::Result::ERROR_PATH_INVALID)
    }
}

/// A well-formed path: `/`-separated non-empty components of lower-case letters,
/// digits, `-`, `_` and `.`, not only dots, no trailing `/`, shorter than XR_MAX_PATH_LENGTH.
pub(crate) fn path_well_formed(name: &str) -> bool {
    name.len() < xr::MAX_PATH_LENGTH
        && name.starts_with('/')
        && name[1..].split('/').all(|c| {
            !c.is_empty()
                && !c.chars().all(|ch| ch == '.')
                && c.chars()
                    .all(|ch| ch.is_ascii_lowercase() || ch.is_ascii_digit() || "-_.".contains(ch))
        })
}

/// The instance behind a handle.
pub(crate) fn get(instance: xr::Instance) -> Result<Arc<Instance>, xr::Result> {
    registry::get::<Instance>(instance.into_raw())
}

fn check_system(system: xr::SystemId) -> Result<(), xr::Result> {
    if system == system_id() {
        Ok(())
    } else {
        Err(xr::Result::ERROR_SYSTEM_INVALID)
    }
}

/// # Safety
/// Pointers as the OpenXR specification requires for xrEnumerateInstanceExtensionProperties.
pub(crate) unsafe fn enumerate_instance_extension_properties(
    layer_name: *const c_char,
    capacity: u32,
    count: *mut u32,
    properties: *mut xr::ExtensionProperties,
) -> XrResult {
    if !layer_name.is_null() {
        return Err(xr::Result::ERROR_API_LAYER_NOT_PRESENT);
    }
    // SAFETY: forwarded contract.
    unsafe {
        util::fill_typed(
            capacity,
            count,
            properties,
            xr::StructureType::EXTENSION_PROPERTIES,
            EXTENSIONS.len(),
            |i, p| {
                util::put_str(&mut p.extension_name, EXTENSIONS[i].0);
                p.extension_version = EXTENSIONS[i].1;
            },
        )
    }
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateApiLayerProperties.
pub(crate) unsafe fn enumerate_api_layer_properties(
    capacity: u32,
    count: *mut u32,
    _props: *mut xr::ApiLayerProperties,
) -> XrResult {
    // SAFETY: forwarded contract; no layers.
    unsafe { util::two_call(capacity, count, 0)? };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrCreateInstance.
pub(crate) unsafe fn create_instance(
    info: *const xr::InstanceCreateInfo,
    out: *mut xr::Instance,
) -> XrResult {
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::INSTANCE_CREATE_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    if info.create_flags != xr::InstanceCreateFlags::EMPTY {
        return Err(INVALID);
    }
    let app = &info.application_info;
    if util::fixed_str(&app.application_name)?.is_empty() {
        return Err(xr::Result::ERROR_NAME_INVALID);
    }
    util::fixed_str(&app.engine_name)?;
    if (app.api_version.major(), app.api_version.minor()) != (1, 0) {
        return Err(xr::Result::ERROR_API_VERSION_UNSUPPORTED);
    }
    // SAFETY: the specification makes these `count` valid strings.
    let names = unsafe { util::slice(info.enabled_extension_names, info.enabled_extension_count)? };
    let mut extensions = Vec::new();
    for &n in names {
        // SAFETY: as above.
        let n = unsafe { util::c_str(n)? };
        let ext = Ext::ALL
            .iter()
            .find(|e| e.name() == n)
            .ok_or(xr::Result::ERROR_EXTENSION_NOT_PRESENT)?;
        if !extensions.contains(ext) {
            extensions.push(*ext);
        }
    }
    let config = crate::config::current().map_err(|msg| {
        eprintln!("xr-sim: {msg}");
        xr::Result::ERROR_INITIALIZATION_FAILED
    })?;
    let poses = match &config.poses {
        Some(path) => Some(Arc::new(PoseFile::read(path).map_err(|msg| {
            eprintln!("xr-sim: {msg}");
            xr::Result::ERROR_INITIALIZATION_FAILED
        })?)),
        None => None,
    };
    if out.is_null() {
        return Err(INVALID);
    }
    let handle = registry::fresh();
    let instance = Instance {
        handle,
        extensions,
        config,
        poses,
        paths: Mutex::default(),
        events: Mutex::default(),
        bindings: Mutex::default(),
        vulkan: Mutex::default(),
        session: Mutex::default(),
    };
    registry::insert(handle, Arc::new(instance), &[]);
    // SAFETY: checked non-null; writable by contract.
    unsafe { util::put(out, xr::Instance::from_raw(handle))? };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn destroy_instance(instance: xr::Instance) -> XrResult {
    let doomed = registry::remove::<Instance>(instance.into_raw())?;
    drop(doomed);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetInstanceProperties.
pub(crate) unsafe fn get_instance_properties(
    instance: xr::Instance,
    props: *mut xr::InstanceProperties,
) -> XrResult {
    get(instance)?;
    // SAFETY: forwarded contract.
    let props = unsafe { util::output(props, xr::StructureType::INSTANCE_PROPERTIES)? };
    // SAFETY: the chain belongs to `props`.
    unsafe { util::chain(props.next, &[])? };
    props.runtime_version = xr::Version::new(0, 1, 0);
    util::put_str(&mut props.runtime_name, "xr-sim (resect test runtime)");
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetSystem.
pub(crate) unsafe fn get_system(
    instance: xr::Instance,
    info: *const xr::SystemGetInfo,
    out: *mut xr::SystemId,
) -> XrResult {
    get(instance)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::SYSTEM_GET_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    match info.form_factor {
        xr::FormFactor::HEAD_MOUNTED_DISPLAY => {}
        xr::FormFactor::HANDHELD_DISPLAY => return Err(xr::Result::ERROR_FORM_FACTOR_UNSUPPORTED),
        _ => return Err(INVALID),
    }
    // SAFETY: forwarded contract.
    unsafe { util::put(out, system_id())? };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetSystemProperties.
pub(crate) unsafe fn get_system_properties(
    instance: xr::Instance,
    system: xr::SystemId,
    props: *mut xr::SystemProperties,
) -> XrResult {
    get(instance)?;
    check_system(system)?;
    // SAFETY: forwarded contract.
    let props = unsafe { util::output(props, xr::StructureType::SYSTEM_PROPERTIES)? };
    // SAFETY: the chain belongs to `props`.
    unsafe { util::chain(props.next, &[])? };
    props.system_id = system_id();
    props.vendor_id = 0x5853;
    util::put_str(&mut props.system_name, "xr-sim headless HMD");
    props.graphics_properties = xr::SystemGraphicsProperties {
        max_swapchain_image_height: MAX_VIEW_SIZE,
        max_swapchain_image_width: MAX_VIEW_SIZE,
        max_layer_count: MAX_LAYERS,
    };
    props.tracking_properties = xr::SystemTrackingProperties {
        orientation_tracking: xr::TRUE,
        position_tracking: xr::TRUE,
    };
    Ok(xr::Result::SUCCESS)
}

fn check_view_config(ty: xr::ViewConfigurationType) -> Result<(), xr::Result> {
    match ty {
        xr::ViewConfigurationType::PRIMARY_STEREO => Ok(()),
        _ => Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED),
    }
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateViewConfigurations.
pub(crate) unsafe fn enumerate_view_configurations(
    instance: xr::Instance,
    system: xr::SystemId,
    capacity: u32,
    count: *mut u32,
    types: *mut xr::ViewConfigurationType,
) -> XrResult {
    get(instance)?;
    check_system(system)?;
    // SAFETY: forwarded contract.
    unsafe {
        util::fill(
            capacity,
            count,
            types,
            &[xr::ViewConfigurationType::PRIMARY_STEREO],
        )
    }
}

/// # Safety
/// Pointers as the specification requires for xrGetViewConfigurationProperties.
pub(crate) unsafe fn get_view_configuration_properties(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    props: *mut xr::ViewConfigurationProperties,
) -> XrResult {
    get(instance)?;
    check_system(system)?;
    check_view_config(ty)?;
    // SAFETY: forwarded contract.
    let props = unsafe { util::output(props, xr::StructureType::VIEW_CONFIGURATION_PROPERTIES)? };
    // SAFETY: the chain belongs to `props`.
    unsafe { util::chain(props.next, &[])? };
    props.view_configuration_type = ty;
    props.fov_mutable = xr::FALSE;
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateViewConfigurationViews.
pub(crate) unsafe fn enumerate_view_configuration_views(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    capacity: u32,
    count: *mut u32,
    views: *mut xr::ViewConfigurationView,
) -> XrResult {
    let size = get(instance)?.config.view_size;
    check_system(system)?;
    check_view_config(ty)?;
    // SAFETY: forwarded contract.
    unsafe {
        util::fill_typed(
            capacity,
            count,
            views,
            xr::StructureType::VIEW_CONFIGURATION_VIEW,
            2,
            |_, v| {
                v.recommended_image_rect_width = size;
                v.recommended_image_rect_height = size;
                v.max_image_rect_width = MAX_VIEW_SIZE;
                v.max_image_rect_height = MAX_VIEW_SIZE;
                v.recommended_swapchain_sample_count = 1;
                v.max_swapchain_sample_count = 4;
            },
        )
    }
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateEnvironmentBlendModes.
pub(crate) unsafe fn enumerate_environment_blend_modes(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    capacity: u32,
    count: *mut u32,
    modes: *mut xr::EnvironmentBlendMode,
) -> XrResult {
    get(instance)?;
    check_system(system)?;
    check_view_config(ty)?;
    // SAFETY: forwarded contract.
    unsafe { util::fill(capacity, count, modes, &[xr::EnvironmentBlendMode::OPAQUE]) }
}

/// # Safety
/// Pointers as the specification requires for xrStringToPath.
pub(crate) unsafe fn string_to_path(
    instance: xr::Instance,
    name: *const c_char,
    out: *mut xr::Path,
) -> XrResult {
    let instance = get(instance)?;
    // SAFETY: forwarded contract.
    let name = unsafe { util::c_str(name)? };
    let path = instance.path(name)?;
    // SAFETY: forwarded contract.
    unsafe { util::put(out, xr::Path::from_raw(path))? };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrPathToString.
pub(crate) unsafe fn path_to_string(
    instance: xr::Instance,
    path: xr::Path,
    capacity: u32,
    count: *mut u32,
    buffer: *mut c_char,
) -> XrResult {
    let instance = get(instance)?;
    let name = instance.path_name(path.into_raw())?;
    // SAFETY: forwarded contract.
    unsafe { util::fill_str(capacity, count, buffer, &name) }
}

/// `XR_` and the name the enum's Debug form gives, or `None` for an unknown value.
fn enum_name(prefix: &str, debug: String) -> Option<String> {
    (debug.parse::<i64>().is_err()).then(|| format!("{prefix}{debug}"))
}

/// # Safety
/// `buffer` as the specification requires for xrResultToString.
pub(crate) unsafe fn result_to_string(
    instance: xr::Instance,
    value: xr::Result,
    buffer: *mut c_char,
) -> XrResult {
    get(instance)?;
    let raw = value.into_raw();
    let name = enum_name("XR_", format!("{value:?}")).unwrap_or_else(|| {
        if raw >= 0 {
            format!("XR_UNKNOWN_SUCCESS_{raw}")
        } else {
            format!("XR_UNKNOWN_FAILURE_{}", -raw)
        }
    });
    // SAFETY: the specification gives XR_MAX_RESULT_STRING_SIZE chars.
    unsafe { write_fixed(buffer, xr::MAX_RESULT_STRING_SIZE, &name) }
}

/// # Safety
/// `buffer` as the specification requires for xrStructureTypeToString.
pub(crate) unsafe fn structure_type_to_string(
    instance: xr::Instance,
    value: xr::StructureType,
    buffer: *mut c_char,
) -> XrResult {
    get(instance)?;
    let name = enum_name("XR_TYPE_", format!("{value:?}"))
        .unwrap_or_else(|| format!("XR_UNKNOWN_STRUCTURE_TYPE_{}", value.into_raw()));
    // SAFETY: the specification gives XR_MAX_STRUCTURE_NAME_SIZE chars.
    unsafe { write_fixed(buffer, xr::MAX_STRUCTURE_NAME_SIZE, &name) }
}

/// # Safety
/// `buffer` is null or has room for `size` chars.
unsafe fn write_fixed(buffer: *mut c_char, size: usize, s: &str) -> XrResult {
    if buffer.is_null() {
        return Err(INVALID);
    }
    // SAFETY: the caller gives `size` writable chars.
    let dst = unsafe { std::slice::from_raw_parts_mut(buffer, size) };
    util::put_str(dst, s);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// `buffer` as the specification requires for xrPollEvent.
pub(crate) unsafe fn poll_event(
    instance: xr::Instance,
    buffer: *mut xr::EventDataBuffer,
) -> XrResult {
    let instance = get(instance)?;
    // SAFETY: forwarded contract.
    let buffer = unsafe { util::output(buffer, xr::StructureType::EVENT_DATA_BUFFER)? };
    let Some(event) = lock(&instance.events).pop_front() else {
        return Ok(xr::Result::EVENT_UNAVAILABLE);
    };
    let out = buffer as *mut xr::EventDataBuffer;
    // SAFETY: EventDataBuffer is larger than every event structure and aligned for them.
    unsafe {
        match event {
            Event::SessionState {
                session,
                state,
                time,
            } => (out as *mut xr::EventDataSessionStateChanged).write(
                xr::EventDataSessionStateChanged {
                    ty: xr::StructureType::EVENT_DATA_SESSION_STATE_CHANGED,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                    state,
                    time: xr::Time::from_nanos(time),
                },
            ),
            Event::ProfileChanged { session } => (out
                as *mut xr::EventDataInteractionProfileChanged)
                .write(xr::EventDataInteractionProfileChanged {
                    ty: xr::StructureType::EVENT_DATA_INTERACTION_PROFILE_CHANGED,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                }),
        }
    }
    Ok(xr::Result::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_syntax() {
        assert!(path_well_formed("/user/hand/left"));
        assert!(path_well_formed(
            "/interaction_profiles/khr/simple_controller"
        ));
        for bad in ["", "/", "user", "/user/", "/User", "//a", "/a/..", "/a b"] {
            assert!(!path_well_formed(bad), "{bad}");
        }
    }

    #[test]
    fn enum_names() {
        assert_eq!(
            enum_name("XR_", format!("{:?}", xr::Result::ERROR_HANDLE_INVALID)).unwrap(),
            "XR_ERROR_HANDLE_INVALID"
        );
        assert_eq!(
            enum_name("XR_", format!("{:?}", xr::Result::from_raw(-987654))),
            None
        );
    }
}
