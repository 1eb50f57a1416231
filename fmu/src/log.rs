//! The host's logger and the FMU's log categories.

use std::ffi::CString;

use crate::state::{status_code, Status};

/// Log categories the FMU declares in `<LogCategories>` and accepts in fmi2SetDebugLogging,
/// with their descriptions: the names the FMI 2.0 standard recommends (section 2.2.4) for the
/// meanings it gives them, and `logCalls`. `logAll` stands for every other one.
pub const LOG_CATEGORIES: [(&str, &str); 8] = [
    (
        "logEvents",
        "changes of the instance's state: initialization, termination, reset, discarded steps",
    ),
    ("logStatusWarning", "calls that return fmi2Warning"),
    ("logStatusDiscard", "calls that return fmi2Discard"),
    (
        "logStatusError",
        "calls that return fmi2Error: misuse of the API and failed computations (always logged)",
    ),
    (
        "logStatusFatal",
        "calls that return fmi2Fatal: an internal error (always logged)",
    ),
    (
        "logStatusPending",
        "calls that return fmi2Pending (none: every step completes synchronously)",
    ),
    ("logAll", "every category"),
    (
        "logCalls",
        "a trace line for every fmi2 call on an instance: arguments and returned status",
    ),
];

/// Category index of events.
pub const CAT_EVENTS: usize = 0;
/// Category index of warnings.
pub const CAT_WARNING: usize = 1;
/// Category index of discards.
pub const CAT_DISCARD: usize = 2;
/// Category index of errors (always logged).
pub const CAT_ERROR: usize = 3;
/// Category index of fatal errors (always logged).
pub const CAT_FATAL: usize = 4;
/// Index of `logAll` (not a category of its own: it switches all).
pub const CAT_ALL: usize = 6;
/// Category index of call traces.
pub const CAT_CALLS: usize = 7;

/// The category of a line reporting a call's status.
pub fn status_category(s: Status) -> usize {
    match s {
        Status::Ok => CAT_EVENTS,
        Status::Warning => CAT_WARNING,
        Status::Discard => CAT_DISCARD,
        Status::Error => CAT_ERROR,
        Status::Fatal => CAT_FATAL,
    }
}

/// The host's logger, called as printf with format "%s" so no text is ever a format string.
pub type LogFn = unsafe extern "C" fn(
    env: *mut std::ffi::c_void,
    instance: *const std::ffi::c_char,
    status: u32,
    category: *const std::ffi::c_char,
    format: *const std::ffi::c_char,
    ...
);

/// The FMI 3.0 host's logger (`fmi3LogMessageCallback`): not variadic, the message is the text.
pub type Log3Fn = unsafe extern "C" fn(
    env: *mut std::ffi::c_void,
    status: u32,
    category: *const std::ffi::c_char,
    message: *const std::ffi::c_char,
);

/// Where log lines go.
#[derive(Clone, Debug)]
pub struct Logger {
    /// The host's callback, if any.
    pub callback: Option<LogFn>,
    /// The FMI 3.0 host's callback, if this is an FMI 3.0 instance (then `callback` is None).
    pub callback3: Option<Log3Fn>,
    /// componentEnvironment, passed back to the callback.
    pub env: *mut std::ffi::c_void,
    /// Instance name.
    pub name: CString,
    /// Which categories are on (order of [`LOG_CATEGORIES`]; the `logAll` entry is unused).
    pub enabled: [bool; LOG_CATEGORIES.len()],
}

fn c_text(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}

impl Logger {
    /// The logger of fmi2Instantiate: the lines that explain a status the host receives
    /// (warnings, discards, errors) are on; events and call traces follow `loggingOn`.
    pub fn new(callback: Option<LogFn>, env: *mut std::ffi::c_void, name: &str, on: bool) -> Self {
        let mut enabled = [true; LOG_CATEGORIES.len()];
        enabled[CAT_EVENTS] = on;
        enabled[CAT_CALLS] = on;
        Logger {
            callback,
            callback3: None,
            env,
            name: c_text(name),
            enabled,
        }
    }

    /// The logger of fmi3InstantiateCoSimulation: as [`Logger::new`], through the FMI 3.0
    /// callback.
    pub fn new3(
        callback: Option<Log3Fn>,
        env: *mut std::ffi::c_void,
        name: &str,
        on: bool,
    ) -> Self {
        let mut l = Logger::new(None, env, name, on);
        l.callback3 = callback;
        l
    }

    /// Switch category `i` ([`CAT_ALL`]: every category).
    pub fn switch(&mut self, i: usize, on: bool) {
        if i == CAT_ALL {
            self.enabled = [on; LOG_CATEGORIES.len()];
        } else {
            self.enabled[i] = on;
        }
    }

    /// Whether lines of `category` are written (errors and fatal errors always are: they
    /// explain a status after which the host cannot go on without knowing why).
    pub fn on(&self, category: usize) -> bool {
        (self.callback.is_some() || self.callback3.is_some())
            && (matches!(category, CAT_ERROR | CAT_FATAL) || self.enabled[category])
    }

    /// Log `message` in `category` if it is on.
    pub fn log(&self, status: Status, category: usize, message: &str) {
        if !self.on(category) {
            return;
        }
        let msg = c_text(message);
        let cat = c_text(LOG_CATEGORIES[category].0);
        if let Some(cb3) = self.callback3 {
            // SAFETY: the callback comes from fmi3InstantiateCoSimulation; both strings are valid,
            // NUL-terminated and outlive the call.
            unsafe { cb3(self.env, status_code(status), cat.as_ptr(), msg.as_ptr()) };
            return;
        }
        let Some(cb) = self.callback else { return };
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
        self.on(CAT_CALLS)
    }
}
