//! The FMI 3.0 exports in process, through the C functions: the lifecycle and the values, the
//! same physics as the FMI 2.0 API (bit for bit), and the misuse cases in which FMI 3.0 differs
//! from FMI 2.0. The cases are counted and their number is pinned.
//!
//! # The rule a rejected call is checked against
//!
//! FMI 3.0, section 2.2.3 "Status Returned by Functions": fmi3Error means "the call failed";
//! "when detecting illegal arguments or a function call not allowed in the current state
//! according to the respective state machine, the FMU must return fmi3Error"; a previously
//! retrieved FMU state can be restored with fmi3SetFMUState, otherwise fmi3FreeInstance or
//! fmi3Reset must be called; other instances are not affected. This FMU's policy is the one of
//! its FMI 2.0 side (fmu/ARCHITECTURE.md "Errors"): a misuse moves the instance to the error
//! state. So [`rejected`] checks after every rejected call:
//!
//! 1. the status is fmi3Error (3), not fmi3Fatal, and the cause is logged (a given phrase);
//! 2. the instance is in the error state: fmi3SetFloat64 of an input, allowed in every state
//!    the cases start from, is refused with "not allowed in the error state";
//! 3. every Float64 and Int32 reads back bit for bit as before the call (cases that start where
//!    the getters are allowed);
//! 4. fmi3SetFMUState with a state taken before the call is accepted, and the legal
//!    continuation (to Step Mode, one fmi3DoStep) gives exactly the values of an untouched twin;
//! 5. fmi3Reset is accepted and the same continuation gives a fresh instance's values.
//!
//! Cases that follow other rules say so where they are defined (instantiation returns NULL;
//! a corrupt serialized state and an unknown log category change nothing; fmi3Discard keeps
//! Step Mode).

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};
use std::sync::Mutex;

mod common;

use fmi_sys::fmi3::*;
use fmu::fmi3::ffi::*;
use fmu::variables::{plant, Kind, Table};

/// The log lines of one instance (status, category, message).
type Lines = Mutex<Vec<(u32, String, String)>>;

unsafe extern "C" fn log3(
    env: *mut c_void,
    status: u32,
    category: *const c_char,
    msg: *const c_char,
) {
    let s = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    let lines = unsafe { &*(env as *const Lines) };
    lines.lock().unwrap().push((status, s(category), s(msg)));
}

/// The state a case starts from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Start {
    Instantiated,
    Initialization,
    Step,
}

/// One FMI 3.0 instance with its resources and log, freed when dropped.
struct Fmu3 {
    c: fmi3Instance,
    lines: Box<Lines>,
    kind: Kind,
    n_floats: u32,
    n_ints: u32,
    _dir: tempfile::TempDir,
}

/// Resources of `kind` for `model`: (scratch dir, resource path with a trailing separator,
/// instantiation token).
fn resources(kind: Kind, model: &Path) -> (tempfile::TempDir, String, String) {
    let dir = common::scratch("fmi3 ");
    let r = common::unpack(kind, model, dir.path());
    let path = format!("{}/", r.resources.display());
    (dir, path, r.guid)
}

fn table(kind: Kind, model: &Path) -> Table {
    Table::new(kind, &vocesc_core::Model::load(model).unwrap()).unwrap()
}

/// fmi3InstantiateCoSimulation with these arguments; the log of the attempt.
fn instantiate(
    token: &str,
    path: Option<&str>,
    event_mode: bool,
    n_intermediate: usize,
) -> (fmi3Instance, Box<Lines>) {
    let lines: Box<Lines> = Box::default();
    let (name, token) = (c"fmi3-test", CString::new(token).unwrap());
    let path = path.map(|p| CString::new(p).unwrap());
    let vrs = [0u32];
    let c = unsafe {
        fmi3InstantiateCoSimulation(
            name.as_ptr(),
            token.as_ptr(),
            path.as_ref().map_or(null(), |p| p.as_ptr()),
            false,
            false,
            event_mode,
            true,
            vrs.as_ptr(),
            n_intermediate,
            &*lines as *const Lines as *mut c_void,
            Some(log3),
            None,
        )
    };
    (c, lines)
}

impl Fmu3 {
    fn new(kind: Kind, model: &Path, start: Start) -> Fmu3 {
        let (dir, path, token) = resources(kind, model);
        let (c, lines) = instantiate(&token, Some(&path), false, 0);
        assert!(!c.is_null(), "{:?}", lines.lock().unwrap());
        let t = table(kind, model);
        let f = Fmu3 {
            c,
            lines,
            kind,
            n_floats: t.n_reals as u32,
            n_ints: t.n_integers as u32,
            _dir: dir,
        };
        f.advance(Start::Instantiated, start);
        f
    }

    /// Take the instance from `from` to `to` by the legal calls.
    fn advance(&self, from: Start, to: Start) {
        unsafe {
            if from == Start::Instantiated && to != Start::Instantiated {
                assert_eq!(
                    fmi3EnterInitializationMode(self.c, false, 0.0, 0.0, false, 0.0),
                    0
                );
            }
            if from != Start::Step && to == Start::Step {
                assert_eq!(fmi3ExitInitializationMode(self.c), 0, "{:?}", self.log());
            }
        }
    }

    fn log(&self) -> Vec<String> {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .map(|l| l.2.clone())
            .collect()
    }

    fn logged(&self, needle: &str) -> bool {
        self.log().iter().any(|l| l.contains(needle))
    }

    /// Every Float64 (by FMI 3.0 value reference 0..n_floats), the Int32s and time, as bits.
    fn values(&self) -> Result<Vec<u64>, String> {
        let vr: Vec<u32> = (0..self.n_floats).collect();
        let mut f = vec![0.0; vr.len()];
        let st = unsafe { fmi3GetFloat64(self.c, vr.as_ptr(), vr.len(), f.as_mut_ptr(), f.len()) };
        let ivr: Vec<u32> = (self.n_floats..self.n_floats + self.n_ints).collect();
        let mut i = vec![0; ivr.len()];
        let si = unsafe { fmi3GetInt32(self.c, ivr.as_ptr(), ivr.len(), i.as_mut_ptr(), i.len()) };
        let t = self.get(self.n_floats + self.n_ints);
        if st != 0 || si != 0 {
            return Err(format!("getters gave {st}, {si}: {:?}", self.log()));
        }
        Ok(f.iter()
            .map(|x| x.to_bits())
            .chain(i.iter().map(|&x| x as u64))
            .chain([t.to_bits()])
            .collect())
    }

    fn get(&self, vr: u32) -> f64 {
        let mut v = [f64::NAN];
        unsafe { fmi3GetFloat64(self.c, [vr].as_ptr(), 1, v.as_mut_ptr(), 1) };
        v[0]
    }

    fn set(&self, vr: u32, v: f64) -> fmi3Status {
        unsafe { fmi3SetFloat64(self.c, [vr].as_ptr(), 1, [v].as_ptr(), 1) }
    }

    /// fmi3DoStep from `t` by `h`: (status, eventHandlingNeeded, terminateSimulation,
    /// earlyReturn, lastSuccessfulTime).
    fn step(&self, t: f64, h: f64) -> (fmi3Status, bool, bool, bool, f64) {
        let (mut e, mut term, mut early, mut last) = (true, true, true, f64::NAN);
        let st = unsafe {
            fmi3DoStep(
                self.c, t, h, false, &mut e, &mut term, &mut early, &mut last,
            )
        };
        (st, e, term, early, last)
    }

    /// The value reference of an input (allowed to be set in every state a case starts from).
    fn input(&self) -> u32 {
        match self.kind {
            Kind::Esc => fmu::variables::esc::J as u32,
            Kind::Plant => plant::u(0) as u32,
        }
    }

    fn get_state(&self) -> fmi3FMUState {
        let mut s: fmi3FMUState = null_mut();
        assert_eq!(unsafe { fmi3GetFMUState(self.c, &mut s) }, 0);
        s
    }
}

impl Drop for Fmu3 {
    fn drop(&mut self) {
        unsafe { fmi3FreeInstance(self.c) }
    }
}

fn mass_spring() -> PathBuf {
    common::model("mass_spring")
}

fn spring_dependent() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/hosts/spring_dependent.toml")
}

/// The legal continuation of a case: to Step Mode, the input set, one step of 0.01.
fn continuation(f: &Fmu3, from: Start) -> Result<Vec<u64>, String> {
    f.advance(from, Start::Step);
    if f.set(f.input(), 0.5) != 0 {
        return Err(format!("SetFloat64 of the input refused: {:?}", f.log()));
    }
    let (st, ..) = f.step(0.0, 0.01);
    if st != 0 {
        return Err(format!("fmi3DoStep gave {st}: {:?}", f.log()));
    }
    f.values()
}

/// Run a misuse `call` on a fresh `kind` instance of `model` in state `start` and check the
/// five points of the module doc; `needle` must be in the logged cause.
fn rejected(
    kind: Kind,
    model: &Path,
    start: Start,
    needle: &str,
    call: impl Fn(&Fmu3) -> fmi3Status,
) -> Result<(), String> {
    let f = Fmu3::new(kind, model, start);
    let twin = Fmu3::new(kind, model, start);
    let expected = continuation(&twin, start)?;
    let saved = f.get_state();
    let before = (start != Start::Instantiated)
        .then(|| f.values())
        .transpose()?;
    let st = call(&f);
    if st != fmi3Status_fmi3Error {
        return Err(format!(
            "status {st}, expected fmi3Error (3); log {:?}",
            f.log()
        ));
    }
    if !f.logged(needle) {
        return Err(format!("no log line with `{needle}`: {:?}", f.log()));
    }
    if f.set(f.input(), 0.25) != fmi3Status_fmi3Error || !f.logged("not allowed in the error state")
    {
        return Err(format!("not in the error state: {:?}", f.log()));
    }
    if let Some(before) = before {
        let after = f.values()?;
        if after != before {
            return Err(format!("values changed: {before:?} -> {after:?}"));
        }
    }
    if unsafe { fmi3SetFMUState(f.c, saved) } != 0 {
        return Err(format!("fmi3SetFMUState refused: {:?}", f.log()));
    }
    let restored = continuation(&f, start)?;
    if restored != expected {
        return Err(format!(
            "after fmi3SetFMUState: {restored:?} != {expected:?}"
        ));
    }
    // Back to the starting state once more: the same call is refused again.
    if unsafe { fmi3SetFMUState(f.c, saved) } != 0 || call(&f) != fmi3Status_fmi3Error {
        return Err("the misuse was accepted the second time".into());
    }
    if unsafe { fmi3Reset(f.c) } != 0 {
        return Err(format!("fmi3Reset refused: {:?}", f.log()));
    }
    let fresh = Fmu3::new(kind, model, Start::Instantiated);
    let (a, b) = (
        continuation(&f, Start::Instantiated)?,
        continuation(&fresh, Start::Instantiated)?,
    );
    if a != b {
        return Err(format!("after fmi3Reset: {a:?} != {b:?}"));
    }
    Ok(())
}

type Case = (String, Box<dyn Fn() -> Result<(), String>>);

/// The misuse cases that follow [`rejected`].
fn rejected_cases() -> Vec<Case> {
    use Kind::*;
    use Start::*;
    let mut v: Vec<Case> = Vec::new();
    let mut add = |name: &str,
                   kind: Kind,
                   model: PathBuf,
                   start: Start,
                   needle: &'static str,
                   call: fn(&Fmu3) -> fmi3Status| {
        v.push((
            name.to_string(),
            Box::new(move || rejected(kind, &model, start, needle, call)),
        ));
    };
    let ms = mass_spring;
    add(
        "fmi3DoStep before fmi3ExitInitializationMode",
        Plant,
        ms(),
        Initialization,
        "fmi3DoStep is not allowed in Initialization Mode",
        |f| f.step(0.0, 0.01).0,
    );
    add(
        "fmi3DoStep before fmi3EnterInitializationMode",
        Esc,
        ms(),
        Instantiated,
        "fmi3DoStep is not allowed in Instantiated",
        |f| f.step(0.0, 0.01).0,
    );
    add(
        "fmi3Terminate in Initialization Mode",
        Esc,
        ms(),
        Initialization,
        "fmi3Terminate is not allowed in Initialization Mode",
        |f| unsafe { fmi3Terminate(f.c) },
    );
    add(
        "fmi3EnterEventMode in co-simulation without event mode",
        Plant,
        ms(),
        Step,
        "no event mode",
        |f| unsafe { fmi3EnterEventMode(f.c) },
    );
    add(
        "fmi3EnterStepMode (only after event mode)",
        Esc,
        ms(),
        Step,
        "no event mode",
        |f| unsafe { fmi3EnterStepMode(f.c) },
    );
    add(
        "fmi3UpdateDiscreteStates in Step Mode",
        Plant,
        ms(),
        Step,
        "no event mode",
        |f| {
            let (mut a, mut b, mut c, mut d, mut e, mut t) =
                (false, false, false, false, false, 0.0);
            unsafe { fmi3UpdateDiscreteStates(f.c, &mut a, &mut b, &mut c, &mut d, &mut e, &mut t) }
        },
    );
    add(
        "fmi3EnterConfigurationMode without structural parameters",
        Esc,
        ms(),
        Instantiated,
        "no Configuration Mode",
        |f| unsafe { fmi3EnterConfigurationMode(f.c) },
    );
    add(
        "fmi3SetTime (model exchange) in co-simulation",
        Plant,
        ms(),
        Step,
        "co-simulation only",
        |f| unsafe { fmi3SetTime(f.c, 0.5) },
    );
    add(
        "fmi3GetAdjointDerivative (providesAdjointDerivatives=false)",
        Esc,
        ms(),
        Step,
        "providesAdjointDerivatives",
        |f| {
            let (u, k, s, mut o) = ([1u32], [0u32], [1.0], [0.0]);
            unsafe {
                fmi3GetAdjointDerivative(
                    f.c,
                    u.as_ptr(),
                    1,
                    k.as_ptr(),
                    1,
                    s.as_ptr(),
                    1,
                    o.as_mut_ptr(),
                    1,
                )
            }
        },
    );
    add(
        "fmi3GetFloat64 with nValues != nValueReferences",
        Plant,
        ms(),
        Step,
        "nValues = 1, but the 2 value references",
        |f| {
            let (vr, mut out) = ([1u32, 2], [0.0; 2]);
            unsafe { fmi3GetFloat64(f.c, vr.as_ptr(), 2, out.as_mut_ptr(), 1) }
        },
    );
    add(
        "fmi3SetFloat64 with nValues != nValueReferences",
        Esc,
        ms(),
        Step,
        "nValues = 2, but the 1 value references",
        |f| {
            let (vr, v) = ([0u32], [1.0, 2.0]);
            unsafe { fmi3SetFloat64(f.c, vr.as_ptr(), 1, v.as_ptr(), 2) }
        },
    );
    add(
        "fmi3GetDirectionalDerivative with nSeed != nKnowns",
        Esc,
        ms(),
        Step,
        "nSeed = 2",
        |f| {
            let (u, k, s, mut o) = ([1u32], [0u32], [1.0, 1.0], [0.0]);
            unsafe {
                fmi3GetDirectionalDerivative(
                    f.c,
                    u.as_ptr(),
                    1,
                    k.as_ptr(),
                    1,
                    s.as_ptr(),
                    2,
                    o.as_mut_ptr(),
                    1,
                )
            }
        },
    );
    add(
        "fmi3GetOutputDerivatives with nValues != nValueReferences",
        Plant,
        ms(),
        Step,
        "nValues = 0",
        |f| {
            let (vr, o, mut out) = ([1u32], [1], [0.0]);
            unsafe {
                fmi3GetOutputDerivatives(f.c, vr.as_ptr(), 1, o.as_ptr(), out.as_mut_ptr(), 0)
            }
        },
    );
    add(
        "fmi3DoStep with eventHandlingNeeded NULL",
        Plant,
        ms(),
        Step,
        "eventHandlingNeeded is NULL",
        |f| {
            let (mut b, mut c, mut t) = (false, false, 0.0);
            unsafe { fmi3DoStep(f.c, 0.0, 0.01, false, null_mut(), &mut b, &mut c, &mut t) }
        },
    );
    add(
        "fmi3DoStep with lastSuccessfulTime NULL",
        Esc,
        ms(),
        Step,
        "lastSuccessfulTime is NULL",
        |f| {
            let (mut a, mut b, mut c) = (false, false, false);
            unsafe { fmi3DoStep(f.c, 0.0, 0.01, false, &mut a, &mut b, &mut c, null_mut()) }
        },
    );
    add(
        "fmi3SetFloat64 of a calculated parameter in Initialization Mode",
        Plant,
        spring_dependent(),
        Initialization,
        "(calculatedParameter) cannot be set",
        |f| {
            // w = sqrt(k/m), a calculated parameter of spring_dependent.
            let t = table(Kind::Plant, &spring_dependent());
            let w = t.vars.iter().find(|v| v.name == "w").expect("w");
            assert_eq!(w.causality, fmu::variables::Causality::CalculatedParameter);
            f.set(w.vr, 3.0)
        },
    );
    add(
        "fmi3SetFloat64 of a fixed parameter in Step Mode",
        Esc,
        ms(),
        Step,
        "(parameter) cannot be set in Step Mode",
        |f| f.set(fmu::variables::esc::k(1) as u32, 1.0),
    );
    add(
        "fmi3SetFloat64 of NaN into an input",
        Esc,
        ms(),
        Step,
        "is not finite",
        |f| f.set(fmu::variables::esc::J as u32, f64::NAN),
    );
    add(
        "fmi3SetFloat64 of the independent variable time",
        Plant,
        ms(),
        Step,
        "independent variable `time`",
        |f| f.set(f.n_floats + f.n_ints, 1.0),
    );
    add(
        "fmi3SetFloat64 with an Int32 value reference",
        Plant,
        ms(),
        Instantiated,
        "(Int32), not a Float64",
        |f| f.set(f.n_floats + plant::SUBSTEPS as u32, 4.0),
    );
    add(
        "fmi3GetInt32 with a Float64 value reference",
        Plant,
        ms(),
        Step,
        "(Float64), not an Int32",
        |f| {
            let mut v = [0];
            unsafe { fmi3GetInt32(f.c, [1u32].as_ptr(), 1, v.as_mut_ptr(), 1) }
        },
    );
    add(
        "fmi3SetInt32 outside the declared range",
        Plant,
        ms(),
        Instantiated,
        "must be in [",
        |f| unsafe {
            fmi3SetInt32(
                f.c,
                [f.n_floats + plant::SUBSTEPS as u32].as_ptr(),
                1,
                [0].as_ptr(),
                1,
            )
        },
    );
    add(
        "fmi3GetFloat32 of a Float64 variable",
        Esc,
        ms(),
        Step,
        "no Float32 variables",
        |f| {
            let mut v = [0.0f32];
            unsafe { fmi3GetFloat32(f.c, [1u32].as_ptr(), 1, v.as_mut_ptr(), 1) }
        },
    );
    add(
        "fmi3GetBoolean with a value reference",
        Plant,
        ms(),
        Step,
        "no Boolean variables",
        |f| {
            let mut v = [false];
            unsafe { fmi3GetBoolean(f.c, [0u32].as_ptr(), 1, v.as_mut_ptr(), 1) }
        },
    );
    add(
        "fmi3EnterInitializationMode with tolerance NaN",
        Esc,
        ms(),
        Instantiated,
        "tolerance must be positive",
        |f| unsafe { fmi3EnterInitializationMode(f.c, true, f64::NAN, 0.0, false, 0.0) },
    );
    v
}

/// Cases with rules of their own.
fn other_cases() -> Vec<Case> {
    let mut v: Vec<Case> = Vec::new();
    let mut add = |name: &str, f: Box<dyn Fn() -> Result<(), String>>| v.push((name.into(), f));

    add(
        "fmi3InstantiateModelExchange: NULL and a log line",
        Box::new(|| {
            let (_d, path, token) = resources(Kind::Plant, &mass_spring());
            let lines: Lines = Mutex::default();
            let (p, t) = (CString::new(path).unwrap(), CString::new(token).unwrap());
            let c = unsafe {
                fmi3InstantiateModelExchange(
                    c"me".as_ptr(),
                    t.as_ptr(),
                    p.as_ptr(),
                    false,
                    false,
                    &lines as *const Lines as *mut c_void,
                    Some(log3),
                )
            };
            let l = lines.lock().unwrap();
            match c.is_null()
                && l.iter()
                    .any(|x| x.0 == 3 && x.2.contains("<ModelExchange>"))
            {
                true => Ok(()),
                false => Err(format!("{c:?} {l:?}")),
            }
        }),
    );
    add(
        "fmi3InstantiateScheduledExecution: NULL and a log line",
        Box::new(|| {
            let lines: Lines = Mutex::default();
            let c = unsafe {
                fmi3InstantiateScheduledExecution(
                    c"se".as_ptr(),
                    c"x".as_ptr(),
                    c"/".as_ptr(),
                    false,
                    false,
                    &lines as *const Lines as *mut c_void,
                    Some(log3),
                    None,
                    None,
                    None,
                )
            };
            let l = lines.lock().unwrap();
            match c.is_null() && l.iter().any(|x| x.2.contains("<ScheduledExecution>")) {
                true => Ok(()),
                false => Err(format!("{c:?} {l:?}")),
            }
        }),
    );
    type Bad = (
        &'static str,
        fn(&str, &str) -> (fmi3Instance, Box<Lines>),
        &'static str,
    );
    let bad: [Bad; 5] = [
        (
            "eventModeUsed = true",
            |t, p| instantiate(t, Some(p), true, 0),
            "hasEventMode",
        ),
        (
            "required intermediate variables",
            |t, p| instantiate(t, Some(p), false, 1),
            "providesIntermediateUpdate",
        ),
        (
            "resourcePath a file: URI",
            |t, p| instantiate(t, Some(&format!("file://{p}")), false, 0),
            "is a URI",
        ),
        (
            "resourcePath NULL",
            |t, _| instantiate(t, None, false, 0),
            "NULL",
        ),
        (
            "a wrong instantiationToken",
            |_, p| instantiate("{00000000-0000-5000-8000-000000000000}", Some(p), false, 0),
            "mismatch",
        ),
    ];
    for (what, call, needle) in bad {
        add(
            &format!("fmi3InstantiateCoSimulation with {what}: NULL"),
            Box::new(move || {
                let (_d, path, token) = resources(Kind::Esc, &mass_spring());
                let (c, lines) = call(&token, &path);
                let l = lines.lock().unwrap();
                match c.is_null() && l.iter().any(|x| x.0 == 3 && x.2.contains(needle)) {
                    true => Ok(()),
                    false => Err(format!("{c:?} {l:?}")),
                }
            }),
        );
    }
    add(
        "fmi3DoStep's output arguments (early return allowed, never taken)",
        Box::new(|| {
            let f = Fmu3::new(Kind::Plant, &mass_spring(), Start::Step);
            let r = f.step(0.0, 0.25);
            match r {
                (0, false, false, false, t)
                    if t == 0.25 && f.get(f.n_floats + f.n_ints) == 0.25 =>
                {
                    Ok(())
                }
                r => Err(format!("{r:?}")),
            }
        }),
    );
    add(
        "fmi3Discard keeps Step Mode: a shorter step follows",
        Box::new(|| {
            let f = Fmu3::new(Kind::Plant, &mass_spring(), Start::Instantiated);
            let vr = [f.n_floats + plant::MAX_STEPS as u32];
            assert_eq!(
                unsafe { fmi3SetInt32(f.c, vr.as_ptr(), 1, [20].as_ptr(), 1) },
                0
            );
            f.advance(Start::Instantiated, Start::Step);
            let before = f.values()?;
            let r = f.step(0.0, 100.0);
            if r != (fmi3Status_fmi3Discard, false, false, false, 0.0)
                || !f.logged("more than 20 steps")
            {
                return Err(format!("{r:?} {:?}", f.log()));
            }
            if f.values()? != before {
                return Err("values moved on fmi3Discard".into());
            }
            match f.step(0.0, 0.01) {
                (0, _, _, _, 0.01) => {}
                r => return Err(format!("retry gave {r:?}: {:?}", f.log())),
            }
            match f.step(0.01, 0.01).0 {
                0 => Ok(()),
                st => Err(format!("the step after the retry gave {st}")),
            }
        }),
    );
    add(
        "a corrupt serialized state: fmi3Error, nothing changes",
        Box::new(|| {
            let f = Fmu3::new(Kind::Esc, &mass_spring(), Start::Step);
            let before = f.values()?;
            let bytes = [0xffu8; 40];
            let mut s: fmi3FMUState = null_mut();
            let st = unsafe { fmi3DeserializeFMUState(f.c, bytes.as_ptr(), bytes.len(), &mut s) };
            if st != 3 || !s.is_null() || f.values()? != before {
                return Err(format!("{st} {s:?}"));
            }
            match f.step(0.0, 0.01).0 {
                0 => Ok(()),
                st => Err(format!("the next step gave {st}: {:?}", f.log())),
            }
        }),
    );
    add(
        "an unknown log category: fmi3Warning, the instance stays usable",
        Box::new(|| {
            let f = Fmu3::new(Kind::Esc, &mass_spring(), Start::Step);
            let cats = [c"logNoSuchThing".as_ptr()];
            let st = unsafe { fmi3SetDebugLogging(f.c, true, 1, cats.as_ptr()) };
            if st != fmi3Status_fmi3Warning || !f.logged("unknown log category `logNoSuchThing`") {
                return Err(format!("{st} {:?}", f.log()));
            }
            match f.step(0.0, 0.01).0 {
                0 => Ok(()),
                st => Err(format!("the next step gave {st}")),
            }
        }),
    );
    add(
        "an FMI 3.0 instance passed to fmi2 functions: fmi2Error, instance untouched",
        Box::new(|| {
            let f = Fmu3::new(Kind::Esc, &mass_spring(), Start::Step);
            let before = f.values()?;
            let mut v = [0.0];
            let a = unsafe { fmu::ffi::fmi2GetReal(f.c, [0u32].as_ptr(), 1, v.as_mut_ptr()) };
            let b = unsafe { fmu::ffi::fmi2DoStep(f.c, 0.0, 0.01, 1) };
            if (a, b) != (3, 3) || f.values()? != before {
                return Err(format!("fmi2GetReal {a}, fmi2DoStep {b}"));
            }
            match f.step(0.0, 0.01).0 {
                0 => Ok(()),
                st => Err(format!("fmi3DoStep after them gave {st}")),
            }
        }),
    );
    add(
        "an FMI 2.0 instance passed to fmi3 functions: fmi3Error",
        Box::new(|| {
            let dir = common::scratch("fmi3 ");
            let c2 = common::initialized(c"fmi2", Kind::Esc, &mass_spring(), dir.path());
            let mut v = [0.0];
            let a = unsafe { fmi3GetFloat64(c2, [0u32].as_ptr(), 1, v.as_mut_ptr(), 1) };
            let (mut e, mut t, mut r, mut l) = (false, false, false, 0.0);
            let b = unsafe { fmi3DoStep(c2, 0.0, 0.01, false, &mut e, &mut t, &mut r, &mut l) };
            let ok = unsafe { fmu::ffi::fmi2DoStep(c2, 0.0, 0.01, 1) };
            unsafe { fmu::ffi::fmi2FreeInstance(c2) };
            match (a, b, ok) {
                (3, 3, 0) => Ok(()),
                r => Err(format!("{r:?}")),
            }
        }),
    );
    v
}

/// The pinned number of misuse cases (a changed count must be a decision, not an accident).
const CASES: usize = 38;

#[test]
fn misuse_cases_differing_from_fmi2() {
    let cases: Vec<Case> = rejected_cases().into_iter().chain(other_cases()).collect();
    let mut failed = Vec::new();
    for (name, run) in &cases {
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(run)) {
            Ok(Ok(())) => println!("ok    {name}"),
            Ok(Err(e)) => failed.push(format!("{name}: {e}")),
            Err(_) => failed.push(format!("{name}: panicked")),
        }
    }
    println!(
        "{} FMI 3.0 misuse cases, {} failed",
        cases.len(),
        failed.len()
    );
    assert!(failed.is_empty(), "{failed:#?}");
    assert_eq!(cases.len(), CASES, "the pinned case count");
}

#[test]
fn version_and_value_references() {
    assert_eq!(unsafe { CStr::from_ptr(fmi3GetVersion()) }, c"3.0");
    let f = Fmu3::new(Kind::Plant, &mass_spring(), Start::Initialization);
    // From the model file: x(0) = 3, x_dot(0) = 0; J = (x - 1)^2 = 4; time = start = 0.
    assert_eq!(f.get(plant::q(1, 0) as u32), 3.0);
    assert_eq!(f.get(plant::q_dot(1, 0) as u32), 0.0);
    assert_eq!(f.get(plant::j(1) as u32), 4.0);
    assert_eq!(f.get(f.n_floats + f.n_ints), 0.0);
    // The Int32s are the FMI 2.0 Integers after the Float64s, with their start values.
    let vr = [
        f.n_floats + plant::METHOD as u32,
        f.n_floats + plant::MAX_STEPS as u32,
    ];
    let mut v = [-1; 2];
    assert_eq!(
        unsafe { fmi3GetInt32(f.c, vr.as_ptr(), 2, v.as_mut_ptr(), 2) },
        0
    );
    assert_eq!(v, [plant::METHOD_DP5, plant::DEFAULT_MAX_STEPS]);
    // No value references: fine for a type the FMU does not have.
    assert_eq!(unsafe { fmi3GetUInt64(f.c, null(), 0, null_mut(), 0) }, 0);
}

#[test]
fn directional_derivative_is_the_slave_jacobian() {
    // ESC of mass_spring: u = c*u_hat + a*omega*cos(omega t), so du/du_hat = c = 3 (model file),
    // and d(der u_hat)/dJ = k*omega*cos(omega t) = 5*50 at t = 0.
    let f = Fmu3::new(Kind::Esc, &mass_spring(), Start::Step);
    use fmu::variables::esc;
    let (u, k) = (
        [esc::u(0) as u32, esc::der_u_hat(1) as u32],
        [esc::u_hat(1) as u32, esc::J as u32],
    );
    let mut out = [0.0; 2];
    for (seed, want) in [([1.0, 0.0], [3.0, 0.0]), ([0.0, 1.0], [0.0, 250.0])] {
        let st = unsafe {
            fmi3GetDirectionalDerivative(
                f.c,
                u.as_ptr(),
                2,
                k.as_ptr(),
                2,
                seed.as_ptr(),
                2,
                out.as_mut_ptr(),
                2,
            )
        };
        assert_eq!(st, 0, "{:?}", f.log());
        assert!(
            (out[0] - want[0]).abs() < 1e-12 && (out[1] - want[1]).abs() < 1e-9,
            "{out:?} vs {want:?}"
        );
    }
}

/// ESC + plant of mass_spring through both APIs, inputs held over each step (FMI 3.0 has no
/// input derivatives): the same slave code, so the same numbers bit for bit.
#[test]
fn fmi3_loop_equals_fmi2_loop_bit_for_bit() {
    use fmu::ffi::*;
    use fmu::variables::esc;
    let dir = common::scratch("fmi2 loop ");
    let e2 = common::initialized(c"esc2", Kind::Esc, &mass_spring(), &dir.path().join("e"));
    let p2 = common::initialized(
        c"plant2",
        Kind::Plant,
        &mass_spring(),
        &dir.path().join("p"),
    );
    let e3 = Fmu3::new(Kind::Esc, &mass_spring(), Start::Step);
    let p3 = Fmu3::new(Kind::Plant, &mass_spring(), Start::Step);
    let get2 = |c, vr: usize| {
        let mut v = [0.0];
        assert_eq!(
            unsafe { fmi2GetReal(c, [vr as u32].as_ptr(), 1, v.as_mut_ptr()) },
            0
        );
        v[0]
    };
    let set2 =
        |c, vr: usize, x: f64| unsafe { fmi2SetReal(c, [vr as u32].as_ptr(), 1, [x].as_ptr()) };
    let h = 2.0 * std::f64::consts::PI / 50.0 / 100.0;
    for k in 0..500 {
        let t = k as f64 * h;
        assert_eq!(set2(e2, esc::J, get2(p2, plant::j(1))), 0);
        assert_eq!(set2(p2, plant::u(0), get2(e2, esc::u(0))), 0);
        assert_eq!(e3.set(esc::J as u32, p3.get(plant::j(1) as u32)), 0);
        assert_eq!(p3.set(plant::u(0) as u32, e3.get(esc::u(0) as u32)), 0);
        assert_eq!(unsafe { fmi2DoStep(e2, t, h, 1) }, 0);
        assert_eq!(unsafe { fmi2DoStep(p2, t, h, 1) }, 0);
        assert_eq!(e3.step(t, h).0, 0);
        assert_eq!(p3.step(t, h).0, 0);
        for (vr2, vr3) in [
            (get2(p2, plant::q(1, 0)), p3.get(plant::q(1, 0) as u32)),
            (get2(e2, esc::u_hat(1)), e3.get(esc::u_hat(1) as u32)),
        ] {
            assert_eq!(vr2.to_bits(), vr3.to_bits(), "step {k}");
        }
    }
    // The loop moved: x left its start 3 (independent of both APIs' agreement).
    assert!((p3.get(plant::q(1, 0) as u32) - 3.0).abs() > 0.1);
    unsafe {
        fmi2FreeInstance(e2);
        fmi2FreeInstance(p2);
    }
}

#[test]
fn serialized_state_round_trip() {
    let f = Fmu3::new(Kind::Plant, &mass_spring(), Start::Step);
    assert_eq!(f.set(plant::u(0) as u32, 20.0), 0);
    assert_eq!(f.step(0.0, 0.1).0, 0);
    let s = f.get_state();
    let mut size = 0;
    assert_eq!(unsafe { fmi3SerializedFMUStateSize(f.c, s, &mut size) }, 0);
    let mut bytes = vec![0u8; size];
    assert_eq!(
        unsafe { fmi3SerializeFMUState(f.c, s, bytes.as_mut_ptr(), size) },
        0
    );
    let at = f.values().unwrap();
    assert_eq!(f.step(0.1, 0.1).0, 0);
    let next = f.values().unwrap();
    let mut s2: fmi3FMUState = null_mut();
    assert_eq!(
        unsafe { fmi3DeserializeFMUState(f.c, bytes.as_ptr(), size, &mut s2) },
        0
    );
    assert_eq!(unsafe { fmi3SetFMUState(f.c, s2) }, 0);
    assert_eq!(f.values().unwrap(), at);
    assert_eq!(f.step(0.1, 0.1).0, 0);
    assert_eq!(f.values().unwrap(), next);
    let (mut a, mut b) = (s, s2);
    assert_eq!(unsafe { fmi3FreeFMUState(f.c, &mut a) }, 0);
    assert_eq!(unsafe { fmi3FreeFMUState(f.c, &mut b) }, 0);
    assert!(a.is_null() && b.is_null());
}

/// The cdylib exports every FMI 3.0 function and no other fmi3 name (`nm -D` of the
/// `libfmu.so` built beside this test binary).
#[test]
fn every_fmi3_function_is_exported() {
    let lib = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .join("libfmu.so");
    let out = std::process::Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(&lib)
        .output()
        .expect("nm (binutils) reads the dynamic symbol table");
    assert!(out.status.success(), "nm failed on {}", lib.display());
    let got: std::collections::BTreeSet<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().nth(2))
        .filter(|s| s.starts_with("fmi3"))
        .map(str::to_owned)
        .collect();
    let want: std::collections::BTreeSet<String> =
        common::FMI3_API.iter().map(|s| s.to_string()).collect();
    assert_eq!(want.len(), 75);
    assert_eq!(got, want);
}
