//! The handle table: every OpenXR handle this runtime gives out is a key here.
//!
//! The table's lock is held only to look up, insert or remove an entry: callers
//! get an `Arc` of the object and work on it with the table unlocked, so no call
//! into the application or the Vulkan driver ever happens under this lock.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, LazyLock, Mutex, MutexGuard};

use openxr_sys as xr;

use crate::actions::{Action, ActionSet};
use crate::instance::Instance;
use crate::session::Session;
use crate::space::Space;
use crate::swapchain::Swapchain;

/// One object behind a handle.
#[derive(Clone)]
pub(crate) enum Object {
    Instance(Arc<Instance>),
    Session(Arc<Session>),
    Space(Arc<Space>),
    Swapchain(Arc<Swapchain>),
    ActionSet(Arc<ActionSet>),
    Action(Arc<Action>),
}

struct Entry {
    object: Object,
    /// The handles this object dies with (its instance, session, action set).
    owners: Vec<u64>,
}

static TABLE: LazyLock<Mutex<HashMap<u64, Entry>>> = LazyLock::new(Mutex::default);
/// Handles start at an odd, recognisable value and never repeat, so a stale
/// handle is never mistaken for a live one.
static NEXT: AtomicU64 = AtomicU64::new(0x5853_0000_0000_0001);

fn table() -> MutexGuard<'static, HashMap<u64, Entry>> {
    // A panic elsewhere never leaves the map half-changed (every change is one
    // insert or remove), so a poisoned lock is still consistent.
    TABLE.lock().unwrap_or_else(|e| e.into_inner())
}

/// An object type that lives behind a handle.
pub(crate) trait Kind: Sized {
    fn wrap(this: Arc<Self>) -> Object;
    fn unwrap(object: &Object) -> Option<Arc<Self>>;
}

macro_rules! kind {
    ($ty:ty, $variant:ident) => {
        impl Kind for $ty {
            fn wrap(this: Arc<Self>) -> Object {
                Object::$variant(this)
            }
            fn unwrap(object: &Object) -> Option<Arc<Self>> {
                match object {
                    Object::$variant(x) => Some(x.clone()),
                    _ => None,
                }
            }
        }
    };
}
kind!(Instance, Instance);
kind!(Session, Session);
kind!(Space, Space);
kind!(Swapchain, Swapchain);
kind!(ActionSet, ActionSet);
kind!(Action, Action);

/// A fresh handle value (not yet in the table).
pub(crate) fn fresh() -> u64 {
    NEXT.fetch_add(2, Ordering::Relaxed)
}

/// Puts `object` under `handle`, owned by `owners` (destroying an owner destroys it).
pub(crate) fn insert<T: Kind>(handle: u64, object: Arc<T>, owners: &[u64]) {
    table().insert(
        handle,
        Entry {
            object: T::wrap(object),
            owners: owners.to_vec(),
        },
    );
}

/// The object of kind `T` under `handle`, or XR_ERROR_HANDLE_INVALID.
pub(crate) fn get<T: Kind>(handle: u64) -> Result<Arc<T>, xr::Result> {
    table()
        .get(&handle)
        .and_then(|e| T::unwrap(&e.object))
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)
}

/// Removes `handle` (which must be of kind `T`) and everything it owns; returns
/// the removed objects so the caller drops them with the table unlocked.
pub(crate) fn remove<T: Kind>(handle: u64) -> Result<Vec<Object>, xr::Result> {
    let mut map = table();
    match map.get(&handle) {
        Some(e) if T::unwrap(&e.object).is_some() => {}
        _ => return Err(xr::Result::ERROR_HANDLE_INVALID),
    }
    let doomed: Vec<u64> = map
        .iter()
        .filter(|(h, e)| **h == handle || e.owners.contains(&handle))
        .map(|(h, _)| *h)
        .collect();
    Ok(doomed
        .into_iter()
        .filter_map(|h| map.remove(&h))
        .map(|e| e.object)
        .collect())
}

/// All live objects of kind `T` owned by `owner`.
pub(crate) fn owned_by<T: Kind>(owner: u64) -> Vec<(u64, Arc<T>)> {
    table()
        .iter()
        .filter(|(_, e)| e.owners.contains(&owner))
        .filter_map(|(h, e)| T::unwrap(&e.object).map(|o| (*h, o)))
        .collect()
}
