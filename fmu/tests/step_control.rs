//! The plant FMU's error control (method = 0, DP5 with rtol/atol): one communication step of
//! 1 s, 10 s or 100 s on mass_spring (x'' = −20x − 2x' + u, m = 1) comes back as accurate as
//! the tolerances ask, against the closed-form solution: with u = u0 constant and x(0) = 3,
//! x'(0) = 0, y = x − u0/20 is e^(−t)·(A cos wt + (A/w) sin wt), w = √19, A = 3 − u0/20, and
//! x' = −e^(−t)·(A/w + wA)·sin wt. The same 10 s step with the old fixed RK4 (method = 1,
//! 10 substeps of 1 s: h·|λ| ≈ 4.5, outside RK4's stability interval) is garbage, which is why
//! that method is only used when a host selects it.

use std::ffi::CString;

mod common;

use fmi_sys::fmi2::*;
use fmu::ffi::*;
use fmu::variables::{plant, Kind};

const U0: f64 = 6.0;

/// Closed-form (x, x') at t.
fn exact(t: f64) -> (f64, f64) {
    let w = 19f64.sqrt();
    let a = 3.0 - U0 / 20.0;
    let b = a / w;
    let e = (-t).exp();
    (
        U0 / 20.0 + e * (a * (w * t).cos() + b * (w * t).sin()),
        -e * (b + w * a) * (w * t).sin(),
    )
}

/// One fmi2DoStep(0, h) of a plant with the Integers and Reals set before initialization;
/// returns the status and (x, x') after it.
fn one_step(h: f64, ints: &[(usize, i32)], reals: &[(usize, f64)]) -> (fmi2Status, f64, f64) {
    let scratch = common::scratch("vocesc-fmu-step-control-");
    let r = common::unpack(Kind::Plant, &common::model("mass_spring"), scratch.path());
    let (g, u) = (CString::new(r.guid).unwrap(), CString::new(r.uri).unwrap());
    unsafe {
        let c = fmi2Instantiate(
            c"step-control".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            g.as_ptr(),
            u.as_ptr(),
            common::silent_callbacks(),
            0,
            0,
        );
        assert!(!c.is_null());
        for &(vr, v) in ints {
            assert_eq!(fmi2SetInteger(c, [vr as u32].as_ptr(), 1, [v].as_ptr()), 0);
        }
        for &(vr, v) in reals {
            assert_eq!(fmi2SetReal(c, [vr as u32].as_ptr(), 1, [v].as_ptr()), 0);
        }
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        let vr = plant::u(0) as u32;
        assert_eq!(fmi2SetReal(c, [vr].as_ptr(), 1, [U0].as_ptr()), 0);
        let st = fmi2DoStep(c, 0.0, h, 1);
        let mut x = [0.0; 2];
        let vrs = [plant::q(1, 0) as u32, plant::q_dot(1, 0) as u32];
        assert_eq!(fmi2GetReal(c, vrs.as_ptr(), 2, x.as_mut_ptr()), 0);
        fmi2FreeInstance(c);
        (st, x[0], x[1])
    }
}

/// Value references of rtol and atol in mass_spring (4 model parameters).
const RTOL: usize = 5 + 1 + 4;
const ATOL: usize = 5 + 2 + 4;

#[test]
fn long_steps_are_accurate_to_the_tolerances() {
    assert_eq!((RTOL, ATOL), (plant::rtol(1, 4), plant::atol(1, 4)));
    // Measured with this file (rtol 1e-8, atol 1e-10): the error of the transient at 1 s is
    // ~2·rtol; at 10 s and 100 s the state has decayed to x ≈ 0.3 and atol dominates. Pinned
    // within a factor 3 both ways: the controller is deterministic, the band absorbs libm.
    for (h, measured) in [(1.0, 1.75e-8), (10.0, 1.81e-10), (100.0, 1.03e-10)] {
        let (st, x, v) = one_step(h, &[], &[]);
        let (xe, ve) = exact(h);
        let err = (x - xe).abs().max((v - ve).abs());
        println!("DP5 defaults, one step of {h} s: x = {x:.12}, error {err:.2e}");
        assert_eq!(st, 0, "h = {h}");
        assert!(
            (measured / 3.0..measured * 3.0).contains(&err),
            "h = {h}: error {err:e}, measured {measured:e}"
        );
    }
}

#[test]
fn the_error_follows_rtol() {
    // One 1 s step with atol = 0: DP5's global error over the transient is proportional to
    // rtol (the controller keeps every local error at rtol·|x|).
    let mut errs = Vec::new();
    for rtol in [1e-5, 1e-7, 1e-9] {
        let (st, x, v) = one_step(1.0, &[], &[(RTOL, rtol), (ATOL, 0.0)]);
        assert_eq!(st, 0);
        let (xe, ve) = exact(1.0);
        let err = (x - xe).abs().max((v - ve).abs());
        println!("rtol {rtol:e}: error {err:.3e}");
        // Measured 2.25, 1.85, 1.63 times rtol.
        assert!(
            (1.0..4.0).contains(&(err / rtol)),
            "rtol {rtol:e}: error {err:e}"
        );
        errs.push(err);
    }
    let ratios = [errs[0] / errs[1], errs[1] / errs[2]];
    println!("ratios per 100x rtol: {:.1} {:.1}", ratios[0], ratios[1]);
    // Measured 122 and 114: proportional to rtol (100) within the controller's slack.
    assert!(
        ratios.iter().all(|r| (80.0..160.0).contains(r)),
        "{ratios:?}"
    );
}

#[test]
fn fixed_rk4_is_only_what_it_was() {
    let (st, x, _) = one_step(10.0, &[(plant::METHOD, plant::METHOD_RK4)], &[]);
    println!("RK4, 10 substeps, one 10 s step: status {st}, x = {x:e}");
    // Unchanged behaviour of the old default, pinned (measured 2.479e10): no error control.
    assert_eq!(st, 0);
    assert!((2.4e10..2.6e10).contains(&x), "{x:e}");
}
