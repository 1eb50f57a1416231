//! The FMI 3.0 co-simulation state machine on the instance's [`Mode`]s: which call is allowed
//! in which state (FMI 3.0 section 4.2); the states' FMI 3.0 names are [`Mode::fmi3_name`].
//! Only Instantiated, Initialization Mode, Step Mode, Terminated, error and fatal occur, and a
//! discarded step stays in Step Mode (docs/fmu.md says why).

use crate::state::Mode;

/// An FMI 3.0 API function (or group), for the state table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call3 {
    /// fmi3SetDebugLogging.
    SetDebugLogging,
    /// fmi3EnterInitializationMode.
    EnterInitializationMode,
    /// fmi3ExitInitializationMode.
    ExitInitializationMode,
    /// fmi3Terminate.
    Terminate,
    /// fmi3Reset.
    Reset,
    /// fmi3Get{Float64, Int32, ...}.
    Get,
    /// fmi3Set{Float64, Int32, ...}.
    Set,
    /// fmi3GetFMUState, fmi3SerializedFMUStateSize, fmi3SerializeFMUState.
    GetFmuState,
    /// fmi3SetFMUState, fmi3FreeFMUState, fmi3DeserializeFMUState.
    SetFmuState,
    /// fmi3GetDirectionalDerivative.
    GetDirectionalDerivative,
    /// fmi3GetOutputDerivatives.
    GetOutputDerivatives,
    /// fmi3DoStep.
    DoStep,
    /// A function of a feature this FMU does not have (event mode, clocks, configuration
    /// mode, model exchange, adjoint derivatives, variable dependencies at run time).
    Unsupported,
}

impl Call3 {
    /// Whether the call is allowed in `mode`.
    pub fn allowed_in(self, mode: Mode) -> bool {
        use Mode::*;
        let get = matches!(
            mode,
            Initialization | StepComplete | StepFailed | Terminated | Error
        );
        match self {
            // After fmi3Fatal nothing is allowed (section 2.2.3).
            Call3::SetDebugLogging | Call3::Reset | Call3::GetFmuState | Call3::SetFmuState => {
                mode != Fatal
            }
            Call3::EnterInitializationMode => mode == Instantiated,
            Call3::ExitInitializationMode => mode == Initialization,
            Call3::Terminate | Call3::DoStep => matches!(mode, StepComplete | StepFailed),
            Call3::Get | Call3::GetDirectionalDerivative => get,
            Call3::Set => matches!(mode, Instantiated | Initialization | StepComplete),
            Call3::GetOutputDerivatives => {
                matches!(mode, StepComplete | StepFailed | Terminated | Error)
            }
            Call3::Unsupported => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table written out by hand (bit i: `Mode::ALL[i]` = Instantiated, Initialization,
    /// StepComplete, StepFailed, Terminated, Error, Fatal).
    #[test]
    fn state_table() {
        use Call3::*;
        let table = [
            (SetDebugLogging, 0b0111111),
            (EnterInitializationMode, 0b0000001),
            (ExitInitializationMode, 0b0000010),
            (Terminate, 0b0001100),
            (Reset, 0b0111111),
            (Get, 0b0111110),
            (Set, 0b0000111),
            (GetFmuState, 0b0111111),
            (SetFmuState, 0b0111111),
            (GetDirectionalDerivative, 0b0111110),
            (GetOutputDerivatives, 0b0111100),
            (DoStep, 0b0001100),
            (Unsupported, 0b0000000),
        ];
        for (call, bits) in table {
            for (i, m) in Mode::ALL.iter().enumerate() {
                assert_eq!(
                    call.allowed_in(*m),
                    bits & (1 << i) != 0,
                    "{call:?} in {m:?}"
                );
            }
        }
    }
}
