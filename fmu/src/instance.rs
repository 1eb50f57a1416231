//! One FMU instance: the FMI 2.0 co-simulation state machine, values behind the variable
//! table, the two slaves (controller, plant), FMU states. Safe Rust; [`crate::ffi`] converts
//! pointers to slices and catches panics.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use vocesc_core::Model;

use crate::controller::{self, EscGains, LinearInput, Phase};
use crate::description::{guid, LOG_CATEGORIES};
use crate::plant::{resolve_parameters, PlantSystem};
use crate::variables::{esc, plant, Causality, Kind, Table};

/// Name of the file in `resources/` that says which FMU this is and where its model is.
pub const CONFIG_FILE: &str = "vocesc-fmu.toml";

/// Marks a live instance behind an `fmi2Component` (a cheap guard against stray pointers).
pub const MAGIC: u64 = 0x766f_6365_7363_464d;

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

/// A failed call: its status and the message to log.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// Error or Fatal.
    pub status: Status,
    /// What went wrong.
    pub message: String,
}

/// `Err(Failure)` with status Error.
pub fn error<T>(message: impl Into<String>) -> Result<T, Failure> {
    Err(Failure {
        status: Status::Error,
        message: message.into(),
    })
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
    fn bit(self) -> u8 {
        1 << (self as u8)
    }
    fn from_u8(b: u8) -> Option<Mode> {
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

const CAT_ERROR: usize = 0;
const CAT_WARNING: usize = 1;
const CAT_CALLS: usize = 2;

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

/// The slave-specific part: what is derived from the values and rebuilt after changes.
#[derive(Clone, Debug)]
enum Engine {
    /// The controller keeps the phase at the current time (a step's end is the next's start).
    Esc { phase: Option<Phase> },
    /// The plant keeps its compiled system, rebuilt when parameters change.
    Plant {
        system: Option<Box<PlantSystem>>,
        built_for: Vec<f64>,
    },
}

/// A saved FMU state: everything that [`Instance`] needs to continue bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    mode: Mode,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    reals: Vec<f64>,
    ints: Vec<i32>,
}

const STATE_MAGIC: &[u8; 8] = b"VOCESC01";

impl Snapshot {
    /// Serialized bytes: magic, kind, mode, counts, then every value's bits, little-endian.
    fn to_bytes(&self, kind: Kind) -> Vec<u8> {
        let mut b = Vec::with_capacity(self.size());
        b.extend_from_slice(STATE_MAGIC);
        b.push(kind as u8);
        b.push(self.mode as u8);
        b.push(self.stop_time.is_some() as u8);
        b.extend_from_slice(&(self.reals.len() as u32).to_le_bytes());
        b.extend_from_slice(&(self.ints.len() as u32).to_le_bytes());
        for v in [self.time, self.start_time, self.stop_time.unwrap_or(0.0)] {
            b.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        for v in &self.reals {
            b.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        for v in &self.ints {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    }

    fn size(&self) -> usize {
        8 + 3 + 8 + 24 + 8 * self.reals.len() + 4 * self.ints.len()
    }

    fn from_bytes(b: &[u8], kind: Kind, n_reals: usize, n_ints: usize) -> Result<Snapshot, String> {
        let expected = 8 + 3 + 8 + 24 + 8 * n_reals + 4 * n_ints;
        if b.len() != expected {
            return Err(format!(
                "serialized state has {} bytes, expected {expected}",
                b.len()
            ));
        }
        if &b[..8] != STATE_MAGIC {
            return Err("serialized state does not start with the vocesc marker".into());
        }
        if b[8] != kind as u8 {
            return Err("serialized state belongs to the other kind of FMU".into());
        }
        let mode = Mode::from_u8(b[9]).ok_or("serialized state has an unknown mode")?;
        let u32_at =
            |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap_or([0; 4])) as usize;
        if u32_at(11) != n_reals || u32_at(15) != n_ints {
            return Err("serialized state has different variable counts".into());
        }
        let f64_at =
            |i: usize| f64::from_bits(u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8])));
        let base = 19;
        let reals = (0..n_reals).map(|k| f64_at(base + 24 + 8 * k)).collect();
        let ib = base + 24 + 8 * n_reals;
        let ints = (0..n_ints)
            .map(|k| i32::from_le_bytes(b[ib + 4 * k..ib + 4 * k + 4].try_into().unwrap_or([0; 4])))
            .collect();
        Ok(Snapshot {
            mode,
            time: f64_at(base),
            start_time: f64_at(base + 8),
            stop_time: (b[10] != 0).then(|| f64_at(base + 16)),
            reals,
            ints,
        })
    }
}

/// What `resources/` holds: the kind and the model.
#[derive(Debug)]
pub struct Resources {
    /// Which FMU.
    pub kind: Kind,
    /// The model.
    pub model: Model,
    /// The model text (for the GUID).
    pub text: String,
}

/// Read `resources/vocesc-fmu.toml` and the model it names; errors name the file and place.
pub fn load_resources(dir: &Path) -> Result<Resources, String> {
    if !dir.is_dir() {
        return Err(format!("resources folder {} does not exist", dir.display()));
    }
    let cfg_path = dir.join(CONFIG_FILE);
    let cfg =
        std::fs::read_to_string(&cfg_path).map_err(|e| format!("{}: {e}", cfg_path.display()))?;
    let table: toml::Table =
        toml::from_str(&cfg).map_err(|e| format!("{}: {}", cfg_path.display(), e.message()))?;
    let get = |k: &str| {
        table
            .get(k)
            .and_then(|v| v.as_str())
            .ok_or_else(|| format!("{}: missing string key `{k}`", cfg_path.display()))
    };
    let kind = Kind::from_suffix(get("kind")?)
        .ok_or_else(|| format!("{}: kind must be \"esc\" or \"plant\"", cfg_path.display()))?;
    let file = get("model")?;
    if file.contains('/') || file.contains('\\') {
        return Err(format!(
            "{}: model must be a file name in resources/",
            cfg_path.display()
        ));
    }
    let model_path: PathBuf = dir.join(file);
    let text = std::fs::read_to_string(&model_path)
        .map_err(|e| format!("{}: {e}", model_path.display()))?;
    let stem = Path::new(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    let model = Model::parse(&text, &model_path.display().to_string(), &stem)
        .map_err(|e| format!("bad model file: {e}"))?;
    Ok(Resources { kind, model, text })
}

/// One FMU instance.
pub struct Instance {
    /// [`MAGIC`] while alive.
    pub magic: u64,
    /// Logging.
    pub logger: Logger,
    mode: Mode,
    kind: Kind,
    model: Model,
    table: Table,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    /// Reals by value reference, then the internal slots ([`Instance::internal`]).
    reals: Vec<f64>,
    ints: Vec<i32>,
    engine: Engine,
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
        let prepared = if logger
            .name
            .as_bytes()
            .iter()
            .all(|b| b.is_ascii_whitespace())
        {
            Err("instanceName must not be empty".to_string())
        } else {
            Self::prepare(fmu_type, guid_given, resource_location)
        };
        let (res, table) = match prepared {
            Ok(p) => p,
            Err(m) => {
                logger.log(Status::Error, CAT_ERROR, &format!("fmi2Instantiate: {m}"));
                return None;
            }
        };
        let engine = match res.kind {
            Kind::Esc => Engine::Esc { phase: None },
            Kind::Plant => Engine::Plant {
                system: None,
                built_for: Vec::new(),
            },
        };
        let mut inst = Box::new(Instance {
            magic: MAGIC,
            logger,
            mode: Mode::Instantiated,
            kind: res.kind,
            model: res.model,
            table,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            reals: Vec::new(),
            ints: Vec::new(),
            engine,
            states: Vec::new(),
        });
        inst.reset_values();
        if let Err(f) = inst.refresh() {
            inst.log(
                Status::Error,
                CAT_ERROR,
                &format!("fmi2Instantiate: {}", f.message),
            );
            return None;
        }
        Some(inst)
    }

    fn prepare(
        fmu_type: u32,
        guid_given: Option<&str>,
        resource_location: Option<&str>,
    ) -> Result<(Resources, Table), String> {
        if fmu_type != 1 {
            return Err(format!(
                "fmuType {fmu_type} is not fmi2CoSimulation (1); only co-simulation is supported"
            ));
        }
        let loc = resource_location.ok_or("fmuResourceLocation is NULL")?;
        let dir = crate::uri::file_uri_to_path(loc)?;
        let res = load_resources(&dir)?;
        let expected = guid(res.kind, &res.text);
        match guid_given {
            None => return Err("fmuGUID is NULL".into()),
            Some(g) if g != expected => {
                return Err(format!(
                    "GUID mismatch: the host passed {g}, these resources are {expected}"
                ))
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

    /// Number of internal Real slots after the table's.
    fn internal(&self) -> usize {
        match self.kind {
            Kind::Esc => 2,                  // dJ/dt, anchor time of J
            Kind::Plant => self.table.n + 1, // du_i/dt, anchor time of u
        }
    }

    fn reset_values(&mut self) {
        self.reals = self.table.real_starts();
        self.reals.resize(self.table.n_reals + self.internal(), 0.0);
        self.ints = self.table.integer_starts();
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.invalidate();
    }

    fn invalidate(&mut self) {
        match &mut self.engine {
            Engine::Esc { phase } => *phase = None,
            Engine::Plant { system, .. } => *system = None,
        }
    }

    /// Log a line in a category.
    pub fn log(&self, status: Status, category: usize, message: &str) {
        self.logger.log(status, category, message);
    }

    /// Log a call trace line if tracing is on.
    pub fn trace(&self, f: impl FnOnce() -> String) {
        if self.logger.tracing() {
            self.log(Status::Ok, CAT_CALLS, &f());
        }
    }

    /// Check the state table; `Err` if `call` is not allowed now.
    pub fn check(&self, call: Call, name: &str) -> Result<(), Failure> {
        if call.allowed() & self.mode.bit() == 0 {
            return error(format!("{name} is not allowed in state {:?}", self.mode));
        }
        Ok(())
    }

    /// Record a failed call: log it and move to the Error or Fatal state.
    pub fn fail(&mut self, name: &str, f: &Failure) {
        let category = match f.status {
            Status::Warning | Status::Discard => CAT_WARNING,
            _ => CAT_ERROR,
        };
        self.log(f.status, category, &format!("{name}: {}", f.message));
        match f.status {
            Status::Error if self.mode != Mode::Fatal => self.mode = Mode::Error,
            Status::Fatal => self.mode = Mode::Fatal,
            Status::Discard => self.mode = Mode::StepFailed,
            _ => {}
        }
    }

    /// After a panic: the instance is unusable.
    pub fn poison(&mut self, name: &str) {
        self.mode = Mode::Fatal;
        self.log(
            Status::Fatal,
            CAT_ERROR,
            &format!("{name}: internal error (panic); the instance is unusable"),
        );
    }

    // -- lifecycle -----------------------------------------------------------------------------

    /// fmi2SetDebugLogging.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<Status, Failure> {
        if categories.is_empty() {
            self.logger.enabled = [on; 3];
            return Ok(Status::Ok);
        }
        let mut idx = Vec::new();
        for c in categories {
            match LOG_CATEGORIES.iter().position(|(n, _)| n == c) {
                Some(i) => idx.push(i),
                None => return error(format!("unknown log category `{c}`")),
            }
        }
        for i in idx {
            self.logger.enabled[i] = on;
        }
        Ok(Status::Ok)
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<Status, Failure> {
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
    pub fn enter_initialization(&mut self) -> Result<Status, Failure> {
        self.mode = Mode::Initialization;
        self.time = self.start_time;
        self.refresh()?;
        Ok(Status::Ok)
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization(&mut self) -> Result<Status, Failure> {
        self.refresh()?;
        self.mode = Mode::StepComplete;
        Ok(Status::Ok)
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<Status, Failure> {
        self.mode = Mode::Terminated;
        Ok(Status::Ok)
    }

    /// fmi2Reset: back to Instantiated with the description's start values.
    pub fn reset(&mut self) -> Result<Status, Failure> {
        self.mode = Mode::Instantiated;
        self.reset_values();
        self.refresh()?;
        Ok(Status::Ok)
    }

    /// Before the first step: put the state at its start values and compute the outputs.
    fn refresh(&mut self) -> Result<(), Failure> {
        let n = self.table.n;
        let before_steps = matches!(self.mode, Mode::Instantiated | Mode::Initialization);
        match self.kind {
            Kind::Esc => {
                let omega = self.reals[esc::omega(n)];
                if !(omega.is_finite() && omega > 0.0) {
                    return error(format!("omega must be positive and finite, got {omega}"));
                }
                if before_steps {
                    self.reals[esc::u_hat(n)] = self.reals[esc::u_hat_start(n)];
                }
                self.esc_outputs();
            }
            Kind::Plant => {
                if before_steps {
                    for i in 0..n {
                        self.reals[plant::q(n, i)] = self.reals[plant::q_start(n, i)];
                        self.reals[plant::q_dot(n, i)] = self.reals[plant::q_dot_start(n, i)];
                    }
                }
                self.plant_system()?;
                self.plant_outputs();
            }
        }
        Ok(())
    }

    // -- the controller ------------------------------------------------------------------------

    fn esc_gains(&self) -> EscGains {
        let n = self.table.n;
        EscGains {
            k: self.reals[esc::k(n)],
            omega: self.reals[esc::omega(n)],
        }
    }

    fn esc_phase(&mut self, t: f64) -> Phase {
        let omega = self.reals[esc::omega(self.table.n)];
        match &mut self.engine {
            Engine::Esc { phase: Some(p) } if p.t == t => *p,
            Engine::Esc { phase } => {
                let p = Phase::at(omega, t);
                *phase = Some(p);
                p
            }
            Engine::Plant { .. } => Phase::at(omega, t),
        }
    }

    /// The ESC's J over a step starting at t0.
    fn esc_input(&self, t0: f64) -> LinearInput {
        let r = self.table.n_reals;
        let (j1, anchor) = (self.reals[r], self.reals[r + 1]);
        LinearInput {
            j0: self.reals[esc::J] + j1 * (t0 - anchor),
            j1,
        }
    }

    fn esc_outputs(&mut self) {
        let n = self.table.n;
        let t = self.time;
        let p = self.esc_phase(t);
        let w = self.reals[esc::omega(n)];
        let u_hat = self.reals[esc::u_hat(n)];
        for i in 0..n {
            self.reals[esc::u(i)] =
                self.reals[esc::c(n, i)] * u_hat + self.reals[esc::a(n, i)] * w * p.cos;
        }
    }

    fn esc_step(&mut self, t0: f64, h: f64) -> Result<Status, Failure> {
        let n = self.table.n;
        let g = self.esc_gains();
        let input = self.esc_input(t0);
        let p0 = self.esc_phase(t0);
        let t1 = t0 + h;
        let p1 = Phase::at(g.omega, t1);
        let d = controller::increment(g, input, p0, p1);
        let u_hat = self.reals[esc::u_hat(n)] + d;
        if !u_hat.is_finite() {
            return error(format!("u_hat became {u_hat} in the step from t = {t0}"));
        }
        self.reals[esc::u_hat(n)] = u_hat;
        if let Engine::Esc { phase } = &mut self.engine {
            *phase = Some(p1);
        }
        self.time = t1;
        self.esc_outputs();
        Ok(Status::Ok)
    }

    // -- the plant -----------------------------------------------------------------------------

    fn plant_parameters(&self) -> Vec<f64> {
        let n = self.table.n;
        (0..self.model.parameters.len())
            .map(|p| self.reals[plant::parameter(n, p)])
            .collect()
    }

    /// The compiled plant for the current parameters (rebuilt if they changed).
    fn plant_system(&mut self) -> Result<(), Failure> {
        let n = self.table.n;
        let first = plant::parameter(n, 0);
        let current = &self.reals[first..first + self.model.parameters.len()];
        if let Engine::Plant {
            system: Some(_),
            built_for,
        } = &self.engine
        {
            // Compared in place: this runs every step and must not allocate.
            if built_for[..] == *current {
                return Ok(());
            }
        }
        let given = self.plant_parameters();
        let values = resolve_parameters(&self.model, &given).or_else(error)?;
        for (p, v) in values.iter().enumerate() {
            self.reals[plant::parameter(n, p)] = *v;
        }
        let system = PlantSystem::new(&self.model, &values).or_else(error)?;
        let given = self.plant_parameters();
        self.engine = Engine::Plant {
            system: Some(Box::new(system)),
            built_for: given,
        };
        Ok(())
    }

    fn plant_state(&self) -> Vec<f64> {
        let n = self.table.n;
        let mut x: Vec<f64> = (0..n).map(|i| self.reals[plant::q(n, i)]).collect();
        x.extend((0..n).map(|i| self.reals[plant::q_dot(n, i)]));
        x
    }

    fn plant_outputs(&mut self) {
        let n = self.table.n;
        let x = self.plant_state();
        if let Engine::Plant {
            system: Some(sys), ..
        } = &mut self.engine
        {
            let (_, j, _) = sys.eval(&x);
            self.reals[plant::j(n)] = j;
        }
    }

    fn plant_step(&mut self, t0: f64, h: f64) -> Result<Status, Failure> {
        let n = self.table.n;
        let r = self.table.n_reals;
        let substeps = self.ints[plant::SUBSTEPS];
        self.plant_system()?;
        // The step's state lives in the reals; copy into a stack buffer for small n.
        let mut buf = [0.0f64; 16];
        let mut heap;
        let x: &mut [f64] = if 2 * n <= buf.len() {
            &mut buf[..2 * n]
        } else {
            heap = vec![0.0; 2 * n];
            &mut heap[..]
        };
        for i in 0..n {
            x[i] = self.reals[plant::q(n, i)];
            x[n + i] = self.reals[plant::q_dot(n, i)];
        }
        let anchor = self.reals[r + n];
        let Engine::Plant {
            system: Some(sys), ..
        } = &mut self.engine
        else {
            return error("plant is not compiled");
        };
        for i in 0..n {
            sys.u0[i] = self.reals[plant::u(i)] + self.reals[r + i] * (t0 - anchor);
            sys.u1[i] = self.reals[r + i];
        }
        sys.anchor = t0;
        if !sys.advance(t0, h, substeps as u32, x) {
            return error(format!(
                "the plant state left the finite numbers in the step from t = {t0}"
            ));
        }
        let (_, j, _) = sys.eval(x);
        self.reals[plant::j(n)] = j;
        for i in 0..n {
            self.reals[plant::q(n, i)] = x[i];
            self.reals[plant::q_dot(n, i)] = x[n + i];
        }
        self.time = t0 + h;
        Ok(Status::Ok)
    }

    // -- values --------------------------------------------------------------------------------

    /// fmi2GetReal.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<Status, Failure> {
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            if (*vr as usize) >= self.table.n_reals {
                return error(format!("unknown Real value reference {vr}"));
            }
            *o = self.reals[*vr as usize];
        }
        Ok(Status::Ok)
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<Status, Failure> {
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            if self.table.integer(*vr).is_none() {
                return error(format!("unknown Integer value reference {vr}"));
            }
            *o = self.ints[*vr as usize];
        }
        Ok(Status::Ok)
    }

    /// Checks shared by fmi2SetReal/fmi2SetInteger: the variable may be set in this mode.
    fn settable(&self, causality: Causality, name: &str) -> Result<(), Failure> {
        let ok = match causality {
            Causality::Input => true,
            Causality::Parameter => matches!(self.mode, Mode::Instantiated | Mode::Initialization),
            Causality::CalculatedParameter | Causality::Output => false,
        };
        if !ok {
            return error(format!(
                "variable `{name}` ({}) cannot be set in state {:?}",
                causality.as_str(),
                self.mode
            ));
        }
        Ok(())
    }

    /// fmi2SetReal. All-or-nothing: nothing changes if any entry is rejected.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<Status, Failure> {
        for (vr, v) in vrs.iter().zip(values) {
            let var = self.table.real(*vr).ok_or_else(|| Failure {
                status: Status::Error,
                message: format!("unknown Real value reference {vr}"),
            })?;
            self.settable(var.causality, &var.name)?;
            if !v.is_finite() {
                return error(format!("value {v} for `{}` is not finite", var.name));
            }
        }
        let mut parameters_changed = false;
        for (vr, v) in vrs.iter().zip(values) {
            let i = *vr as usize;
            if self.table.vars[self.table.real_index[i]].causality == Causality::Input {
                // An input's polynomial is re-anchored at the current time (its slope is kept),
                // then its value replaced.
                self.reanchor_inputs();
            } else {
                parameters_changed = true;
            }
            self.reals[i] = *v;
        }
        if parameters_changed {
            self.invalidate();
            self.refresh()?;
        }
        Ok(Status::Ok)
    }

    /// Re-express the input polynomials at the current time (values at now, same slopes).
    fn reanchor_inputs(&mut self) {
        let r = self.table.n_reals;
        let t = self.time;
        match self.kind {
            Kind::Esc => {
                let (j1, anchor) = (self.reals[r], self.reals[r + 1]);
                self.reals[esc::J] += j1 * (t - anchor);
                self.reals[r + 1] = t;
            }
            Kind::Plant => {
                let n = self.table.n;
                let anchor = self.reals[r + n];
                for i in 0..n {
                    self.reals[plant::u(i)] += self.reals[r + i] * (t - anchor);
                }
                self.reals[r + n] = t;
            }
        }
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<Status, Failure> {
        for (vr, v) in vrs.iter().zip(values) {
            let var = self.table.integer(*vr).ok_or_else(|| Failure {
                status: Status::Error,
                message: format!("unknown Integer value reference {vr}"),
            })?;
            self.settable(var.causality, &var.name)?;
            if let Some(min) = var.min {
                if (*v as f64) < min || *v > 1_000_000 {
                    return error(format!(
                        "`{}` must be in [{min}, 1000000], got {v}",
                        var.name
                    ));
                }
            }
        }
        for (vr, v) in vrs.iter().zip(values) {
            self.ints[*vr as usize] = *v;
        }
        Ok(Status::Ok)
    }

    /// fmi2SetRealInputDerivatives (order 1 only).
    pub fn set_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<Status, Failure> {
        let r = self.table.n_reals;
        for ((vr, o), v) in vrs.iter().zip(orders).zip(values) {
            let var = self
                .table
                .real(*vr)
                .filter(|v| v.causality == Causality::Input)
                .ok_or_else(|| Failure {
                    status: Status::Error,
                    message: format!("value reference {vr} is not a Real input"),
                })?;
            if *o != 1 {
                return error(format!(
                    "derivative order {o} of `{}`: only order 1 is supported",
                    var.name
                ));
            }
            if !v.is_finite() {
                return error(format!("derivative {v} of `{}` is not finite", var.name));
            }
        }
        self.reanchor_inputs();
        for (vr, v) in vrs.iter().zip(values) {
            let slot = match self.kind {
                Kind::Esc => r,
                Kind::Plant => r + *vr as usize,
            };
            self.reals[slot] = *v;
        }
        Ok(Status::Ok)
    }

    /// fmi2GetRealOutputDerivatives (order 1) at the current time.
    pub fn get_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<Status, Failure> {
        let n = self.table.n;
        for ((vr, o), slot) in vrs.iter().zip(orders).zip(out.iter_mut()) {
            let var = self
                .table
                .real(*vr)
                .filter(|v| v.causality == Causality::Output)
                .ok_or_else(|| Failure {
                    status: Status::Error,
                    message: format!("value reference {vr} is not a Real output"),
                })?;
            if *o != 1 {
                return error(format!(
                    "derivative order {o} of `{}`: maxOutputDerivativeOrder is 1",
                    var.name
                ));
            }
            let vr = *vr as usize;
            *slot = match self.kind {
                Kind::Esc => {
                    let g = self.esc_gains();
                    let t = self.time;
                    let p = self.esc_phase(t);
                    let j = self.esc_input(t).j0;
                    let rate = controller::u_hat_rate(g, j, p);
                    if vr == esc::u_hat(n) {
                        rate
                    } else {
                        let i = vr - esc::u(0);
                        self.reals[esc::c(n, i)] * rate
                            - self.reals[esc::a(n, i)] * g.omega * g.omega * p.sin
                    }
                }
                Kind::Plant => {
                    let x = self.plant_state();
                    let r = self.table.n_reals;
                    let anchor = self.reals[r + n];
                    let t = self.time;
                    let u: Vec<f64> = (0..n)
                        .map(|i| self.reals[plant::u(i)] + self.reals[r + i] * (t - anchor))
                        .collect();
                    self.plant_system()?;
                    let Engine::Plant {
                        system: Some(sys), ..
                    } = &mut self.engine
                    else {
                        return error("plant is not compiled");
                    };
                    let (f, _, grad) = sys.eval(&x);
                    if vr == plant::j(n) {
                        (0..n).map(|i| grad[i] * x[n + i]).sum()
                    } else if vr < plant::q_dot(n, 0) {
                        x[n + vr - plant::q(n, 0)]
                    } else {
                        let i = vr - plant::q_dot(n, 0);
                        f[i] + u[i]
                    }
                }
            };
        }
        Ok(Status::Ok)
    }

    // -- stepping ------------------------------------------------------------------------------

    /// fmi2DoStep.
    pub fn do_step(&mut self, t0: f64, h: f64) -> Result<Status, Failure> {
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
        match self.kind {
            Kind::Esc => self.esc_step(t0, h),
            Kind::Plant => self.plant_step(t0, h),
        }
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime).
    pub fn time(&self) -> f64 {
        self.time
    }

    // -- FMU states ----------------------------------------------------------------------------

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            mode: self.mode,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            reals: self.reals.clone(),
            ints: self.ints.clone(),
        }
    }

    fn position(&self, h: StateHandle) -> Option<usize> {
        self.states
            .iter()
            .position(|s| std::ptr::eq(&**s as *const Snapshot, h as *const Snapshot))
    }

    /// fmi2GetFMUstate: a new handle, or `existing` overwritten.
    pub fn get_state(&mut self, existing: StateHandle) -> Result<StateHandle, Failure> {
        let snap = self.snapshot();
        if existing.is_null() {
            let b = Box::new(snap);
            let h = &*b as *const Snapshot as StateHandle;
            self.states.push(b);
            Ok(h)
        } else {
            let i = self.position(existing).ok_or_else(|| Failure {
                status: Status::Error,
                message: "FMUstate was not created by this instance".into(),
            })?;
            *self.states[i] = snap;
            Ok(existing)
        }
    }

    fn restore(&mut self, s: Snapshot) -> Result<Status, Failure> {
        if s.reals.len() != self.reals.len() || s.ints.len() != self.ints.len() {
            return error("FMUstate does not fit this instance");
        }
        self.mode = s.mode;
        self.time = s.time;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.reals = s.reals;
        self.ints = s.ints;
        self.invalidate();
        Ok(Status::Ok)
    }

    /// fmi2SetFMUstate.
    pub fn set_state(&mut self, h: StateHandle) -> Result<Status, Failure> {
        let i = self.position(h).ok_or_else(|| Failure {
            status: Status::Error,
            message: "FMUstate was not created by this instance (or was freed)".into(),
        })?;
        let s = (*self.states[i]).clone();
        self.restore(s)
    }

    /// fmi2FreeFMUstate.
    pub fn free_state(&mut self, h: StateHandle) -> Result<Status, Failure> {
        if h.is_null() {
            return Ok(Status::Ok);
        }
        let i = self.position(h).ok_or_else(|| Failure {
            status: Status::Error,
            message: "FMUstate was not created by this instance (or was already freed)".into(),
        })?;
        self.states.swap_remove(i);
        Ok(Status::Ok)
    }

    fn state_ref(&self, h: StateHandle) -> Result<&Snapshot, Failure> {
        self.position(h)
            .map(|i| &*self.states[i])
            .ok_or_else(|| Failure {
                status: Status::Error,
                message: "FMUstate was not created by this instance".into(),
            })
    }

    /// fmi2SerializedFMUstateSize.
    pub fn serialized_size(&self, h: StateHandle) -> Result<usize, Failure> {
        Ok(self.state_ref(h)?.size())
    }

    /// fmi2SerializeFMUstate into `buf` (exactly the serialized size or larger).
    pub fn serialize(&self, h: StateHandle, buf: &mut [u8]) -> Result<Status, Failure> {
        let bytes = self.state_ref(h)?.to_bytes(self.kind);
        if buf.len() < bytes.len() {
            return error(format!(
                "buffer of {} bytes is too small for {}",
                buf.len(),
                bytes.len()
            ));
        }
        buf[..bytes.len()].copy_from_slice(&bytes);
        Ok(Status::Ok)
    }

    /// fmi2DeSerializeFMUstate: a new handle, or `existing` overwritten.
    pub fn deserialize(
        &mut self,
        bytes: &[u8],
        existing: StateHandle,
    ) -> Result<StateHandle, Failure> {
        let s = Snapshot::from_bytes(bytes, self.kind, self.reals.len(), self.ints.len())
            .or_else(error)?;
        if existing.is_null() {
            let b = Box::new(s);
            let h = &*b as *const Snapshot as StateHandle;
            self.states.push(b);
            Ok(h)
        } else {
            let i = self.position(existing).ok_or_else(|| Failure {
                status: Status::Error,
                message: "FMUstate was not created by this instance".into(),
            })?;
            *self.states[i] = s;
            Ok(existing)
        }
    }
}
