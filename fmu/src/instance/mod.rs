//! One FMU instance: the generic glue between the C layers ([`crate::ffi`], [`crate::fmi3`])
//! and a [`Slave`]: here the lifecycle, logging, the state table check and stepping; the values
//! behind the variable table are in `values.rs`, the FMU states in `fmu_state.rs`. Safe Rust:
//! the C layers convert pointers to slices and catch panics.

use crate::description::guid;
use crate::log::{
    status_category, Logger, CAT_CALLS, CAT_ERROR, CAT_EVENTS, CAT_WARNING, LOG_CATEGORIES,
};
use crate::resources::{load_resources, Resources};
use crate::slave::esc::EscSlave;
use crate::slave::plant::PlantSlave;
use crate::slave::{Slave, Stepped, Values};
use crate::snapshot::Snapshot;
use crate::variables::{Kind, Table};

mod fmu_state;
mod values;

pub use crate::state::{error, status_code, Call, CallError, Mode, Status};

/// Why fmi2Instantiate returns NULL (logged as its message).
#[derive(Debug, thiserror::Error)]
pub enum InstantiateError {
    /// instanceName is empty or blank.
    #[error("instanceName must not be empty")]
    EmptyName,
    /// Model exchange was asked for.
    #[error("fmuType {fmu_type} is not fmi2CoSimulation (1); only co-simulation is supported")]
    NotCoSimulation {
        /// The fmuType given.
        fmu_type: u32,
    },
    /// fmuResourceLocation is NULL.
    #[error("fmuResourceLocation is NULL")]
    NullLocation,
    /// FMI 3.0's resourcePath is a `file:` URI (FMI 2.0's convention), not a path.
    #[error("resourcePath `{given}` is a URI; FMI 3.0 passes the resources folder as a file path")]
    UriNotPath {
        /// The resourcePath given.
        given: String,
    },
    /// fmuGUID is NULL.
    #[error("fmuGUID is NULL")]
    NullGuid,
    /// The GUID is not that of the resources.
    #[error("GUID mismatch: the host passed {given}, these resources are {expected}")]
    GuidMismatch {
        /// The host's GUID.
        given: String,
        /// The resources' GUID.
        expected: String,
    },
    /// The resource location is not a local file: URI.
    #[error(transparent)]
    Uri(#[from] crate::uri::UriError),
    /// The resources cannot be read.
    #[error(transparent)]
    Resources(#[from] crate::resources::ResourceError),
    /// The variable table cannot be built.
    #[error(transparent)]
    Table(#[from] crate::variables::TableError),
}

/// The declared range of an Integer variable, if it has one.
fn int_range(var: &crate::variables::Var) -> Option<(i64, i64)> {
    var.min
        .map(|min| (min as i64, var.max.map_or(i32::MAX as i64, |m| m as i64)))
}

/// Why `v` is outside the declared range of the Real `var`, if it is.
fn out_of_range(var: &crate::variables::Var, v: f64) -> Option<String> {
    let (min, max) = (var.min.unwrap_or(f64::MIN), var.max.unwrap_or(f64::MAX));
    (!(min..=max).contains(&v)).then(|| {
        format!(
            "`{}` = {v:?} is outside its declared range [{min:?}, {max:?}]",
            var.name
        )
    })
}

/// Marks a live instance behind an `fmi2Component` (a cheap guard against stray pointers).
pub const MAGIC: u64 = 0x766f_6365_7363_464d;

/// Marks a live FMI 3.0 instance behind an `fmi3Instance`: an FMI 3.0 instance passed to an
/// fmi2 function (or the other way round) is refused as not an instance.
pub const MAGIC3: u64 = 0x766f_6365_7363_4633;

/// One FMU instance.
pub struct Instance {
    /// [`MAGIC`] while alive.
    pub magic: u64,
    /// Logging.
    pub logger: Logger,
    mode: Mode,
    kind: Kind,
    table: Table,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    /// Reals by value reference, then the internal slots ([`Instance::internal`]).
    reals: Vec<f64>,
    ints: Vec<i32>,
    slave: Box<dyn Slave>,
    /// The last fmi2Discard came with a request to terminate (fmi2Terminated).
    terminate_requested: bool,
    /// FMU states handed out by fmi2GetFMUstate / fmi2DeSerializeFMUstate; a pointer from the
    /// host is accepted only if it is one of these. Boxed: a handle is the snapshot's address,
    /// which must not move when the Vec grows.
    #[allow(clippy::vec_box)]
    states: Vec<Box<Snapshot>>,
}

/// The pointer the host sees for a state.
pub type StateHandle = *mut std::ffi::c_void;

impl Instance {
    /// fmi2Instantiate after the pointers are read. Logs and returns `None` on failure.
    pub fn instantiate(
        logger: Logger,
        fmu_type: u32,
        guid_given: Option<&str>,
        resource_location: Option<&str>,
    ) -> Option<Box<Instance>> {
        let prepared = (|| {
            if fmu_type != 1 {
                return Err(InstantiateError::NotCoSimulation { fmu_type });
            }
            let loc = resource_location.ok_or(InstantiateError::NullLocation)?;
            let dir = crate::uri::file_uri_to_path(loc)?;
            Self::prepare(guid_given, &dir)
        })();
        Self::build(logger, "fmi2Instantiate", MAGIC, prepared)
    }

    /// fmi3InstantiateCoSimulation after the pointers are read: `resource_path` is the
    /// resources folder as a native path (FMI 3.0 passes a path, not a URI), `token` the
    /// instantiationToken (the same GUID). The instance is marked [`MAGIC3`], so the fmi2
    /// functions refuse it. Logs and returns `None` on failure.
    pub fn instantiate3(
        logger: Logger,
        token: Option<&str>,
        resource_path: Option<&str>,
    ) -> Option<Box<Instance>> {
        let prepared = (|| {
            let loc = resource_path.ok_or(InstantiateError::NullLocation)?;
            if loc.starts_with("file:") {
                return Err(InstantiateError::UriNotPath { given: loc.into() });
            }
            Self::prepare(token, std::path::Path::new(loc))
        })();
        Self::build(logger, "fmi3InstantiateCoSimulation", MAGIC3, prepared)
    }

    fn build(
        logger: Logger,
        api: &str,
        magic: u64,
        prepared: Result<(Resources, Table), InstantiateError>,
    ) -> Option<Box<Instance>> {
        let prepared = if logger
            .name
            .as_bytes()
            .iter()
            .all(|b| b.is_ascii_whitespace())
        {
            Err(InstantiateError::EmptyName)
        } else {
            prepared
        };
        let (res, table) = match prepared {
            Ok(p) => p,
            Err(m) => {
                logger.log(Status::Error, CAT_ERROR, &format!("{api}: {m}"));
                return None;
            }
        };
        let slave: Box<dyn Slave> = match res.kind {
            Kind::Esc => Box::new(EscSlave::new()),
            Kind::Plant => Box::new(PlantSlave::new(res.model)),
        };
        let mut inst = Box::new(Instance {
            magic,
            logger,
            mode: Mode::Instantiated,
            kind: res.kind,
            table,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            reals: Vec::new(),
            ints: Vec::new(),
            slave,
            terminate_requested: false,
            states: Vec::new(),
        });
        inst.reset_values();
        if let Err(f) = inst.refresh() {
            inst.log(Status::Error, CAT_ERROR, &format!("{api}: {}", f.message));
            return None;
        }
        Some(inst)
    }

    fn prepare(
        guid_given: Option<&str>,
        dir: &std::path::Path,
    ) -> Result<(Resources, Table), InstantiateError> {
        let res = load_resources(dir)?;
        let expected = guid(res.kind, &res.text);
        match guid_given {
            None => return Err(InstantiateError::NullGuid),
            Some(g) if g != expected => {
                return Err(InstantiateError::GuidMismatch {
                    given: g.into(),
                    expected,
                })
            }
            Some(_) => {}
        }
        let table = Table::new(res.kind, &res.model)?;
        Ok((res, table))
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Which FMU.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// The variable table (the FMI 3.0 layer maps its value references onto it).
    pub fn table(&self) -> &Table {
        &self.table
    }

    fn reset_values(&mut self) {
        self.reals = self.table.real_starts();
        self.reals
            .resize(self.table.n_reals + self.slave.internal(&self.table), 0.0);
        self.ints = self.table.integer_starts();
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.terminate_requested = false;
        self.invalidate();
    }

    fn invalidate(&mut self) {
        self.slave.invalidate();
    }

    /// The values, for the slave.
    fn values(&mut self) -> (&mut dyn Slave, Values<'_>) {
        (
            &mut *self.slave,
            Values {
                table: &self.table,
                reals: &mut self.reals,
                ints: &self.ints,
            },
        )
    }

    /// Log a line in a category.
    pub fn log(&self, status: Status, category: usize, message: &str) {
        self.logger.log(status, category, message);
    }

    /// Log an event (a change of the instance's state).
    pub fn event(&self, message: &str) {
        self.log(Status::Ok, CAT_EVENTS, message);
    }

    /// Log a call trace line if tracing is on.
    pub fn trace(&self, f: impl FnOnce() -> String) {
        if self.logger.tracing() {
            self.log(Status::Ok, CAT_CALLS, &f());
        }
    }

    /// The current state as log lines name it: the FMI 3.0 name ("Step Mode") for an FMI 3.0
    /// instance, the FMI 2.0 state otherwise ("state StepComplete").
    fn mode_text(&self) -> String {
        if self.magic == MAGIC3 {
            self.mode.fmi3_name().to_string()
        } else {
            format!("state {:?}", self.mode)
        }
    }

    /// Check the state table; `Err` if `call` is not allowed now.
    pub fn check(&self, call: Call, name: &str) -> Result<(), CallError> {
        if !call.allowed_in(self.mode) {
            return error(format!("{name} is not allowed in state {:?}", self.mode));
        }
        Ok(())
    }

    /// Record a failed call: log it and move to the Error or Fatal state.
    pub fn fail(&mut self, name: &str, f: &CallError) {
        self.log(
            f.status,
            status_category(f.status),
            &format!("{name}: {}", f.message),
        );
        match f.status {
            Status::Error if self.mode != Mode::Fatal => self.mode = Mode::Error,
            Status::Fatal => self.mode = Mode::Fatal,
            Status::Discard => self.mode = Mode::StepFailed,
            _ => {}
        }
    }

    /// Log a refused call that changes nothing, not even the mode.
    pub fn refuse(&self, name: &str, f: &CallError) {
        self.log(
            f.status,
            status_category(f.status),
            &format!("{name}: {}", f.message),
        );
    }

    /// After a panic: the instance is unusable.
    pub fn poison(&mut self, name: &str) {
        self.mode = Mode::Fatal;
        self.log(
            Status::Fatal,
            crate::log::CAT_FATAL,
            &format!("{name}: internal error (panic); the instance is unusable"),
        );
    }

    // -- lifecycle -----------------------------------------------------------------------------

    /// fmi2SetDebugLogging. An unknown category is a warning (logged), the known ones are
    /// switched all the same; no categories means all of them.
    pub fn set_debug_logging(
        &mut self,
        on: bool,
        categories: &[&str],
    ) -> Result<Status, CallError> {
        self.set_debug_logging_as("fmi2SetDebugLogging", on, categories)
    }

    /// [`Instance::set_debug_logging`], its warning naming the function `api`.
    pub fn set_debug_logging_as(
        &mut self,
        api: &str,
        on: bool,
        categories: &[&str],
    ) -> Result<Status, CallError> {
        if categories.is_empty() {
            self.logger.switch(crate::log::CAT_ALL, on);
            return Ok(Status::Ok);
        }
        let mut status = Status::Ok;
        for c in categories {
            match LOG_CATEGORIES.iter().position(|(n, _)| n == c) {
                Some(i) => self.logger.switch(i, on),
                None => {
                    let known: Vec<&str> = LOG_CATEGORIES.iter().map(|(n, _)| *n).collect();
                    self.log(
                        Status::Warning,
                        CAT_WARNING,
                        &format!(
                            "{api}: unknown log category `{c}` ignored (known: {})",
                            known.join(", ")
                        ),
                    );
                    status = Status::Warning;
                }
            }
        }
        Ok(status)
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<Status, CallError> {
        if !start.is_finite() {
            return error(format!("startTime {start} is not finite"));
        }
        if let Some(s) = stop {
            if !(s.is_finite() && s >= start) {
                return error(format!(
                    "stopTime {s} must be finite and not before startTime {start}"
                ));
            }
        }
        self.start_time = start;
        self.stop_time = stop;
        self.time = start;
        self.invalidate();
        Ok(Status::Ok)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization(&mut self) -> Result<Status, CallError> {
        self.event("entered initialization mode");
        self.mode = Mode::Initialization;
        self.time = self.start_time;
        self.refresh()?;
        Ok(Status::Ok)
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization(&mut self) -> Result<Status, CallError> {
        self.refresh()?;
        self.mode = Mode::StepComplete;
        self.event("left initialization mode: stepping");
        Ok(Status::Ok)
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<Status, CallError> {
        self.mode = Mode::Terminated;
        self.event(&format!("terminated at t = {}", self.time));
        Ok(Status::Ok)
    }

    /// fmi2Reset: back to Instantiated with the description's start values.
    pub fn reset(&mut self) -> Result<Status, CallError> {
        self.event("reset to the start values");
        self.mode = Mode::Instantiated;
        self.reset_values();
        self.refresh()?;
        Ok(Status::Ok)
    }

    /// Before the first step: put the state at its start values; compute the outputs.
    fn refresh(&mut self) -> Result<(), CallError> {
        let before_steps = matches!(self.mode, Mode::Instantiated | Mode::Initialization);
        let t = self.time;
        let (slave, v) = self.values();
        slave.refresh(v, t, before_steps)
    }

    // -- stepping ------------------------------------------------------------------------------

    /// fmi2DoStep.
    pub fn do_step(&mut self, t0: f64, h: f64) -> Result<Status, CallError> {
        if !t0.is_finite() {
            return error(format!("currentCommunicationPoint {t0} is not finite"));
        }
        if !(h.is_finite() && h > 0.0) {
            return error(format!(
                "communicationStepSize must be positive and finite, got {h}"
            ));
        }
        let slack = 1e-9 * self.time.abs().max(1.0);
        if (t0 - self.time).abs() > slack {
            return error(format!(
                "currentCommunicationPoint {t0} does not match the FMU's time {}",
                self.time
            ));
        }
        if let Some(stop) = self.stop_time {
            if t0 + h > stop + 1e-9 * stop.abs().max(1.0) {
                return error(format!("a step to {} passes the stop time {stop}", t0 + h));
            }
        }
        // The host's clock wins within the slack, so its grid and ours never drift apart.
        self.time = t0;
        let (slave, v) = self.values();
        match slave.step(v, t0, h)? {
            Stepped::Done => {
                self.time = t0 + h;
                self.terminate_requested = false;
                // FMI 3.0 retries a discarded step (FMI 2.0's table never gets here).
                if self.mode == Mode::StepFailed {
                    self.mode = Mode::StepComplete;
                }
                Ok(Status::Ok)
            }
            Stepped::Discarded { why, terminate } => {
                self.terminate_requested = terminate;
                self.event(&format!(
                    "step discarded: last successful time {t0}, terminate requested: {terminate}"
                ));
                Err(CallError {
                    status: Status::Discard,
                    message: why,
                })
            }
        }
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime): the end of the last completed step (after
    /// fmi2Discard the values are still those of this time).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// After a step was discarded: whether the slave asks to end the simulation (FMI 3.0's
    /// terminateSimulation output of fmi3DoStep, read before the mode changes).
    pub fn discard_asks_to_terminate(&self) -> bool {
        self.terminate_requested
    }

    /// fmi2GetBooleanStatus(fmi2Terminated): after fmi2Discard, whether the slave asks to end
    /// the simulation (the solution diverged: no shorter step helps).
    pub fn terminate_requested(&self) -> bool {
        self.mode == Mode::StepFailed && self.terminate_requested
    }
}
