//! The host's logger and the FMU's log categories.

use std::ffi::CString;

use crate::state::{status_code, Status};

/// Log categories the FMU understands (fmi2SetDebugLogging), with their descriptions.
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    (
        "logStatusError",
        "errors: misuse of the API and failed computations",
    ),
    ("logStatusWarning", "warnings"),
    ("logCalls", "every call of the FMI API"),
];

/// Category index of errors (always logged).
pub const CAT_ERROR: usize = 0;
/// Category index of warnings.
pub const CAT_WARNING: usize = 1;
/// Category index of call traces.
pub const CAT_CALLS: usize = 2;

/// The host's logger, called as printf with format "%s" so no text is ever a format string.
pub type LogFn = unsafe extern "C" fn(
    env: *mut std::ffi::c_void,
    instance: *const std::ffi::c_char,
    status: u32,
    category: *const std::ffi::c_char,
    format: *const std::ffi::c_char,
    ...
);

/// Where log lines go.
#[derive(Clone, Debug)]
pub struct Logger {
    /// The host's callback, if any.
    pub callback: Option<LogFn>,
    /// componentEnvironment, passed back to the callback.
    pub env: *mut std::ffi::c_void,
    /// Instance name.
    pub name: CString,
    /// Which categories are on (order of [`LOG_CATEGORIES`]).
    pub enabled: [bool; 3],
}

fn c_text(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}

impl Logger {
    /// A logger with every category set to `on`.
    pub fn new(callback: Option<LogFn>, env: *mut std::ffi::c_void, name: &str, on: bool) -> Self {
        Logger {
            callback,
            env,
            name: c_text(name),
            enabled: [on; 3],
        }
    }

    /// Log `message`; errors are always logged, other categories only when enabled.
    pub fn log(&self, status: Status, category: usize, message: &str) {
        let Some(cb) = self.callback else { return };
        if category != CAT_ERROR && !self.enabled[category] {
            return;
        }
        let msg = c_text(message);
        let cat = c_text(LOG_CATEGORIES[category].0);
        // SAFETY: the callback comes from the host's fmi2CallbackFunctions; every pointer passed
        // is a valid NUL-terminated string that outlives the call, and "%s" consumes exactly the
        // one string argument given.
        unsafe {
            cb(
                self.env,
                self.name.as_ptr(),
                status_code(status),
                cat.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr(),
            )
        }
    }

    /// Whether call tracing is on (so callers can skip formatting).
    pub fn tracing(&self) -> bool {
        self.callback.is_some() && self.enabled[CAT_CALLS]
    }
}
