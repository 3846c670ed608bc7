//! The OpenXR action set of the pen and the panel, read as a [`PoseSource`].

use openxr as xr;

use super::profiles::{Hands, Profile, Role};
use super::{xr_call, XrError};
use crate::interact::{Button, ButtonEdge, Buttons, InputFrame, Pose, PoseSource};

/// One action of each role.
struct Actions {
    pen_pose: xr::Action<xr::Posef>,
    pen_tip: xr::Action<f32>,
    pen_secondary: xr::Action<bool>,
    panel_pose: xr::Action<xr::Posef>,
    pen_haptic: xr::Action<xr::Haptic>,
    panel_haptic: xr::Action<xr::Haptic>,
}

/// A haptic pulse the client asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pulse {
    /// The pen grabbed a tool.
    Grab,
    /// A panel button was clicked.
    PanelClick,
}

/// The pen and the panel through OpenXR actions, sampled at the frame's predicted
/// display time; the head through the VIEW space.
pub struct XrInput {
    // Spaces before the session they belong to (drop order).
    pen_space: xr::Space,
    panel_space: xr::Space,
    view_space: xr::Space,
    /// The reference space poses are given in (STAGE, else LOCAL).
    pub stage: xr::Space,
    actions: Actions,
    set: xr::ActionSet,
    session: xr::Session<xr::Vulkan>,
    /// Input is read only while the session is focused.
    pub focused: bool,
    buttons: Buttons,
    tip_threshold: f32,
    last_t: f64,
    /// The previous focused frame's time.
    last_time: Option<xr::Time>,
}

/// Seconds of an XrTime (nanoseconds).
pub fn seconds(t: xr::Time) -> f64 {
    t.as_nanos() as f64 * 1e-9
}

/// The XrTime of seconds.
pub fn xr_time(t: f64) -> xr::Time {
    xr::Time::from_nanos((t * 1e9).round() as i64)
}

/// A located pose, if the runtime tracks both its position and its orientation.
fn tracked(loc: &xr::SpaceLocation) -> Option<Pose> {
    let need = xr::SpaceLocationFlags::POSITION_VALID | xr::SpaceLocationFlags::ORIENTATION_VALID;
    if !loc.location_flags.contains(need) {
        return None;
    }
    Some(pose_of(&loc.pose))
}

/// An OpenXR pose as the client's.
pub fn pose_of(p: &xr::Posef) -> Pose {
    let o = p.orientation;
    Pose::new(
        glam::Vec3::new(p.position.x, p.position.y, p.position.z),
        glam::Quat::from_xyzw(o.x, o.y, o.z, o.w),
    )
}

impl XrInput {
    /// Creates the actions, suggests bindings for every profile the enabled
    /// extensions allow, attaches the set and makes the spaces.
    pub fn new(
        instance: &xr::Instance,
        session: &xr::Session<xr::Vulkan>,
        hands: Hands,
        enabled_extensions: &[&str],
    ) -> Result<XrInput, XrError> {
        let (set, actions) = Actions::suggested(instance, hands, enabled_extensions)?;
        xr_call(
            "xrAttachSessionActionSets",
            session.attach_action_sets(&[&set]),
        )?;
        let spaces = reference_spaces(session)?;
        let pen_space = xr_call(
            "xrCreateActionSpace",
            actions
                .pen_pose
                .create_space(session, xr::Path::NULL, xr::Posef::IDENTITY),
        )?;
        let panel_space = xr_call(
            "xrCreateActionSpace",
            actions
                .panel_pose
                .create_space(session, xr::Path::NULL, xr::Posef::IDENTITY),
        )?;
        Ok(XrInput {
            pen_space,
            panel_space,
            view_space: spaces.1,
            stage: spaces.0,
            actions,
            set,
            session: session.clone(),
            focused: false,
            buttons: Buttons::default(),
            tip_threshold: super::profiles::TIP_THRESHOLD,
            last_t: f64::NEG_INFINITY,
            last_time: None,
        })
    }

    /// The interaction profile the runtime chose for the pen hand (after the first
    /// focused frames), and uses its tip threshold.
    pub fn profile(&mut self, instance: &xr::Instance, hands: Hands) -> Option<String> {
        let hand = instance.string_to_path(hands.pen.path()).ok()?;
        let path = self.session.current_interaction_profile(hand).ok()?;
        if path == xr::Path::NULL {
            return None;
        }
        let name = instance.path_to_string(path).ok()?;
        if let Some(p) = Profile::find(&name) {
            self.tip_threshold = p.tip_threshold();
        }
        Some(name)
    }

    /// Sends a short pulse to the hand a pulse is for (errors are logged: a missing
    /// vibration motor must not stop the session).
    pub fn pulse(&self, p: Pulse) {
        let (action, amplitude) = match p {
            Pulse::Grab => (&self.actions.pen_haptic, 0.6),
            Pulse::PanelClick => (&self.actions.panel_haptic, 0.3),
        };
        let v = xr::HapticVibration::new()
            .amplitude(amplitude)
            .duration(xr::Duration::from_nanos(20_000_000))
            .frequency(xr::FREQUENCY_UNSPECIFIED);
        if let Err(e) = action.apply_feedback(&self.session, xr::Path::NULL, &v) {
            tracing::warn!("xrApplyHapticFeedback: {e}");
        }
    }

    fn locate(&self, space: &xr::Space, t: xr::Time) -> Option<Pose> {
        space.locate(&self.stage, t).ok().as_ref().and_then(tracked)
    }

    /// The head at `t` (tracked also when not focused: it is where the eyes are).
    pub fn head(&self, t: xr::Time) -> Option<Pose> {
        self.locate(&self.view_space, t)
    }

    /// Reads the actions (xrSyncActions) and builds the frame's input.
    fn read(&mut self, t: f64) -> Result<InputFrame, XrError> {
        let now = xr_time(t);
        let mut frame = InputFrame {
            t,
            head: self.head(now),
            ..InputFrame::default()
        };
        if !self.focused {
            // Not focused: no input, the buttons stay as they were (a grab resumes).
            frame.buttons = self.buttons;
            return Ok(frame);
        }
        xr_call(
            "xrSyncActions",
            self.session
                .sync_actions(&[xr::ActiveActionSet::new(&self.set)]),
        )?;
        let tip = xr_call(
            "xrGetActionStateFloat",
            self.actions.pen_tip.state(&self.session, xr::Path::NULL),
        )?;
        let secondary = xr_call(
            "xrGetActionStateBoolean",
            self.actions
                .pen_secondary
                .state(&self.session, xr::Path::NULL),
        )?;
        let buttons = Buttons {
            tip: tip.is_active && tip.current_state >= self.tip_threshold,
            secondary: secondary.is_active && secondary.current_state,
        };
        let changes = [
            (
                Button::Tip,
                self.buttons.tip,
                buttons.tip,
                tip.last_change_time,
                tip.changed_since_last_sync,
            ),
            (
                Button::Secondary,
                self.buttons.secondary,
                buttons.secondary,
                secondary.last_change_time,
                secondary.changed_since_last_sync,
            ),
        ];
        for (button, was, is, at, changed) in changes {
            if was == is {
                continue;
            }
            // The pen where it was when the button changed, within this frame's span
            // (a runtime's lastChangeTime; this frame's time if it gives none).
            let from = self.last_time.map_or(i64::MIN, xr::Time::as_nanos);
            let at = if changed {
                xr::Time::from_nanos(
                    at.as_nanos()
                        .clamp(from.min(now.as_nanos()), now.as_nanos()),
                )
            } else {
                now
            };
            frame.edges.push(ButtonEdge {
                t: seconds(at),
                button,
                pressed: is,
                pen: self.locate(&self.pen_space, at),
            });
        }
        frame.edges.sort_by(|a, b| a.t.total_cmp(&b.t));
        self.buttons = buttons;
        frame.buttons = buttons;
        frame.pen = self.locate(&self.pen_space, now);
        frame.panel = self.locate(&self.panel_space, now);
        self.last_time = Some(now);
        Ok(frame)
    }
}

/// The frame's input; a failing xrSyncActions (e.g. the session being lost) gives a
/// frame without input and is logged once per frame.
impl PoseSource for XrInput {
    fn frame(&mut self, t: f64) -> InputFrame {
        let t = t.max(self.last_t);
        let out = match self.read(t) {
            Ok(f) => f,
            Err(e) => {
                tracing::warn!("{e}");
                InputFrame {
                    t,
                    buttons: self.buttons,
                    ..InputFrame::default()
                }
            }
        };
        self.last_t = t;
        out
    }
}

impl Actions {
    /// The action set and its actions, with bindings suggested for every profile the
    /// enabled extensions allow (`hands` says which hand is which).
    fn suggested(
        instance: &xr::Instance,
        hands: Hands,
        enabled_extensions: &[&str],
    ) -> Result<(xr::ActionSet, Actions), XrError> {
        let set = xr_call(
            "xrCreateActionSet",
            instance.create_action_set("resect", "resect planning", 0),
        )?;
        let actions = Actions {
            pen_pose: action(&set, Role::PenPose)?,
            pen_tip: action(&set, Role::PenTip)?,
            pen_secondary: action(&set, Role::PenSecondary)?,
            panel_pose: action(&set, Role::PanelPose)?,
            pen_haptic: action(&set, Role::PenHaptic)?,
            panel_haptic: action(&set, Role::PanelHaptic)?,
        };
        for profile in Profile::available(enabled_extensions) {
            suggest(instance, &actions, profile, hands)?;
        }
        Ok((set, actions))
    }
}

/// The action of a role (its type `T` must be the role's kind).
fn action<T: xr::ActionTy>(set: &xr::ActionSet, role: Role) -> Result<xr::Action<T>, XrError> {
    xr_call(
        "xrCreateAction",
        set.create_action(role.action_name(), role.localized_name(), &[]),
    )
}

/// Suggests the bindings of one profile.
fn suggest(
    instance: &xr::Instance,
    a: &Actions,
    profile: &Profile,
    hands: Hands,
) -> Result<(), XrError> {
    let paths = profile.bindings(hands);
    let mut bindings = Vec::new();
    for (role, path) in &paths {
        let p = xr_call("xrStringToPath", instance.string_to_path(path))?;
        let b = match role {
            Role::PenPose => xr::Binding::new(&a.pen_pose, p),
            Role::PenTip => xr::Binding::new(&a.pen_tip, p),
            Role::PenSecondary => xr::Binding::new(&a.pen_secondary, p),
            Role::PanelPose => xr::Binding::new(&a.panel_pose, p),
            Role::PenHaptic => xr::Binding::new(&a.pen_haptic, p),
            Role::PanelHaptic => xr::Binding::new(&a.panel_haptic, p),
        };
        bindings.push(b);
    }
    let profile_path = xr_call("xrStringToPath", instance.string_to_path(profile.path))?;
    xr_call(
        "xrSuggestInteractionProfileBindings",
        instance.suggest_interaction_profile_bindings(profile_path, &bindings),
    )
}

/// The reference space (STAGE when offered, else LOCAL) and the VIEW space.
fn reference_spaces(session: &xr::Session<xr::Vulkan>) -> Result<(xr::Space, xr::Space), XrError> {
    let offered = xr_call(
        "xrEnumerateReferenceSpaces",
        session.enumerate_reference_spaces(),
    )?;
    let kind = if offered.contains(&xr::ReferenceSpaceType::STAGE) {
        xr::ReferenceSpaceType::STAGE
    } else {
        xr::ReferenceSpaceType::LOCAL
    };
    tracing::info!("reference space: {kind:?}");
    let stage = xr_call(
        "xrCreateReferenceSpace",
        session.create_reference_space(kind, xr::Posef::IDENTITY),
    )?;
    let view = xr_call(
        "xrCreateReferenceSpace",
        session.create_reference_space(xr::ReferenceSpaceType::VIEW, xr::Posef::IDENTITY),
    )?;
    Ok((stage, view))
}

/// In-process tests on the strict test runtime (tools/xr-sim linked in, no loader).
#[cfg(test)]
mod tests {
    use super::*;

    /// An instance of xr-sim with the stylus extension enabled.
    fn instance() -> xr::Instance {
        // SAFETY: xr-sim's xrGetInstanceProcAddr follows the specification (it is the
        // same function the loader calls through its manifest).
        let entry = unsafe {
            xr::Entry::from_get_instance_proc_addr(xr_sim::get_instance_proc_addr(), &())
        }
        .expect("an entry on xr-sim");
        let mut wanted = xr::ExtensionSet::default();
        wanted.logitech_mx_ink_stylus_interaction = true;
        entry
            .create_instance(&super::super::run::APP, &wanted, &[], &())
            .expect("an xr-sim instance")
    }

    #[test]
    fn every_suggested_binding_is_one_a_strict_runtime_accepts_for_either_hand() {
        let instance = instance();
        let extensions = ["XR_LOGITECH_mx_ink_stylus_interaction"];
        for hands in [Hands::new(false), Hands::new(true)] {
            let made = Actions::suggested(&instance, hands, &extensions);
            assert!(made.is_ok(), "{hands:?}: {:?}", made.err());
        }
        assert_eq!(Profile::available(&extensions).count(), 6);
    }

    #[test]
    fn the_runtime_refuses_a_path_its_profile_does_not_have() {
        // The check above could not fail if the runtime took any path.
        let instance = instance();
        let set = instance.create_action_set("probe", "probe", 0).unwrap();
        let tip: xr::Action<f32> = set.create_action("tip", "tip", &[]).unwrap();
        let profile = instance
            .string_to_path("/interaction_profiles/khr/simple_controller")
            .unwrap();
        let wrong = instance
            .string_to_path("/user/hand/right/input/trigger/value")
            .unwrap();
        let refused = instance
            .suggest_interaction_profile_bindings(profile, &[xr::Binding::new(&tip, wrong)]);
        assert_eq!(refused, Err(xr::sys::Result::ERROR_PATH_UNSUPPORTED));
    }
}
