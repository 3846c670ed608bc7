//! Swapchains: VkImages made on the application's device, acquired, waited and
//! released in strict order.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use ash::vk;
use ash::vk::Handle as _;
use openxr_sys as xr;
use xr::Handle;

use crate::gpu::{Gpu, Image, ImageSpec};
use crate::instance::MAX_VIEW_SIZE;
use crate::registry;
use crate::session::{self, Session};
use crate::util::{self, XrResult, INVALID};

/// The formats offered, most preferred first: colour, then depth.
const COLOR_FORMATS: [vk::Format; 4] = [
    vk::Format::R8G8B8A8_UNORM,
    vk::Format::B8G8R8A8_UNORM,
    vk::Format::R8G8B8A8_SRGB,
    vk::Format::B8G8R8A8_SRGB,
];
const DEPTH_FORMATS: [vk::Format; 1] = [vk::Format::D32_SFLOAT];
/// Images per swapchain.
const IMAGES: usize = 3;
const MAX_ARRAY: u32 = 4;

/// An XrSwapchain.
pub(crate) struct Swapchain {
    pub session: u64,
    pub spec: ImageSpec,
    gpu: Arc<Gpu>,
    pub images: Vec<Image>,
    is_static: bool,
    order: Mutex<Order>,
}

/// Which images are where in the acquire → wait → release cycle.
#[derive(Default)]
struct Order {
    /// Acquired and not yet released, oldest first.
    acquired: VecDeque<usize>,
    /// The oldest acquired image has been waited for.
    waited: bool,
    next: usize,
    acquires: u64,
    /// Images whose layout was set up (at their first acquire).
    ready: Vec<bool>,
    /// The image released last.
    pub released: Option<usize>,
}

impl Swapchain {
    fn order(&self) -> MutexGuard<'_, Order> {
        self.order.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The last released image, if any was released.
    pub fn released(&self) -> Option<usize> {
        self.order().released
    }
}

impl Drop for Swapchain {
    fn drop(&mut self) {
        for image in &self.images {
            // SAFETY: the specification has the application finish all work on
            // a swapchain's images before destroying it.
            unsafe { self.gpu.destroy_image(image) };
        }
    }
}

pub(crate) fn get(swapchain: xr::Swapchain) -> Result<Arc<Swapchain>, xr::Result> {
    registry::get::<Swapchain>(swapchain.into_raw())
}

/// The formats the session's device can make swapchains of.
fn formats(s: &Session) -> Vec<vk::Format> {
    let usable = |format: vk::Format, usage: vk::ImageUsageFlags, depth: bool| {
        let spec = ImageSpec {
            format,
            width: 1,
            height: 1,
            layers: 1,
            samples: vk::SampleCountFlags::TYPE_1,
            usage,
            mutable: false,
            depth,
        };
        s.gpu.supports(&spec)
    };
    let color = vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC;
    let mut out: Vec<vk::Format> = COLOR_FORMATS
        .into_iter()
        .filter(|&f| usable(f, color, false))
        .collect();
    out.extend(DEPTH_FORMATS.into_iter().filter(|&f| {
        let usage =
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC;
        usable(f, usage, true)
    }));
    out
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateSwapchainFormats.
pub(crate) unsafe fn enumerate_swapchain_formats(
    session: xr::Session,
    capacity: u32,
    count: *mut u32,
    out: *mut i64,
) -> XrResult {
    let s = session::get(session)?;
    let list: Vec<i64> = formats(&s).into_iter().map(|f| f.as_raw() as i64).collect();
    // SAFETY: forwarded contract.
    unsafe { util::fill(capacity, count, out, &list) }
}

fn usage_of(flags: xr::SwapchainUsageFlags) -> Result<vk::ImageUsageFlags, xr::Result> {
    use xr::SwapchainUsageFlags as U;
    let map = [
        (U::COLOR_ATTACHMENT, vk::ImageUsageFlags::COLOR_ATTACHMENT),
        (
            U::DEPTH_STENCIL_ATTACHMENT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        ),
        (U::UNORDERED_ACCESS, vk::ImageUsageFlags::STORAGE),
        (U::TRANSFER_SRC, vk::ImageUsageFlags::TRANSFER_SRC),
        (U::TRANSFER_DST, vk::ImageUsageFlags::TRANSFER_DST),
        (U::SAMPLED, vk::ImageUsageFlags::SAMPLED),
        (U::MUTABLE_FORMAT, vk::ImageUsageFlags::empty()),
        (U::INPUT_ATTACHMENT, vk::ImageUsageFlags::INPUT_ATTACHMENT),
    ];
    let known = map.iter().fold(0, |a, (x, _)| a | x.into_raw());
    if flags.into_raw() & !known != 0 {
        return Err(INVALID);
    }
    Ok(map
        .iter()
        .filter(|(x, _)| flags.contains(*x))
        .fold(vk::ImageUsageFlags::empty(), |a, (_, v)| a | *v))
}

fn spec_of(s: &Session, info: &xr::SwapchainCreateInfo) -> Result<ImageSpec, xr::Result> {
    let format = vk::Format::from_raw(
        i32::try_from(info.format).map_err(|_| xr::Result::ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED)?,
    );
    if !formats(s).contains(&format) {
        return Err(xr::Result::ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED);
    }
    let depth = DEPTH_FORMATS.contains(&format);
    let flags = info.usage_flags;
    let wants_depth = flags.contains(xr::SwapchainUsageFlags::DEPTH_STENCIL_ATTACHMENT);
    if (depth && flags.contains(xr::SwapchainUsageFlags::COLOR_ATTACHMENT))
        || (!depth && wants_depth)
    {
        return Err(xr::Result::ERROR_FEATURE_UNSUPPORTED);
    }
    if info.face_count != 1 || info.mip_count != 1 {
        return Err(xr::Result::ERROR_FEATURE_UNSUPPORTED);
    }
    let sizes_ok =
        (1..=MAX_VIEW_SIZE).contains(&info.width) && (1..=MAX_VIEW_SIZE).contains(&info.height);
    if !sizes_ok || !(1..=MAX_ARRAY).contains(&info.array_size) {
        return Err(INVALID);
    }
    let samples = match info.sample_count {
        1 => vk::SampleCountFlags::TYPE_1,
        4 => vk::SampleCountFlags::TYPE_4,
        _ => return Err(xr::Result::ERROR_FEATURE_UNSUPPORTED),
    };
    let mut usage = usage_of(flags)?;
    if samples == vk::SampleCountFlags::TYPE_1 {
        // For XRSIM_DUMP's read-back (of colour and of depth).
        usage |= vk::ImageUsageFlags::TRANSFER_SRC;
    }
    let spec = ImageSpec {
        format,
        width: info.width,
        height: info.height,
        layers: info.array_size,
        samples,
        usage,
        mutable: flags.contains(xr::SwapchainUsageFlags::MUTABLE_FORMAT),
        depth,
    };
    if !s.gpu.supports(&spec) {
        return Err(xr::Result::ERROR_FEATURE_UNSUPPORTED);
    }
    Ok(spec)
}

/// # Safety
/// Pointers as the specification requires for xrCreateSwapchain.
pub(crate) unsafe fn create_swapchain(
    session: xr::Session,
    info: *const xr::SwapchainCreateInfo,
    out: *mut xr::Swapchain,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::SWAPCHAIN_CREATE_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    Session::check_alive(&s.state())?;
    let flags = info.create_flags;
    if flags.contains(xr::SwapchainCreateFlags::PROTECTED_CONTENT) {
        return Err(xr::Result::ERROR_FEATURE_UNSUPPORTED);
    }
    if flags.into_raw() & !xr::SwapchainCreateFlags::STATIC_IMAGE.into_raw() != 0 || out.is_null() {
        return Err(INVALID);
    }
    let spec = spec_of(&s, info)?;
    let mut images = Vec::new();
    for _ in 0..IMAGES {
        match s.gpu.create_image(&spec) {
            Ok(image) => images.push(image),
            Err(_) => {
                for image in &images {
                    // SAFETY: never handed out.
                    unsafe { s.gpu.destroy_image(image) };
                }
                return Err(xr::Result::ERROR_RUNTIME_FAILURE);
            }
        }
    }
    let chain = Swapchain {
        session: s.handle,
        spec,
        gpu: s.gpu.clone(),
        images,
        is_static: flags.contains(xr::SwapchainCreateFlags::STATIC_IMAGE),
        order: Mutex::new(Order {
            ready: vec![false; IMAGES],
            ..Order::default()
        }),
    };
    let handle = registry::fresh();
    registry::insert(handle, Arc::new(chain), &[s.handle, s.instance.handle]);
    // SAFETY: checked non-null; writable by contract.
    unsafe { out.write(xr::Swapchain::from_raw(handle)) };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn destroy_swapchain(swapchain: xr::Swapchain) -> XrResult {
    drop(registry::remove::<Swapchain>(swapchain.into_raw())?);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateSwapchainImages.
pub(crate) unsafe fn enumerate_swapchain_images(
    swapchain: xr::Swapchain,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::SwapchainImageBaseHeader,
) -> XrResult {
    let c = get(swapchain)?;
    let out = out as *mut xr::SwapchainImageVulkanKHR;
    // SAFETY: forwarded contract; a Vulkan session's images are XrSwapchainImageVulkanKHR.
    unsafe {
        util::fill_typed(
            capacity,
            count,
            out,
            xr::StructureType::SWAPCHAIN_IMAGE_VULKAN_KHR,
            c.images.len(),
            |i, item| {
                item.image = c.images[i].image.as_raw();
            },
        )
    }
}

/// # Safety
/// Pointers as the specification requires for xrAcquireSwapchainImage.
pub(crate) unsafe fn acquire_swapchain_image(
    swapchain: xr::Swapchain,
    info: *const xr::SwapchainImageAcquireInfo,
    index: *mut u32,
) -> XrResult {
    let c = get(swapchain)?;
    if !info.is_null() {
        // SAFETY: forwarded contract.
        let info = unsafe { util::input(info, xr::StructureType::SWAPCHAIN_IMAGE_ACQUIRE_INFO)? };
        // SAFETY: the chain belongs to `info`.
        unsafe { util::chain(info.next, &[])? };
    }
    if index.is_null() {
        return Err(INVALID);
    }
    let mut order = c.order();
    if order.acquired.len() == c.images.len() || (c.is_static && order.acquires > 0) {
        return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
    }
    let i = order.next;
    if !order.ready[i] {
        let (image, layout) = (c.images[i].image, c.spec.layout());
        // SAFETY: the image is new and idle; OpenXR lets the runtime use the
        // application's queue during xrAcquireSwapchainImage.
        unsafe {
            c.gpu.run_once(|cmd| {
                c.gpu
                    .barrier(cmd, image, &c.spec, vk::ImageLayout::UNDEFINED, layout)
            })
        }
        .map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)?;
        order.ready[i] = true;
    }
    order.next = (i + 1) % c.images.len();
    order.acquired.push_back(i);
    order.acquires += 1;
    // SAFETY: checked non-null; writable by contract.
    unsafe { index.write(i as u32) };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrWaitSwapchainImage.
pub(crate) unsafe fn wait_swapchain_image(
    swapchain: xr::Swapchain,
    info: *const xr::SwapchainImageWaitInfo,
) -> XrResult {
    let c = get(swapchain)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::SWAPCHAIN_IMAGE_WAIT_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    let mut order = c.order();
    if order.acquired.is_empty() || order.waited {
        return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
    }
    order.waited = true;
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrReleaseSwapchainImage.
pub(crate) unsafe fn release_swapchain_image(
    swapchain: xr::Swapchain,
    info: *const xr::SwapchainImageReleaseInfo,
) -> XrResult {
    let c = get(swapchain)?;
    if !info.is_null() {
        // SAFETY: forwarded contract.
        let info = unsafe { util::input(info, xr::StructureType::SWAPCHAIN_IMAGE_RELEASE_INFO)? };
        // SAFETY: the chain belongs to `info`.
        unsafe { util::chain(info.next, &[])? };
    }
    let mut order = c.order();
    if !order.waited {
        return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
    }
    let i = order
        .acquired
        .pop_front()
        .ok_or(xr::Result::ERROR_CALL_ORDER_INVALID)?;
    order.waited = false;
    order.released = Some(i);
    Ok(xr::Result::SUCCESS)
}
