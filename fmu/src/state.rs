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
    /// Every mode, in the order of its serialized byte (`mode as u8`).
    pub const ALL: [Mode; 7] = [
        Mode::Instantiated,
        Mode::Initialization,
        Mode::StepComplete,
        Mode::StepFailed,
        Mode::Terminated,
        Mode::Error,
        Mode::Fatal,
    ];

    pub(crate) const fn bit(self) -> u8 {
        1 << (self as u8)
    }

    /// The mode of a serialized byte.
    pub fn from_u8(b: u8) -> Option<Mode> {
        Mode::ALL.get(b as usize).copied()
    }

    /// The FMI 3.0 name of the state this mode stands for, for log lines of FMI 3.0 instances
    /// (the FMI 3.0 state table on these modes is [`crate::fmi3::state`]).
    pub fn fmi3_name(self) -> &'static str {
        match self {
            Mode::Instantiated => "Instantiated",
            Mode::Initialization => "Initialization Mode",
            Mode::StepComplete => "Step Mode",
            Mode::StepFailed => "Step Mode (after fmi3Discard)",
            Mode::Terminated => "Terminated",
            Mode::Error => "the error state (after fmi3Error)",
            Mode::Fatal => "the fatal state (after fmi3Fatal)",
        }
    }
}

/// The set of `modes` as a bit mask of [`Mode::bit`].
const fn modes(modes: &[Mode]) -> u8 {
    let mut set = 0;
    let mut i = 0;
    while i < modes.len() {
        set |= modes[i].bit();
        i += 1;
    }
    set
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
    const fn allowed(self) -> u8 {
        use Mode::*;
        // After fmi2Fatal nothing is allowed; every other mode admits these calls.
        const ANY: u8 = modes(&Mode::ALL) & !Fatal.bit();
        const GET: u8 = modes(&[Initialization, StepComplete, StepFailed, Terminated, Error]);
        const SET: u8 = modes(&[Instantiated, Initialization, StepComplete]);
        match self {
            Call::SetDebugLogging | Call::Reset | Call::FreeInstance => ANY,
            Call::GetFmuState | Call::SetFmuState => ANY,
            Call::SetupExperiment | Call::EnterInitializationMode => modes(&[Instantiated]),
            Call::ExitInitializationMode => modes(&[Initialization]),
            Call::Terminate => modes(&[StepComplete, StepFailed]),
            Call::Get | Call::GetDirectionalDerivative => GET,
            Call::Set | Call::SetRealInputDerivatives => SET,
            Call::GetRealOutputDerivatives => modes(&[StepComplete, StepFailed, Terminated, Error]),
            Call::DoStep => modes(&[StepComplete]),
            Call::CancelStep => 0,
            Call::GetStatus => modes(&[StepComplete, StepFailed, Terminated]),
        }
    }

    /// Whether the standard allows this call in `mode`.
    pub fn allowed_in(self, mode: Mode) -> bool {
        self.allowed() & mode.bit() != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_round_trip_through_their_byte() {
        for (i, m) in Mode::ALL.iter().enumerate() {
            assert_eq!(*m as usize, i);
            assert_eq!(Mode::from_u8(i as u8), Some(*m));
        }
        assert_eq!(Mode::from_u8(7), None);
        assert_eq!(Mode::from_u8(255), None);
    }

    /// The table as it stood before it was folded onto `Mode::ALL` (bit i: `Mode::ALL[i]`).
    #[test]
    fn state_table_is_unchanged() {
        use Call::*;
        let table = [
            (SetDebugLogging, 0b0111111),
            (SetupExperiment, 0b0000001),
            (EnterInitializationMode, 0b0000001),
            (ExitInitializationMode, 0b0000010),
            (Terminate, 0b0001100),
            (Reset, 0b0111111),
            (FreeInstance, 0b0111111),
            (Get, 0b0111110),
            (Set, 0b0000111),
            (GetFmuState, 0b0111111),
            (SetFmuState, 0b0111111),
            (SetRealInputDerivatives, 0b0000111),
            (GetRealOutputDerivatives, 0b0111100),
            (GetDirectionalDerivative, 0b0111110),
            (DoStep, 0b0000100),
            (CancelStep, 0b0000000),
            (GetStatus, 0b0011100),
        ];
        for (call, bits) in table {
            assert_eq!(call.allowed(), bits, "{call:?}");
            for m in Mode::ALL {
                assert_eq!(call.allowed_in(m), bits & m.bit() != 0, "{call:?} in {m:?}");
            }
        }
    }
}
