//! Which controller inputs drive the pen and the panel, per interaction profile.
//!
//! The pen is the dominant hand: its aim pose is `world_from_pen`, its tip is the
//! select/trigger input (on the Logitech MX Ink stylus, the tip's force), and its
//! secondary button is one the thumb reaches. The panel is the other hand's grip pose.
//! Haptic pulses go to both hands' outputs. `--left-handed` swaps the hands.
//!
//! These are plain values so the mapping is tested without a runtime.

/// What an action is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// The pen's aim pose (`world_from_pen`).
    PenPose,
    /// The pen's tip (select / trigger / tip force), a float in [0, 1].
    PenTip,
    /// The pen's secondary button.
    PenSecondary,
    /// The panel hand's grip pose (`world_from_panel`).
    PanelPose,
    /// The pen hand's haptic output.
    PenHaptic,
    /// The panel hand's haptic output.
    PanelHaptic,
}

impl Role {
    /// Every role, in the order the actions are created.
    pub const ALL: [Role; 6] = [
        Role::PenPose,
        Role::PenTip,
        Role::PenSecondary,
        Role::PanelPose,
        Role::PenHaptic,
        Role::PanelHaptic,
    ];

    /// The action's name (lower case, as OpenXR requires).
    pub fn action_name(self) -> &'static str {
        match self {
            Role::PenPose => "pen_pose",
            Role::PenTip => "pen_tip",
            Role::PenSecondary => "pen_secondary",
            Role::PanelPose => "panel_pose",
            Role::PenHaptic => "pen_haptic",
            Role::PanelHaptic => "panel_haptic",
        }
    }

    /// The name shown to the user by the runtime.
    pub fn localized_name(self) -> &'static str {
        match self {
            Role::PenPose => "Pen pose",
            Role::PenTip => "Pen tip",
            Role::PenSecondary => "Pen secondary button",
            Role::PanelPose => "Panel pose",
            Role::PenHaptic => "Pen vibration",
            Role::PanelHaptic => "Panel vibration",
        }
    }

    /// The kind of OpenXR action.
    pub fn kind(self) -> ActionKind {
        match self {
            Role::PenPose | Role::PanelPose => ActionKind::Pose,
            Role::PenTip => ActionKind::Float,
            Role::PenSecondary => ActionKind::Bool,
            Role::PenHaptic | Role::PanelHaptic => ActionKind::Haptic,
        }
    }

    /// Whether the role belongs to the pen hand (else the panel hand).
    pub fn on_pen_hand(self) -> bool {
        match self {
            Role::PenPose | Role::PenTip | Role::PenSecondary | Role::PenHaptic => true,
            Role::PanelPose | Role::PanelHaptic => false,
        }
    }
}

/// The OpenXR action type of a role.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionKind {
    /// `XR_ACTION_TYPE_POSE_INPUT`.
    Pose,
    /// `XR_ACTION_TYPE_FLOAT_INPUT`.
    Float,
    /// `XR_ACTION_TYPE_BOOLEAN_INPUT`.
    Bool,
    /// `XR_ACTION_TYPE_VIBRATION_OUTPUT`.
    Haptic,
}

/// A hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hand {
    /// `/user/hand/left`.
    Left,
    /// `/user/hand/right`.
    Right,
}

impl Hand {
    /// The top-level user path.
    pub fn path(self) -> &'static str {
        match self {
            Hand::Left => "/user/hand/left",
            Hand::Right => "/user/hand/right",
        }
    }
}

/// Which hand holds the pen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Hands {
    /// The pen hand (the panel is in the other).
    pub pen: Hand,
}

impl Default for Hands {
    fn default() -> Self {
        Hands::new(false)
    }
}

impl Hands {
    /// Right-handed (pen right) unless `left_handed`.
    pub fn new(left_handed: bool) -> Hands {
        Hands {
            pen: if left_handed { Hand::Left } else { Hand::Right },
        }
    }

    /// The panel hand.
    pub fn panel(self) -> Hand {
        match self.pen {
            Hand::Left => Hand::Right,
            Hand::Right => Hand::Left,
        }
    }

    /// The hand a role is on.
    pub fn of(self, role: Role) -> Hand {
        if role.on_pen_hand() {
            self.pen
        } else {
            self.panel()
        }
    }
}

/// An interaction profile resect suggests bindings for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Profile {
    /// `/interaction_profiles/...`.
    pub path: &'static str,
    /// The instance extension the profile needs (none: core).
    pub extension: Option<&'static str>,
    /// The tip's component below the hand path.
    tip: &'static str,
    /// The secondary button's component on the left and on the right hand.
    secondary: (&'static str, &'static str),
}

/// The extension that brings the Logitech MX Ink stylus profile.
pub const MX_INK_EXTENSION: &str = "XR_LOGITECH_mx_ink_stylus_interaction";

/// Every profile resect suggests bindings for.
pub const PROFILES: [Profile; 6] = [
    Profile {
        path: "/interaction_profiles/khr/simple_controller",
        extension: None,
        tip: "input/select/click",
        secondary: ("input/menu/click", "input/menu/click"),
    },
    Profile {
        path: "/interaction_profiles/oculus/touch_controller",
        extension: None,
        tip: "input/trigger/value",
        secondary: ("input/y/click", "input/b/click"),
    },
    Profile {
        path: "/interaction_profiles/valve/index_controller",
        extension: None,
        tip: "input/trigger/value",
        secondary: ("input/b/click", "input/b/click"),
    },
    Profile {
        path: "/interaction_profiles/htc/vive_controller",
        extension: None,
        tip: "input/trigger/value",
        secondary: ("input/menu/click", "input/menu/click"),
    },
    Profile {
        path: "/interaction_profiles/microsoft/motion_controller",
        extension: None,
        tip: "input/trigger/value",
        secondary: ("input/menu/click", "input/menu/click"),
    },
    Profile {
        path: "/interaction_profiles/logitech/mx_ink_stylus_logitech",
        extension: Some(MX_INK_EXTENSION),
        tip: "input/tip_logitech/force",
        secondary: (
            "input/cluster_front_logitech/click",
            "input/cluster_front_logitech/click",
        ),
    },
];

/// Tip values at or above this count as pressed (a trigger pulled half-way, or the
/// stylus pressed with a light touch on its force sensor).
pub const TIP_THRESHOLD: f32 = 0.5;

/// On the stylus the force is a pressure, not a pull: a lighter threshold.
pub const STYLUS_TIP_THRESHOLD: f32 = 0.15;

impl Profile {
    /// The binding paths of every role on this profile for `hands`.
    pub fn bindings(&self, hands: Hands) -> Vec<(Role, String)> {
        Role::ALL
            .iter()
            .map(|&role| {
                let hand = hands.of(role);
                let component = match role {
                    Role::PenPose => "input/aim/pose",
                    Role::PanelPose => "input/grip/pose",
                    Role::PenTip => self.tip,
                    Role::PenSecondary => match hand {
                        Hand::Left => self.secondary.0,
                        Hand::Right => self.secondary.1,
                    },
                    Role::PenHaptic | Role::PanelHaptic => "output/haptic",
                };
                (role, format!("{}/{component}", hand.path()))
            })
            .collect()
    }

    /// The tip value from which the tip counts as pressed.
    pub fn tip_threshold(&self) -> f32 {
        if self.extension == Some(MX_INK_EXTENSION) {
            STYLUS_TIP_THRESHOLD
        } else {
            TIP_THRESHOLD
        }
    }

    /// The profile with this path.
    pub fn find(path: &str) -> Option<&'static Profile> {
        PROFILES.iter().find(|p| p.path == path)
    }

    /// The profiles usable with the enabled instance extensions.
    pub fn available<'a>(enabled: &'a [&'a str]) -> impl Iterator<Item = &'static Profile> + 'a {
        PROFILES
            .iter()
            .filter(move |p| p.extension.is_none_or(|e| enabled.contains(&e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path_of(b: &[(Role, String)], role: Role) -> &str {
        &b.iter().find(|(r, _)| *r == role).unwrap().1
    }

    #[test]
    fn every_profile_binds_every_role_once_on_the_right_hand() {
        for p in &PROFILES {
            for left_handed in [false, true] {
                let hands = Hands::new(left_handed);
                let b = p.bindings(hands);
                assert_eq!(b.len(), Role::ALL.len(), "{}", p.path);
                for (role, path) in &b {
                    let hand = if role.on_pen_hand() {
                        hands.pen
                    } else {
                        hands.panel()
                    };
                    assert!(path.starts_with(hand.path()), "{} {role:?}: {path}", p.path);
                }
            }
        }
    }

    #[test]
    fn touch_controller_maps_trigger_b_and_y_by_hand() {
        let touch = Profile::find("/interaction_profiles/oculus/touch_controller").unwrap();
        let right = touch.bindings(Hands::new(false));
        assert_eq!(
            path_of(&right, Role::PenTip),
            "/user/hand/right/input/trigger/value"
        );
        assert_eq!(
            path_of(&right, Role::PenSecondary),
            "/user/hand/right/input/b/click"
        );
        assert_eq!(
            path_of(&right, Role::PanelPose),
            "/user/hand/left/input/grip/pose"
        );
        assert_eq!(
            path_of(&right, Role::PenPose),
            "/user/hand/right/input/aim/pose"
        );
        let left = touch.bindings(Hands::new(true));
        assert_eq!(
            path_of(&left, Role::PenSecondary),
            "/user/hand/left/input/y/click"
        );
        assert_eq!(
            path_of(&left, Role::PanelHaptic),
            "/user/hand/right/output/haptic"
        );
    }

    #[test]
    fn the_stylus_needs_its_extension_and_uses_tip_force() {
        assert_eq!(Profile::available(&[]).count(), 5);
        let all: Vec<_> = Profile::available(&[MX_INK_EXTENSION]).collect();
        assert_eq!(all.len(), 6);
        let ink = all[5];
        let b = ink.bindings(Hands::new(false));
        assert_eq!(
            path_of(&b, Role::PenTip),
            "/user/hand/right/input/tip_logitech/force"
        );
        assert_eq!(
            path_of(&b, Role::PenSecondary),
            "/user/hand/right/input/cluster_front_logitech/click"
        );
        assert!(ink.tip_threshold() < PROFILES[1].tip_threshold());
    }

    #[test]
    fn simple_controller_uses_select_and_menu() {
        let b = PROFILES[0].bindings(Hands::new(false));
        assert_eq!(
            path_of(&b, Role::PenTip),
            "/user/hand/right/input/select/click"
        );
        assert_eq!(
            path_of(&b, Role::PenSecondary),
            "/user/hand/right/input/menu/click"
        );
        assert_eq!(Role::PenTip.kind(), ActionKind::Float);
    }
}
