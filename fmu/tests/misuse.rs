//! The FMI misuse suite, in process through the exported C functions: every function in every
//! reachable state where the FMI 2.0 state table forbids it, null pointers, unknown value
//! references, non-finite values, bad step sizes and communication points, GUID and resource
//! problems, two instances side by side, FMU state round trips. Each case must give fmi2Error and
//! a log line (a null component cannot be logged to), never a crash, and leave the instance as
//! the standard prescribes (below). The cases are counted, printed, and their number is pinned.
//!
//! Three groups follow other rules, each stated where it is defined: corrupt serialized states
//! ([`corrupt_state_refused`]: fmi2Error, and the instance keeps its mode and values, checked
//! against an untouched twin), log categories ([`logging_categories`]: an unknown one is
//! fmi2Warning and changes nothing; `logCalls` traces every call, [`log_calls_traces_every_call`])
//! and plant steps that cannot be taken to tolerance (fmi2Discard, section 4.2.3).
//!
//! A `harness = false` test, so the counts show in `cargo test` output.
//!
//! The logger is fmi-sys's C `callback_logger_handler`: a real variadic printf-style callback that
//! formats with vsnprintf, so a message passed as the format string would be mangled here.
//!
//! # What a rejected call leaves behind
//!
//! The rule, from the FMI 2.0 standard (wording and section numbers of 2.0.2):
//!
//! - Section 2.1.3 "Status Returned by Functions": after fmi2Error "the simulation cannot be
//!   continued with this FMU instance"; it can be restarted from a formerly stored FMU state with
//!   fmi2SetFMUstate, otherwise fmi2FreeInstance or fmi2Reset must be called; other instances are
//!   not affected. fmi2Fatal means "the model computations are irreparably corrupted for all FMU
//!   instances" (the standard's example: a run-time exception such as an access violation), and
//!   no other function may be called for any instance. A wrong argument or a call in the wrong
//!   state corrupts nothing, so every case here must return exactly fmi2Error, never fmi2Fatal;
//!   fmi2Fatal is left to a panic caught at the C boundary, which no case provokes.
//! - Section 4.2.4 "State Machine of Calling Sequence from Master to Slave": a call that returns
//!   fmi2Error takes the slave to state `error`, where the table allows only the getters
//!   (fmi2GetReal/Integer/Boolean/String, fmi2GetRealOutputDerivatives,
//!   fmi2GetDirectionalDerivative), the FMU-state functions, fmi2SetDebugLogging, fmi2Reset and
//!   fmi2FreeInstance.
//!
//! So [`rejected`] checks after every rejected call:
//!
//! 1. the status is fmi2Error (not fmi2Fatal, not fmi2OK) and the cause is logged;
//! 2. the instance is in state `error`, told apart through the table alone: fmi2GetReal and
//!    fmi2GetRealOutputDerivatives are accepted (instantiated, initializationMode and fatal refuse
//!    one of them), fmi2GetStatus is refused (stepComplete, stepFailed, terminated accept it);
//! 3. every variable (Reals, Integers; there are no Booleans or Strings) reads back bit for bit as
//!    before the call: a rejected call changes nothing (the FMU's all-or-nothing promise; the
//!    table leaves the getters open in `error` so that a master can inspect the last accepted
//!    values);
//! 4. fmi2SetFMUstate with a state taken before the call is accepted, gives those values back,
//!    and the legal continuation from the earlier state (the rest of initialization, one doStep)
//!    gives bit-identical values to the same continuation run before the misuse;
//! 5. fmi2Reset is accepted, and initialization plus one doStep then give a fresh instance's
//!    values bit for bit.

use std::collections::BTreeMap;
use std::ffi::{c_char, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

mod common;

use fmi_sys::fmi2::*;
use fmu::ffi::*;
use fmu::variables::{esc, plant, Kind};

// -- log capture ------------------------------------------------------------------------------

/// Log lines by instance name (fmi-sys's logger uses the instance name as the log target).
struct Sink(Mutex<BTreeMap<String, Vec<String>>>);

impl log::Log for Sink {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        let mut m = self.0.lock().unwrap();
        m.entry(r.target().to_string())
            .or_default()
            .push(r.args().to_string());
    }
    fn flush(&self) {}
}

fn sink() -> &'static Sink {
    static SINK: OnceLock<&'static Sink> = OnceLock::new();
    SINK.get_or_init(|| {
        let s: &'static Sink = Box::leak(Box::new(Sink(Mutex::new(BTreeMap::new()))));
        log::set_logger(s).unwrap();
        log::set_max_level(log::LevelFilter::Trace);
        s
    })
}

fn lines(name: &str) -> Vec<String> {
    sink()
        .0
        .lock()
        .unwrap()
        .get(name)
        .cloned()
        .unwrap_or_default()
}

fn unique_name(tag: &str) -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    format!("{tag}-{}", N.fetch_add(1, Ordering::Relaxed))
}

fn callbacks() -> fmi2CallbackFunctions {
    sink();
    fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }
}

// -- resources --------------------------------------------------------------------------------

fn model(stem: &str) -> PathBuf {
    common::model(stem)
}

/// The scratch folder of the cached resources (removed at the end of `main`).
fn scratch_root() -> &'static Path {
    static ROOT: OnceLock<tempfile::TempDir> = OnceLock::new();
    ROOT.get_or_init(|| common::scratch("vocesc-fmu-misuse-"))
        .path()
}

/// (resource URI, GUID) of an unpacked FMU of `kind` for `stem`, once per process.
fn resources(kind: Kind, stem: &str) -> (String, String) {
    static CACHE: OnceLock<Mutex<BTreeMap<String, (String, String)>>> = OnceLock::new();
    let key = format!("{stem}_{}", kind.suffix());
    let mut m = CACHE.get_or_init(Default::default).lock().unwrap();
    m.entry(key.clone())
        .or_insert_with(|| {
            let r = common::unpack(kind, &model(stem), &scratch_root().join(&key));
            (r.uri, r.guid)
        })
        .clone()
}

// -- instances --------------------------------------------------------------------------------

struct Fmu {
    c: fmi2Component,
    name: String,
    kind: Kind,
    _cb: Box<fmi2CallbackFunctions>,
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) }
    }
}

fn instantiate_raw(
    name: &str,
    ty: fmi2Type,
    guid: Option<&str>,
    uri: Option<&str>,
) -> (fmi2Component, Box<fmi2CallbackFunctions>) {
    let cb = Box::new(callbacks());
    let n = CString::new(name).unwrap();
    let g = guid.map(|g| CString::new(g).unwrap());
    let u = uri.map(|u| CString::new(u).unwrap());
    let c = unsafe {
        fmi2Instantiate(
            n.as_ptr(),
            ty,
            g.as_ref().map_or(std::ptr::null(), |g| g.as_ptr()),
            u.as_ref().map_or(std::ptr::null(), |u| u.as_ptr()),
            &*cb,
            0,
            0,
        )
    };
    (c, cb)
}

fn new(kind: Kind, tag: &str) -> Fmu {
    let (uri, guid) = resources(kind, "mass_spring");
    let name = unique_name(tag);
    let (c, cb) = instantiate_raw(&name, fmi2Type_fmi2CoSimulation, Some(&guid), Some(&uri));
    assert!(!c.is_null(), "instantiate failed: {:?}", lines(&name));
    Fmu {
        c,
        name,
        kind,
        _cb: cb,
    }
}

/// The reachable states, by how to get there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum St {
    Instantiated,
    Initialization,
    StepComplete,
    Terminated,
    Error,
}

const STATES: [St; 5] = [
    St::Instantiated,
    St::Initialization,
    St::StepComplete,
    St::Terminated,
    St::Error,
];

fn in_state(kind: Kind, s: St) -> Fmu {
    let f = new(kind, &format!("{s:?}"));
    unsafe {
        if s == St::Error {
            let vr = [999u32];
            let mut v = [0.0];
            assert_eq!(
                fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_mut_ptr()),
                fmi2Status_fmi2Error
            );
            return f;
        }
        if s == St::Instantiated {
            return f;
        }
        assert_eq!(fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(f.c), 0);
        if s == St::Initialization {
            return f;
        }
        assert_eq!(fmi2ExitInitializationMode(f.c), 0);
        assert_eq!(fmi2DoStep(f.c, 0.0, 1e-3, 1), 0);
        if s == St::Terminated {
            assert_eq!(fmi2Terminate(f.c), 0);
        }
    }
    f
}

/// Expect fmi2Error (section 2.1.3: a misuse is never fmi2Fatal) and a log line containing
/// `needle` for instance `f`.
fn expect_error(f: &Fmu, status: fmi2Status, needle: &str) -> Result<(), String> {
    let l = lines(&f.name);
    if status != fmi2Status_fmi2Error {
        return Err(format!(
            "status {status}, expected fmi2Error (3); log {l:?}"
        ));
    }
    if !l.iter().any(|s| s.contains(needle)) {
        return Err(format!("no log line with `{needle}`: {l:?}"));
    }
    Ok(())
}

// -- after a rejected call (see the module doc) -----------------------------------------------

/// Numbers of Reals and Integers of the mass_spring FMU of `kind`, and one Real output (from
/// the FMU's own variable table, once per kind).
fn layout(kind: Kind) -> (usize, usize, u32) {
    static ESC: OnceLock<(usize, usize, u32)> = OnceLock::new();
    static PLANT: OnceLock<(usize, usize, u32)> = OnceLock::new();
    let cell = match kind {
        Kind::Esc => &ESC,
        Kind::Plant => &PLANT,
    };
    *cell.get_or_init(|| {
        let m = vocesc_core::Model::load(model("mass_spring")).expect("mass_spring");
        let t = fmu::variables::Table::new(kind, &m).expect("variable table");
        let output = match kind {
            Kind::Esc => esc::u_hat(t.n),
            Kind::Plant => plant::j(t.n),
        };
        (t.n_reals, t.n_integers, output as u32)
    })
}

/// Every variable of an instance as the getters give it (Reals as bit patterns).
#[derive(Clone, Debug, PartialEq, Eq)]
struct Values {
    reals: Vec<u64>,
    ints: Vec<i32>,
}

/// All variables through fmi2GetReal/GetInteger; fmi2GetBoolean/GetString (no such variables)
/// must accept an empty request.
fn read_all(f: &Fmu) -> Result<Values, String> {
    let (nr, ni, _) = layout(f.kind);
    let vr: Vec<u32> = (0..nr.max(ni) as u32).collect();
    let mut reals = vec![0.0; nr];
    let mut ints = vec![0; ni];
    let st = unsafe {
        [
            fmi2GetReal(f.c, vr.as_ptr(), nr, reals.as_mut_ptr()),
            fmi2GetInteger(f.c, vr.as_ptr(), ni, ints.as_mut_ptr()),
            fmi2GetBoolean(f.c, vr.as_ptr(), 0, std::ptr::null_mut()),
            fmi2GetString(f.c, vr.as_ptr(), 0, std::ptr::null_mut()),
        ]
    };
    if st != [0; 4] {
        return Err(format!(
            "getters gave {st:?} (Real, Integer, Boolean, String); log {:?}",
            lines(&f.name)
        ));
    }
    Ok(Values {
        reals: reals.iter().map(|v| v.to_bits()).collect(),
        ints,
    })
}

fn same(got: &Values, want: &Values, when: &str) -> Result<(), String> {
    if got == want {
        return Ok(());
    }
    let diff: Vec<String> = (got.reals.iter().zip(&want.reals).enumerate())
        .filter(|(_, (g, w))| g != w)
        .map(|(vr, (g, w))| {
            format!(
                "Real {vr}: {} != {}",
                f64::from_bits(*g),
                f64::from_bits(*w)
            )
        })
        .chain(
            (got.ints.iter().zip(&want.ints).enumerate())
                .filter(|(_, (g, w))| g != w)
                .map(|(vr, (g, w))| format!("Integer {vr}: {g} != {w}")),
        )
        .collect();
    Err(format!("values changed {when}: {}", diff.join(", ")))
}

/// Whether the state table (section 4.2.4) lets the getters run in `s`.
fn getters_allowed(s: St) -> bool {
    s != St::Instantiated
}

/// A fresh instance's values in Instantiated (read in initialization mode, where enter has
/// recomputed the same start values at the same time), and after the continuation from
/// Instantiated: once per kind.
fn fresh(kind: Kind) -> &'static (Values, Values) {
    static ESC: OnceLock<(Values, Values)> = OnceLock::new();
    static PLANT: OnceLock<(Values, Values)> = OnceLock::new();
    let cell = match kind {
        Kind::Esc => &ESC,
        Kind::Plant => &PLANT,
    };
    cell.get_or_init(|| {
        let f = new(kind, "fresh");
        unsafe {
            assert_eq!(fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0), 0);
            assert_eq!(fmi2EnterInitializationMode(f.c), 0);
        }
        let start = read_all(&f).expect("fresh values");
        let g = new(kind, "fresh");
        let stepped = continuation(&g, St::Instantiated).expect("fresh continuation");
        (start, stepped)
    })
}

/// The values before a call in state `s` (for Instantiated, where the getters are closed, those
/// of a fresh instance: every case in Instantiated starts from one).
fn values_in(f: &Fmu, s: St) -> Result<Values, String> {
    if getters_allowed(s) {
        read_all(f)
    } else {
        Ok(fresh(f.kind).0.clone())
    }
}

/// The legal calls that lead on from state `s` to a completed step (section 4.2.4), then all
/// values; from Terminated and Error only the getters lead on.
fn continuation(f: &Fmu, s: St) -> Result<Values, String> {
    let check = |what: &str, st: fmi2Status| {
        if st == 0 {
            Ok(())
        } else {
            Err(format!(
                "{what} gave {st} on the way on from {s:?}; log {:?}",
                lines(&f.name)
            ))
        }
    };
    unsafe {
        if s == St::Instantiated {
            check(
                "fmi2SetupExperiment",
                fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0),
            )?;
            check(
                "fmi2EnterInitializationMode",
                fmi2EnterInitializationMode(f.c),
            )?;
        }
        if matches!(s, St::Instantiated | St::Initialization) {
            check(
                "fmi2ExitInitializationMode",
                fmi2ExitInitializationMode(f.c),
            )?;
        }
        if matches!(s, St::Instantiated | St::Initialization | St::StepComplete) {
            let mut t = f64::NAN;
            check(
                "fmi2GetRealStatus",
                fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t),
            )?;
            check("fmi2DoStep", fmi2DoStep(f.c, t, 1e-3, 1))?;
        }
    }
    read_all(f)
}

/// Checks 2 and 3 of the module doc: the instance is in state `error` and its values are
/// `before`.
fn in_error_state(f: &Fmu, before: &Values) -> Result<(), String> {
    let now = read_all(f).map_err(|e| format!("in state error the getters must work: {e}"))?;
    same(&now, before, "by the rejected call")?;
    let (_, _, output) = layout(f.kind);
    let (vr, order, mut v) = ([output], [1], [0.0]);
    let st = unsafe {
        fmi2GetRealOutputDerivatives(f.c, vr.as_ptr(), 1, order.as_ptr(), v.as_mut_ptr())
    };
    if st != 0 {
        return Err(format!(
            "fmi2GetRealOutputDerivatives gave {st} after the rejected call (allowed in error)"
        ));
    }
    let mut s = 0;
    let st = unsafe { fmi2GetStatus(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut s) };
    if st != fmi2Status_fmi2Error {
        return Err(format!(
            "fmi2GetStatus gave {st} after the rejected call: not in state error"
        ));
    }
    Ok(())
}

fn get_state(f: &Fmu) -> Result<fmi2FMUstate, String> {
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    match unsafe { fmi2GetFMUstate(f.c, &mut s) } {
        0 if !s.is_null() => Ok(s),
        st => Err(format!(
            "fmi2GetFMUstate gave {st}; log {:?}",
            lines(&f.name)
        )),
    }
}

fn set_state(f: &Fmu, s: fmi2FMUstate, when: &str) -> Result<(), String> {
    match unsafe { fmi2SetFMUstate(f.c, s) } {
        0 => Ok(()),
        st => Err(format!("fmi2SetFMUstate {when} gave {st}")),
    }
}

/// Check 5 of the module doc: fmi2Reset, then a fresh instance's run. With `stepping`, the
/// instance is in stepComplete: an input and its slope are set away from their start values
/// first, so that a reset that kept them would show (the initialization refresh recomputes
/// everything else from the parameters).
fn reset_works(f: &Fmu, stepping: bool) -> Result<(), String> {
    if stepping {
        let input = match f.kind {
            Kind::Esc => esc::J,
            Kind::Plant => plant::u(0),
        } as u32;
        let (vr, order, v, dv) = ([input], [1], [0.75], [-2.0]);
        let st = unsafe {
            [
                fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()),
                fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, order.as_ptr(), dv.as_ptr()),
            ]
        };
        if st != [0, 0] {
            return Err(format!("setting an input before fmi2Reset gave {st:?}"));
        }
    }
    let st = unsafe { fmi2Reset(f.c) };
    if st != 0 {
        return Err(format!("fmi2Reset gave {st} after the rejected call"));
    }
    let after = continuation(f, St::Instantiated)?;
    same(
        &after,
        &fresh(f.kind).1,
        "in a run after fmi2Reset (against a fresh instance)",
    )
}

/// `call` (legal FMU-state calls that set nothing up, then one call that must be rejected) on
/// `f`, which is in state `s`, with every check of the module doc.
fn rejected(
    f: &Fmu,
    s: St,
    needle: &str,
    call: impl FnOnce(&Fmu) -> fmi2Status,
) -> Result<(), String> {
    let before = values_in(f, s)?;
    let pre = get_state(f)?;
    let control = continuation(f, s)?;
    set_state(f, pre, "before the misuse")?;
    expect_error(f, call(f), needle)?;
    in_error_state(f, &before)?;
    set_state(f, pre, "after the misuse")?;
    if getters_allowed(s) {
        same(
            &read_all(f)?,
            &before,
            "by fmi2SetFMUstate after the misuse",
        )?;
    }
    let resumed = continuation(f, s)?;
    same(
        &resumed,
        &control,
        "in the continuation after fmi2SetFMUstate",
    )?;
    // After the continuation the instance is in stepComplete unless it started in terminated
    // or error.
    reset_works(
        f,
        matches!(s, St::Instantiated | St::Initialization | St::StepComplete),
    )?;
    let mut pre = pre;
    match unsafe { fmi2FreeFMUstate(f.c, &mut pre) } {
        0 => Ok(()),
        st => Err(format!("fmi2FreeFMUstate gave {st}")),
    }
}

/// [`rejected`] on a new `kind` instance brought to state `s`.
fn on(
    kind: Kind,
    s: St,
    needle: &str,
    call: impl FnOnce(&Fmu) -> fmi2Status,
) -> Result<(), String> {
    let f = in_state(kind, s);
    rejected(&f, s, needle, call)
}

/// The number of cases, pinned: a case that disappears (or one added) must show up here.
const CASES: usize = 171;

/// Cases run so far (the groups run one after another in `main`).
static TOTAL: AtomicUsize = AtomicUsize::new(0);

type Case = (String, Box<dyn Fn() -> Result<(), String>>);

fn run(group: &str, cases: Vec<Case>) {
    let n = cases.len();
    let mut failed = Vec::new();
    for (name, f) in cases {
        if let Err(e) = f() {
            failed.push(format!("{name}: {e}"));
        }
    }
    println!("misuse [{group}]: {n} cases, {} failed", failed.len());
    TOTAL.fetch_add(n, Ordering::Relaxed);
    assert!(failed.is_empty(), "{group}:\n{}", failed.join("\n"));
}

// -- the state table --------------------------------------------------------------------------

type ApiCall = fn(fmi2Component) -> fmi2Status;

/// Every API function with valid arguments, and the states (FMI 2.0 CS state table) in which the
/// standard allows it. Written out from the standard, not from the FMU's own table.
fn api() -> Vec<(&'static str, ApiCall, &'static [St])> {
    use St::*;
    const GET: &[St] = &[Initialization, StepComplete, Terminated, Error];
    const SET: &[St] = &[Instantiated, Initialization, StepComplete];
    unsafe {
        vec![
            (
                "fmi2SetupExperiment",
                |c| fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
                &[Instantiated],
            ),
            (
                "fmi2EnterInitializationMode",
                |c| fmi2EnterInitializationMode(c),
                &[Instantiated],
            ),
            (
                "fmi2ExitInitializationMode",
                |c| fmi2ExitInitializationMode(c),
                &[Initialization],
            ),
            ("fmi2Terminate", |c| fmi2Terminate(c), &[StepComplete]),
            (
                "fmi2GetReal",
                |c| {
                    let (vr, mut v) = ([0u32], [0.0]);
                    fmi2GetReal(c, vr.as_ptr(), 1, v.as_mut_ptr())
                },
                GET,
            ),
            (
                "fmi2GetInteger",
                |c| fmi2GetInteger(c, std::ptr::null(), 0, std::ptr::null_mut()),
                GET,
            ),
            (
                "fmi2GetBoolean",
                |c| fmi2GetBoolean(c, std::ptr::null(), 0, std::ptr::null_mut()),
                GET,
            ),
            (
                "fmi2GetString",
                |c| fmi2GetString(c, std::ptr::null(), 0, std::ptr::null_mut()),
                GET,
            ),
            (
                "fmi2SetReal",
                |c| {
                    let (vr, v) = ([esc::J as u32], [1.0]);
                    fmi2SetReal(c, vr.as_ptr(), 1, v.as_ptr())
                },
                SET,
            ),
            (
                "fmi2SetInteger",
                |c| fmi2SetInteger(c, std::ptr::null(), 0, std::ptr::null()),
                SET,
            ),
            (
                "fmi2SetBoolean",
                |c| fmi2SetBoolean(c, std::ptr::null(), 0, std::ptr::null()),
                SET,
            ),
            (
                "fmi2SetString",
                |c| fmi2SetString(c, std::ptr::null(), 0, std::ptr::null()),
                SET,
            ),
            (
                "fmi2SetRealInputDerivatives",
                |c| {
                    let (vr, o, v) = ([esc::J as u32], [1], [0.5]);
                    fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, o.as_ptr(), v.as_ptr())
                },
                SET,
            ),
            (
                "fmi2GetRealOutputDerivatives",
                |c| {
                    let (vr, o, mut v) = ([esc::u(0) as u32], [1], [0.0]);
                    fmi2GetRealOutputDerivatives(c, vr.as_ptr(), 1, o.as_ptr(), v.as_mut_ptr())
                },
                &[StepComplete, Terminated, Error],
            ),
            (
                "fmi2GetDirectionalDerivative",
                |c| {
                    let (u, k, dv, mut out) =
                        ([esc::u(0) as u32], [esc::u_hat(1) as u32], [1.0], [0.0]);
                    fmi2GetDirectionalDerivative(
                        c,
                        u.as_ptr(),
                        1,
                        k.as_ptr(),
                        1,
                        dv.as_ptr(),
                        out.as_mut_ptr(),
                    )
                },
                GET,
            ),
            (
                "fmi2DoStep",
                |c| fmi2DoStep(c, 1e-3, 1e-3, 1),
                &[StepComplete],
            ),
            (
                "fmi2GetStatus",
                |c| {
                    let mut s = 0;
                    fmi2GetStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut s)
                },
                &[StepComplete, Terminated],
            ),
            (
                "fmi2GetRealStatus",
                |c| {
                    let mut s = 0.0;
                    fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut s)
                },
                &[StepComplete, Terminated],
            ),
            (
                "fmi2GetBooleanStatus",
                |c| {
                    let mut s = 0;
                    fmi2GetBooleanStatus(c, fmi2StatusKind_fmi2Terminated, &mut s)
                },
                &[StepComplete, Terminated],
            ),
        ]
    }
}

fn forbidden_calls_in_every_state() {
    let mut cases: Vec<Case> = Vec::new();
    let mut allowed_ok = 0;
    for (name, call, allowed) in api() {
        for s in STATES {
            if allowed.contains(&s) {
                // Sanity: where allowed, the same call succeeds (so the forbidden ones test the
                // state, not the arguments).
                let f = in_state(Kind::Esc, s);
                let st = call(f.c);
                assert!(st == 0, "{name} in {s:?}: {st} {:?}", lines(&f.name));
                allowed_ok += 1;
                continue;
            }
            cases.push((
                format!("{name} in {s:?}"),
                Box::new(move || {
                    on(
                        Kind::Esc,
                        s,
                        &format!("{name} is not allowed in state"),
                        |f| call(f.c),
                    )
                }),
            ));
        }
    }
    // CancelStep: no step is ever pending, so it is forbidden everywhere.
    for s in STATES {
        cases.push((
            format!("fmi2CancelStep in {s:?}"),
            Box::new(move || {
                on(Kind::Esc, s, "fmi2CancelStep is not allowed", |f| unsafe {
                    fmi2CancelStep(f.c)
                })
            }),
        ));
    }
    println!("misuse [state table]: {allowed_ok} allowed calls succeeded");
    run("state table", cases);
}

// -- arguments --------------------------------------------------------------------------------

fn stepping(kind: Kind) -> Fmu {
    in_state(kind, St::StepComplete)
}

macro_rules! case {
    ($cases:ident, $name:expr, $body:expr) => {
        $cases.push(($name.to_string(), Box::new($body)));
    };
}

fn null_pointers_unknown_references_and_bad_values() {
    use St::{Instantiated, StepComplete};
    let mut c: Vec<Case> = Vec::new();
    let null_r = std::ptr::null::<f64>();
    case!(c, "GetReal vr NULL", move || {
        on(Kind::Esc, StepComplete, "vr is NULL", |f| {
            let mut v = [0.0];
            unsafe { fmi2GetReal(f.c, std::ptr::null(), 1, v.as_mut_ptr()) }
        })
    });
    case!(c, "GetReal value NULL", move || {
        on(Kind::Esc, StepComplete, "value is NULL", |f| {
            let vr = [0u32];
            unsafe { fmi2GetReal(f.c, vr.as_ptr(), 1, std::ptr::null_mut()) }
        })
    });
    case!(c, "SetReal value NULL", move || {
        on(Kind::Esc, StepComplete, "value is NULL", |f| {
            let vr = [0u32];
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, null_r) }
        })
    });
    case!(c, "GetFMUstate NULL", || {
        on(Kind::Esc, StepComplete, "FMUstate is NULL", |f| unsafe {
            fmi2GetFMUstate(f.c, std::ptr::null_mut())
        })
    });
    case!(c, "SerializedFMUstateSize size NULL", || {
        on(Kind::Esc, StepComplete, "size is NULL", |f| {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, 0);
            unsafe { fmi2SerializedFMUstateSize(f.c, s, std::ptr::null_mut()) }
        })
    });
    case!(c, "DeSerializeFMUstate bytes NULL", || {
        on(Kind::Esc, StepComplete, "serializedState is NULL", |f| {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            unsafe { fmi2DeSerializeFMUstate(f.c, std::ptr::null(), 64, &mut s) }
        })
    });
    case!(c, "SetDebugLogging categories NULL", || {
        on(Kind::Esc, StepComplete, "categories is NULL", |f| unsafe {
            fmi2SetDebugLogging(f.c, 1, 1, std::ptr::null())
        })
    });
    case!(c, "GetRealStatus value NULL", || {
        on(Kind::Esc, StepComplete, "value is NULL", |f| unsafe {
            fmi2GetRealStatus(f.c, 2, std::ptr::null_mut())
        })
    });
    case!(c, "SetRealInputDerivatives order NULL", || {
        on(Kind::Esc, StepComplete, "order is NULL", |f| {
            let (vr, v) = ([0u32], [1.0]);
            unsafe {
                fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, std::ptr::null(), v.as_ptr())
            }
        })
    });
    for (vr, kind) in [
        (999u32, Kind::Esc),
        (esc::count(1) as u32, Kind::Esc),
        (u32::MAX, Kind::Plant),
    ] {
        case!(c, format!("GetReal unknown vr {vr}"), move || {
            let needle = format!("unknown Real value reference {vr}");
            on(kind, StepComplete, &needle, |f| {
                let (vrs, mut v) = ([vr], [0.0]);
                unsafe { fmi2GetReal(f.c, vrs.as_ptr(), 1, v.as_mut_ptr()) }
            })
        });
        case!(c, format!("SetReal unknown vr {vr}"), move || {
            let needle = format!("unknown Real value reference {vr}");
            on(kind, StepComplete, &needle, |f| {
                let (vrs, v) = ([vr], [0.0]);
                unsafe { fmi2SetReal(f.c, vrs.as_ptr(), 1, v.as_ptr()) }
            })
        });
    }
    case!(c, "GetInteger unknown vr on the ESC", || {
        on(
            Kind::Esc,
            StepComplete,
            "unknown Integer value reference 0",
            |f| {
                let (vr, mut v) = ([0u32], [0]);
                unsafe { fmi2GetInteger(f.c, vr.as_ptr(), 1, v.as_mut_ptr()) }
            },
        )
    });
    case!(c, "GetBoolean any vr", || {
        on(Kind::Plant, StepComplete, "no Boolean variables", |f| {
            let (vr, mut v) = ([0u32], [0]);
            unsafe { fmi2GetBoolean(f.c, vr.as_ptr(), 1, v.as_mut_ptr()) }
        })
    });
    case!(c, "SetString any vr", || {
        on(Kind::Plant, StepComplete, "no String variables", |f| {
            let s = c"x";
            let (vr, v) = ([0u32], [s.as_ptr()]);
            unsafe { fmi2SetString(f.c, vr.as_ptr(), 1, v.as_ptr()) }
        })
    });
    case!(c, "SetReal an output", || {
        on(Kind::Esc, StepComplete, "cannot be set", |f| {
            let (vr, v) = ([esc::u(0) as u32], [1.0]);
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) }
        })
    });
    case!(c, "SetReal a fixed parameter after initialization", || {
        on(
            Kind::Esc,
            StepComplete,
            "cannot be set in state StepComplete",
            |f| {
                let (vr, v) = ([esc::k(1) as u32], [1.0]);
                unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) }
            },
        )
    });
    // All or nothing: a valid entry before the rejected one must not be applied either.
    case!(
        c,
        "SetReal [J, k] after initialization sets neither",
        || {
            on(
                Kind::Esc,
                StepComplete,
                "cannot be set in state StepComplete",
                |f| {
                    let (vr, v) = ([esc::J as u32, esc::k(1) as u32], [2.5, 1.0]);
                    unsafe { fmi2SetReal(f.c, vr.as_ptr(), 2, v.as_ptr()) }
                },
            )
        }
    );
    case!(
        c,
        "SetReal [u[1], u[1] = NaN] on the plant sets neither",
        || {
            on(Kind::Plant, StepComplete, "is not finite", |f| {
                let vr = [plant::u(0) as u32; 2];
                let v = [4.0, f64::NAN];
                unsafe { fmi2SetReal(f.c, vr.as_ptr(), 2, v.as_ptr()) }
            })
        }
    );
    for (what, v) in [
        ("NaN", f64::NAN),
        ("+Inf", f64::INFINITY),
        ("-Inf", f64::NEG_INFINITY),
    ] {
        case!(c, format!("SetReal J = {what}"), move || {
            on(Kind::Esc, StepComplete, "is not finite", |f| {
                let (vr, vals) = ([esc::J as u32], [v]);
                unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, vals.as_ptr()) }
            })
        });
        case!(
            c,
            format!("SetReal u[1] = {what} on the plant"),
            move || {
                on(Kind::Plant, StepComplete, "is not finite", |f| {
                    let (vr, vals) = ([plant::u(0) as u32], [v]);
                    unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, vals.as_ptr()) }
                })
            }
        );
        case!(c, format!("SetRealInputDerivatives = {what}"), move || {
            on(Kind::Esc, StepComplete, "is not finite", |f| {
                let (vr, o, vals) = ([esc::J as u32], [1], [v]);
                unsafe {
                    fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), vals.as_ptr())
                }
            })
        });
    }
    case!(c, "parameter k = NaN before initialization", || {
        on(Kind::Esc, Instantiated, "is not finite", |f| {
            let (vr, v) = ([esc::k(1) as u32], [f64::NAN]);
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) }
        })
    });
    case!(c, "omega = 0", || {
        on(
            Kind::Esc,
            Instantiated,
            "`omega` = 0.0 is outside its declared range",
            |f| {
                let (vr, v) = ([esc::omega(1) as u32], [0.0]);
                unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) }
            },
        )
    });
    case!(
        c,
        "[k = 2, omega = -1] before initialization sets neither",
        || {
            on(
                Kind::Esc,
                Instantiated,
                "`omega` = -1.0 is outside its declared range",
                |f| {
                    let (vr, v) = ([esc::k(1) as u32, esc::omega(1) as u32], [2.0, -1.0]);
                    unsafe { fmi2SetReal(f.c, vr.as_ptr(), 2, v.as_ptr()) }
                },
            )
        }
    );
    case!(c, "omega = 0 in initialization mode", || {
        on(
            Kind::Esc,
            St::Initialization,
            "`omega` = 0.0 is outside its declared range",
            |f| {
                let (vr, v) = ([esc::omega(1) as u32], [0.0]);
                unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) }
            },
        )
    });
    case!(c, "substeps = 0", || {
        on(Kind::Plant, Instantiated, "substeps", |f| {
            let (vr, v) = ([plant::SUBSTEPS as u32], [0]);
            unsafe { fmi2SetInteger(f.c, vr.as_ptr(), 1, v.as_ptr()) }
        })
    });
    case!(c, "substeps = 2000000", || {
        on(Kind::Plant, Instantiated, "must be in [1, 1000000]", |f| {
            let (vr, v) = ([plant::SUBSTEPS as u32], [2_000_000]);
            unsafe { fmi2SetInteger(f.c, vr.as_ptr(), 1, v.as_ptr()) }
        })
    });
    case!(c, "input derivative of an output", || {
        on(Kind::Esc, StepComplete, "is not a Real input", |f| {
            let (vr, o, v) = ([esc::u_hat(1) as u32], [1], [1.0]);
            unsafe { fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_ptr()) }
        })
    });
    case!(c, "input derivative order 2", || {
        on(Kind::Esc, StepComplete, "only order 1", |f| {
            let (vr, o, v) = ([esc::J as u32], [2], [1.0]);
            unsafe { fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_ptr()) }
        })
    });
    case!(c, "output derivative of an input", || {
        on(Kind::Plant, StepComplete, "is not a Real output", |f| {
            let (vr, o, mut v) = ([plant::u(0) as u32], [1], [0.0]);
            unsafe { fmi2GetRealOutputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_mut_ptr()) }
        })
    });
    case!(c, "output derivative order 2", || {
        on(
            Kind::Esc,
            StepComplete,
            "maxOutputDerivativeOrder is 1",
            |f| {
                let (vr, o, mut v) = ([esc::u_hat(1) as u32], [2], [0.0]);
                unsafe {
                    fmi2GetRealOutputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_mut_ptr())
                }
            },
        )
    });
    // fmi2GetDirectionalDerivative: unknowns are outputs and state derivatives, knowns inputs
    // and states; every array with a nonzero count must be there.
    type Dd = (Kind, [u32; 1], [u32; 1], [f64; 1], &'static str);
    let dd: [(&str, Dd); 6] = [
        (
            "directional derivative, unknown value reference",
            (
                Kind::Esc,
                [999],
                [esc::J as u32],
                [1.0],
                "unknown Real value reference 999",
            ),
        ),
        (
            "directional derivative of a parameter",
            (
                Kind::Esc,
                [esc::k(1) as u32],
                [esc::J as u32],
                [1.0],
                "`k` (value reference 3) is neither an output nor a state derivative",
            ),
        ),
        (
            "directional derivative with respect to a parameter",
            (
                Kind::Esc,
                [esc::der_u_hat(1) as u32],
                [esc::omega(1) as u32],
                [1.0],
                "`omega` (value reference 4) is neither an input nor a state",
            ),
        ),
        (
            "directional derivative with respect to an output that is no state",
            (
                Kind::Plant,
                [plant::j(1) as u32],
                [plant::j(1) as u32],
                [1.0],
                "`J` (value reference 3) is neither an input nor a state",
            ),
        ),
        (
            "directional derivative, plant, unknown known value reference",
            (
                Kind::Plant,
                [plant::j(1) as u32],
                [4096],
                [1.0],
                "unknown Real value reference 4096",
            ),
        ),
        (
            "directional derivative, dvKnown NaN",
            (
                Kind::Esc,
                [esc::der_u_hat(1) as u32],
                [esc::J as u32],
                [f64::NAN],
                "dvKnown[0] = NaN is not finite",
            ),
        ),
    ];
    for (name, (kind, unknown, known, dv, needle)) in dd {
        case!(c, name, move || {
            on(kind, StepComplete, needle, |f| {
                let mut out = [0.0];
                unsafe {
                    fmi2GetDirectionalDerivative(
                        f.c,
                        unknown.as_ptr(),
                        1,
                        known.as_ptr(),
                        1,
                        dv.as_ptr(),
                        out.as_mut_ptr(),
                    )
                }
            })
        });
    }
    // NULL arrays with a count of 1, one at a time.
    for null in 0..4 {
        let what = ["vUnknown_ref", "vKnown_ref", "dvKnown", "dvUnknown"][null];
        case!(
            c,
            &format!("directional derivative, {what} NULL"),
            move || {
                on(Kind::Esc, StepComplete, &format!("{what} is NULL"), |f| {
                    let (u, k, dv, mut out) =
                        ([esc::u_hat(1) as u32], [esc::J as u32], [1.0], [0.0]);
                    let p = |i: usize| null == i;
                    unsafe {
                        fmi2GetDirectionalDerivative(
                            f.c,
                            if p(0) { std::ptr::null() } else { u.as_ptr() },
                            1,
                            if p(1) { std::ptr::null() } else { k.as_ptr() },
                            1,
                            if p(2) { std::ptr::null() } else { dv.as_ptr() },
                            if p(3) {
                                std::ptr::null_mut()
                            } else {
                                out.as_mut_ptr()
                            },
                        )
                    }
                })
            }
        );
    }
    case!(c, "SetupExperiment startTime NaN", || {
        on(
            Kind::Esc,
            Instantiated,
            "startTime NaN is not finite",
            |f| unsafe { fmi2SetupExperiment(f.c, 0, 0.0, f64::NAN, 0, 0.0) },
        )
    });
    case!(c, "SetupExperiment stopTime before startTime", || {
        on(
            Kind::Esc,
            Instantiated,
            "must be finite and not before",
            |f| unsafe { fmi2SetupExperiment(f.c, 0, 0.0, 1.0, 1, 0.5) },
        )
    });
    run("arguments", c);
}

fn step_sizes_and_communication_points() {
    let mut c: Vec<Case> = Vec::new();
    /// A new instance through initialization at t = 0 (stop time `stop`), not stepped yet.
    fn initialized(kind: Kind, tag: &str, stop: Option<f64>) -> Fmu {
        let f = new(kind, tag);
        unsafe {
            let (defined, stop) = stop.map_or((0, 0.0), |s| (1, s));
            assert_eq!(fmi2SetupExperiment(f.c, 0, 0.0, 0.0, defined, stop), 0);
            assert_eq!(fmi2EnterInitializationMode(f.c), 0);
            assert_eq!(fmi2ExitInitializationMode(f.c), 0);
        }
        f
    }
    for (t, h, needle) in [
        (0.0, 0.0, "communicationStepSize must be positive"),
        (0.0, -1e-3, "communicationStepSize must be positive"),
        (0.0, f64::NAN, "communicationStepSize must be positive"),
        (0.0, f64::INFINITY, "communicationStepSize must be positive"),
        (
            f64::NAN,
            1e-3,
            "currentCommunicationPoint NaN is not finite",
        ),
        (0.5, 1e-3, "does not match"),
        (-1e-3, 1e-3, "does not match"),
    ] {
        for kind in [Kind::Esc, Kind::Plant] {
            case!(c, format!("{kind:?} DoStep(t={t}, h={h})"), move || {
                let f = initialized(kind, "step", None);
                rejected(&f, St::StepComplete, needle, |f| unsafe {
                    fmi2DoStep(f.c, t, h, 1)
                })
            });
        }
    }
    case!(c, "step past the stop time", || {
        let f = initialized(Kind::Esc, "past-stop", Some(0.01));
        rejected(&f, St::StepComplete, "passes the stop time", |f| unsafe {
            fmi2DoStep(f.c, 0.0, 0.02, 1)
        })
    });
    // No step can succeed from the state before (u = 1e300), so the continuation after
    // fmi2SetFMUstate first takes the input back; otherwise the checks of `rejected`.
    case!(
        c,
        "plant diverges to non-finite numbers (method = RK4)",
        || {
            let f = new(Kind::Plant, "diverge");
            let (vr, v) = ([plant::METHOD as u32], [plant::METHOD_RK4]);
            if unsafe { fmi2SetInteger(f.c, vr.as_ptr(), 1, v.as_ptr()) } != 0 {
                return Err("SetInteger method = RK4 refused".into());
            }
            start(&f);
            if set(&f, plant::u(0), 1e300) != 0 {
                return Err("SetReal u[1] = 1e300 refused".into());
            }
            let before = read_all(&f)?;
            let mut pre = get_state(&f)?;
            expect_error(
                &f,
                unsafe { fmi2DoStep(f.c, 0.0, 1e10, 1) },
                "left the finite numbers",
            )?;
            in_error_state(&f, &before)?;
            set_state(&f, pre, "after the failed step")?;
            same(
                &read_all(&f)?,
                &before,
                "by fmi2SetFMUstate after the failed step",
            )?;
            if set(&f, plant::u(0), 0.0) != 0 {
                return Err("SetReal u[1] = 0 refused after fmi2SetFMUstate".into());
            }
            continuation(&f, St::StepComplete)?;
            reset_works(&f, true)?;
            match unsafe { fmi2FreeFMUstate(f.c, &mut pre) } {
                0 => Ok(()),
                st => Err(format!("fmi2FreeFMUstate gave {st}")),
            }
        }
    );
    // FMI 2.0, section 4.2.3: fmi2Discard from fmi2DoStep means the slave computed only a
    // subinterval; fmi2GetRealStatus(fmi2LastSuccessfulTime) says up to where, and
    // fmi2GetBooleanStatus(fmi2Terminated) whether the slave wants the simulation to end. The
    // master may redo the step from a saved state with fmi2SetFMUstate and a shorter step.
    for (what, max_steps, u, h, needle, terminate) in [
        ("diverges (bound 1e12)", None, 1e300, 1e10, "diverged", 1),
        (
            "runs out of its step budget",
            Some(20),
            0.0,
            100.0,
            "more than 20 steps",
            0,
        ),
    ] {
        case!(c, format!("DP5 step that {what}: fmi2Discard"), move || {
            let f = new(Kind::Plant, "discard");
            if let Some(m) = max_steps {
                let (vr, v) = ([plant::MAX_STEPS as u32], [m]);
                if unsafe { fmi2SetInteger(f.c, vr.as_ptr(), 1, v.as_ptr()) } != 0 {
                    return Err("SetInteger max_steps refused".into());
                }
            }
            start(&f);
            if set(&f, plant::u(0), u) != 0 {
                return Err("SetReal u[1] refused".into());
            }
            let before = read_all(&f)?;
            let mut pre = get_state(&f)?;
            let st = unsafe { fmi2DoStep(f.c, 0.0, h, 1) };
            let l = lines(&f.name);
            if st != fmi2Status_fmi2Discard || !l.iter().any(|s| s.contains(needle)) {
                return Err(format!("status {st} (expected fmi2Discard, 2), log {l:?}"));
            }
            same(
                &read_all(&f)?,
                &before,
                "by the discarded step (the plant stays at t0)",
            )?;
            let (mut t, mut ds, mut term) = (f64::NAN, 99, 99);
            let st = unsafe {
                [
                    fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t),
                    fmi2GetStatus(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut ds),
                    fmi2GetBooleanStatus(f.c, fmi2StatusKind_fmi2Terminated, &mut term),
                ]
            };
            if st != [0; 3] || t != 0.0 || ds != fmi2Status_fmi2Discard || term != terminate {
                return Err(format!(
                    "statuses {st:?}: last successful time {t} (0), doStep status {ds} (2), \
                     terminated {term} ({terminate})"
                ));
            }
            // State stepFailed: no further step; fmi2SetFMUstate leads back.
            set_state(&f, pre, "after the discarded step")?;
            if set(&f, plant::u(0), 0.0) != 0 {
                return Err("SetReal u[1] = 0 refused after fmi2SetFMUstate".into());
            }
            let st = unsafe { fmi2DoStep(f.c, 0.0, 1e-3, 1) };
            if st != 0 {
                return Err(format!("a short step after fmi2SetFMUstate gave {st}"));
            }
            match unsafe { fmi2FreeFMUstate(f.c, &mut pre) } {
                0 => Ok(()),
                st => Err(format!("fmi2FreeFMUstate gave {st}")),
            }
        });
    }
    run("steps", c);
}

fn instantiation_problems_return_null_with_a_log_line() {
    let mut c: Vec<Case> = Vec::new();
    fn null_with(
        name: &str,
        ty: fmi2Type,
        guid: Option<&str>,
        uri: Option<&str>,
        needle: &str,
    ) -> Result<(), String> {
        let (comp, _cb) = instantiate_raw(name, ty, guid, uri);
        if !comp.is_null() {
            unsafe { fmi2FreeInstance(comp) };
            return Err("instantiated".into());
        }
        let l = lines(name);
        if !l.iter().any(|s| s.contains(needle)) {
            return Err(format!("no `{needle}` in {l:?}"));
        }
        // The next legal call, a correct fmi2Instantiate, gives a working fresh instance (a
        // failed instantiation leaves nothing behind that other instances could see).
        let g = new(Kind::Esc, "after-null");
        same(
            &continuation(&g, St::Instantiated)?,
            &fresh(Kind::Esc).1,
            "in an instance made after the failed fmi2Instantiate",
        )
    }
    case!(c, "GUID mismatch", || {
        let (uri, _) = resources(Kind::Esc, "mass_spring");
        null_with(
            &unique_name("guid"),
            1,
            Some("{0}"),
            Some(&uri),
            "GUID mismatch",
        )
    });
    case!(c, "GUID of the other kind", || {
        let (uri, _) = resources(Kind::Esc, "mass_spring");
        let (_, g) = resources(Kind::Plant, "mass_spring");
        null_with(
            &unique_name("guid2"),
            1,
            Some(&g),
            Some(&uri),
            "GUID mismatch",
        )
    });
    case!(c, "GUID NULL", || {
        let (uri, _) = resources(Kind::Esc, "mass_spring");
        null_with(
            &unique_name("guidnull"),
            1,
            None,
            Some(&uri),
            "fmuGUID is NULL",
        )
    });
    case!(c, "missing resources folder", || {
        let (_, g) = resources(Kind::Esc, "mass_spring");
        null_with(
            &unique_name("nores"),
            1,
            Some(&g),
            Some("file:///nonexistent/vocesc/resources"),
            "does not exist",
        )
    });
    case!(c, "resource location NULL", || {
        let (_, g) = resources(Kind::Esc, "mass_spring");
        null_with(
            &unique_name("locnull"),
            1,
            Some(&g),
            None,
            "fmuResourceLocation is NULL",
        )
    });
    case!(c, "resource location not a file URI", || {
        let (_, g) = resources(Kind::Esc, "mass_spring");
        null_with(
            &unique_name("http"),
            1,
            Some(&g),
            Some("http://example.com/r"),
            "not a file: URI",
        )
    });
    case!(c, "resource location on a remote host", || {
        let (_, g) = resources(Kind::Esc, "mass_spring");
        null_with(
            &unique_name("remote"),
            1,
            Some(&g),
            Some("file://server/share/resources"),
            "remote host",
        )
    });
    case!(c, "model exchange requested", || {
        let (uri, g) = resources(Kind::Esc, "mass_spring");
        null_with(
            &unique_name("me"),
            0,
            Some(&g),
            Some(&uri),
            "only co-simulation",
        )
    });
    case!(c, "empty instance name", || {
        let (uri, g) = resources(Kind::Esc, "mass_spring");
        null_with(
            "",
            1,
            Some(&g),
            Some(&uri),
            "instanceName must not be empty",
        )
    });
    case!(c, "bad model file gives a located error", || {
        let scratch = common::scratch("vocesc-fmu-badmodel-");
        let dir = scratch.path();
        let common::Unpacked { uri, guid: g, .. } =
            common::unpack(Kind::Plant, &model("mass_spring"), dir);
        let p = dir.join("resources").join("mass_spring.toml");
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("J = \"(x - x_desired)^2\"", "J = \"(x - x_desired\"");
        let line = text.lines().position(|l| l.starts_with("J = ")).unwrap() + 1;
        std::fs::write(&p, text).unwrap();
        null_with(
            &unique_name("badmodel"),
            1,
            Some(&g),
            Some(&uri),
            &format!("mass_spring.toml:{line}:"),
        )
    });
    case!(
        c,
        "null component everywhere (no log possible): error status",
        || {
            let n = std::ptr::null_mut();
            let st = unsafe {
                [
                    fmi2SetupExperiment(n, 0, 0.0, 0.0, 0, 0.0),
                    fmi2EnterInitializationMode(n),
                    fmi2ExitInitializationMode(n),
                    fmi2DoStep(n, 0.0, 1.0, 0),
                    fmi2Terminate(n),
                    fmi2Reset(n),
                    fmi2GetReal(n, std::ptr::null(), 0, std::ptr::null_mut()),
                    fmi2SetFMUstate(n, std::ptr::null_mut()),
                ]
            };
            unsafe { fmi2FreeInstance(n) };
            if st.iter().all(|&s| s == fmi2Status_fmi2Error) {
                Ok(())
            } else {
                Err(format!("{st:?}"))
            }
        }
    );
    run("instantiation", c);
}

// -- instances side by side, states -----------------------------------------------------------

fn get(f: &Fmu, vr: usize) -> f64 {
    let (vrs, mut v) = ([vr as u32], [0.0]);
    assert_eq!(
        unsafe { fmi2GetReal(f.c, vrs.as_ptr(), 1, v.as_mut_ptr()) },
        0
    );
    v[0]
}

fn set(f: &Fmu, vr: usize, v: f64) -> fmi2Status {
    let (vrs, vals) = ([vr as u32], [v]);
    unsafe { fmi2SetReal(f.c, vrs.as_ptr(), 1, vals.as_ptr()) }
}

fn start(f: &Fmu) {
    unsafe {
        assert_eq!(fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(f.c), 0);
        assert_eq!(fmi2ExitInitializationMode(f.c), 0);
    }
}

fn two_instances_stepped_alternately_do_not_cross_talk() {
    // û = k J sin ωt for constant J: each instance against its own closed form.
    let a = new(Kind::Esc, "A");
    let b = new(Kind::Esc, "B");
    assert_eq!(set(&a, esc::k(1), 5.0), 0);
    assert_eq!(set(&b, esc::k(1), -3.0), 0);
    assert_eq!(set(&b, esc::omega(1), 20.0), 0);
    start(&a);
    start(&b);
    set(&a, esc::J, 2.0);
    set(&b, esc::J, 0.5);
    let (mut t, h) = (0.0, 1e-3);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        unsafe {
            assert_eq!(fmi2DoStep(a.c, t, h, 1), 0);
            assert_eq!(fmi2DoStep(b.c, t, h, 1), 0);
        }
        t += h;
        worst = worst.max((get(&a, esc::u_hat(1)) - 5.0 * 2.0 * (50.0 * t).sin()).abs());
        worst = worst.max((get(&b, esc::u_hat(1)) + 3.0 * 0.5 * (20.0 * t).sin()).abs());
    }
    println!("misuse [crosstalk]: 1 case (2 ESC instances, 2000 alternating steps), max error {worst:.2e}");
    assert!(worst < 1e-11, "{worst}");
    TOTAL.fetch_add(1, Ordering::Relaxed);
}

fn plant_trace(f: &Fmu, t0: f64, n: usize) -> Vec<u64> {
    let mut out = Vec::new();
    let h = 1e-3;
    for k in 0..n {
        set(f, plant::u(0), (k as f64).sin() * 10.0);
        assert_eq!(unsafe { fmi2DoStep(f.c, t0 + k as f64 * h, h, 1) }, 0);
        for vr in [plant::q(1, 0), plant::q_dot(1, 0), plant::j(1)] {
            out.push(get(f, vr).to_bits());
        }
    }
    out
}

fn fmu_state_round_trips_are_bit_exact() {
    let mut c: Vec<Case> = Vec::new();
    case!(c, "Get/SetFMUstate", || {
        let f = new(Kind::Plant, "state");
        start(&f);
        plant_trace(&f, 0.0, 20);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, 0);
        let first = plant_trace(&f, 0.02, 30);
        assert_eq!(unsafe { fmi2SetFMUstate(f.c, s) }, 0);
        let second = plant_trace(&f, 0.02, 30);
        unsafe { fmi2FreeFMUstate(f.c, &mut s) };
        if first == second && s.is_null() {
            Ok(())
        } else {
            Err("trajectories differ".into())
        }
    });
    case!(c, "Serialize/DeSerialize into a fresh instance", || {
        let ok = |what: &str, st: fmi2Status| {
            if st == 0 {
                Ok(())
            } else {
                Err(format!("{what} gave {st}"))
            }
        };
        let f = new(Kind::Esc, "ser");
        start(&f);
        ok("SetReal J", set(&f, esc::J, 1.7))?;
        for k in 0..10 {
            ok("fmi2DoStep of the original", unsafe {
                fmi2DoStep(f.c, k as f64 * 1e-2, 1e-2, 1)
            })?;
        }
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let mut size = 0usize;
        ok("fmi2GetFMUstate", unsafe { fmi2GetFMUstate(f.c, &mut s) })?;
        ok("fmi2SerializedFMUstateSize", unsafe {
            fmi2SerializedFMUstateSize(f.c, s, &mut size)
        })?;
        let mut buf = vec![0u8; size];
        ok("fmi2SerializeFMUstate", unsafe {
            fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut fmi2Byte, size)
        })?;
        let g = new(Kind::Esc, "deser");
        let mut s2: fmi2FMUstate = std::ptr::null_mut();
        ok("fmi2DeSerializeFMUstate", unsafe {
            fmi2DeSerializeFMUstate(g.c, buf.as_ptr() as *const fmi2Byte, size, &mut s2)
        })?;
        ok("fmi2SetFMUstate", unsafe { fmi2SetFMUstate(g.c, s2) })?;
        // The restored instance holds every value of the original, bit for bit, at its time.
        same(&read_all(&g)?, &read_all(&f)?, "by the round trip")?;
        let (mut tf, mut tg) = (f64::NAN, f64::NAN);
        unsafe {
            ok("fmi2GetRealStatus", fmi2GetRealStatus(f.c, 2, &mut tf))?;
            ok("fmi2GetRealStatus", fmi2GetRealStatus(g.c, 2, &mut tg))?;
        }
        // The last step was DoStep(9e-2, 1e-2); the FMU's clock is t0 + h of it.
        let t_end = 9.0 * 1e-2 + 1e-2;
        if tf.to_bits() != tg.to_bits() || tf != t_end {
            return Err(format!(
                "time {tg} restored, original at {tf}, expected {t_end}"
            ));
        }
        // Serializing the restored state again gives the same bytes.
        let mut s3: fmi2FMUstate = std::ptr::null_mut();
        let mut again = vec![0u8; size];
        ok("fmi2GetFMUstate of the copy", unsafe {
            fmi2GetFMUstate(g.c, &mut s3)
        })?;
        ok("fmi2SerializeFMUstate of the copy", unsafe {
            fmi2SerializeFMUstate(g.c, s3, again.as_mut_ptr() as *mut fmi2Byte, size)
        })?;
        if again != buf {
            return Err("the restored state serializes to other bytes".into());
        }
        for k in 10..40 {
            let t = k as f64 * 1e-2;
            ok("SetReal J of the original", set(&f, esc::J, t.cos()))?;
            ok("SetReal J of the copy", set(&g, esc::J, t.cos()))?;
            unsafe {
                ok("fmi2DoStep of the original", fmi2DoStep(f.c, t, 1e-2, 1))?;
                ok("fmi2DoStep of the copy", fmi2DoStep(g.c, t, 1e-2, 1))?;
            }
            same(&read_all(&g)?, &read_all(&f)?, &format!("at step {k}"))?;
        }
        Ok(())
    });
    case!(c, "serialize into a too small buffer", || {
        on(Kind::Esc, St::StepComplete, "too small", |f| {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, 0);
            let mut buf = [0u8; 8];
            unsafe { fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut fmi2Byte, 8) }
        })
    });
    case!(c, "SetFMUstate with another instance's state", || {
        let f = stepping(Kind::Esc);
        let g = stepping(Kind::Esc);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(unsafe { fmi2GetFMUstate(g.c, &mut s) }, 0);
        rejected(
            &f,
            St::StepComplete,
            "not created by this instance",
            |f| unsafe { fmi2SetFMUstate(f.c, s) },
        )
    });
    case!(c, "FreeFMUstate twice (stale copy)", || {
        on(Kind::Esc, St::StepComplete, "already freed", |f| {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, 0);
            let mut stale = s;
            assert_eq!(unsafe { fmi2FreeFMUstate(f.c, &mut s) }, 0);
            unsafe { fmi2FreeFMUstate(f.c, &mut stale) }
        })
    });
    // Section 2.1.3: after fmi2Error "other FMU instances are not affected".
    case!(
        c,
        "a rejected call leaves another instance stepping",
        || {
            let control = continuation(&stepping(Kind::Plant), St::StepComplete)?;
            let a = stepping(Kind::Plant);
            let b = stepping(Kind::Plant);
            let before = read_all(&a)?;
            expect_error(&a, set(&a, plant::u(0), f64::NAN), "is not finite")?;
            in_error_state(&a, &before)?;
            same(
                &continuation(&b, St::StepComplete)?,
                &control,
                "in another instance after the rejected call",
            )
        }
    );
    case!(c, "SetFMUstate rescues the Error state", || {
        let f = stepping(Kind::Esc);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        unsafe { fmi2GetFMUstate(f.c, &mut s) };
        set(&f, 999, 0.0); // -> Error
        let blocked = unsafe { fmi2DoStep(f.c, 1e-3, 1e-3, 1) };
        let restored = unsafe { fmi2SetFMUstate(f.c, s) };
        let resumed = unsafe { fmi2DoStep(f.c, 1e-3, 1e-3, 1) };
        if blocked == 3 && restored == 0 && resumed == 0 {
            Ok(())
        } else {
            Err(format!("{blocked} {restored} {resumed}"))
        }
    });
    case!(c, "fmi2Reset gives a fresh instance's outputs", || {
        let f = new(Kind::Plant, "reset");
        start(&f);
        let fresh = plant_trace(&f, 0.0, 15);
        assert_eq!(unsafe { fmi2Reset(f.c) }, 0);
        start(&f);
        let again = plant_trace(&f, 0.0, 15);
        if fresh == again {
            Ok(())
        } else {
            Err("reset run differs".into())
        }
    });
    run("states", c);
}

// -- corrupt serialized states ----------------------------------------------------------------

/// Serialized bytes of a state of `f` taken now.
fn serialized(f: &Fmu) -> Result<Vec<u8>, String> {
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    let mut size = 0usize;
    let st = unsafe {
        [
            fmi2GetFMUstate(f.c, &mut s),
            fmi2SerializedFMUstateSize(f.c, s, &mut size),
        ]
    };
    if st != [0, 0] {
        return Err(format!("getting the state to serialize gave {st:?}"));
    }
    let mut buf = vec![0u8; size];
    let st = unsafe { fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut fmi2Byte, size) };
    let fr = unsafe { fmi2FreeFMUstate(f.c, &mut s) };
    if st != 0 || fr != 0 {
        return Err(format!(
            "fmi2SerializeFMUstate gave {st}, fmi2FreeFMUstate {fr}"
        ));
    }
    Ok(buf)
}

/// Byte offsets of the serialized layout (snapshot.rs): magic 0..8 (format version in 6..8),
/// kind 8, mode 9, stop-time flag 10, terminate flag 11, counts 12..20, time 20, start 28,
/// stop 36, Reals from 44 (internal slots after the variables), the Integers last.
const AT_KIND: usize = 8;
const AT_MODE: usize = 9;
const AT_STOP_FLAG: usize = 10;
const AT_TIME: usize = 20;
const AT_REALS: usize = 44;

/// A corrupt state given to fmi2DeSerializeFMUstate (FMI 2.0, section 2.1.8: the function
/// "deserializes the byte vector ... and copies it into FMUstate"; bytes that are not a state
/// this FMU wrote cannot be a state): fmi2Error, a log line with `needle`, and the instance
/// exactly as it was: the handle passed keeps its old content, the mode is unchanged (it still
/// steps), every value reads back bit for bit, and its continuation equals an untouched twin's.
fn corrupt_state_refused(
    kind: Kind,
    needle: &'static str,
    mangle: impl Fn(&mut Vec<u8>, usize),
) -> Result<(), String> {
    let f = stepping(kind);
    let twin = stepping(kind);
    let (_, ni, _) = layout(kind);
    let mut bytes = serialized(&f)?;
    let ints = bytes.len() - 4 * ni;
    mangle(&mut bytes, ints);
    let before = read_all(&f)?;
    let mut h = get_state(&f)?;
    let held = h;
    let st = unsafe {
        fmi2DeSerializeFMUstate(f.c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut h)
    };
    expect_error(&f, st, needle)?;
    if h != held {
        return Err("the handle passed was replaced".into());
    }
    same(&read_all(&f)?, &before, "by the refused deserialization")?;
    let mut ds = 99;
    let st = unsafe { fmi2GetStatus(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut ds) };
    if st != 0 {
        return Err(format!(
            "fmi2GetStatus gave {st}: the instance left stepComplete"
        ));
    }
    same(
        &continuation(&f, St::StepComplete)?,
        &continuation(&twin, St::StepComplete)?,
        "in the continuation against an untouched twin",
    )?;
    // The handle still holds the state taken before: restoring it gives `before` back.
    set_state(&f, h, "with the handle passed to the refused call")?;
    same(&read_all(&f)?, &before, "by the kept handle")?;
    match unsafe { fmi2FreeFMUstate(f.c, &mut h) } {
        0 => Ok(()),
        st => Err(format!("fmi2FreeFMUstate gave {st}")),
    }
}

fn corrupt_states_are_refused_and_change_nothing() {
    let mut c: Vec<Case> = Vec::new();
    let sub =
        |b: &mut Vec<u8>, ints: usize, v: i32| b[ints..ints + 4].copy_from_slice(&v.to_le_bytes());
    let real = |b: &mut Vec<u8>, at: usize, v: f64| {
        b[at..at + 8].copy_from_slice(&v.to_bits().to_le_bytes())
    };
    case!(c, "mode byte Fatal", || corrupt_state_refused(
        Kind::Plant,
        "mode",
        |b, _| b[AT_MODE] = 6
    ));
    case!(c, "mode byte 200", || corrupt_state_refused(
        Kind::Esc,
        "unknown mode",
        |b, _| b[AT_MODE] = 200
    ));
    case!(c, "substeps 0", move || corrupt_state_refused(
        Kind::Plant,
        "`substeps`",
        move |b, i| sub(b, i, 0)
    ));
    case!(c, "substeps -1", move || corrupt_state_refused(
        Kind::Plant,
        "`substeps`",
        move |b, i| sub(b, i, -1)
    ));
    case!(c, "truncated by one byte", || corrupt_state_refused(
        Kind::Plant,
        "bytes, expected",
        |b, _| {
            b.pop();
        }
    ));
    case!(c, "empty", || corrupt_state_refused(
        Kind::Esc,
        "bytes, expected",
        |b, _| b.clear()
    ));
    case!(c, "wrong marker", || corrupt_state_refused(
        Kind::Esc,
        "vocesc marker",
        |b, _| b[0] ^= 0xff
    ));
    case!(c, "wrong kind", || corrupt_state_refused(
        Kind::Plant,
        "other kind",
        |b, _| b[AT_KIND] = Kind::Esc as u8
    ));
    case!(c, "unknown format version", || corrupt_state_refused(
        Kind::Esc,
        "format version",
        |b, _| b[7] = b'9'
    ));
    case!(c, "stop-time flag 2", || corrupt_state_refused(
        Kind::Esc,
        "stop-time flag",
        |b, _| b[AT_STOP_FLAG] = 2
    ));
    case!(c, "NaN real (plant q)", move || corrupt_state_refused(
        Kind::Plant,
        "not finite",
        move |b, _| real(b, AT_REALS + 8 * plant::q(1, 0), f64::NAN)
    ));
    case!(c, "+Inf real (ESC u_hat)", move || corrupt_state_refused(
        Kind::Esc,
        "not finite",
        move |b, _| real(b, AT_REALS + 8 * esc::u_hat(1), f64::INFINITY)
    ));
    case!(c, "NaN time", move || corrupt_state_refused(
        Kind::Esc,
        "not finite",
        move |b, _| real(b, AT_TIME, f64::NAN)
    ));
    case!(c, "omega = 0 (a limit the FMU enforces)", move || {
        corrupt_state_refused(
            Kind::Esc,
            "`omega` = 0.0 is outside its declared range",
            move |b, _| real(b, AT_REALS + 8 * esc::omega(1), 0.0),
        )
    });
    run("corrupt states", c);
}

// -- logging ----------------------------------------------------------------------------------

fn debug_logging(f: &Fmu, on: bool, cats: &[&str]) -> fmi2Status {
    let owned: Vec<CString> = cats.iter().map(|c| CString::new(*c).unwrap()).collect();
    let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
    unsafe { fmi2SetDebugLogging(f.c, on as i32, ptrs.len(), ptrs.as_ptr()) }
}

/// The standard's category names (FMI 2.0, section 2.2.4, "Definition of the Model Interface":
/// the names "should be used" for the listed meanings) that the FMU declares and accepts.
const STANDARD_CATEGORIES: [&str; 7] = [
    "logEvents",
    "logStatusWarning",
    "logStatusDiscard",
    "logStatusError",
    "logStatusFatal",
    "logStatusPending",
    "logAll",
];

fn logging_categories() {
    let mut c: Vec<Case> = Vec::new();
    for cat in STANDARD_CATEGORIES.into_iter().chain(["logCalls"]) {
        case!(
            c,
            format!("SetDebugLogging(true, [{cat}]) is accepted"),
            move || {
                let f = stepping(Kind::Esc);
                let twin = stepping(Kind::Esc);
                let st = debug_logging(&f, true, &[cat]);
                if st != 0 {
                    return Err(format!("status {st}; log {:?}", lines(&f.name)));
                }
                same(
                    &continuation(&f, St::StepComplete)?,
                    &continuation(&twin, St::StepComplete)?,
                    "after enabling a category",
                )
            }
        );
    }
    // An unknown category is a warning (the host asked for something harmless the FMU does not
    // have), not an error: the instance stays in its state and steps on.
    for (name, cats) in [
        ("bogus", vec!["bogus"]),
        ("printf directives", vec!["%s%s%n%x"]),
        ("a known one and an unknown one", vec!["logCalls", "nope"]),
    ] {
        case!(c, format!("unknown category: {name}"), move || {
            let f = stepping(Kind::Plant);
            let twin = stepping(Kind::Plant);
            let before = read_all(&f)?;
            let st = debug_logging(&f, true, &cats);
            let unknown = cats.last().unwrap();
            let l = lines(&f.name);
            if st != fmi2Status_fmi2Warning {
                return Err(format!("status {st}, expected fmi2Warning (1); log {l:?}"));
            }
            let needle = format!("unknown log category `{unknown}`");
            if !l.iter().any(|s| s.contains(&needle)) {
                return Err(format!("no `{needle}` in {l:?}"));
            }
            same(&read_all(&f)?, &before, "by the warning")?;
            same(
                &continuation(&f, St::StepComplete)?,
                &continuation(&twin, St::StepComplete)?,
                "after the warning",
            )
        });
    }
    // Honoured: a disabled category is silent, an enabled one speaks.
    case!(c, "logStatusWarning off silences warnings", || {
        let f = stepping(Kind::Esc);
        debug_logging(&f, false, &["logStatusWarning"]);
        let n = lines(&f.name).len();
        let st = debug_logging(&f, true, &["unknown-one"]);
        let l = lines(&f.name);
        if st != fmi2Status_fmi2Warning || l.len() != n {
            return Err(format!("status {st}, new lines {:?}", &l[n..]));
        }
        Ok(())
    });
    case!(
        c,
        "logEvents on: initialization is logged; off: not",
        || {
            let on = new(Kind::Esc, "events-on");
            let off = new(Kind::Esc, "events-off");
            debug_logging(&on, true, &["logEvents"]);
            debug_logging(&off, false, &["logEvents"]);
            start(&on);
            start(&off);
            let has = |f: &Fmu| {
                lines(&f.name)
                    .iter()
                    .any(|s| s.contains("initialization mode"))
            };
            if has(&on) && !has(&off) {
                Ok(())
            } else {
                Err(format!(
                    "on: {:?}; off: {:?}",
                    lines(&on.name),
                    lines(&off.name)
                ))
            }
        }
    );
    case!(c, "logAll off, then logCalls on: only traces", || {
        let f = new(Kind::Esc, "only-calls");
        debug_logging(&f, false, &["logAll"]);
        debug_logging(&f, true, &["logCalls"]);
        let n = lines(&f.name).len();
        start(&f);
        let l = lines(&f.name)[n..].to_vec();
        let calls = l.iter().filter(|s| s.contains("fmi2")).count();
        if calls >= 3 && !l.iter().any(|s| s.contains("initialization mode")) {
            Ok(())
        } else {
            Err(format!("{l:?}"))
        }
    });
    run("logging", c);
}

/// With logCalls on, every fmi2 function that takes an instance leaves a trace line naming it
/// (fmi2GetTypesPlatform and fmi2GetVersion take none, so nothing can be logged for them).
fn log_calls_traces_every_call() {
    let f = new(Kind::Plant, "trace");
    assert_eq!(debug_logging(&f, true, &["logCalls"]), 0);
    let mut called: Vec<&str> = vec!["fmi2SetDebugLogging"];
    let (vr, ivr, o) = ([plant::u(0) as u32], [plant::SUBSTEPS as u32], [1]);
    let (mut r, mut i, mut b, mut s) = ([0.0], [0], [0], [std::ptr::null::<c_char>()]);
    let mut st: fmi2FMUstate = std::ptr::null_mut();
    let mut size = 0usize;
    let mut status = 0;
    let mut buf = Vec::new();
    unsafe {
        let mut call = |name: &'static str, _status: fmi2Status| called.push(name);
        call(
            "fmi2SetInteger",
            fmi2SetInteger(f.c, ivr.as_ptr(), 1, [10].as_ptr()),
        );
        call(
            "fmi2SetupExperiment",
            fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0),
        );
        call(
            "fmi2EnterInitializationMode",
            fmi2EnterInitializationMode(f.c),
        );
        call(
            "fmi2ExitInitializationMode",
            fmi2ExitInitializationMode(f.c),
        );
        call(
            "fmi2SetReal",
            fmi2SetReal(f.c, vr.as_ptr(), 1, [0.5].as_ptr()),
        );
        call(
            "fmi2SetBoolean",
            fmi2SetBoolean(f.c, vr.as_ptr(), 0, b.as_ptr()),
        );
        call(
            "fmi2SetString",
            fmi2SetString(f.c, vr.as_ptr(), 0, s.as_ptr()),
        );
        call(
            "fmi2SetRealInputDerivatives",
            fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), [0.1].as_ptr()),
        );
        call("fmi2DoStep", fmi2DoStep(f.c, 0.0, 1e-3, 1));
        call(
            "fmi2GetReal",
            fmi2GetReal(f.c, vr.as_ptr(), 1, r.as_mut_ptr()),
        );
        call(
            "fmi2GetInteger",
            fmi2GetInteger(f.c, ivr.as_ptr(), 1, i.as_mut_ptr()),
        );
        call(
            "fmi2GetBoolean",
            fmi2GetBoolean(f.c, vr.as_ptr(), 0, b.as_mut_ptr()),
        );
        call(
            "fmi2GetString",
            fmi2GetString(f.c, vr.as_ptr(), 0, s.as_mut_ptr()),
        );
        let ovr = [plant::q(1, 0) as u32];
        call(
            "fmi2GetRealOutputDerivatives",
            fmi2GetRealOutputDerivatives(f.c, ovr.as_ptr(), 1, o.as_ptr(), r.as_mut_ptr()),
        );
        call(
            "fmi2GetStatus",
            fmi2GetStatus(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut status),
        );
        call(
            "fmi2GetRealStatus",
            fmi2GetRealStatus(f.c, 2, r.as_mut_ptr()),
        );
        call(
            "fmi2GetIntegerStatus",
            fmi2GetIntegerStatus(f.c, 0, i.as_mut_ptr()),
        );
        call(
            "fmi2GetBooleanStatus",
            fmi2GetBooleanStatus(f.c, 3, b.as_mut_ptr()),
        );
        call(
            "fmi2GetStringStatus",
            fmi2GetStringStatus(f.c, 4, s.as_mut_ptr()),
        );
        call("fmi2GetFMUstate", fmi2GetFMUstate(f.c, &mut st));
        call("fmi2SetFMUstate", fmi2SetFMUstate(f.c, st));
        call(
            "fmi2SerializedFMUstateSize",
            fmi2SerializedFMUstateSize(f.c, st, &mut size),
        );
        buf.resize(size, 0u8);
        call(
            "fmi2SerializeFMUstate",
            fmi2SerializeFMUstate(f.c, st, buf.as_mut_ptr() as *mut fmi2Byte, size),
        );
        call(
            "fmi2DeSerializeFMUstate",
            fmi2DeSerializeFMUstate(f.c, buf.as_ptr() as *const fmi2Byte, size, &mut st),
        );
        call("fmi2FreeFMUstate", fmi2FreeFMUstate(f.c, &mut st));
        call(
            "fmi2GetDirectionalDerivative",
            fmi2GetDirectionalDerivative(
                f.c,
                std::ptr::null(),
                0,
                std::ptr::null(),
                0,
                std::ptr::null(),
                std::ptr::null_mut(),
            ),
        );
        call("fmi2CancelStep", fmi2CancelStep(f.c));
        call("fmi2Reset", fmi2Reset(f.c));
        call(
            "fmi2SetupExperiment",
            fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0),
        );
        call(
            "fmi2EnterInitializationMode",
            fmi2EnterInitializationMode(f.c),
        );
        call(
            "fmi2ExitInitializationMode",
            fmi2ExitInitializationMode(f.c),
        );
        call("fmi2Terminate", fmi2Terminate(f.c));
    }
    let name = f.name.clone();
    drop(f);
    called.push("fmi2FreeInstance");
    let l = lines(&name);
    // Each call's trace line starts with its name, in call order.
    let traced: Vec<&str> = l
        .iter()
        .filter(|s| s.contains(" -> "))
        .filter_map(|s| s.split(['(', ' ']).next())
        .collect();
    assert_eq!(traced, called, "trace lines {l:?}");
    println!(
        "misuse [logCalls]: 1 case, {} calls traced in order",
        called.len()
    );
    TOTAL.fetch_add(1, Ordering::Relaxed);
}

fn resource_uri_forms_are_accepted() {
    // file:///p, file:/p, file://localhost/p, a trailing slash, percent-encoding (a space).
    let scratch = common::scratch("vocesc fmu uri ");
    let r = common::unpack(Kind::Esc, &model("mass_spring"), scratch.path());
    let guid = r.guid;
    let path = r.resources.display().to_string();
    assert!(path.contains(' '), "the scratch path has a space: {path}");
    let encoded = path.replace(' ', "%20");
    let forms = [
        format!("file://{encoded}"),
        format!("file://{encoded}/"),
        format!("file:{encoded}"),
        format!("file://localhost{encoded}"),
        format!("file://{path}"),
    ];
    for form in &forms {
        let name = unique_name("uri");
        let (c, _cb) = instantiate_raw(&name, 1, Some(&guid), Some(form));
        assert!(!c.is_null(), "{form}: {:?}", lines(&name));
        unsafe { fmi2FreeInstance(c) };
    }
    println!("misuse [uri forms]: {} accepted forms", forms.len());
}

fn main() {
    forbidden_calls_in_every_state();
    null_pointers_unknown_references_and_bad_values();
    step_sizes_and_communication_points();
    instantiation_problems_return_null_with_a_log_line();
    two_instances_stepped_alternately_do_not_cross_talk();
    fmu_state_round_trips_are_bit_exact();
    corrupt_states_are_refused_and_change_nothing();
    logging_categories();
    log_calls_traces_every_call();
    resource_uri_forms_are_accepted();
    let _ = std::fs::remove_dir_all(scratch_root());
    let total = TOTAL.load(Ordering::Relaxed);
    println!("misuse: {total} cases passed (pinned: {CASES})");
    assert_eq!(
        total, CASES,
        "the suite has {total} cases, {CASES} are pinned: update CASES with the change"
    );
}
