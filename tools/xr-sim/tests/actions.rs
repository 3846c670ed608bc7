//! Actions driven by a small pose file: bindings, the chosen profile, button
//! states (a tap shorter than a frame is not lost), action-space poses,
//! haptics, and the exit request at the end of the file.

mod common;

use openxr as xr;
use xr::sys;
use xr_sim::config::Config;

use common::Rig;

fn fixture() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tap.poses")
}

#[test]
fn pose_file_drives_buttons_poses_and_exit() {
    use xr::SessionState as S;
    let rig = Rig::new(Config {
        poses: Some(fixture()),
        ..Config::default()
    });
    let i = &rig.instance;
    let right = i.string_to_path("/user/hand/right").unwrap();
    let left = i.string_to_path("/user/hand/left").unwrap();
    let set = i.create_action_set("pen", "Pen", 0).unwrap();
    let tip = set.create_action::<bool>("tip", "Tip", &[]).unwrap();
    let secondary = set
        .create_action::<bool>("secondary", "Secondary", &[])
        .unwrap();
    let aim = set
        .create_action::<xr::Posef>("aim", "Aim", &[left, right])
        .unwrap();
    let buzz = set
        .create_action::<xr::Haptic>("buzz", "Buzz", &[right])
        .unwrap();
    assert_eq!(
        set.create_action::<bool>("tip", "Tip again", &[]).err(),
        Some(sys::Result::ERROR_NAME_DUPLICATED)
    );
    let p = |s: &str| i.string_to_path(s).unwrap();
    let simple = p("/interaction_profiles/khr/simple_controller");
    // The simple controller has no trigger.
    let bad = i.suggest_interaction_profile_bindings(
        simple,
        &[xr::Binding::new(
            &tip,
            p("/user/hand/right/input/trigger/value"),
        )],
    );
    assert_eq!(bad.err(), Some(sys::Result::ERROR_PATH_UNSUPPORTED));
    // A pose action cannot take a button.
    let bad = i.suggest_interaction_profile_bindings(
        simple,
        &[xr::Binding::new(
            &aim,
            p("/user/hand/right/input/select/click"),
        )],
    );
    assert_eq!(bad.err(), Some(sys::Result::ERROR_PATH_UNSUPPORTED));
    i.suggest_interaction_profile_bindings(
        simple,
        &[
            xr::Binding::new(&tip, p("/user/hand/right/input/select/click")),
            xr::Binding::new(&secondary, p("/user/hand/right/input/menu/click")),
            xr::Binding::new(&aim, p("/user/hand/right/input/aim/pose")),
            xr::Binding::new(&aim, p("/user/hand/left/input/grip/pose")),
            xr::Binding::new(&buzz, p("/user/hand/right/output/haptic")),
        ],
    )
    .unwrap();
    let touch = p("/interaction_profiles/oculus/touch_controller");
    i.suggest_interaction_profile_bindings(
        touch,
        &[xr::Binding::new(
            &tip,
            p("/user/hand/right/input/trigger/value"),
        )],
    )
    .unwrap();

    let (session, mut waiter, mut stream) = rig.session().unwrap();
    session.attach_action_sets(&[&set]).unwrap();
    assert_eq!(
        set.create_action::<bool>("late", "Late", &[]).err(),
        Some(sys::Result::ERROR_ACTIONSETS_ALREADY_ATTACHED)
    );
    assert_eq!(session.current_interaction_profile(right).unwrap(), simple);
    let stage = session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();
    let pen_space = aim
        .create_space(&session, right, xr::Posef::IDENTITY)
        .unwrap();
    let panel_space = aim
        .create_space(&session, left, xr::Posef::IDENTITY)
        .unwrap();
    session
        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();

    let period = xr_sim::FRAME_PERIOD_NS as f64 * 1e-9;
    let mut tip_frames = Vec::new();
    let mut secondary_from = None;
    let mut stopping_at = None;
    for frame in 0..40 {
        let state = waiter.wait().unwrap();
        let t = state.predicted_display_time;
        if rig.states().contains(&S::STOPPING) {
            stopping_at = Some(frame);
            break;
        }
        stream.begin().unwrap();
        session
            .sync_actions(&[xr::ActiveActionSet::new(&set)])
            .unwrap();
        let s = tip.state(&session, xr::Path::NULL).unwrap();
        assert!(s.is_active);
        if s.current_state {
            tip_frames.push(frame);
        }
        if secondary
            .state(&session, xr::Path::NULL)
            .unwrap()
            .current_state
            && secondary_from.is_none()
        {
            secondary_from = Some(frame);
        }
        let pen = pen_space.locate(&stage, t).unwrap();
        assert!(pen
            .location_flags
            .contains(xr::SpaceLocationFlags::POSITION_TRACKED));
        let expected_x = 0.1 + 0.2 / 0.3 * (frame as f64 * period);
        assert!(
            (pen.pose.position.x as f64 - expected_x).abs() < 1e-4,
            "frame {frame}: {} vs {expected_x}",
            pen.pose.position.x
        );
        let panel = panel_space.locate(&stage, t).unwrap();
        // The panel is untracked from t = 0.2 on (the earlier value holds before).
        let panel_tracked = panel
            .location_flags
            .contains(xr::SpaceLocationFlags::POSITION_VALID);
        assert_eq!(panel_tracked, frame as f64 * period < 0.2, "frame {frame}");
        stream
            .end(t, xr::EnvironmentBlendMode::OPAQUE, &[])
            .unwrap();
    }
    // The 10 ms tap at t = 0.05 falls between frames 4 (0.044 s) and 5 (0.056 s):
    // it is reported pressed for one sync, released at the next.
    assert_eq!(tip_frames, vec![5], "tip pressed in frames {tip_frames:?}");
    // Secondary goes down at t = 0.2: frame 18 is at 0.199999998 s (18 periods of
    // 11111111 ns), so frame 19 is the first after it.
    assert_eq!(secondary_from, Some(19));
    // The file ends at 0.3 s: frame 28 (0.311 s) is the first past it.
    assert_eq!(stopping_at, Some(28));

    buzz.apply_feedback(
        &session,
        right,
        &xr::HapticVibration::new()
            .amplitude(0.5)
            .duration(xr::Duration::from_nanos(20_000_000))
            .frequency(0.0),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let pulses = xr_sim::haptic_pulses(session.as_raw()).unwrap();
    // STOPPING is not FOCUSED: the pulse is not delivered.
    assert!(pulses.is_empty(), "{pulses:?}");
}

#[test]
fn haptics_are_recorded_while_focused() {
    let rig = Rig::with(Config::default(), true);
    let i = &rig.instance;
    let right = i.string_to_path("/user/hand/right").unwrap();
    let set = i.create_action_set("ink", "Ink", 0).unwrap();
    let force = set.create_action::<f32>("force", "Force", &[]).unwrap();
    let buzz = set
        .create_action::<xr::Haptic>("buzz", "Buzz", &[right])
        .unwrap();
    let ink = i
        .string_to_path("/interaction_profiles/logitech/mx_ink_stylus_logitech")
        .unwrap();
    let p = |s: &str| i.string_to_path(s).unwrap();
    i.suggest_interaction_profile_bindings(
        ink,
        &[
            xr::Binding::new(&force, p("/user/hand/right/input/tip_logitech/force")),
            xr::Binding::new(&buzz, p("/user/hand/right/output/haptic")),
        ],
    )
    .unwrap();
    let (session, mut waiter, _stream) = rig.session().unwrap();
    session.attach_action_sets(&[&set]).unwrap();
    assert_eq!(session.current_interaction_profile(right).unwrap(), ink);
    session
        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    waiter.wait().unwrap();
    session
        .sync_actions(&[xr::ActiveActionSet::new(&set)])
        .unwrap();
    let f = force.state(&session, xr::Path::NULL).unwrap();
    assert!(f.is_active);
    assert_eq!(f.current_state, 0.0);
    let vibration = xr::HapticVibration::new()
        .amplitude(0.75)
        .duration(xr::Duration::from_nanos(5_000_000))
        .frequency(160.0);
    buzz.apply_feedback(&session, right, &vibration).unwrap();
    let pulses = xr_sim::haptic_pulses(session.as_raw()).unwrap();
    assert_eq!(pulses.len(), 1);
    assert_eq!(
        (pulses[0].action.as_str(), pulses[0].subaction.as_str()),
        ("buzz", "/user/hand/right")
    );
    assert_eq!(
        (pulses[0].amplitude, pulses[0].duration, pulses[0].frequency),
        (0.75, 5_000_000, 160.0)
    );
    // The haptic action has no left-hand subaction path.
    let left = i.string_to_path("/user/hand/left").unwrap();
    assert_eq!(
        buzz.apply_feedback(&session, left, &vibration).err(),
        Some(sys::Result::ERROR_PATH_UNSUPPORTED)
    );
}
