//! Swapchains on the application's device, their strict image order, xrEndFrame's
//! layer checks, and XRSIM_DUMP's read-back of what was submitted.

mod common;

use std::ptr;

use ash::vk;
use ash::vk::Handle as _;
use openxr as xr;
use xr::sys;
use xr_sim::config::Config;

use common::Rig;

fn info(
    format: vk::Format,
    usage: xr::SwapchainUsageFlags,
    array_size: u32,
) -> xr::SwapchainCreateInfo<xr::Vulkan> {
    xr::SwapchainCreateInfo {
        create_flags: xr::SwapchainCreateFlags::EMPTY,
        usage_flags: usage,
        format: format.as_raw() as u32,
        sample_count: 1,
        width: 64,
        height: 48,
        face_count: 1,
        array_size,
        mip_count: 1,
    }
}

/// Clears layer 0 of `image` to red and layer 1 to green (the application's rendering).
fn clear_layers(rig: &Rig, image: vk::Image) {
    let d = &rig.device;
    let range = |layer| {
        vk::ImageSubresourceRange::default()
            .aspect_mask(vk::ImageAspectFlags::COLOR)
            .base_array_layer(layer)
            .layer_count(1)
            .level_count(1)
    };
    let all = vk::ImageSubresourceRange::default()
        .aspect_mask(vk::ImageAspectFlags::COLOR)
        .layer_count(2)
        .level_count(1);
    let barrier = |from, to| {
        vk::ImageMemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::MEMORY_WRITE)
            .dst_access_mask(vk::AccessFlags::MEMORY_WRITE | vk::AccessFlags::MEMORY_READ)
            .old_layout(from)
            .new_layout(to)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image)
            .subresource_range(all)
    };
    // SAFETY: objects made and destroyed here on the live device; the queue is idle after the wait.
    unsafe {
        let pool = d
            .create_command_pool(
                &vk::CommandPoolCreateInfo::default().queue_family_index(rig.queue_family),
                None,
            )
            .unwrap();
        let cmd = d
            .allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(pool)
                    .command_buffer_count(1),
            )
            .unwrap()[0];
        d.begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())
            .unwrap();
        let stage = vk::PipelineStageFlags::ALL_COMMANDS;
        let to_dst = barrier(
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
        );
        d.cmd_pipeline_barrier(
            cmd,
            stage,
            stage,
            vk::DependencyFlags::empty(),
            &[],
            &[],
            &[to_dst],
        );
        for (layer, rgba) in [(0, [1.0, 0.0, 0.0, 1.0]), (1, [0.0, 1.0, 0.0, 1.0])] {
            let colour = vk::ClearColorValue { float32: rgba };
            d.cmd_clear_color_image(
                cmd,
                image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &colour,
                &[range(layer)],
            );
        }
        let back = barrier(
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        );
        d.cmd_pipeline_barrier(
            cmd,
            stage,
            stage,
            vk::DependencyFlags::empty(),
            &[],
            &[],
            &[back],
        );
        d.end_command_buffer(cmd).unwrap();
        let queue = d.get_device_queue(rig.queue_family, 0);
        let cmds = [cmd];
        d.queue_submit(
            queue,
            &[vk::SubmitInfo::default().command_buffers(&cmds)],
            vk::Fence::null(),
        )
        .unwrap();
        d.queue_wait_idle(queue).unwrap();
        d.destroy_command_pool(pool, None);
    }
}

fn view(
    swapchain: sys::Swapchain,
    layer: u32,
    rect: sys::Rect2Di,
    next: *const std::ffi::c_void,
) -> sys::CompositionLayerProjectionView {
    sys::CompositionLayerProjectionView {
        ty: sys::StructureType::COMPOSITION_LAYER_PROJECTION_VIEW,
        next,
        pose: xr::Posef::IDENTITY,
        fov: sys::Fovf {
            angle_left: -0.8,
            angle_right: 0.8,
            angle_up: 0.8,
            angle_down: -0.8,
        },
        sub_image: sys::SwapchainSubImage {
            swapchain,
            image_rect: rect,
            image_array_index: layer,
        },
    }
}

fn rect(x: i32, y: i32, w: i32, h: i32) -> sys::Rect2Di {
    sys::Rect2Di {
        offset: sys::Offset2Di { x, y },
        extent: sys::Extent2Di {
            width: w,
            height: h,
        },
    }
}

/// xrEndFrame with one projection layer of `views`, raw (to chain depth).
fn end_frame(
    rig: &Rig,
    session: sys::Session,
    t: xr::Time,
    space: sys::Space,
    views: &[sys::CompositionLayerProjectionView],
) -> sys::Result {
    let layer = sys::CompositionLayerProjection {
        ty: sys::StructureType::COMPOSITION_LAYER_PROJECTION,
        next: ptr::null(),
        layer_flags: sys::CompositionLayerFlags::EMPTY,
        space,
        view_count: views.len() as u32,
        views: views.as_ptr(),
    };
    let layers = [&layer as *const _ as *const sys::CompositionLayerBaseHeader];
    let info = sys::FrameEndInfo {
        ty: sys::StructureType::FRAME_END_INFO,
        next: ptr::null(),
        display_time: t,
        environment_blend_mode: xr::EnvironmentBlendMode::OPAQUE,
        layer_count: 1,
        layers: layers.as_ptr(),
    };
    // SAFETY: valid structures that outlive the call.
    unsafe { (rig.instance.fp().end_frame)(session, &info) }
}

#[test]
fn images_follow_strict_order_and_the_dump_shows_what_was_submitted() {
    let dump = std::env::temp_dir().join(format!("xr-sim-dump-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dump);
    let rig = Rig::new(Config {
        dump: Some(dump.clone()),
        ..Config::default()
    });
    let (session, mut waiter, mut stream) = rig.session().unwrap();
    let formats = session.enumerate_swapchain_formats().unwrap();
    for f in [
        vk::Format::R8G8B8A8_UNORM,
        vk::Format::R8G8B8A8_SRGB,
        vk::Format::B8G8R8A8_UNORM,
        vk::Format::B8G8R8A8_SRGB,
        vk::Format::D32_SFLOAT,
    ] {
        assert!(
            formats.contains(&(f.as_raw() as u32)),
            "{f:?} missing from {formats:?}"
        );
    }
    let colour = xr::SwapchainUsageFlags::COLOR_ATTACHMENT | xr::SwapchainUsageFlags::SAMPLED;
    let depth_usage = xr::SwapchainUsageFlags::DEPTH_STENCIL_ATTACHMENT;
    let e = session
        .create_swapchain(&info(vk::Format::R16G16B16A16_SFLOAT, colour, 1))
        .err();
    assert_eq!(e, Some(sys::Result::ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED));
    assert_eq!(
        session
            .create_swapchain(&info(vk::Format::D32_SFLOAT, colour, 1))
            .err(),
        Some(sys::Result::ERROR_FEATURE_UNSUPPORTED)
    );
    let sc = session
        .create_swapchain(&info(vk::Format::R8G8B8A8_UNORM, colour, 2))
        .unwrap();
    let mut depth = session
        .create_swapchain(&info(vk::Format::D32_SFLOAT, depth_usage, 2))
        .unwrap();
    let never_released = session
        .create_swapchain(&info(vk::Format::R8G8B8A8_UNORM, colour, 2))
        .unwrap();
    let images = sc.enumerate_images().unwrap();
    assert_eq!(images.len(), 3);

    // Order, raw (the openxr crate checks it itself): wait and release need an
    // acquired image, release a waited one; at most all images acquired.
    let fp = rig.instance.fp();
    let h = sc.as_raw();
    let wait_info = sys::SwapchainImageWaitInfo {
        ty: sys::StructureType::SWAPCHAIN_IMAGE_WAIT_INFO,
        next: ptr::null(),
        timeout: xr::Duration::INFINITE,
    };
    let mut index = 0;
    // SAFETY: valid arguments; the order is what is tested.
    unsafe {
        assert_eq!(
            (fp.wait_swapchain_image)(h, &wait_info),
            sys::Result::ERROR_CALL_ORDER_INVALID
        );
        assert_eq!(
            (fp.release_swapchain_image)(h, ptr::null()),
            sys::Result::ERROR_CALL_ORDER_INVALID
        );
        assert_eq!(
            (fp.acquire_swapchain_image)(h, ptr::null(), &mut index),
            sys::Result::SUCCESS
        );
        let first = index;
        assert_eq!(
            (fp.release_swapchain_image)(h, ptr::null()),
            sys::Result::ERROR_CALL_ORDER_INVALID
        );
        assert_eq!(
            (fp.wait_swapchain_image)(h, &wait_info),
            sys::Result::SUCCESS
        );
        assert_eq!(
            (fp.wait_swapchain_image)(h, &wait_info),
            sys::Result::ERROR_CALL_ORDER_INVALID
        );
        assert_eq!(
            (fp.release_swapchain_image)(h, ptr::null()),
            sys::Result::SUCCESS
        );
        for _ in 0..3 {
            assert_eq!(
                (fp.acquire_swapchain_image)(h, ptr::null(), &mut index),
                sys::Result::SUCCESS
            );
        }
        assert_eq!(
            (fp.acquire_swapchain_image)(h, ptr::null(), &mut index),
            sys::Result::ERROR_CALL_ORDER_INVALID
        );
        // Release two of the three again (oldest first), keeping the last one for the frame.
        for _ in 0..2 {
            assert_eq!(
                (fp.wait_swapchain_image)(h, &wait_info),
                sys::Result::SUCCESS
            );
            assert_eq!(
                (fp.release_swapchain_image)(h, ptr::null()),
                sys::Result::SUCCESS
            );
        }
        assert_eq!(index, first);
        assert_eq!(
            (fp.wait_swapchain_image)(h, &wait_info),
            sys::Result::SUCCESS
        );
    }
    clear_layers(&rig, vk::Image::from_raw(images[index as usize]));
    // SAFETY: as above.
    assert_eq!(
        unsafe { (fp.release_swapchain_image)(h, ptr::null()) },
        sys::Result::SUCCESS
    );
    depth.acquire_image().unwrap();
    depth.wait_image(xr::Duration::INFINITE).unwrap();
    depth.release_image().unwrap();

    session
        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    let stage = session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();
    let state = waiter.wait().unwrap();
    stream.begin().unwrap();
    let t = state.predicted_display_time;
    let (s, sp) = (session.as_raw(), stage.as_raw());
    let depth_info = |layer| sys::CompositionLayerDepthInfoKHR {
        ty: sys::StructureType::COMPOSITION_LAYER_DEPTH_INFO_KHR,
        next: ptr::null(),
        sub_image: sys::SwapchainSubImage {
            swapchain: depth.as_raw(),
            image_rect: rect(0, 0, 64, 48),
            image_array_index: layer,
        },
        min_depth: 0.0,
        max_depth: 1.0,
        near_z: 0.05,
        far_z: 100.0,
    };
    let (d0, d1) = (depth_info(0), depth_info(1));
    let r = rect(8, 4, 32, 24);
    let unreleased = [
        view(never_released.as_raw(), 0, r, ptr::null()),
        view(never_released.as_raw(), 1, r, ptr::null()),
    ];
    assert_eq!(
        end_frame(&rig, s, t, sp, &unreleased),
        sys::Result::ERROR_LAYER_INVALID
    );
    let outside = [
        view(sc.as_raw(), 0, rect(40, 0, 32, 24), ptr::null()),
        view(sc.as_raw(), 1, r, ptr::null()),
    ];
    assert_eq!(
        end_frame(&rig, s, t, sp, &outside),
        sys::Result::ERROR_SWAPCHAIN_RECT_INVALID
    );
    let no_layer_2 = [
        view(sc.as_raw(), 0, r, ptr::null()),
        view(sc.as_raw(), 2, r, ptr::null()),
    ];
    assert_eq!(
        end_frame(&rig, s, t, sp, &no_layer_2),
        sys::Result::ERROR_VALIDATION_FAILURE
    );
    let good = [
        view(sc.as_raw(), 0, r, &d0 as *const _ as *const _),
        view(sc.as_raw(), 1, r, &d1 as *const _ as *const _),
    ];
    assert_eq!(end_frame(&rig, s, t, sp, &good), sys::Result::SUCCESS);

    for (eye, rgb) in [(0, [255, 0, 0]), (1, [0, 255, 0])] {
        let path = dump.join(format!("frame_000000_eye{eye}.png"));
        let decoder = png::Decoder::new(
            std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
        );
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let frame = reader.next_frame(&mut buf).unwrap();
        assert_eq!((frame.width, frame.height), (32, 24));
        let wanted = [rgb[0], rgb[1], rgb[2], 255];
        assert!(
            buf[..frame.buffer_size()]
                .chunks_exact(4)
                .all(|p| p == wanted),
            "eye {eye} is not {wanted:?}"
        );
    }
    drop((never_released, depth, sc));
    let _ = std::fs::remove_dir_all(&dump);
}
