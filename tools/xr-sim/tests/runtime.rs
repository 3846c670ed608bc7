//! The runtime in-process, through the openxr crate and raw calls: negotiation,
//! instance, system, views, the lifecycle, strict errors.

mod common;

use std::ffi::CString;
use std::ptr;

use openxr as xr;
use xr::sys;
use xr::sys::Handle as _;
use xr_sim::config::Config;

use common::Rig;

fn raw_gipa(instance: sys::Instance, name: &str) -> (sys::Result, Option<sys::pfn::VoidFunction>) {
    let name = CString::new(name).unwrap();
    let mut f = None;
    // SAFETY: valid arguments.
    let r = unsafe { (xr_sim::get_instance_proc_addr())(instance, name.as_ptr(), &mut f) };
    (r, f)
}

#[test]
fn negotiation_checks_the_loader_structs() {
    let good_info = sys::NegotiateLoaderInfo {
        struct_type: sys::NegotiateLoaderInfo::TYPE,
        struct_version: sys::NegotiateLoaderInfo::VERSION,
        struct_size: std::mem::size_of::<sys::NegotiateLoaderInfo>(),
        min_interface_version: 1,
        max_interface_version: 1,
        min_api_version: sys::Version::new(1, 0, 0),
        max_api_version: sys::Version::new(1, 0, 20),
    };
    let request = || sys::NegotiateRuntimeRequest {
        struct_type: sys::NegotiateRuntimeRequest::TYPE,
        struct_version: sys::NegotiateRuntimeRequest::VERSION,
        struct_size: std::mem::size_of::<sys::NegotiateRuntimeRequest>(),
        runtime_interface_version: 0,
        runtime_api_version: sys::Version::new(0, 0, 0),
        get_instance_proc_addr: None,
    };
    let mut req = request();
    // SAFETY: valid structures.
    let r = unsafe { xr_sim::xrNegotiateLoaderRuntimeInterface(&good_info, &mut req) };
    assert_eq!(r, sys::Result::SUCCESS);
    assert_eq!(req.runtime_interface_version, 1);
    assert_eq!(req.runtime_api_version, sys::Version::new(1, 0, 20));
    assert!(req.get_instance_proc_addr.is_some());
    let bad = [
        sys::NegotiateLoaderInfo {
            struct_size: 8,
            ..good_info
        },
        sys::NegotiateLoaderInfo {
            struct_type: sys::LoaderInterfaceStructs::RUNTIME_REQUEST,
            ..good_info
        },
        sys::NegotiateLoaderInfo {
            min_interface_version: 2,
            max_interface_version: 3,
            ..good_info
        },
        sys::NegotiateLoaderInfo {
            min_api_version: sys::Version::new(1, 1, 0),
            max_api_version: sys::Version::new(1, 1, 0),
            ..good_info
        },
    ];
    for info in bad {
        let mut req = request();
        // SAFETY: valid pointers.
        let r = unsafe { xr_sim::xrNegotiateLoaderRuntimeInterface(&info, &mut req) };
        assert_eq!(r, sys::Result::ERROR_INITIALIZATION_FAILED, "{info:?}");
        assert!(req.get_instance_proc_addr.is_none());
    }
    let mut req = sys::NegotiateRuntimeRequest {
        struct_version: 7,
        ..request()
    };
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { xr_sim::xrNegotiateLoaderRuntimeInterface(&good_info, &mut req) },
        sys::Result::ERROR_INITIALIZATION_FAILED
    );
    // SAFETY: null pointers are checked.
    assert_eq!(
        unsafe { xr_sim::xrNegotiateLoaderRuntimeInterface(ptr::null(), &mut req) },
        sys::Result::ERROR_INITIALIZATION_FAILED
    );
}

#[test]
fn get_instance_proc_addr_is_strict() {
    assert_eq!(
        raw_gipa(sys::Instance::NULL, "xrCreateInstance").0,
        sys::Result::SUCCESS
    );
    assert_eq!(
        raw_gipa(sys::Instance::NULL, "xrGetSystem").0,
        sys::Result::ERROR_HANDLE_INVALID
    );
    let (_entry, instance) = common::instance(Config::default(), false);
    let h = instance.as_raw();
    let (r, f) = raw_gipa(h, "xrFrobnicateKHR");
    assert_eq!(r, sys::Result::ERROR_FUNCTION_UNSUPPORTED);
    assert!(f.is_none());
    // An extension's function exists only when the extension is enabled.
    assert_eq!(
        raw_gipa(h, "xrCreateVulkanInstanceKHR").0,
        sys::Result::SUCCESS
    );
    assert_eq!(
        raw_gipa(h, "xrGetVulkanInstanceExtensionsKHR").0,
        sys::Result::ERROR_FUNCTION_UNSUPPORTED
    );
    assert_eq!(
        raw_gipa(h, xr_sim::ext::SET_CLIENT_BUSY_NAME).0,
        sys::Result::SUCCESS
    );
    assert_eq!(
        raw_gipa(sys::Instance::from_raw(12345), "xrGetSystem").0,
        sys::Result::ERROR_HANDLE_INVALID
    );
}

#[test]
fn instance_extensions_strings_and_paths() {
    let entry = common::entry();
    let exts = entry.enumerate_extensions().unwrap();
    assert!(exts.khr_vulkan_enable2 && exts.khr_vulkan_enable && exts.khr_composition_layer_depth);
    assert!(exts.logitech_mx_ink_stylus_interaction);
    assert!(exts
        .other
        .iter()
        .any(|n| n.starts_with(b"XR_RESECT_client_sync")));
    let mut v11 = common::app_info();
    v11.api_version = xr::Version::new(1, 1, 0);
    let e = entry
        .create_instance(&v11, &xr::ExtensionSet::default(), &[], &())
        .err();
    assert_eq!(e, Some(sys::Result::ERROR_API_VERSION_UNSUPPORTED));
    let mut unknown = xr::ExtensionSet::default();
    unknown.other.push(b"XR_EXT_not_here\0".to_vec());
    assert_eq!(
        entry
            .create_instance(&common::app_info(), &unknown, &[], &())
            .err(),
        Some(sys::Result::ERROR_EXTENSION_NOT_PRESENT)
    );

    let (_entry, instance) = common::instance(Config::default(), false);
    assert!(instance
        .properties()
        .unwrap()
        .runtime_name
        .starts_with("xr-sim"));
    let mut buf = [0 as std::ffi::c_char; sys::MAX_RESULT_STRING_SIZE];
    // SAFETY: a buffer of the specified size.
    let r = unsafe {
        (instance.fp().result_to_string)(
            instance.as_raw(),
            sys::Result::ERROR_CALL_ORDER_INVALID,
            buf.as_mut_ptr(),
        )
    };
    assert_eq!(r, sys::Result::SUCCESS);
    // SAFETY: NUL-terminated by the runtime.
    let s = unsafe { std::ffi::CStr::from_ptr(buf.as_ptr()) };
    assert_eq!(s.to_str().unwrap(), "XR_ERROR_CALL_ORDER_INVALID");
    let mut buf = [0 as std::ffi::c_char; sys::MAX_STRUCTURE_NAME_SIZE];
    // SAFETY: as above.
    unsafe {
        (instance.fp().structure_type_to_string)(
            instance.as_raw(),
            sys::StructureType::FRAME_END_INFO,
            buf.as_mut_ptr(),
        )
    };
    // SAFETY: as above.
    assert_eq!(
        unsafe { std::ffi::CStr::from_ptr(buf.as_ptr()) }
            .to_str()
            .unwrap(),
        "XR_TYPE_FRAME_END_INFO"
    );

    let p = instance.string_to_path("/user/hand/left").unwrap();
    assert_eq!(instance.string_to_path("/user/hand/left").unwrap(), p);
    assert_eq!(instance.path_to_string(p).unwrap(), "/user/hand/left");
    assert_eq!(
        instance.string_to_path("/User/Hand").err(),
        Some(sys::Result::ERROR_PATH_FORMAT_INVALID)
    );
    assert_eq!(
        instance.path_to_string(sys::Path::from_raw(9999)).err(),
        Some(sys::Result::ERROR_PATH_INVALID)
    );
}

#[test]
fn system_and_view_configuration() {
    let (_entry, instance) = common::instance(Config::default(), false);
    assert_eq!(
        instance.system(xr::FormFactor::HANDHELD_DISPLAY).err(),
        Some(sys::Result::ERROR_FORM_FACTOR_UNSUPPORTED)
    );
    let system = instance
        .system(xr::FormFactor::HEAD_MOUNTED_DISPLAY)
        .unwrap();
    let props = instance.system_properties(system).unwrap();
    assert!(props.tracking_properties.position_tracking);
    assert_eq!(
        instance.enumerate_view_configurations(system).unwrap(),
        vec![xr::ViewConfigurationType::PRIMARY_STEREO]
    );
    let views = instance
        .enumerate_view_configuration_views(system, xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    assert_eq!(views.len(), 2);
    assert_eq!(
        (
            views[0].recommended_image_rect_width,
            views[0].recommended_image_rect_height
        ),
        (640, 640)
    );
    let modes = instance
        .enumerate_environment_blend_modes(system, xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    assert_eq!(modes, vec![xr::EnvironmentBlendMode::OPAQUE]);
    let mono = instance
        .enumerate_view_configuration_views(system, xr::ViewConfigurationType::PRIMARY_MONO);
    assert_eq!(
        mono.err(),
        Some(sys::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED)
    );
    let wrong = instance.system_properties(sys::SystemId::from_raw(77));
    assert_eq!(wrong.err(), Some(sys::Result::ERROR_SYSTEM_INVALID));
}

#[test]
fn lifecycle_and_frame_order() {
    use xr::SessionState as S;
    let rig = Rig::new(Config {
        exit_after: Some(3),
        ..Config::default()
    });
    let (session, mut waiter, mut stream) = rig.session().unwrap();
    assert_eq!(rig.states(), vec![S::IDLE, S::READY]);
    // Frame calls before xrBeginSession.
    assert_eq!(
        waiter.wait().err(),
        Some(sys::Result::ERROR_SESSION_NOT_RUNNING)
    );
    session
        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    assert_eq!(rig.states(), vec![S::SYNCHRONIZED, S::VISIBLE, S::FOCUSED]);
    assert_eq!(
        stream.begin().err(),
        Some(sys::Result::ERROR_CALL_ORDER_INVALID)
    );
    let stage = session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();
    let mut times = Vec::new();
    for _ in 0..3 {
        let state = waiter.wait().unwrap();
        assert!(state.should_render);
        times.push(state.predicted_display_time.as_nanos());
        stream.begin().unwrap();
        let wrong = xr::Time::from_nanos(state.predicted_display_time.as_nanos() + 1);
        assert_eq!(
            stream
                .end(wrong, xr::EnvironmentBlendMode::OPAQUE, &[])
                .err(),
            Some(sys::Result::ERROR_TIME_INVALID)
        );
        let additive = stream.end(
            state.predicted_display_time,
            xr::EnvironmentBlendMode::ADDITIVE,
            &[],
        );
        assert_eq!(
            additive.err(),
            Some(sys::Result::ERROR_ENVIRONMENT_BLEND_MODE_UNSUPPORTED)
        );
        stream
            .end(
                state.predicted_display_time,
                xr::EnvironmentBlendMode::OPAQUE,
                &[],
            )
            .unwrap();
        assert_eq!(
            stream
                .end(
                    state.predicted_display_time,
                    xr::EnvironmentBlendMode::OPAQUE,
                    &[]
                )
                .err(),
            Some(sys::Result::ERROR_CALL_ORDER_INVALID)
        );
    }
    let t0 = xr_sim::FIRST_DISPLAY_TIME_NS;
    let period = xr_sim::FRAME_PERIOD_NS;
    assert_eq!(times, vec![t0, t0 + period, t0 + 2 * period]);
    assert_eq!(rig.states(), vec![]);
    // XRSIM_EXIT_AFTER=3: the fourth frame asks the application to stop.
    assert!(!waiter.wait().unwrap().should_render);
    assert_eq!(rig.states(), vec![S::VISIBLE, S::SYNCHRONIZED, S::STOPPING]);
    drop(stage);
    session.end().unwrap();
    assert_eq!(rig.states(), vec![S::IDLE, S::EXITING]);
    assert_eq!(
        session.end().err(),
        Some(sys::Result::ERROR_SESSION_NOT_RUNNING)
    );
}

#[test]
fn bad_handles_and_wrong_structure_types() {
    let rig = Rig::new(Config::default());
    let (session, _waiter, _stream) = rig.session().unwrap();
    let fp = rig.instance.fp();
    let mut state = sys::FrameState {
        ty: sys::StructureType::FRAME_STATE,
        next: ptr::null_mut(),
        predicted_display_time: sys::Time::from_nanos(0),
        predicted_display_period: sys::Duration::from_nanos(0),
        should_render: sys::FALSE,
    };
    // SAFETY: a made-up handle is the point; pointers are valid.
    let r = unsafe { (fp.wait_frame)(sys::Session::from_raw(0xdead), ptr::null(), &mut state) };
    assert_eq!(r, sys::Result::ERROR_HANDLE_INVALID);
    // SAFETY: as above.
    assert_eq!(
        unsafe { (fp.destroy_space)(sys::Space::from_raw(session.as_raw().into_raw())) },
        sys::Result::ERROR_HANDLE_INVALID
    );
    let info = sys::SessionBeginInfo {
        ty: sys::StructureType::FRAME_BEGIN_INFO,
        next: ptr::null(),
        primary_view_configuration_type: xr::ViewConfigurationType::PRIMARY_STEREO,
    };
    // SAFETY: a valid structure with the wrong type tag.
    assert_eq!(
        unsafe { (fp.begin_session)(session.as_raw(), &info) },
        sys::Result::ERROR_VALIDATION_FAILURE
    );
    let chained = sys::SessionBeginInfo {
        ty: sys::StructureType::SESSION_BEGIN_INFO,
        next: &info as *const _ as *const _,
        ..info
    };
    // SAFETY: a valid chain with a structure the function does not take.
    assert_eq!(
        unsafe { (fp.begin_session)(session.as_raw(), &chained) },
        sys::Result::ERROR_VALIDATION_FAILURE
    );
    // A second session on the instance.
    assert_eq!(rig.session().err(), Some(sys::Result::ERROR_LIMIT_REACHED));
}

#[test]
fn views_have_ipd_and_follow_the_head() {
    let rig = Rig::new(Config::default());
    let (session, _w, _s) = rig.session().unwrap();
    let stage = session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();
    let t = xr::Time::from_nanos(xr_sim::FIRST_DISPLAY_TIME_NS);
    let (flags, views) = session
        .locate_views(xr::ViewConfigurationType::PRIMARY_STEREO, t, &stage)
        .unwrap();
    assert!(flags.contains(xr::ViewStateFlags::POSITION_TRACKED));
    let (a, b) = (views[0].pose.position, views[1].pose.position);
    assert!(((b.x - a.x) - 0.063).abs() < 1e-6, "{a:?} {b:?}");
    assert!((a.y - 1.6).abs() < 1e-6);
    assert!(views[0].fov.angle_left < 0.0 && views[0].fov.angle_right > 0.0);
    assert_eq!(views[0].fov.angle_left, -views[1].fov.angle_right);
    let view = session
        .create_reference_space(xr::ReferenceSpaceType::VIEW, xr::Posef::IDENTITY)
        .unwrap();
    let loc = view.locate(&stage, t).unwrap();
    assert!(loc
        .location_flags
        .contains(xr::SpaceLocationFlags::POSITION_VALID));
    assert!((loc.pose.position.y - 1.6).abs() < 1e-6);
    assert_eq!(
        view.locate(&stage, xr::Time::from_nanos(0)).err(),
        Some(sys::Result::ERROR_TIME_INVALID)
    );
    // LOCAL starts at the head: the head is at LOCAL's origin at the first frame.
    let local = session
        .create_reference_space(xr::ReferenceSpaceType::LOCAL, xr::Posef::IDENTITY)
        .unwrap();
    let in_local = view.locate(&local, t).unwrap().pose.position;
    assert!(
        in_local.x.abs() + in_local.y.abs() + in_local.z.abs() < 1e-6,
        "{in_local:?}"
    );
    let spaces = session.enumerate_reference_spaces().unwrap();
    assert_eq!(
        spaces,
        vec![
            xr::ReferenceSpaceType::VIEW,
            xr::ReferenceSpaceType::LOCAL,
            xr::ReferenceSpaceType::STAGE
        ]
    );
}

#[test]
fn failing_session_creation_knob() {
    let rig = Rig::new(Config {
        fail_session: true,
        ..Config::default()
    });
    assert_eq!(
        rig.session().err(),
        Some(sys::Result::ERROR_RUNTIME_FAILURE)
    );
}

#[test]
fn focus_drop_and_session_loss_knobs() {
    use xr::SessionState as S;
    let rig = Rig::new(Config {
        unfocus: Some((1, 2)),
        lose_at: Some(3),
        ..Config::default()
    });
    let (session, mut waiter, mut stream) = rig.session().unwrap();
    session
        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    rig.states();
    let mut seen = Vec::new();
    for _ in 0..3 {
        let st = waiter.wait().unwrap();
        seen.extend(rig.states());
        stream.begin().unwrap();
        stream
            .end(
                st.predicted_display_time,
                xr::EnvironmentBlendMode::OPAQUE,
                &[],
            )
            .unwrap();
    }
    assert_eq!(seen, vec![S::VISIBLE, S::FOCUSED]);
    waiter.wait().unwrap();
    assert_eq!(rig.states(), vec![S::LOSS_PENDING]);
    assert_eq!(stream.begin().err(), Some(sys::Result::ERROR_SESSION_LOST));
}

/// Runs frames until the runtime asks to stop, with the client busy (through
/// XR_RESECT_client_sync) in `busy_frames`; returns the head's x per frame.
fn run_sync_file(busy_frames: std::ops::Range<usize>) -> Vec<f32> {
    let poses = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sync.poses");
    let rig = Rig::new(Config {
        poses: Some(poses),
        ..Config::default()
    });
    let (session, mut waiter, mut stream) = rig.session().unwrap();
    let (r, f) = raw_gipa(rig.instance.as_raw(), xr_sim::ext::SET_CLIENT_BUSY_NAME);
    assert_eq!(r, sys::Result::SUCCESS);
    // SAFETY: the runtime returned this function under this name (see xr_sim::ext).
    let set_busy: xr_sim::ext::SetClientBusyRESECT = unsafe { std::mem::transmute(f.unwrap()) };
    session
        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    let stage = session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();
    let view = session
        .create_reference_space(xr::ReferenceSpaceType::VIEW, xr::Posef::IDENTITY)
        .unwrap();
    let mut xs = Vec::new();
    for frame in 0..100 {
        // SAFETY: a live session handle.
        assert_eq!(
            unsafe { set_busy(session.as_raw(), busy_frames.contains(&frame).into()) },
            sys::Result::SUCCESS
        );
        let state = waiter.wait().unwrap();
        if rig.states().contains(&xr::SessionState::STOPPING) {
            return xs;
        }
        stream.begin().unwrap();
        xs.push(
            view.locate(&stage, state.predicted_display_time)
                .unwrap()
                .pose
                .position
                .x,
        );
        stream
            .end(
                state.predicted_display_time,
                xr::EnvironmentBlendMode::OPAQUE,
                &[],
            )
            .unwrap();
    }
    panic!("no exit request in 100 frames");
}

#[test]
fn a_busy_client_holds_the_pose_clock_before_a_sync_sample() {
    let free = run_sync_file(0..0);
    // 18 periods are 0.199999998 s: frame 19 is the first past the end (0.2 s).
    assert_eq!(free.len(), 19);
    let held = run_sync_file(2..15);
    // Busy from frame 2 to 14: the clock stops at frame 9 (0.0999 s, just before
    // the sync sample at 0.1 s) and goes on at frame 15: five frames later.
    assert_eq!(held.len(), 24);
    assert_eq!(&held[..10], &free[..10]);
    assert!(held[9..15].iter().all(|&x| x == held[9]), "{held:?}");
    assert!(held[9] > 0.99 && held[9] <= 1.0, "{}", held[9]);
    // After the hold the same samples come, shifted by the held frames.
    for (a, b) in held[15..].iter().zip(&free[10..]) {
        assert!((a - b).abs() < 1e-4, "{held:?} vs {free:?}");
    }
}

#[test]
fn a_second_wait_blocks_until_another_thread_begins_the_frame() {
    let rig = Rig::new(Config::default());
    let (session, mut waiter, _stream) = rig.session().unwrap();
    session
        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    let first = waiter.wait().unwrap();
    let begin = rig.instance.fp().begin_frame;
    let raw = session.as_raw();
    let started = std::time::Instant::now();
    let other = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(200));
        // SAFETY: a live session; a null begin info is allowed.
        unsafe { begin(raw, ptr::null()) }
    });
    let second = waiter.wait().unwrap();
    assert!(started.elapsed() >= std::time::Duration::from_millis(200));
    assert_eq!(other.join().unwrap(), sys::Result::SUCCESS);
    let step = second.predicted_display_time.as_nanos() - first.predicted_display_time.as_nanos();
    assert_eq!(step, xr_sim::FRAME_PERIOD_NS);
    // On one thread the frame is never begun: the wait gives up.
    let started = std::time::Instant::now();
    assert_eq!(
        waiter.wait().err(),
        Some(sys::Result::ERROR_CALL_ORDER_INVALID)
    );
    assert!(started.elapsed() >= xr_sim::WAIT_FOR_BEGIN);
}
