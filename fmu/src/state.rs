//! The FMI 2.0 co-simulation state machine: statuses, the instance's modes, the API calls and
//! the state table that says which call is allowed in which mode; [`CallError`], how a call fails.

/// FMI 2.0 status, as an enum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// fmi2OK.
    Ok,
    /// fmi2Warning.
    Warning,
    /// fmi2Discard.
    Discard,
    /// fmi2Error.
    Error,
    /// fmi2Fatal.
    Fatal,
}

/// The numeric fmi2Status of a [`Status`].
pub fn status_code(s: Status) -> u32 {
    match s {
        Status::Ok => 0,
        Status::Warning => 1,
        Status::Discard => 2,
        Status::Error => 3,
        Status::Fatal => 4,
    }
}

/// A failed FMI call: its status and the message to log.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct CallError {
    /// Error or Fatal.
    pub status: Status,
    /// What went wrong.
    pub message: String,
}

impl CallError {
    /// A failure with status Error.
    pub fn new(message: impl Into<String>) -> CallError {
        CallError {
            status: Status::Error,
            message: message.into(),
        }
    }
}

/// `Err(CallError)` with status Error.
pub fn error<T>(message: impl Into<String>) -> Result<T, CallError> {
    Err(CallError::new(message))
}

/// The states of the FMI 2.0 co-simulation state machine this FMU can be in (it never returns
/// fmi2Pending, so stepInProgress and stepCanceled do not occur).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// After fmi2Instantiate or fmi2Reset.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    Initialization,
    /// Ready for fmi2DoStep.
    StepComplete,
    /// A step returned fmi2Discard.
    StepFailed,
    /// After fmi2Terminate.
    Terminated,
    /// After a call returned fmi2Error.
    Error,
    /// After a call returned fmi2Fatal.
    Fatal,
}

impl Mode {
    pub(crate) fn bit(self) -> u8 {
        1 << (self as u8)
    }

    /// The mode of a serialized byte.
    pub fn from_u8(b: u8) -> Option<Mode> {
        use Mode::*;
        [
            Instantiated,
            Initialization,
            StepComplete,
            StepFailed,
            Terminated,
            Error,
            Fatal,
        ]
        .get(b as usize)
        .copied()
    }
}

/// An API function, for the state table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Call {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    FreeInstance,
    Get,
    Set,
    GetFmuState,
    SetFmuState,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    GetDirectionalDerivative,
    DoStep,
    CancelStep,
    GetStatus,
}

impl Call {
    /// Modes in which the standard allows the call (FMI 2.0, section 4.2.4, state table).
    fn allowed(self) -> u8 {
        use Mode::*;
        let set = |m: &[Mode]| m.iter().fold(0u8, |a, m| a | m.bit());
        let all = set(&[
            Instantiated,
            Initialization,
            StepComplete,
            StepFailed,
            Terminated,
            Error,
        ]);
        match self {
            Call::SetDebugLogging | Call::Reset | Call::FreeInstance => all,
            Call::GetFmuState | Call::SetFmuState => all,
            Call::SetupExperiment | Call::EnterInitializationMode => set(&[Instantiated]),
            Call::ExitInitializationMode => set(&[Initialization]),
            Call::Terminate => set(&[StepComplete, StepFailed]),
            Call::Get | Call::GetDirectionalDerivative => {
                set(&[Initialization, StepComplete, StepFailed, Terminated, Error])
            }
            Call::Set | Call::SetRealInputDerivatives => {
                set(&[Instantiated, Initialization, StepComplete])
            }
            Call::GetRealOutputDerivatives => set(&[StepComplete, StepFailed, Terminated, Error]),
            Call::DoStep => set(&[StepComplete]),
            Call::CancelStep => 0,
            Call::GetStatus => set(&[StepComplete, StepFailed, Terminated]),
        }
    }

    /// Whether the standard allows this call in `mode`.
    pub fn allowed_in(self, mode: Mode) -> bool {
        self.allowed() & mode.bit() != 0
    }
}
