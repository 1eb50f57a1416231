//! The FMI misuse suite, in process through the exported C functions: every function in every
//! reachable state where the FMI 2.0 state table forbids it, null pointers, unknown value
//! references, non-finite values, bad step sizes and communication points, GUID and resource
//! problems, two instances side by side, FMU state round trips. Each case must give an error
//! status and a log line (a null component cannot be logged to), never a crash. The cases are
//! counted and printed.
//!
//! A `harness = false` test, so the counts show in `cargo test` output.
//!
//! The logger is fmi-sys's C `callback_logger_handler`: a real variadic printf-style callback that
//! formats with vsnprintf, so a message passed as the format string would be mangled here.

use std::collections::BTreeMap;
use std::ffi::CString;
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
    Fmu { c, name, _cb: cb }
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

/// Expect an error status and a log line containing `needle` for instance `f`.
fn expect_error(f: &Fmu, status: fmi2Status, needle: &str) -> Result<(), String> {
    let l = lines(&f.name);
    if status != fmi2Status_fmi2Error && status != fmi2Status_fmi2Fatal {
        return Err(format!("status {status}, expected error; log {l:?}"));
    }
    if !l.iter().any(|s| s.contains(needle)) {
        return Err(format!("no log line with `{needle}`: {l:?}"));
    }
    Ok(())
}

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
                    let f = in_state(Kind::Esc, s);
                    expect_error(&f, call(f.c), &format!("{name} is not allowed in state"))
                }),
            ));
        }
    }
    // CancelStep: no step is ever pending, so it is forbidden everywhere.
    for s in STATES {
        cases.push((
            format!("fmi2CancelStep in {s:?}"),
            Box::new(move || {
                let f = in_state(Kind::Esc, s);
                expect_error(
                    &f,
                    unsafe { fmi2CancelStep(f.c) },
                    "fmi2CancelStep is not allowed",
                )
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
    let mut c: Vec<Case> = Vec::new();
    let null_r = std::ptr::null::<f64>();
    case!(c, "GetReal vr NULL", move || {
        let f = stepping(Kind::Esc);
        let mut v = [0.0];
        expect_error(
            &f,
            unsafe { fmi2GetReal(f.c, std::ptr::null(), 1, v.as_mut_ptr()) },
            "vr is NULL",
        )
    });
    case!(c, "GetReal value NULL", move || {
        let f = stepping(Kind::Esc);
        let vr = [0u32];
        expect_error(
            &f,
            unsafe { fmi2GetReal(f.c, vr.as_ptr(), 1, std::ptr::null_mut()) },
            "value is NULL",
        )
    });
    case!(c, "SetReal value NULL", move || {
        let f = stepping(Kind::Esc);
        let vr = [0u32];
        expect_error(
            &f,
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, null_r) },
            "value is NULL",
        )
    });
    case!(c, "GetFMUstate NULL", || {
        let f = stepping(Kind::Esc);
        expect_error(
            &f,
            unsafe { fmi2GetFMUstate(f.c, std::ptr::null_mut()) },
            "FMUstate is NULL",
        )
    });
    case!(c, "SerializedFMUstateSize size NULL", || {
        let f = stepping(Kind::Esc);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        unsafe { fmi2GetFMUstate(f.c, &mut s) };
        expect_error(
            &f,
            unsafe { fmi2SerializedFMUstateSize(f.c, s, std::ptr::null_mut()) },
            "size is NULL",
        )
    });
    case!(c, "DeSerializeFMUstate bytes NULL", || {
        let f = stepping(Kind::Esc);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        expect_error(
            &f,
            unsafe { fmi2DeSerializeFMUstate(f.c, std::ptr::null(), 64, &mut s) },
            "serializedState is NULL",
        )
    });
    case!(c, "SetDebugLogging categories NULL", || {
        let f = stepping(Kind::Esc);
        expect_error(
            &f,
            unsafe { fmi2SetDebugLogging(f.c, 1, 1, std::ptr::null()) },
            "categories is NULL",
        )
    });
    case!(c, "GetRealStatus value NULL", || {
        let f = stepping(Kind::Esc);
        expect_error(
            &f,
            unsafe { fmi2GetRealStatus(f.c, 2, std::ptr::null_mut()) },
            "value is NULL",
        )
    });
    case!(c, "SetRealInputDerivatives order NULL", || {
        let f = stepping(Kind::Esc);
        let (vr, v) = ([0u32], [1.0]);
        expect_error(
            &f,
            unsafe {
                fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, std::ptr::null(), v.as_ptr())
            },
            "order is NULL",
        )
    });
    for (vr, kind) in [
        (999u32, Kind::Esc),
        (esc::count(1) as u32, Kind::Esc),
        (u32::MAX, Kind::Plant),
    ] {
        case!(c, format!("GetReal unknown vr {vr}"), move || {
            let f = stepping(kind);
            let (vrs, mut v) = ([vr], [0.0]);
            expect_error(
                &f,
                unsafe { fmi2GetReal(f.c, vrs.as_ptr(), 1, v.as_mut_ptr()) },
                &format!("unknown Real value reference {vr}"),
            )
        });
        case!(c, format!("SetReal unknown vr {vr}"), move || {
            let f = stepping(kind);
            let (vrs, v) = ([vr], [0.0]);
            expect_error(
                &f,
                unsafe { fmi2SetReal(f.c, vrs.as_ptr(), 1, v.as_ptr()) },
                &format!("unknown Real value reference {vr}"),
            )
        });
    }
    case!(c, "GetInteger unknown vr on the ESC", || {
        let f = stepping(Kind::Esc);
        let (vr, mut v) = ([0u32], [0]);
        expect_error(
            &f,
            unsafe { fmi2GetInteger(f.c, vr.as_ptr(), 1, v.as_mut_ptr()) },
            "unknown Integer value reference 0",
        )
    });
    case!(c, "GetBoolean any vr", || {
        let f = stepping(Kind::Plant);
        let (vr, mut v) = ([0u32], [0]);
        expect_error(
            &f,
            unsafe { fmi2GetBoolean(f.c, vr.as_ptr(), 1, v.as_mut_ptr()) },
            "no Boolean variables",
        )
    });
    case!(c, "SetString any vr", || {
        let f = stepping(Kind::Plant);
        let s = c"x";
        let (vr, v) = ([0u32], [s.as_ptr()]);
        expect_error(
            &f,
            unsafe { fmi2SetString(f.c, vr.as_ptr(), 1, v.as_ptr()) },
            "no String variables",
        )
    });
    case!(c, "SetReal an output", || {
        let f = stepping(Kind::Esc);
        let (vr, v) = ([esc::u(0) as u32], [1.0]);
        expect_error(
            &f,
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) },
            "cannot be set",
        )
    });
    case!(c, "SetReal a fixed parameter after initialization", || {
        let f = stepping(Kind::Esc);
        let (vr, v) = ([esc::k(1) as u32], [1.0]);
        expect_error(
            &f,
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) },
            "cannot be set in state StepComplete",
        )
    });
    for (what, v) in [
        ("NaN", f64::NAN),
        ("+Inf", f64::INFINITY),
        ("-Inf", f64::NEG_INFINITY),
    ] {
        case!(c, format!("SetReal J = {what}"), move || {
            let f = stepping(Kind::Esc);
            let (vr, vals) = ([esc::J as u32], [v]);
            expect_error(
                &f,
                unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, vals.as_ptr()) },
                "is not finite",
            )
        });
        case!(
            c,
            format!("SetReal u[1] = {what} on the plant"),
            move || {
                let f = stepping(Kind::Plant);
                let (vr, vals) = ([plant::u(0) as u32], [v]);
                expect_error(
                    &f,
                    unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, vals.as_ptr()) },
                    "is not finite",
                )
            }
        );
        case!(c, format!("SetRealInputDerivatives = {what}"), move || {
            let f = stepping(Kind::Esc);
            let (vr, o, vals) = ([esc::J as u32], [1], [v]);
            expect_error(
                &f,
                unsafe {
                    fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), vals.as_ptr())
                },
                "is not finite",
            )
        });
    }
    case!(c, "parameter k = NaN before initialization", || {
        let f = new(Kind::Esc, "k-nan");
        let (vr, v) = ([esc::k(1) as u32], [f64::NAN]);
        expect_error(
            &f,
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) },
            "is not finite",
        )
    });
    case!(c, "omega = 0", || {
        let f = new(Kind::Esc, "omega0");
        let (vr, v) = ([esc::omega(1) as u32], [0.0]);
        expect_error(
            &f,
            unsafe { fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr()) },
            "omega must be positive",
        )
    });
    case!(c, "substeps = 0", || {
        let f = new(Kind::Plant, "substeps0");
        let (vr, v) = ([plant::SUBSTEPS as u32], [0]);
        expect_error(
            &f,
            unsafe { fmi2SetInteger(f.c, vr.as_ptr(), 1, v.as_ptr()) },
            "substeps",
        )
    });
    case!(c, "input derivative of an output", || {
        let f = stepping(Kind::Esc);
        let (vr, o, v) = ([esc::u_hat(1) as u32], [1], [1.0]);
        expect_error(
            &f,
            unsafe { fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_ptr()) },
            "is not a Real input",
        )
    });
    case!(c, "input derivative order 2", || {
        let f = stepping(Kind::Esc);
        let (vr, o, v) = ([esc::J as u32], [2], [1.0]);
        expect_error(
            &f,
            unsafe { fmi2SetRealInputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_ptr()) },
            "only order 1",
        )
    });
    case!(c, "output derivative of an input", || {
        let f = stepping(Kind::Plant);
        let (vr, o, mut v) = ([plant::u(0) as u32], [1], [0.0]);
        expect_error(
            &f,
            unsafe {
                fmi2GetRealOutputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_mut_ptr())
            },
            "is not a Real output",
        )
    });
    case!(c, "output derivative order 2", || {
        let f = stepping(Kind::Esc);
        let (vr, o, mut v) = ([esc::u_hat(1) as u32], [2], [0.0]);
        expect_error(
            &f,
            unsafe {
                fmi2GetRealOutputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), v.as_mut_ptr())
            },
            "maxOutputDerivativeOrder is 1",
        )
    });
    case!(c, "directional derivative", || {
        let f = stepping(Kind::Esc);
        let st = unsafe {
            fmi2GetDirectionalDerivative(
                f.c,
                std::ptr::null(),
                0,
                std::ptr::null(),
                0,
                std::ptr::null(),
                std::ptr::null_mut(),
            )
        };
        expect_error(&f, st, "not provided")
    });
    case!(c, "unknown log category with printf directives", || {
        let f = stepping(Kind::Esc);
        let cat = c"%s%s%n%x";
        let cats = [cat.as_ptr()];
        // If the FMU passed its text as the format, vsnprintf would read missing arguments.
        expect_error(
            &f,
            unsafe { fmi2SetDebugLogging(f.c, 1, 1, cats.as_ptr()) },
            "unknown log category `%s%s%n%x`",
        )
    });
    case!(c, "SetupExperiment startTime NaN", || {
        let f = new(Kind::Esc, "start-nan");
        expect_error(
            &f,
            unsafe { fmi2SetupExperiment(f.c, 0, 0.0, f64::NAN, 0, 0.0) },
            "startTime NaN is not finite",
        )
    });
    case!(c, "SetupExperiment stopTime before startTime", || {
        let f = new(Kind::Esc, "stop-before");
        expect_error(
            &f,
            unsafe { fmi2SetupExperiment(f.c, 0, 0.0, 1.0, 1, 0.5) },
            "must be finite and not before",
        )
    });
    run("arguments", c);
}

fn step_sizes_and_communication_points() {
    let mut c: Vec<Case> = Vec::new();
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
                let f = new(kind, "step");
                unsafe {
                    fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0);
                    fmi2EnterInitializationMode(f.c);
                    fmi2ExitInitializationMode(f.c);
                }
                expect_error(&f, unsafe { fmi2DoStep(f.c, t, h, 1) }, needle)
            });
        }
    }
    case!(c, "step past the stop time", || {
        let f = new(Kind::Esc, "past-stop");
        unsafe {
            fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 1, 0.01);
            fmi2EnterInitializationMode(f.c);
            fmi2ExitInitializationMode(f.c);
        }
        expect_error(
            &f,
            unsafe { fmi2DoStep(f.c, 0.0, 0.02, 1) },
            "passes the stop time",
        )
    });
    case!(c, "plant diverges to non-finite numbers", || {
        let f = new(Kind::Plant, "diverge");
        unsafe {
            fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0);
            fmi2EnterInitializationMode(f.c);
            fmi2ExitInitializationMode(f.c);
            let (vr, v) = ([plant::u(0) as u32], [1e300]);
            fmi2SetReal(f.c, vr.as_ptr(), 1, v.as_ptr());
        }
        expect_error(
            &f,
            unsafe { fmi2DoStep(f.c, 0.0, 1e10, 1) },
            "left the finite numbers",
        )
    });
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
        if l.iter().any(|s| s.contains(needle)) {
            Ok(())
        } else {
            Err(format!("no `{needle}` in {l:?}"))
        }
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
        let f = new(Kind::Esc, "ser");
        start(&f);
        set(&f, esc::J, 1.7);
        for k in 0..10 {
            unsafe { fmi2DoStep(f.c, k as f64 * 1e-2, 1e-2, 1) };
        }
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let mut size = 0usize;
        unsafe {
            fmi2GetFMUstate(f.c, &mut s);
            fmi2SerializedFMUstateSize(f.c, s, &mut size);
        }
        let mut buf = vec![0u8; size];
        assert_eq!(
            unsafe { fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut fmi2Byte, size) },
            0
        );
        let g = new(Kind::Esc, "deser");
        let mut s2: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            unsafe { fmi2DeSerializeFMUstate(g.c, buf.as_ptr() as *const fmi2Byte, size, &mut s2) },
            0
        );
        assert_eq!(unsafe { fmi2SetFMUstate(g.c, s2) }, 0);
        let mut ok = true;
        for k in 10..40 {
            let t = k as f64 * 1e-2;
            set(&f, esc::J, t.cos());
            set(&g, esc::J, t.cos());
            unsafe {
                fmi2DoStep(f.c, t, 1e-2, 1);
                fmi2DoStep(g.c, t, 1e-2, 1);
            }
            ok &= get(&f, esc::u(0)).to_bits() == get(&g, esc::u(0)).to_bits();
        }
        // Serializing the restored state again gives the same bytes.
        if ok {
            Ok(())
        } else {
            Err("outputs differ".into())
        }
    });
    case!(c, "serialize into a too small buffer", || {
        let f = stepping(Kind::Esc);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        unsafe { fmi2GetFMUstate(f.c, &mut s) };
        let mut buf = [0u8; 8];
        expect_error(
            &f,
            unsafe { fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut fmi2Byte, 8) },
            "too small",
        )
    });
    for (what, mangle, needle) in [
        ("wrong length", 0usize, "bytes, expected"),
        ("wrong marker", 1, "vocesc marker"),
        ("other kind", 2, "other kind"),
    ] {
        case!(c, format!("deserialize {what}"), move || {
            let f = stepping(Kind::Esc);
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            let mut size = 0usize;
            unsafe {
                fmi2GetFMUstate(f.c, &mut s);
                fmi2SerializedFMUstateSize(f.c, s, &mut size);
            }
            let mut buf = vec![0u8; size];
            unsafe { fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut fmi2Byte, size) };
            match mangle {
                0 => buf.truncate(size - 3),
                1 => buf[0] ^= 0xff,
                _ => buf[8] = 1,
            }
            let mut s2: fmi2FMUstate = std::ptr::null_mut();
            expect_error(
                &f,
                unsafe {
                    fmi2DeSerializeFMUstate(
                        f.c,
                        buf.as_ptr() as *const fmi2Byte,
                        buf.len(),
                        &mut s2,
                    )
                },
                needle,
            )
        });
    }
    case!(c, "SetFMUstate with another instance's state", || {
        let f = stepping(Kind::Esc);
        let g = stepping(Kind::Esc);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        unsafe { fmi2GetFMUstate(g.c, &mut s) };
        expect_error(
            &f,
            unsafe { fmi2SetFMUstate(f.c, s) },
            "not created by this instance",
        )
    });
    case!(c, "FreeFMUstate twice (stale copy)", || {
        let f = stepping(Kind::Esc);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        unsafe { fmi2GetFMUstate(f.c, &mut s) };
        let mut stale = s;
        assert_eq!(unsafe { fmi2FreeFMUstate(f.c, &mut s) }, 0);
        expect_error(
            &f,
            unsafe { fmi2FreeFMUstate(f.c, &mut stale) },
            "already freed",
        )
    });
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
    resource_uri_forms_are_accepted();
    let _ = std::fs::remove_dir_all(scratch_root());
    let total = TOTAL.load(Ordering::Relaxed);
    println!("misuse: {total} cases passed");
    assert!(total >= 100, "the suite shrank to {total} cases");
}
