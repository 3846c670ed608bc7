//! Action sets, actions, suggested bindings, attachment, xrSyncActions, action
//! states, action spaces and haptics (recorded).

use std::collections::HashMap;
use std::ffi::c_char;
use std::io::Write;
use std::sync::{Arc, Mutex};

use openxr_sys as xr;
use xr::Handle;

use crate::config::Hand;
use crate::instance::{self, Event, Instance};
use crate::poses::{Buttons, Devices, Pose};
use crate::profiles::{self, Binding, Profile, Value, PROFILES};
use crate::registry;
use crate::session::{self, Session};
use crate::space::{self, Anchor, Space};
use crate::util::{self, XrResult, INVALID};

/// An XrActionSet.
pub(crate) struct ActionSet {
    pub instance: u64,
    pub name: String,
    pub localized: String,
    /// Attached to a session: no more actions, no more bindings.
    pub attached: Mutex<bool>,
}

/// An XrAction.
pub(crate) struct Action {
    pub set: u64,
    pub name: String,
    pub localized: String,
    pub ty: xr::ActionType,
    pub subactions: Vec<u64>,
}

/// One recorded haptic pulse (or stop, with zero duration and amplitude).
#[derive(Clone, Debug, PartialEq)]
pub struct Pulse {
    /// The frame (xrWaitFrame count) it came in.
    pub frame: u64,
    /// The action's name.
    pub action: String,
    /// The subaction path, or empty.
    pub subaction: String,
    /// Nanoseconds (XR_MIN_HAPTIC_DURATION is -1).
    pub duration: i64,
    /// Hz (0: the runtime's choice).
    pub frequency: f32,
    /// 0..1.
    pub amplitude: f32,
}

/// Per-session input state.
#[derive(Default)]
pub(crate) struct SessionInput {
    pub attached: Vec<u64>,
    pub profile: Option<&'static Profile>,
    /// The current profile's bindings: (action, subaction user path, binding).
    bindings: Vec<(u64, u64, Binding)>,
    /// Action sets active since the last xrSyncActions.
    active: Vec<u64>,
    /// Per (action, subaction path or 0): value, changed since last sync, last change time.
    values: HashMap<(u64, u64), (f32, bool, i64)>,
    /// How many button changes of the pose file have been reported.
    cursor: usize,
    buttons: Buttons,
    pub pulses: Vec<Pulse>,
}

const USER_PATHS: [&str; 4] = [
    "/user/hand/left",
    "/user/hand/right",
    "/user/head",
    "/user/gamepad",
];

fn name_ok(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || "-_.".contains(c))
}

fn action(a: xr::Action) -> Result<Arc<Action>, xr::Result> {
    registry::get::<Action>(a.into_raw())
}

/// # Safety
/// Pointers as the specification requires for xrCreateActionSet.
pub(crate) unsafe fn create_action_set(
    instance: xr::Instance,
    info: *const xr::ActionSetCreateInfo,
    out: *mut xr::ActionSet,
) -> XrResult {
    let i = instance::get(instance)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::ACTION_SET_CREATE_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    let name = util::fixed_str(&info.action_set_name)?;
    let localized = util::fixed_str(&info.localized_action_set_name)?;
    if !name_ok(&name) {
        return Err(xr::Result::ERROR_PATH_FORMAT_INVALID);
    }
    if localized.is_empty() {
        return Err(xr::Result::ERROR_LOCALIZED_NAME_INVALID);
    }
    let others = registry::owned_by::<ActionSet>(i.handle);
    if others.iter().any(|(_, s)| s.name == name) {
        return Err(xr::Result::ERROR_NAME_DUPLICATED);
    }
    if others.iter().any(|(_, s)| s.localized == localized) {
        return Err(xr::Result::ERROR_LOCALIZED_NAME_DUPLICATED);
    }
    if out.is_null() {
        return Err(INVALID);
    }
    let handle = registry::fresh();
    registry::insert(
        handle,
        Arc::new(ActionSet {
            instance: i.handle,
            name,
            localized,
            attached: Mutex::new(false),
        }),
        &[i.handle],
    );
    // SAFETY: checked non-null; writable by contract.
    unsafe { out.write(xr::ActionSet::from_raw(handle)) };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn destroy_action_set(set: xr::ActionSet) -> XrResult {
    drop(registry::remove::<ActionSet>(set.into_raw())?);
    Ok(xr::Result::SUCCESS)
}

fn attached(set: &ActionSet) -> bool {
    *set.attached.lock().unwrap_or_else(|e| e.into_inner())
}

/// # Safety
/// Pointers as the specification requires for xrCreateAction.
pub(crate) unsafe fn create_action(
    set: xr::ActionSet,
    info: *const xr::ActionCreateInfo,
    out: *mut xr::Action,
) -> XrResult {
    let set_handle = set.into_raw();
    let set = registry::get::<ActionSet>(set_handle)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::ACTION_CREATE_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    if attached(&set) {
        return Err(xr::Result::ERROR_ACTIONSETS_ALREADY_ATTACHED);
    }
    let name = util::fixed_str(&info.action_name)?;
    let localized = util::fixed_str(&info.localized_action_name)?;
    if !name_ok(&name) {
        return Err(xr::Result::ERROR_PATH_FORMAT_INVALID);
    }
    if localized.is_empty() {
        return Err(xr::Result::ERROR_LOCALIZED_NAME_INVALID);
    }
    use xr::ActionType as T;
    if ![
        T::BOOLEAN_INPUT,
        T::FLOAT_INPUT,
        T::VECTOR2F_INPUT,
        T::POSE_INPUT,
        T::VIBRATION_OUTPUT,
    ]
    .contains(&info.action_type)
    {
        return Err(INVALID);
    }
    let i = registry::get::<Instance>(set.instance)?;
    // SAFETY: the specification makes these `count` paths.
    let subs = unsafe { util::slice(info.subaction_paths, info.count_subaction_paths)? };
    let mut subactions = Vec::new();
    for p in subs {
        let name = i.path_name(p.into_raw())?;
        if !USER_PATHS.contains(&name.as_str()) || subactions.contains(&p.into_raw()) {
            return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
        }
        subactions.push(p.into_raw());
    }
    let others = registry::owned_by::<Action>(set_handle);
    if others.iter().any(|(_, a)| a.name == name) {
        return Err(xr::Result::ERROR_NAME_DUPLICATED);
    }
    if others.iter().any(|(_, a)| a.localized == localized) {
        return Err(xr::Result::ERROR_LOCALIZED_NAME_DUPLICATED);
    }
    if out.is_null() {
        return Err(INVALID);
    }
    let handle = registry::fresh();
    let a = Action {
        set: set_handle,
        name,
        localized,
        ty: info.action_type,
        subactions,
    };
    registry::insert(handle, Arc::new(a), &[set_handle, set.instance]);
    // SAFETY: checked non-null; writable by contract.
    unsafe { out.write(xr::Action::from_raw(handle)) };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn destroy_action(a: xr::Action) -> XrResult {
    drop(registry::remove::<Action>(a.into_raw())?);
    Ok(xr::Result::SUCCESS)
}

fn fits(ty: xr::ActionType, value: Value) -> bool {
    use xr::ActionType as T;
    match value {
        Value::Bool | Value::Float => ty == T::BOOLEAN_INPUT || ty == T::FLOAT_INPUT,
        Value::Vec2 => ty == T::VECTOR2F_INPUT,
        Value::Pose => ty == T::POSE_INPUT,
        Value::Haptic => ty == T::VIBRATION_OUTPUT,
    }
}

/// # Safety
/// Pointers as the specification requires for xrSuggestInteractionProfileBindings.
pub(crate) unsafe fn suggest_bindings(
    instance: xr::Instance,
    info: *const xr::InteractionProfileSuggestedBinding,
) -> XrResult {
    let i = instance::get(instance)?;
    // SAFETY: forwarded contract.
    let info = unsafe {
        util::input(
            info,
            xr::StructureType::INTERACTION_PROFILE_SUGGESTED_BINDING,
        )?
    };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    let profile_name = i.path_name(info.interaction_profile.into_raw())?;
    let profile =
        profiles::find(&profile_name, &i.extensions).ok_or(xr::Result::ERROR_PATH_UNSUPPORTED)?;
    // SAFETY: the specification makes these `count` bindings.
    let list = unsafe { util::slice(info.suggested_bindings, info.count_suggested_bindings)? };
    if list.is_empty() {
        return Err(INVALID);
    }
    let mut bindings = Vec::new();
    for b in list {
        let a = action(b.action)?;
        let set = registry::get::<ActionSet>(a.set)?;
        if set.instance != i.handle {
            return Err(INVALID);
        }
        if attached(&set) {
            return Err(xr::Result::ERROR_ACTIONSETS_ALREADY_ATTACHED);
        }
        let path = i.path_name(b.binding.into_raw())?;
        let resolved = profile
            .resolve(&path)
            .ok_or(xr::Result::ERROR_PATH_UNSUPPORTED)?;
        if !fits(a.ty, resolved.value) {
            return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
        }
        bindings.push((b.action.into_raw(), b.binding.into_raw()));
    }
    i.bindings
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(info.interaction_profile.into_raw(), bindings);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrAttachSessionActionSets.
pub(crate) unsafe fn attach_action_sets(
    session: xr::Session,
    info: *const xr::SessionActionSetsAttachInfo,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::SESSION_ACTION_SETS_ATTACH_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    // SAFETY: the specification makes these `count` handles.
    let sets = unsafe { util::slice(info.action_sets, info.count_action_sets)? };
    if sets.is_empty() {
        return Err(INVALID);
    }
    let sets: Vec<(u64, Arc<ActionSet>)> = sets
        .iter()
        .map(|h| registry::get::<ActionSet>(h.into_raw()).map(|a| (h.into_raw(), a)))
        .collect::<Result<_, _>>()?;
    if sets
        .iter()
        .any(|(_, set)| set.instance != s.instance.handle)
    {
        return Err(INVALID);
    }
    let mut st = s.state();
    Session::check_alive(&st)?;
    if !st.input.attached.is_empty() {
        return Err(xr::Result::ERROR_ACTIONSETS_ALREADY_ATTACHED);
    }
    let handles: Vec<u64> = sets.iter().map(|(h, _)| *h).collect();
    let (profile, bindings) = choose_profile(&s.instance, &handles);
    for (_, set) in &sets {
        *set.attached.lock().unwrap_or_else(|e| e.into_inner()) = true;
    }
    st.input.attached = handles;
    st.input.profile = profile;
    st.input.bindings = bindings;
    drop(st);
    if profile.is_some() {
        s.instance
            .push_event(Event::ProfileChanged { session: s.handle });
    }
    Ok(xr::Result::SUCCESS)
}

/// The profile the simulated controllers are: XRSIM_PROFILE when suggested, else
/// the first suggested one in [`PROFILES`] order; with its bindings of the
/// attached actions.
fn choose_profile(
    i: &Instance,
    sets: &[u64],
) -> (Option<&'static Profile>, Vec<(u64, u64, Binding)>) {
    let suggested = i.bindings.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let bound = |p: &Profile| i.path(p.path).ok().and_then(|path| suggested.get(&path));
    let wanted = i.config.profile.as_deref();
    let profile = PROFILES
        .iter()
        .filter(|p| p.ext.is_none_or(|e| i.has(e)))
        .filter(|p| wanted.is_none_or(|w| w == p.path))
        .find(|p| bound(p).is_some());
    let Some(profile) = profile else {
        return (None, Vec::new());
    };
    let mut out = Vec::new();
    for &(a, path) in bound(profile).into_iter().flatten() {
        let Ok(act) = action(xr::Action::from_raw(a)) else {
            continue;
        };
        if !sets.contains(&act.set) {
            continue;
        }
        let Ok(name) = i.path_name(path) else {
            continue;
        };
        if let Some(b) = profile.resolve(&name) {
            let user = i.path(profiles::hand_path(b.hand)).unwrap_or(0);
            out.push((a, user, b));
        }
    }
    (Some(profile), out)
}

/// # Safety
/// Pointers as the specification requires for xrGetCurrentInteractionProfile.
pub(crate) unsafe fn get_current_interaction_profile(
    session: xr::Session,
    user: xr::Path,
    out: *mut xr::InteractionProfileState,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let out = unsafe { util::output(out, xr::StructureType::INTERACTION_PROFILE_STATE)? };
    let name = s.instance.path_name(user.into_raw())?;
    if !USER_PATHS.contains(&name.as_str()) {
        return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
    }
    let st = s.state();
    if st.input.attached.is_empty() {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    let is_hand = name.starts_with("/user/hand/");
    out.interaction_profile = match st.input.profile {
        Some(p) if is_hand => xr::Path::from_raw(s.instance.path(p.path)?),
        _ => xr::Path::NULL,
    };
    Ok(xr::Result::SUCCESS)
}

impl SessionInput {
    fn bound(&self, action: u64, subaction: u64) -> impl Iterator<Item = &Binding> {
        self.bindings
            .iter()
            .filter(move |(a, u, _)| *a == action && (subaction == 0 || *u == subaction))
            .map(|(_, _, b)| b)
    }

    fn active(&self, a: &Action, action: u64, subaction: u64) -> bool {
        self.active.contains(&a.set) && self.bound(action, subaction).next().is_some()
    }

    /// `stage_from_pose` of a pose action (`None`: inactive or untracked).
    pub fn pose(
        &self,
        i: &Instance,
        action: u64,
        subaction: u64,
        devices: &Devices,
    ) -> Option<Pose> {
        let a = registry::get::<Action>(action).ok()?;
        if !self.active(&a, action, subaction) {
            return None;
        }
        let b = self
            .bound(action, subaction)
            .find(|b| b.value == Value::Pose)?;
        profiles::pose(b, i.config.pen_hand, devices)
    }

    fn value(&self, pen_hand: Hand, action: u64, subaction: u64) -> f32 {
        let Some(p) = self.profile else { return 0.0 };
        self.bound(action, subaction)
            .map(|b| p.scalar(b, pen_hand, self.buttons))
            .fold(0.0, f32::max)
    }
}

/// # Safety
/// Pointers as the specification requires for xrSyncActions.
pub(crate) unsafe fn sync_actions(
    session: xr::Session,
    info: *const xr::ActionsSyncInfo,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::ACTIONS_SYNC_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    // SAFETY: the specification makes these `count` structures.
    let active = unsafe { util::slice(info.active_action_sets, info.count_active_action_sets)? };
    let mut st = s.state();
    Session::check_alive(&st)?;
    for a in active {
        if !st.input.attached.contains(&a.action_set.into_raw()) {
            return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
        }
        if a.subaction_path != xr::Path::NULL {
            let name = s.instance.path_name(a.subaction_path.into_raw())?;
            if !USER_PATHS.contains(&name.as_str()) {
                return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
            }
        }
    }
    if !st.life.focused() {
        st.input.active.clear();
        return Ok(xr::Result::SESSION_NOT_FOCUSED);
    }
    let now = st.frames.last_display_time();
    // When the change happened (lastChangeTime), if one is applied in this sync.
    let mut change_at = None;
    // One button change per sync, so a press shorter than a frame is still seen.
    if let Some(file) = &s.instance.poses {
        let changes = file.button_changes();
        let pose_now = st.timeline.pose_time(now);
        if let Some(&(t, b)) = changes.get(st.input.cursor).filter(|c| c.0 <= pose_now) {
            st.input.buttons = b;
            st.input.cursor += 1;
            change_at = Some(st.timeline.mark(t));
        }
    }
    st.input.active = active.iter().map(|a| a.action_set.into_raw()).collect();
    let pen = s.instance.config.pen_hand;
    let keys: Vec<(u64, u64)> = st
        .input
        .bindings
        .iter()
        .flat_map(|(a, u, _)| [(*a, 0), (*a, *u)])
        .collect();
    for key in keys {
        let v = st.input.value(pen, key.0, key.1);
        let entry = st.input.values.entry(key).or_insert((0.0, false, 0));
        let changed = entry.0 != v;
        *entry = (
            v,
            changed,
            if changed {
                change_at.unwrap_or(now)
            } else {
                entry.2
            },
        );
    }
    Ok(xr::Result::SUCCESS)
}

/// An action's state as the last xrSyncActions left it.
struct Reading {
    active: bool,
    value: f32,
    changed: bool,
    last_change: i64,
}

/// The state of the action `info` names, checked to be of type `ty`.
fn state_of(
    s: &Session,
    info: &xr::ActionStateGetInfo,
    ty: xr::ActionType,
) -> Result<Reading, xr::Result> {
    let a = action(info.action)?;
    if a.ty != ty {
        return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
    }
    let sub = info.subaction_path.into_raw();
    if sub != 0 && !a.subactions.contains(&sub) {
        return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
    }
    let st = s.state();
    if !st.input.attached.contains(&a.set) {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    let active = st.input.active(&a, info.action.into_raw(), sub);
    let (v, changed, last) = st
        .input
        .values
        .get(&(info.action.into_raw(), sub))
        .copied()
        .unwrap_or((0.0, false, 0));
    Ok(Reading {
        active,
        value: if active { v } else { 0.0 },
        changed: active && changed,
        last_change: last,
    })
}

/// # Safety
/// `info` and `out` as the specification requires for the xrGetActionState* functions.
unsafe fn read_state<'a, T>(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut T,
    out_ty: xr::StructureType,
    ty: xr::ActionType,
) -> Result<(Reading, &'a mut T), xr::Result> {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::ACTION_STATE_GET_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    // SAFETY: forwarded contract.
    let out = unsafe { util::output(out, out_ty)? };
    Ok((state_of(&s, info, ty)?, out))
}

/// # Safety
/// Pointers as the specification requires for xrGetActionStateBoolean.
pub(crate) unsafe fn get_action_state_boolean(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStateBoolean,
) -> XrResult {
    // SAFETY: forwarded contract.
    let (r, out) = unsafe {
        read_state(
            session,
            info,
            out,
            xr::StructureType::ACTION_STATE_BOOLEAN,
            xr::ActionType::BOOLEAN_INPUT,
        )?
    };
    out.is_active = r.active.into();
    out.current_state = (r.value > 0.5).into();
    out.changed_since_last_sync = r.changed.into();
    out.last_change_time = xr::Time::from_nanos(r.last_change);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetActionStateFloat.
pub(crate) unsafe fn get_action_state_float(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStateFloat,
) -> XrResult {
    // SAFETY: forwarded contract.
    let (r, out) = unsafe {
        read_state(
            session,
            info,
            out,
            xr::StructureType::ACTION_STATE_FLOAT,
            xr::ActionType::FLOAT_INPUT,
        )?
    };
    out.is_active = r.active.into();
    out.current_state = r.value;
    out.changed_since_last_sync = r.changed.into();
    out.last_change_time = xr::Time::from_nanos(r.last_change);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetActionStateVector2f.
pub(crate) unsafe fn get_action_state_vector2f(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStateVector2f,
) -> XrResult {
    // SAFETY: forwarded contract.
    let (r, out) = unsafe {
        read_state(
            session,
            info,
            out,
            xr::StructureType::ACTION_STATE_VECTOR2F,
            xr::ActionType::VECTOR2F_INPUT,
        )?
    };
    out.is_active = r.active.into();
    out.current_state = xr::Vector2f { x: 0.0, y: 0.0 };
    out.changed_since_last_sync = xr::FALSE;
    out.last_change_time = xr::Time::from_nanos(0);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetActionStatePose.
pub(crate) unsafe fn get_action_state_pose(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStatePose,
) -> XrResult {
    // SAFETY: forwarded contract.
    let (r, out) = unsafe {
        read_state(
            session,
            info,
            out,
            xr::StructureType::ACTION_STATE_POSE,
            xr::ActionType::POSE_INPUT,
        )?
    };
    out.is_active = r.active.into();
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrCreateActionSpace.
pub(crate) unsafe fn create_action_space(
    session: xr::Session,
    info: *const xr::ActionSpaceCreateInfo,
    out: *mut xr::Space,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::ACTION_SPACE_CREATE_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    let a = action(info.action)?;
    if a.ty != xr::ActionType::POSE_INPUT {
        return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
    }
    let sub = info.subaction_path.into_raw();
    if sub != 0 && !a.subactions.contains(&sub) {
        return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
    }
    if !util::pose_valid(&info.pose_in_action_space) {
        return Err(xr::Result::ERROR_POSE_INVALID);
    }
    let anchor = Anchor::Action {
        action: info.action.into_raw(),
        subaction: sub,
    };
    let sp = Space {
        session: s.handle,
        anchor,
        offset: space::to_pose(&info.pose_in_action_space),
    };
    // SAFETY: forwarded contract.
    unsafe { space::insert(&s, sp, out) }
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateBoundSourcesForAction.
pub(crate) unsafe fn enumerate_bound_sources(
    session: xr::Session,
    info: *const xr::BoundSourcesForActionEnumerateInfo,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::Path,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe {
        util::input(
            info,
            xr::StructureType::BOUND_SOURCES_FOR_ACTION_ENUMERATE_INFO,
        )?
    };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    let a = action(info.action)?;
    let st = s.state();
    if !st.input.attached.contains(&a.set) {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    let names: Vec<String> = st
        .input
        .bound(info.action.into_raw(), 0)
        .map(|b| format!("{}/{}", profiles::hand_path(b.hand), b.component))
        .collect();
    drop(st);
    let paths: Vec<xr::Path> = names
        .iter()
        .map(|n| s.instance.path(n).map(xr::Path::from_raw))
        .collect::<Result<_, _>>()?;
    // SAFETY: forwarded contract.
    unsafe { util::fill(capacity, count, out, &paths) }
}

/// # Safety
/// Pointers as the specification requires for xrGetInputSourceLocalizedName.
pub(crate) unsafe fn get_input_source_localized_name(
    session: xr::Session,
    info: *const xr::InputSourceLocalizedNameGetInfo,
    capacity: u32,
    count: *mut u32,
    buffer: *mut c_char,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe {
        util::input(
            info,
            xr::StructureType::INPUT_SOURCE_LOCALIZED_NAME_GET_INFO,
        )?
    };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    use xr::InputSourceLocalizedNameFlags as F;
    let which = info.which_components;
    let known =
        F::USER_PATH.into_raw() | F::INTERACTION_PROFILE.into_raw() | F::COMPONENT.into_raw();
    if which.into_raw() == 0 || which.into_raw() & !known != 0 {
        return Err(INVALID);
    }
    let name = s.instance.path_name(info.source_path.into_raw())?;
    if s.state().input.attached.is_empty() {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    let (user, component) = name.split_at(
        name.find("/input/")
            .or_else(|| name.find("/output/"))
            .ok_or(xr::Result::ERROR_PATH_UNSUPPORTED)?,
    );
    let mut parts = Vec::new();
    if which.contains(F::USER_PATH) {
        parts.push(user.trim_start_matches("/user/").replace('/', " "));
    }
    if which.contains(F::INTERACTION_PROFILE) {
        parts.push(
            s.state()
                .input
                .profile
                .map_or("none", |p| p.path.rsplit('/').next().unwrap_or(""))
                .replace('_', " "),
        );
    }
    if which.contains(F::COMPONENT) {
        parts.push(component.trim_start_matches('/').replace(['/', '_'], " "));
    }
    // SAFETY: forwarded contract.
    unsafe { util::fill_str(capacity, count, buffer, &parts.join(" ")) }
}

fn haptic_target(s: &Session, info: &xr::HapticActionInfo) -> Result<Arc<Action>, xr::Result> {
    let a = action(info.action)?;
    if a.ty != xr::ActionType::VIBRATION_OUTPUT {
        return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
    }
    let sub = info.subaction_path.into_raw();
    if sub != 0 && !a.subactions.contains(&sub) {
        return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
    }
    if !s.state().input.attached.contains(&a.set) {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    Ok(a)
}

fn record(
    s: &Session,
    info: &xr::HapticActionInfo,
    a: &Action,
    duration: i64,
    frequency: f32,
    amplitude: f32,
) -> XrResult {
    let mut st = s.state();
    if !st.life.focused() {
        return Ok(xr::Result::SESSION_NOT_FOCUSED);
    }
    let subaction = match info.subaction_path.into_raw() {
        0 => String::new(),
        p => s.instance.path_name(p)?,
    };
    let pulse = Pulse {
        frame: st.frames.frames(),
        action: a.name.clone(),
        subaction,
        duration,
        frequency,
        amplitude,
    };
    st.input.pulses.push(pulse.clone());
    drop(st);
    if let Some(path) = &s.instance.config.haptics {
        let line = serde_json::json!({
            "frame": pulse.frame, "action": pulse.action, "subaction": pulse.subaction,
            "duration_ns": pulse.duration, "frequency": pulse.frequency, "amplitude": pulse.amplitude,
        });
        let written = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .and_then(|mut f| writeln!(f, "{line}"));
        if let Err(e) = written {
            eprintln!("xr-sim: XRSIM_HAPTICS: {}: {e}", path.display());
        }
    }
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrApplyHapticFeedback.
pub(crate) unsafe fn apply_haptic_feedback(
    session: xr::Session,
    info: *const xr::HapticActionInfo,
    feedback: *const xr::HapticBaseHeader,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::HAPTIC_ACTION_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    // SAFETY: forwarded contract; the only haptic structure is XrHapticVibration.
    let v = unsafe {
        util::input(
            feedback as *const xr::HapticVibration,
            xr::StructureType::HAPTIC_VIBRATION,
        )?
    };
    // SAFETY: the chain belongs to `v`.
    unsafe { util::chain(v.next, &[])? };
    if !(0.0..=1.0).contains(&v.amplitude) || v.frequency < 0.0 || v.duration.as_nanos() < -1 {
        return Err(INVALID);
    }
    let a = haptic_target(&s, info)?;
    record(
        &s,
        info,
        &a,
        v.duration.as_nanos(),
        v.frequency,
        v.amplitude,
    )
}

/// # Safety
/// Pointers as the specification requires for xrStopHapticFeedback.
pub(crate) unsafe fn stop_haptic_feedback(
    session: xr::Session,
    info: *const xr::HapticActionInfo,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::HAPTIC_ACTION_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    let a = haptic_target(&s, info)?;
    record(&s, info, &a, 0, 0.0, 0.0)
}
