//! What can go wrong talking to a camera, split into the caller's mistakes (a feature request
//! the device's XML does not allow) and the device's failures (it stopped answering).

use std::ffi::CStr;

use crate::ffi;

/// Why a feature was not read or written: the request, not the device, is wrong. Each message
/// names the feature and what it allows, so an operator can correct the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    #[error("the camera has no feature '{name}'")]
    Unknown { name: String },
    #[error("'{name}' is read-only")]
    ReadOnly { name: String },
    #[error("'{name}' is not available now (the device locks it, e.g. while acquiring)")]
    Unavailable { name: String },
    #[error("'{name}' is {expected}, not {given}")]
    WrongType {
        name: String,
        expected: &'static str,
        given: String,
    },
    #[error("'{name}': {value} is outside {range}")]
    OutOfRange {
        name: String,
        value: String,
        range: String,
    },
    #[error("'{name}': '{value}' is not one of {entries}")]
    NotAnEntry {
        name: String,
        value: String,
        entries: String,
    },
}

/// A failed camera operation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Feature(#[from] FeatureError),
    /// The device or Aravis failed: the camera may be gone.
    #[error("{0}")]
    Device(String),
}

/// Takes ownership of a GError Aravis set, answering its message.
///
/// # Safety
/// `error` is null or a GError Aravis allocated and nobody else frees.
pub(crate) unsafe fn take(error: *mut ffi::GError) -> Option<String> {
    if error.is_null() {
        return None;
    }
    // SAFETY: a GError Aravis set has a NUL-terminated message (or none) and is ours to free.
    unsafe {
        let message = if (*error).message.is_null() {
            "unknown Aravis error".to_owned()
        } else {
            CStr::from_ptr((*error).message)
                .to_string_lossy()
                .into_owned()
        };
        ffi::g_error_free(error);
        Some(message)
    }
}

/// Runs an Aravis call that reports through a `GError**`, turning a set error into `Err`.
pub(crate) fn checked<T>(call: impl FnOnce(*mut *mut ffi::GError) -> T) -> Result<T, String> {
    let mut error: *mut ffi::GError = std::ptr::null_mut();
    let value = call(&mut error);
    // SAFETY: `error` was set (or left null) by the call just made, and is not used again.
    match unsafe { take(error) } {
        Some(message) => Err(message),
        None => Ok(value),
    }
}

/// An owned copy of a C string Aravis keeps, or `None` for a null pointer.
///
/// # Safety
/// `text` is null or NUL-terminated and valid for the duration of the call.
pub(crate) unsafe fn string(text: *const std::ffi::c_char) -> Option<String> {
    if text.is_null() {
        None
    } else {
        // SAFETY: the caller's contract.
        Some(
            unsafe { CStr::from_ptr(text) }
                .to_string_lossy()
                .into_owned(),
        )
    }
}
