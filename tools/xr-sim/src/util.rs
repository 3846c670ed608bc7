//! Checks and copies at the API boundary: structure types, next chains, the
//! two-call idiom, strings.

use std::ffi::{c_char, c_void, CStr};

use openxr_sys as xr;

/// What an entry point returns inside the runtime: `Ok` a success code, `Err` an error code.
pub(crate) type XrResult = Result<xr::Result, xr::Result>;

/// Shorthand for a failed check.
pub(crate) const INVALID: xr::Result = xr::Result::ERROR_VALIDATION_FAILURE;

/// Longest next chain walked before the chain is taken for a loop.
const MAX_CHAIN: usize = 32;

/// Reads an input structure, checking that it is non-null and of type `ty`.
///
/// # Safety
/// `ptr` is null or points to a readable structure that begins with an
/// `XrStructureType` and a next pointer, of at least `size_of::<T>()` bytes when
/// its type is `ty`.
pub(crate) unsafe fn input<'a, T>(
    ptr: *const T,
    ty: xr::StructureType,
) -> Result<&'a T, xr::Result> {
    if ptr.is_null() {
        return Err(INVALID);
    }
    // SAFETY: non-null, and every OpenXR structure begins with the base header.
    let base = unsafe { &*(ptr as *const xr::BaseInStructure) };
    if base.ty != ty {
        return Err(INVALID);
    }
    // SAFETY: the type matches, so the caller's contract says `ptr` is a whole `T`.
    Ok(unsafe { &*ptr })
}

/// Checks an output structure the application prepared: non-null and of type `ty`.
///
/// # Safety
/// As [`input`], and the structure is writable.
pub(crate) unsafe fn output<'a, T>(
    ptr: *mut T,
    ty: xr::StructureType,
) -> Result<&'a mut T, xr::Result> {
    if ptr.is_null() {
        return Err(INVALID);
    }
    // SAFETY: non-null, and every OpenXR structure begins with the base header.
    let base = unsafe { &*(ptr as *const xr::BaseInStructure) };
    if base.ty != ty {
        return Err(INVALID);
    }
    // SAFETY: the type matches, so the caller's contract says `ptr` is a whole, writable `T`.
    Ok(unsafe { &mut *ptr })
}

/// Walks a next chain: every structure in it must be of one of the `allowed`
/// types (this runtime is stricter than the specification, which lets
/// runtimes ignore unknown structures). Returns the structures found.
///
/// # Safety
/// `next` is null or the head of a chain of readable OpenXR structures.
pub(crate) unsafe fn chain(
    next: *const c_void,
    allowed: &[xr::StructureType],
) -> Result<Vec<(xr::StructureType, *const c_void)>, xr::Result> {
    let mut found = Vec::new();
    let mut at = next as *const xr::BaseInStructure;
    while !at.is_null() {
        if found.len() == MAX_CHAIN {
            return Err(INVALID);
        }
        // SAFETY: the caller promises a chain of readable structures.
        let base = unsafe { &*at };
        if !allowed.contains(&base.ty) {
            return Err(INVALID);
        }
        found.push((base.ty, at as *const c_void));
        at = base.next;
    }
    Ok(found)
}

/// Checks the application's output count pointer and capacity for the two-call
/// idiom; returns `Some(())` when items should be written, `None` when only the
/// count was asked for.
///
/// # Safety
/// `count_out` is null or writable.
pub(crate) unsafe fn two_call(
    capacity: u32,
    count_out: *mut u32,
    len: usize,
) -> Result<bool, xr::Result> {
    if count_out.is_null() {
        return Err(INVALID);
    }
    let len = u32::try_from(len).map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)?;
    // SAFETY: checked non-null; the caller promises it is writable.
    unsafe { *count_out = len };
    if capacity == 0 {
        return Ok(false);
    }
    if capacity < len {
        return Err(xr::Result::ERROR_SIZE_INSUFFICIENT);
    }
    Ok(true)
}

/// The two-call idiom for plain values (no structure type).
///
/// # Safety
/// `count_out` is null or writable; `items` is null or has room for `capacity` values.
pub(crate) unsafe fn fill<T: Copy>(
    capacity: u32,
    count_out: *mut u32,
    items: *mut T,
    src: &[T],
) -> XrResult {
    // SAFETY: forwarded contract.
    if unsafe { two_call(capacity, count_out, src.len())? } {
        if items.is_null() {
            return Err(INVALID);
        }
        // SAFETY: the caller gave room for `capacity` ≥ `src.len()` values.
        unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), items, src.len()) };
    }
    Ok(xr::Result::SUCCESS)
}

/// The two-call idiom for structures the application typed: each element must
/// have type `ty`; `write` fills one element (keeping its `ty` and `next`).
///
/// # Safety
/// `count_out` is null or writable; `items` is null or points to `capacity`
/// writable structures of type `T`.
pub(crate) unsafe fn fill_typed<T>(
    capacity: u32,
    count_out: *mut u32,
    items: *mut T,
    ty: xr::StructureType,
    len: usize,
    mut write: impl FnMut(usize, &mut T),
) -> XrResult {
    // SAFETY: forwarded contract.
    if unsafe { two_call(capacity, count_out, len)? } {
        if items.is_null() {
            return Err(INVALID);
        }
        for i in 0..len {
            // SAFETY: `i < len ≤ capacity` elements of `T` are writable.
            let item = unsafe { output(items.add(i), ty)? };
            write(i, item);
        }
    }
    Ok(xr::Result::SUCCESS)
}

/// The two-call idiom for a string (the count includes the terminating NUL).
///
/// # Safety
/// `count_out` is null or writable; `buffer` is null or has room for `capacity` chars.
pub(crate) unsafe fn fill_str(
    capacity: u32,
    count_out: *mut u32,
    buffer: *mut c_char,
    s: &str,
) -> XrResult {
    let mut bytes: Vec<c_char> = s.bytes().map(|b| b as c_char).collect();
    bytes.push(0);
    // SAFETY: forwarded contract.
    unsafe { fill(capacity, count_out, buffer, &bytes) }
}

/// Copies `s` into a fixed-size, NUL-terminated char array (truncating).
pub(crate) fn put_str(dst: &mut [c_char], s: &str) {
    let n = s.len().min(dst.len() - 1);
    for (d, b) in dst.iter_mut().zip(s.bytes().take(n)) {
        *d = b as c_char;
    }
    dst[n] = 0;
}

/// A NUL-terminated UTF-8 string the application passed.
///
/// # Safety
/// `ptr` is null or a NUL-terminated string.
pub(crate) unsafe fn c_str<'a>(ptr: *const c_char) -> Result<&'a str, xr::Result> {
    if ptr.is_null() {
        return Err(INVALID);
    }
    // SAFETY: the caller promises a NUL-terminated string.
    unsafe { CStr::from_ptr(ptr) }.to_str().map_err(|_| INVALID)
}

/// A fixed-size char array that must hold a NUL within its length.
pub(crate) fn fixed_str(src: &[c_char]) -> Result<String, xr::Result> {
    let end = src.iter().position(|&c| c == 0).ok_or(INVALID)?;
    let bytes: Vec<u8> = src[..end].iter().map(|&c| c as u8).collect();
    String::from_utf8(bytes).map_err(|_| INVALID)
}

/// Writes `value` through an output pointer the application passed.
///
/// # Safety
/// `ptr` is null or writable.
pub(crate) unsafe fn put<T>(ptr: *mut T, value: T) -> Result<(), xr::Result> {
    if ptr.is_null() {
        return Err(INVALID);
    }
    // SAFETY: non-null; the caller promises it is writable.
    unsafe { ptr.write(value) };
    Ok(())
}

/// A slice the application passed as pointer and count.
///
/// # Safety
/// When `count > 0`, `ptr` is null or points to `count` readable values.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, count: u32) -> Result<&'a [T], xr::Result> {
    if count == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(INVALID);
    }
    // SAFETY: non-null with `count` readable values by the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, count as usize) })
}

/// A quaternion is a rotation when its length is 1 within 1e-3.
pub(crate) fn pose_valid(pose: &xr::Posef) -> bool {
    let q = pose.orientation;
    let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    (n - 1.0).abs() <= 1e-3
        && [pose.position.x, pose.position.y, pose.position.z]
            .iter()
            .all(|v| v.is_finite())
}
