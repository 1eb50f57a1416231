//! The fmi3 exports of features this FMU does not have (event mode, configuration mode, clocks,
//! scheduled execution, adjoint derivatives, run-time dependency queries, model exchange): each
//! returns fmi3Error with a log line that says why, allowed in no state.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use fmi_sys::fmi3::*;

use crate::fmi3::call::with;
use crate::fmi3::state::Call3;
use crate::instance::error;

/// Why event-mode functions are refused.
const NO_EVENT_MODE: &str = "this FMU has no event mode (hasEventMode=\"false\"): in \
     co-simulation it goes from Initialization Mode straight to Step Mode";
/// Why clock functions are refused.
const NO_CLOCKS: &str = "this FMU has no clocks";
/// Why model exchange functions are refused.
const NOT_ME: &str =
    "this FMU is co-simulation only (its modelDescription has no <ModelExchange> element)";
/// Why configuration mode functions are refused.
const NO_CONFIGURATION: &str = "this FMU has no structural parameters, so no Configuration Mode";
/// Why scheduled execution functions are refused.
const NOT_SE: &str =
    "this FMU is co-simulation only (its modelDescription has no <ScheduledExecution> element)";
/// Why adjoint derivatives are refused.
const NO_ADJOINT: &str =
    "providesAdjointDerivatives is false (directional derivatives are provided)";
/// Why run-time dependency queries are refused.
const NO_DEPENDENCIES: &str = "providesPerElementDependencies is false: the dependencies are \
     those of the <ModelStructure> in modelDescription.xml";

/// Functions of a feature this FMU does not have: fmi3Error, logged with `why`. One line each:
/// `name(argument types after the instance): typedef = why;`.
macro_rules! unsupported {
    ($($name:ident $(($($arg:ty),*))? : $ty:ident = $why:expr;)*) => {$(
        #[doc = concat!(
            stringify!($name),
            ": fmi3Error with a log line (a feature this FMU does not have)."
        )]
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: fmi3Instance $($(, _: $arg)*)?) -> fmi3Status {
            unsafe {
                with(instance, stringify!($name), Call3::Unsupported, |_| {
                    error(format!("not supported: {}", $why))
                })
            }
        }
        const _: $ty = Some($name);
    )*};
}

unsupported! {
    fmi3EnterEventMode: fmi3EnterEventModeTYPE = NO_EVENT_MODE;
    fmi3EnterStepMode: fmi3EnterStepModeTYPE = NO_EVENT_MODE;
    fmi3EvaluateDiscreteStates: fmi3EvaluateDiscreteStatesTYPE = NO_EVENT_MODE;
    fmi3UpdateDiscreteStates(
        *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean,
        *mut fmi3Float64
    ): fmi3UpdateDiscreteStatesTYPE = NO_EVENT_MODE;
    fmi3EnterConfigurationMode: fmi3EnterConfigurationModeTYPE = NO_CONFIGURATION;
    fmi3ExitConfigurationMode: fmi3ExitConfigurationModeTYPE = NO_CONFIGURATION;
    fmi3GetClock(*const fmi3ValueReference, usize, *mut fmi3Clock): fmi3GetClockTYPE = NO_CLOCKS;
    fmi3SetClock(*const fmi3ValueReference, usize, *const fmi3Clock): fmi3SetClockTYPE = NO_CLOCKS;
    fmi3GetIntervalDecimal(
        *const fmi3ValueReference, usize, *mut fmi3Float64, *mut fmi3IntervalQualifier
    ): fmi3GetIntervalDecimalTYPE = NO_CLOCKS;
    fmi3GetIntervalFraction(
        *const fmi3ValueReference, usize, *mut fmi3UInt64, *mut fmi3UInt64,
        *mut fmi3IntervalQualifier
    ): fmi3GetIntervalFractionTYPE = NO_CLOCKS;
    fmi3GetShiftDecimal(*const fmi3ValueReference, usize, *mut fmi3Float64)
        : fmi3GetShiftDecimalTYPE = NO_CLOCKS;
    fmi3GetShiftFraction(*const fmi3ValueReference, usize, *mut fmi3UInt64, *mut fmi3UInt64)
        : fmi3GetShiftFractionTYPE = NO_CLOCKS;
    fmi3SetIntervalDecimal(*const fmi3ValueReference, usize, *const fmi3Float64)
        : fmi3SetIntervalDecimalTYPE = NO_CLOCKS;
    fmi3SetIntervalFraction(
        *const fmi3ValueReference, usize, *const fmi3UInt64, *const fmi3UInt64
    ): fmi3SetIntervalFractionTYPE = NO_CLOCKS;
    fmi3SetShiftDecimal(*const fmi3ValueReference, usize, *const fmi3Float64)
        : fmi3SetShiftDecimalTYPE = NO_CLOCKS;
    fmi3SetShiftFraction(*const fmi3ValueReference, usize, *const fmi3UInt64, *const fmi3UInt64)
        : fmi3SetShiftFractionTYPE = NO_CLOCKS;
    fmi3ActivateModelPartition(fmi3ValueReference, fmi3Float64)
        : fmi3ActivateModelPartitionTYPE = NOT_SE;
    fmi3GetAdjointDerivative(
        *const fmi3ValueReference, usize, *const fmi3ValueReference, usize, *const fmi3Float64,
        usize, *mut fmi3Float64, usize
    ): fmi3GetAdjointDerivativeTYPE = NO_ADJOINT;
    fmi3GetNumberOfVariableDependencies(fmi3ValueReference, *mut usize)
        : fmi3GetNumberOfVariableDependenciesTYPE = NO_DEPENDENCIES;
    fmi3GetVariableDependencies(
        fmi3ValueReference, *mut usize, *mut fmi3ValueReference, *mut usize,
        *mut fmi3DependencyKind, usize
    ): fmi3GetVariableDependenciesTYPE = NO_DEPENDENCIES;
    fmi3EnterContinuousTimeMode: fmi3EnterContinuousTimeModeTYPE = NOT_ME;
    fmi3CompletedIntegratorStep(fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean)
        : fmi3CompletedIntegratorStepTYPE = NOT_ME;
    fmi3SetTime(fmi3Float64): fmi3SetTimeTYPE = NOT_ME;
    fmi3SetContinuousStates(*const fmi3Float64, usize): fmi3SetContinuousStatesTYPE = NOT_ME;
    fmi3GetContinuousStateDerivatives(*mut fmi3Float64, usize)
        : fmi3GetContinuousStateDerivativesTYPE = NOT_ME;
    fmi3GetEventIndicators(*mut fmi3Float64, usize): fmi3GetEventIndicatorsTYPE = NOT_ME;
    fmi3GetContinuousStates(*mut fmi3Float64, usize): fmi3GetContinuousStatesTYPE = NOT_ME;
    fmi3GetNominalsOfContinuousStates(*mut fmi3Float64, usize)
        : fmi3GetNominalsOfContinuousStatesTYPE = NOT_ME;
    fmi3GetNumberOfEventIndicators(*mut usize): fmi3GetNumberOfEventIndicatorsTYPE = NOT_ME;
    fmi3GetNumberOfContinuousStates(*mut usize): fmi3GetNumberOfContinuousStatesTYPE = NOT_ME;
}
