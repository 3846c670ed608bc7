//! The interaction profiles the simulated controllers can be, their input and
//! output paths, and what the pose file's devices and buttons drive.

use crate::config::Hand;
use crate::instance::Ext;
use crate::poses::{Buttons, Devices, Pose};

/// What a component path gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Value {
    /// A button (`click`, `touch`, ...): boolean.
    Bool,
    /// A scalar (`value`, `force`, `x`, `y`): float.
    Float,
    /// A two-axis input (`thumbstick`, `trackpad`).
    Vec2,
    /// A pose (`grip/pose`, `aim/pose`, ...).
    Pose,
    /// A haptic output.
    Haptic,
}

/// Which hands a component exists on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum On {
    Both,
    Left,
    Right,
}

/// One interaction profile.
pub struct Profile {
    /// `/interaction_profiles/...`.
    pub path: &'static str,
    /// The extension that must be enabled for the profile to exist.
    pub(crate) ext: Option<Ext>,
    components: &'static [(On, &'static str, Value)],
    /// The component the pen's secondary button drives, per hand (left, right).
    secondary: (&'static str, &'static str),
}

use On::{Both as B, Left as L, Right as R};
use Value::{Bool as Bo, Float as F, Haptic as H, Pose as P, Vec2 as V};

const POSES: [(On, &str, Value); 3] = [
    (B, "input/grip/pose", P),
    (B, "input/aim/pose", P),
    (B, "output/haptic", H),
];

macro_rules! components {
    ($($c:expr),* $(,)?) => {{
        const LIST: &[(On, &str, Value)] = &[$($c,)* POSES[0], POSES[1], POSES[2]];
        LIST
    }};
}

/// Every profile, in the order the runtime prefers one when several are suggested.
pub const PROFILES: [Profile; 6] = [
    Profile {
        path: "/interaction_profiles/khr/simple_controller",
        ext: None,
        components: components![(B, "input/select/click", Bo), (B, "input/menu/click", Bo)],
        secondary: ("input/menu/click", "input/menu/click"),
    },
    Profile {
        path: "/interaction_profiles/oculus/touch_controller",
        ext: None,
        components: components![
            (L, "input/x/click", Bo),
            (L, "input/x/touch", Bo),
            (L, "input/y/click", Bo),
            (L, "input/y/touch", Bo),
            (L, "input/menu/click", Bo),
            (R, "input/a/click", Bo),
            (R, "input/a/touch", Bo),
            (R, "input/b/click", Bo),
            (R, "input/b/touch", Bo),
            (R, "input/system/click", Bo),
            (B, "input/squeeze/value", F),
            (B, "input/trigger/value", F),
            (B, "input/trigger/touch", Bo),
            (B, "input/thumbstick", V),
            (B, "input/thumbstick/x", F),
            (B, "input/thumbstick/y", F),
            (B, "input/thumbstick/click", Bo),
            (B, "input/thumbstick/touch", Bo),
            (B, "input/thumbrest/touch", Bo),
        ],
        secondary: ("input/y/click", "input/b/click"),
    },
    Profile {
        path: "/interaction_profiles/valve/index_controller",
        ext: None,
        components: components![
            (B, "input/system/click", Bo),
            (B, "input/system/touch", Bo),
            (B, "input/a/click", Bo),
            (B, "input/a/touch", Bo),
            (B, "input/b/click", Bo),
            (B, "input/b/touch", Bo),
            (B, "input/squeeze/value", F),
            (B, "input/squeeze/force", F),
            (B, "input/trigger/click", Bo),
            (B, "input/trigger/value", F),
            (B, "input/trigger/touch", Bo),
            (B, "input/thumbstick", V),
            (B, "input/thumbstick/x", F),
            (B, "input/thumbstick/y", F),
            (B, "input/thumbstick/click", Bo),
            (B, "input/thumbstick/touch", Bo),
            (B, "input/trackpad", V),
            (B, "input/trackpad/x", F),
            (B, "input/trackpad/y", F),
            (B, "input/trackpad/force", F),
            (B, "input/trackpad/touch", Bo),
        ],
        secondary: ("input/b/click", "input/b/click"),
    },
    Profile {
        path: "/interaction_profiles/htc/vive_controller",
        ext: None,
        components: components![
            (B, "input/system/click", Bo),
            (B, "input/squeeze/click", Bo),
            (B, "input/menu/click", Bo),
            (B, "input/trigger/click", Bo),
            (B, "input/trigger/value", F),
            (B, "input/trackpad", V),
            (B, "input/trackpad/x", F),
            (B, "input/trackpad/y", F),
            (B, "input/trackpad/click", Bo),
            (B, "input/trackpad/touch", Bo),
        ],
        secondary: ("input/menu/click", "input/menu/click"),
    },
    Profile {
        path: "/interaction_profiles/microsoft/motion_controller",
        ext: None,
        components: components![
            (B, "input/menu/click", Bo),
            (B, "input/squeeze/click", Bo),
            (B, "input/trigger/value", F),
            (B, "input/thumbstick", V),
            (B, "input/thumbstick/x", F),
            (B, "input/thumbstick/y", F),
            (B, "input/thumbstick/click", Bo),
            (B, "input/trackpad", V),
            (B, "input/trackpad/x", F),
            (B, "input/trackpad/y", F),
            (B, "input/trackpad/click", Bo),
            (B, "input/trackpad/touch", Bo),
        ],
        secondary: ("input/menu/click", "input/menu/click"),
    },
    Profile {
        path: "/interaction_profiles/logitech/mx_ink_stylus_logitech",
        ext: Some(Ext::MxInk),
        components: components![
            (B, "input/system/click", Bo),
            (B, "input/tip_logitech/force", F),
            (B, "input/tip_logitech/pose", P),
            (B, "input/cluster_middle_logitech/force", F),
            (B, "input/cluster_front_logitech/click", Bo),
            (B, "input/cluster_front_logitech/double_tap_logitech", Bo),
            (B, "input/cluster_back_logitech/click", Bo),
            (B, "input/cluster_back_logitech/double_tap_logitech", Bo),
            (B, "input/dock_logitech/docked_logitech", Bo),
        ],
        secondary: (
            "input/cluster_front_logitech/click",
            "input/cluster_front_logitech/click",
        ),
    },
];

/// The components the pen's tip drives (on the pen hand).
const TIP: [&str; 5] = [
    "input/select/click",
    "input/trigger/value",
    "input/trigger/click",
    "input/trigger/touch",
    "input/tip_logitech/force",
];

/// A binding path resolved against a profile.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Binding {
    /// The hand.
    pub hand: Hand,
    /// The component below the hand's path, e.g. `input/trigger/value`.
    pub component: &'static str,
    /// What it gives.
    pub value: Value,
}

/// The profile with this path, if it exists with the enabled extensions.
pub(crate) fn find(path: &str, enabled: &[Ext]) -> Option<&'static Profile> {
    PROFILES
        .iter()
        .find(|p| p.path == path && p.ext.is_none_or(|e| enabled.contains(&e)))
}

/// The user path of a hand.
pub fn hand_path(hand: Hand) -> &'static str {
    match hand {
        Hand::Left => "/user/hand/left",
        Hand::Right => "/user/hand/right",
    }
}

impl Profile {
    /// Resolves a binding path (`/user/hand/right/input/select/click`, or just an
    /// identifier such as `/user/hand/right/input/trigger`, which means its first
    /// component). `None` when the profile has no such input or output.
    pub fn resolve(&self, path: &str) -> Option<Binding> {
        let (hand, rest) = if let Some(r) = path.strip_prefix("/user/hand/left/") {
            (Hand::Left, r)
        } else {
            (Hand::Right, path.strip_prefix("/user/hand/right/")?)
        };
        let on_hand = |on: On| {
            matches!(
                (on, hand),
                (On::Both, _) | (On::Left, Hand::Left) | (On::Right, Hand::Right)
            )
        };
        let candidates = self.components.iter().filter(|(on, _, _)| on_hand(*on));
        let exact = candidates.clone().find(|(_, c, _)| *c == rest);
        let by_identifier = || {
            candidates
                .clone()
                .find(|(_, c, _)| c.strip_prefix(rest).is_some_and(|t| t.starts_with('/')))
        };
        exact
            .or_else(by_identifier)
            .map(|&(_, component, value)| Binding {
                hand,
                component,
                value,
            })
    }

    /// The value of a boolean or float component at this moment (tip and
    /// secondary act on the pen hand; everything else is released).
    pub fn scalar(&self, b: &Binding, pen_hand: Hand, buttons: Buttons) -> f32 {
        if b.hand != pen_hand {
            return 0.0;
        }
        let secondary = match b.hand {
            Hand::Left => self.secondary.0,
            Hand::Right => self.secondary.1,
        };
        let on = (buttons.tip && TIP.contains(&b.component))
            || (buttons.secondary && b.component == secondary);
        if on {
            1.0
        } else {
            0.0
        }
    }
}

/// The pose of a pose component: the pen hand's poses are the pen's, the other
/// hand's the panel's (`None`: untracked).
pub fn pose(b: &Binding, pen_hand: Hand, devices: &Devices) -> Option<Pose> {
    if b.hand == pen_hand {
        devices.pen
    } else {
        devices.panel
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bindings_resolve_per_profile_and_hand() {
        let touch = find("/interaction_profiles/oculus/touch_controller", &[]).unwrap();
        assert_eq!(
            touch
                .resolve("/user/hand/right/input/a/click")
                .unwrap()
                .value,
            Value::Bool
        );
        assert!(touch.resolve("/user/hand/left/input/a/click").is_none());
        let trigger = touch.resolve("/user/hand/left/input/trigger").unwrap();
        assert_eq!(
            (trigger.component, trigger.value),
            ("input/trigger/value", Value::Float)
        );
        assert!(touch.resolve("/user/head/input/volume_up/click").is_none());
        assert!(find("/interaction_profiles/logitech/mx_ink_stylus_logitech", &[]).is_none());
        let ink = find(
            "/interaction_profiles/logitech/mx_ink_stylus_logitech",
            &[Ext::MxInk],
        )
        .unwrap();
        let tip = ink
            .resolve("/user/hand/right/input/tip_logitech/force")
            .unwrap();
        let front = ink
            .resolve("/user/hand/right/input/cluster_front_logitech/click")
            .unwrap();
        let pressed = Buttons {
            tip: true,
            secondary: false,
        };
        assert_eq!(ink.scalar(&tip, Hand::Right, pressed), 1.0);
        assert_eq!(ink.scalar(&tip, Hand::Left, pressed), 0.0);
        assert_eq!(ink.scalar(&front, Hand::Right, pressed), 0.0);
        assert_eq!(
            ink.scalar(
                &front,
                Hand::Right,
                Buttons {
                    tip: false,
                    secondary: true
                }
            ),
            1.0
        );
    }
}
