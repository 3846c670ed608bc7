//! Reference spaces (VIEW, LOCAL, STAGE), action spaces, xrLocateSpace and xrLocateViews.

use std::sync::Arc;

use glam::{Quat, Vec3};
use openxr_sys as xr;
use xr::Handle;

use crate::instance::{HALF_IPD, LEFT_FOV};
use crate::poses::Pose;
use crate::registry;
use crate::session::{self, Session, State};
use crate::util::{self, XrResult, INVALID};

/// What a space is attached to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Anchor {
    Reference(xr::ReferenceSpaceType),
    Action { action: u64, subaction: u64 },
}

/// An XrSpace.
pub(crate) struct Space {
    pub session: u64,
    pub anchor: Anchor,
    /// `anchor_from_space`.
    pub offset: Pose,
}

const REFERENCE_SPACES: [xr::ReferenceSpaceType; 3] = [
    xr::ReferenceSpaceType::VIEW,
    xr::ReferenceSpaceType::LOCAL,
    xr::ReferenceSpaceType::STAGE,
];

pub(crate) fn to_pose(p: &xr::Posef) -> Pose {
    let q = p.orientation;
    Pose {
        q: Quat::from_xyzw(q.x, q.y, q.z, q.w).normalize(),
        p: Vec3::new(p.position.x, p.position.y, p.position.z),
    }
}

pub(crate) fn from_pose(p: &Pose) -> xr::Posef {
    xr::Posef {
        orientation: xr::Quaternionf {
            x: p.q.x,
            y: p.q.y,
            z: p.q.z,
            w: p.q.w,
        },
        position: xr::Vector3f {
            x: p.p.x,
            y: p.p.y,
            z: p.p.z,
        },
    }
}

fn get(space: xr::Space) -> Result<Arc<Space>, xr::Result> {
    registry::get::<Space>(space.into_raw())
}

/// `stage_from_space` at display time `t`, `None` while untracked.
pub(crate) fn stage_from(s: &Session, st: &State, space: &Space, t: i64) -> Option<Pose> {
    let devices = s.devices_at(st, t);
    let anchor = match space.anchor {
        Anchor::Reference(xr::ReferenceSpaceType::STAGE) => Some(Pose::IDENTITY),
        Anchor::Reference(xr::ReferenceSpaceType::LOCAL) => Some(s.stage_from_local),
        Anchor::Reference(_) => devices.head,
        Anchor::Action { action, subaction } => {
            st.input.pose(&s.instance, action, subaction, &devices)
        }
    }?;
    Some(anchor.mul(&space.offset))
}

/// # Safety
/// Pointers as the specification requires for xrEnumerateReferenceSpaces.
pub(crate) unsafe fn enumerate_reference_spaces(
    session: xr::Session,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::ReferenceSpaceType,
) -> XrResult {
    session::get(session)?;
    // SAFETY: forwarded contract.
    unsafe { util::fill(capacity, count, out, &REFERENCE_SPACES) }
}

/// # Safety
/// Pointers as the specification requires for xrCreateReferenceSpace.
pub(crate) unsafe fn create_reference_space(
    session: xr::Session,
    info: *const xr::ReferenceSpaceCreateInfo,
    out: *mut xr::Space,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::REFERENCE_SPACE_CREATE_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    if !REFERENCE_SPACES.contains(&info.reference_space_type) {
        return Err(xr::Result::ERROR_REFERENCE_SPACE_UNSUPPORTED);
    }
    if !util::pose_valid(&info.pose_in_reference_space) {
        return Err(xr::Result::ERROR_POSE_INVALID);
    }
    let space = Space {
        session: s.handle,
        anchor: Anchor::Reference(info.reference_space_type),
        offset: to_pose(&info.pose_in_reference_space),
    };
    // SAFETY: forwarded contract.
    unsafe { insert(&s, space, out) }
}

/// # Safety
/// `out` is null or writable.
pub(crate) unsafe fn insert(s: &Session, space: Space, out: *mut xr::Space) -> XrResult {
    if out.is_null() {
        return Err(INVALID);
    }
    let handle = registry::fresh();
    registry::insert(handle, Arc::new(space), &[s.handle, s.instance.handle]);
    // SAFETY: checked non-null; writable by contract.
    unsafe { out.write(xr::Space::from_raw(handle)) };
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// None beyond a handle value.
pub(crate) unsafe fn destroy_space(space: xr::Space) -> XrResult {
    drop(registry::remove::<Space>(space.into_raw())?);
    Ok(xr::Result::SUCCESS)
}

/// # Safety
/// Pointers as the specification requires for xrGetReferenceSpaceBoundsRect.
pub(crate) unsafe fn get_reference_space_bounds_rect(
    session: xr::Session,
    ty: xr::ReferenceSpaceType,
    out: *mut xr::Extent2Df,
) -> XrResult {
    session::get(session)?;
    if !REFERENCE_SPACES.contains(&ty) {
        return Err(xr::Result::ERROR_REFERENCE_SPACE_UNSUPPORTED);
    }
    let (bounds, code) = match ty {
        xr::ReferenceSpaceType::STAGE => (
            xr::Extent2Df {
                width: 3.0,
                height: 3.0,
            },
            xr::Result::SUCCESS,
        ),
        _ => (
            xr::Extent2Df {
                width: 0.0,
                height: 0.0,
            },
            xr::Result::SPACE_BOUNDS_UNAVAILABLE,
        ),
    };
    // SAFETY: forwarded contract.
    unsafe { util::put(out, bounds)? };
    Ok(code)
}

/// Both spaces' session, checked to be the same live one.
fn session_of(space: &Space, base: &Space) -> Result<Arc<Session>, xr::Result> {
    if space.session != base.session {
        return Err(INVALID);
    }
    registry::get::<Session>(space.session)
}

fn check_time(t: xr::Time) -> Result<i64, xr::Result> {
    match t.as_nanos() {
        t if t > 0 => Ok(t),
        _ => Err(xr::Result::ERROR_TIME_INVALID),
    }
}

fn tracked() -> xr::SpaceLocationFlags {
    xr::SpaceLocationFlags::ORIENTATION_VALID
        | xr::SpaceLocationFlags::POSITION_VALID
        | xr::SpaceLocationFlags::ORIENTATION_TRACKED
        | xr::SpaceLocationFlags::POSITION_TRACKED
}

/// # Safety
/// Pointers as the specification requires for xrLocateSpace.
pub(crate) unsafe fn locate_space(
    space: xr::Space,
    base: xr::Space,
    time: xr::Time,
    out: *mut xr::SpaceLocation,
) -> XrResult {
    let (space, base) = (get(space)?, get(base)?);
    let s = session_of(&space, &base)?;
    let t = check_time(time)?;
    // SAFETY: forwarded contract.
    let out = unsafe { util::output(out, xr::StructureType::SPACE_LOCATION)? };
    // SAFETY: the chain belongs to `out`.
    let chain = unsafe { util::chain(out.next, &[xr::StructureType::SPACE_VELOCITY])? };
    let st = s.state();
    let located = stage_from(&s, &st, &base, t).zip(stage_from(&s, &st, &space, t));
    drop(st);
    match located {
        Some((stage_from_base, stage_from_space)) => {
            out.location_flags = tracked();
            out.pose = from_pose(&stage_from_base.inverse().mul(&stage_from_space));
        }
        None => {
            out.location_flags = xr::SpaceLocationFlags::EMPTY;
            out.pose = from_pose(&Pose::IDENTITY);
        }
    }
    for (_, v) in chain {
        // SAFETY: the chain walk checked the type; output chains are writable.
        let v = unsafe { &mut *(v as *mut xr::SpaceVelocity) };
        v.velocity_flags = xr::SpaceVelocityFlags::EMPTY;
        v.linear_velocity = xr::Vector3f::default();
        v.angular_velocity = xr::Vector3f::default();
    }
    Ok(xr::Result::SUCCESS)
}

/// The field of view of eye 0 (left) or 1 (right).
pub(crate) fn eye_fov(eye: usize) -> xr::Fovf {
    match eye {
        0 => LEFT_FOV,
        _ => xr::Fovf {
            angle_left: -LEFT_FOV.angle_right,
            angle_right: -LEFT_FOV.angle_left,
            ..LEFT_FOV
        },
    }
}

/// # Safety
/// Pointers as the specification requires for xrLocateViews.
pub(crate) unsafe fn locate_views(
    session: xr::Session,
    info: *const xr::ViewLocateInfo,
    view_state: *mut xr::ViewState,
    capacity: u32,
    count: *mut u32,
    views: *mut xr::View,
) -> XrResult {
    let s = session::get(session)?;
    // SAFETY: forwarded contract.
    let info = unsafe { util::input(info, xr::StructureType::VIEW_LOCATE_INFO)? };
    // SAFETY: the chain belongs to `info`.
    unsafe { util::chain(info.next, &[])? };
    if info.view_configuration_type != xr::ViewConfigurationType::PRIMARY_STEREO {
        return Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED);
    }
    let base = get(info.space)?;
    if base.session != s.handle {
        return Err(INVALID);
    }
    let t = check_time(info.display_time)?;
    // SAFETY: forwarded contract.
    let view_state = unsafe { util::output(view_state, xr::StructureType::VIEW_STATE)? };
    // SAFETY: the chain belongs to `view_state`.
    unsafe { util::chain(view_state.next, &[])? };
    let st = s.state();
    let head = stage_from(&s, &st, &base, t).zip(s.devices_at(&st, t).head);
    drop(st);
    let base_from_head = head
        .map(|(stage_from_base, stage_from_head)| stage_from_base.inverse().mul(&stage_from_head));
    view_state.view_state_flags = match base_from_head {
        Some(_) => xr::ViewStateFlags::from_raw(tracked().into_raw()),
        None => xr::ViewStateFlags::EMPTY,
    };
    let base_from_head = base_from_head.unwrap_or(Pose::IDENTITY);
    // SAFETY: forwarded contract.
    unsafe {
        util::fill_typed(
            capacity,
            count,
            views,
            xr::StructureType::VIEW,
            2,
            |eye, v| {
                let x = if eye == 0 { -HALF_IPD } else { HALF_IPD };
                let head_from_eye = Pose {
                    q: Quat::IDENTITY,
                    p: Vec3::new(x, 0.0, 0.0),
                };
                v.pose = from_pose(&base_from_head.mul(&head_from_eye));
                v.fov = eye_fov(eye);
            },
        )
    }
}
