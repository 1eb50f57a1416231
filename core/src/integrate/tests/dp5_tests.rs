//! DP5 stepper, dense output and adaptive driver.

use super::problems::{
    kepler_exact, logistic_exact, max_abs_diff, order, Counting, Kepler, Logistic, ECC,
};
use crate::integrate::{integrate, Dp5Stepper, IntegrateError, Method, Options, Tolerance};
use std::f64::consts::PI;

fn kepler_x0() -> [f64; 4] {
    kepler_exact(0.0)
}

#[test]
fn kepler_initial_state_is_pericentre() {
    let x0 = kepler_x0();
    assert!((x0[0] - (1.0 - ECC)).abs() < 1e-15);
    assert!((x0[3] - ((1.0 + ECC) / (1.0 - ECC)).sqrt()).abs() < 1e-15);
    assert!(max_abs_diff(&kepler_exact(2.0 * PI), &x0) < 1e-14);
}

/// Achieved error and accepted steps for each tolerance (rtol = atol = tol).
fn tolerance_sweep(run: impl Fn(f64) -> (f64, u64)) -> (Vec<f64>, Vec<f64>) {
    let (mut errs, mut steps) = (Vec::new(), Vec::new());
    for &tol in &TOLS {
        let (err, n) = run(tol);
        eprintln!(
            "  tol {tol:e}: err {err:.3e} ({:.1} tol), {n} steps",
            err / tol
        );
        errs.push(err);
        steps.push(n as f64);
    }
    for w in steps.windows(2) {
        // 100x tighter tolerance: expect about 100^(1/5) ≈ 2.51 times the steps.
        let ratio = w[1] / w[0];
        eprintln!("  step ratio per 100x tol: {ratio:.3}");
        assert!(
            (1.9..=3.3).contains(&ratio),
            "step ratio {ratio}, steps {steps:?}"
        );
    }
    for w in errs.windows(2) {
        // Tolerance proportionality: the error should follow the tolerance (100x per step).
        let ratio = w[0] / w[1];
        assert!(
            (30.0..=300.0).contains(&ratio),
            "error ratio {ratio}, errors {errs:?}"
        );
    }
    (errs, steps)
}

const TOLS: [f64; 4] = [1e-4, 1e-6, 1e-8, 1e-10];

#[test]
fn logistic_meets_tolerance_and_steps_scale_like_tol_to_minus_one_fifth() {
    // y' = y(1 − y) from 0.01: a nonlinear growth phase, then saturation. 200
    // samples over [0, 20] are many more than steps, so most come from dense output.
    let y0 = 0.01;
    let times: Vec<f64> = (1..=200).map(|i| i as f64 * 0.1).collect();
    eprintln!("dp5 logistic:");
    let (errs, _) = tolerance_sweep(|tol| {
        let (tr, stats) =
            integrate(&mut Logistic, 0.0, &[y0], &times, &Options::dp5(tol, tol)).unwrap();
        assert_eq!(tr.t, times);
        let worst = tr
            .iter()
            .map(|(t, x)| (x[0] - logistic_exact(y0, t)).abs())
            .fold(0.0, f64::max);
        (worst, stats.steps)
    });
    for (&tol, &err) in TOLS.iter().zip(&errs) {
        // Observed 2–12 tol: the unstable growth phase amplifies the local errors a little.
        assert!(err <= 20.0 * tol, "tol {tol:e}: error {err:e}");
        // A solver far more accurate than asked would be wasting steps.
        assert!(
            err >= 0.1 * tol,
            "tol {tol:e}: error {err:e} suspiciously small"
        );
    }
}

#[test]
fn kepler_meets_tolerance_and_steps_scale_like_tol_to_minus_one_fifth() {
    // One orbit with eccentricity 0.5. The phase error of an orbit grows with time,
    // so the global error here is ~100–250 tol (SciPy's RK45 gives ~40–450 tol on
    // the same problem); the check is proportionality and a 500·tol ceiling.
    let x0 = kepler_x0();
    let t_end = 2.0 * PI;
    eprintln!("dp5 kepler:");
    let (errs, _) = tolerance_sweep(|tol| {
        let (tr, stats) =
            integrate(&mut Kepler, 0.0, &x0, &[t_end], &Options::dp5(tol, tol)).unwrap();
        // FSAL: one evaluation at load, one for the initial step guess, six per attempt.
        assert_eq!(stats.rhs_evals, 2 + 6 * (stats.steps + stats.rejected));
        (max_abs_diff(tr.row(0), &kepler_exact(t_end)), stats.steps)
    });
    for (&tol, &err) in TOLS.iter().zip(&errs) {
        assert!(err <= 500.0 * tol, "tol {tol:e}: error {err:e}");
        assert!(err >= tol, "tol {tol:e}: error {err:e} suspiciously small");
    }
}

#[test]
fn kepler_dense_samples_are_as_good_as_step_ends() {
    let x0 = kepler_x0();
    let times: Vec<f64> = (0..=200).map(|i| i as f64 * 2.0 * PI / 200.0).collect();
    for &tol in &[1e-6, 1e-9] {
        let opts = Options::dp5(tol, tol);
        let (tr, stats) = integrate(&mut Kepler, 0.0, &x0, &times, &opts).unwrap();
        assert_eq!(tr.t, times);
        assert!(stats.steps < 150, "steps {}", stats.steps);
        let worst = tr
            .iter()
            .map(|(t, x)| max_abs_diff(x, &kepler_exact(t)))
            .fold(0.0, f64::max);
        // Reference: the error at the end of a run without intermediate samples.
        let (end, _) = integrate(&mut Kepler, 0.0, &x0, &[2.0 * PI], &opts).unwrap();
        let end_err = max_abs_diff(end.row(0), &kepler_exact(2.0 * PI));
        eprintln!("dp5 kepler dense tol {tol:e}: worst sample {worst:.3e}, end-only {end_err:.3e}");
        assert!(
            worst <= 2.0 * end_err,
            "tol {tol:e}: worst {worst:e} vs {end_err:e}"
        );
    }
}

/// Largest local error of the interpolant over a few steps started from the exact
/// solution, sampled at several interior θ.
fn dense_local_error(h: f64) -> f64 {
    let mut st = Dp5Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let mut out = [0.0; 4];
    let mut y = [0.0; 4];
    let mut worst: f64 = 0.0;
    for &t in &[0.3, 1.7, 2.9, 4.4] {
        st.step(&mut Kepler, t, h, &kepler_exact(t), &mut out)
            .unwrap();
        for &theta in &[0.2, 0.5, 0.7, 0.9] {
            st.dense(theta, &mut y).unwrap();
            worst = worst.max(max_abs_diff(&y, &kepler_exact(t + theta * h)));
        }
    }
    worst
}

#[test]
fn dense_output_local_error_is_fifth_order() {
    let errs: Vec<f64> = (0..4)
        .map(|k| dense_local_error(0.2 / f64::powi(2.0, k)))
        .collect();
    for w in errs.windows(2) {
        let p = order(w[0], w[1]);
        eprintln!(
            "dp5 dense local: err {:.3e} -> {:.3e}, order {p:.3}",
            w[0], w[1]
        );
        assert!(
            (4.6..=5.4).contains(&p),
            "observed order {p}, errors {errs:?}"
        );
    }
}

#[test]
fn step_local_error_and_estimate_orders() {
    // rtol = 0, atol = 1 makes the returned norm the plain RMS of the estimate.
    let mut st = Dp5Stepper::new(4, 0.0, &[1.0]).unwrap();
    let mut out = [0.0; 4];
    let (mut sol, mut est) = (Vec::new(), Vec::new());
    for k in 0..4 {
        let h = 0.2 / f64::powi(2.0, k);
        let (mut s, mut e) = (0.0f64, 0.0f64);
        for &t in &[0.3, 1.1, 2.9, 4.4] {
            e = e.max(
                st.step(&mut Kepler, t, h, &kepler_exact(t), &mut out)
                    .unwrap(),
            );
            s = s.max(max_abs_diff(&out, &kepler_exact(t + h)));
        }
        sol.push(s);
        est.push(e);
    }
    for k in 0..3 {
        let ps = order(sol[k], sol[k + 1]);
        let pe = order(est[k], est[k + 1]);
        eprintln!("dp5 step: local order {ps:.3}, estimate order {pe:.3}");
        // Fifth-order method: local error O(h^6); the embedded estimate is O(h^5).
        assert!(
            (5.5..=7.0).contains(&ps),
            "solution local order {ps}: {sol:?}"
        );
        assert!((4.6..=5.4).contains(&pe), "estimate order {pe}: {est:?}");
    }
}

#[test]
fn dense_output_hits_step_ends() {
    let mut st = Dp5Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let x0 = kepler_x0();
    let mut out = [0.0; 4];
    let mut y = [0.0; 4];
    st.step(&mut Kepler, 0.0, 0.3, &x0, &mut out).unwrap();
    st.dense(0.0, &mut y).unwrap();
    assert_eq!(y, x0);
    st.dense(1.0, &mut y).unwrap();
    assert!(max_abs_diff(&y, &out) < 1e-15);
    assert_eq!(st.last_step(), Some((0.0, 0.3)));
}

#[test]
fn stepper_reuses_stages() {
    let mut sys = Counting {
        inner: Kepler,
        evals: 0,
    };
    let mut st = Dp5Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let mut x = kepler_x0();
    let mut out = [0.0; 4];
    let h = 0.1;
    st.step(&mut sys, 0.0, h, &x, &mut out).unwrap();
    assert_eq!(sys.evals, 7);
    // Retrying from the same start (as after a rejection) reuses k1.
    st.step(&mut sys, 0.0, h / 2.0, &x, &mut out).unwrap();
    assert_eq!(sys.evals, 13);
    let mut t = h / 2.0;
    x = out;
    // Continuing from the end reuses k7 as the next k1 (FSAL).
    for _ in 0..10 {
        st.step(&mut sys, t, h, &x, &mut out).unwrap();
        t += h;
        x = out;
    }
    assert_eq!(sys.evals, 13 + 60);
    // The reused stages give the same numbers as a fresh stepper.
    let mut fresh = Dp5Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let mut x_again = kepler_x0();
    let mut t2 = 0.0;
    let mut o2 = [0.0; 4];
    fresh
        .step(&mut Kepler, t2, h / 2.0, &x_again, &mut o2)
        .unwrap();
    t2 += h / 2.0;
    x_again = o2;
    for _ in 0..10 {
        fresh.reset();
        fresh.step(&mut Kepler, t2, h, &x_again, &mut o2).unwrap();
        t2 += h;
        x_again = o2;
    }
    assert_eq!(x, x_again);
    // A different start is detected and evaluated afresh.
    let before = sys.evals;
    st.step(&mut sys, t, h, &kepler_x0(), &mut out).unwrap();
    assert_eq!(sys.evals, before + 7);
}

#[test]
fn h_max_limits_steps() {
    let x0 = kepler_x0();
    let opts = Options {
        method: Method::Dp5 {
            rtol: 1e-3,
            atol: vec![1e-3],
            h_init: Some(0.01),
            h_max: 0.05,
        },
        ..Options::dp5(1e-3, 1e-3)
    };
    let (tr, stats) = integrate(&mut Kepler, 0.0, &x0, &[2.0 * PI], &opts).unwrap();
    assert!(
        stats.steps >= (2.0 * PI / 0.05) as u64,
        "steps {}",
        stats.steps
    );
    assert_eq!(tr.t, [2.0 * PI]);
    // Without the cap the same tolerance needs far fewer steps.
    let (_, free) = integrate(
        &mut Kepler,
        0.0,
        &x0,
        &[2.0 * PI],
        &Options::dp5(1e-3, 1e-3),
    )
    .unwrap();
    assert!(
        free.steps < stats.steps / 2,
        "{} vs {}",
        free.steps,
        stats.steps
    );
}

#[test]
fn per_component_atol_is_used() {
    let x0 = kepler_x0();
    let loose = Options {
        method: Method::Dp5 {
            rtol: 0.0,
            atol: vec![1e-3, 1e-3, 1e-3, 1e-3],
            h_init: None,
            h_max: f64::INFINITY,
        },
        ..Options::dp5(0.0, 1e-3)
    };
    let mut tight = loose.clone();
    if let Method::Dp5 { atol, .. } = &mut tight.method {
        atol[2] = 1e-10;
    }
    let (_, a) = integrate(&mut Kepler, 0.0, &x0, &[2.0 * PI], &loose).unwrap();
    let (_, b) = integrate(&mut Kepler, 0.0, &x0, &[2.0 * PI], &tight).unwrap();
    // One tight component drives the step size.
    assert!(b.steps > 5 * a.steps, "{} vs {}", b.steps, a.steps);
}

#[test]
fn last_sample_is_hit_exactly_and_t0_samples_are_x0() {
    let x0 = kepler_x0();
    let times = [0.0, 0.0, 1.0, 3.0];
    let (tr, _) = integrate(&mut Kepler, 0.0, &x0, &times, &Options::dp5(1e-8, 1e-8)).unwrap();
    assert_eq!(tr.t, times);
    assert_eq!(tr.row(0), &x0);
    assert_eq!(tr.row(1), &x0);
    assert!(max_abs_diff(tr.row(3), &kepler_exact(3.0)) < 1e-7);
    let col: Vec<f64> = tr.column(0).collect();
    assert_eq!(col.len(), 4);
    assert_eq!(col[0], x0[0]);
}

#[test]
fn dense_rejects_bad_use() {
    let mut st = Dp5Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let mut y = [0.0; 4];
    let err = st.dense(0.5, &mut y).unwrap_err();
    assert!(matches!(err, IntegrateError::DenseBeforeStep), "{err:?}");
    assert_eq!(
        err.to_string(),
        "invalid input: dense output requested before any step"
    );
    let mut out = [0.0; 4];
    st.step(&mut Kepler, 0.0, 0.1, &kepler_x0(), &mut out)
        .unwrap();
    let mut short = [0.0; 3];
    let err = st.dense(0.5, &mut short).unwrap_err();
    assert!(
        matches!(err, IntegrateError::DenseBufferLength { len: 3, dim: 4 }),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "invalid input: dense output buffer has length 3, expected 4"
    );
    let err = st.dense(f64::NAN, &mut y).unwrap_err();
    assert!(
        matches!(err, IntegrateError::NonFinite { what: "theta", value } if value.is_nan()),
        "{err:?}"
    );
    assert_eq!(err.to_string(), "invalid input: theta = NaN is not finite");
    assert!(matches!(
        st.step(&mut Kepler, 0.0, 0.1, &[0.0; 3], &mut out),
        Err(IntegrateError::StepDimensions {
            stepper: 4,
            system: 4,
            x: 3,
            out: 4
        })
    ));
    assert!(matches!(
        st.step(&mut Kepler, 0.0, f64::NAN, &kepler_x0(), &mut out),
        Err(IntegrateError::NonFiniteStep { .. })
    ));
    let err = Dp5Stepper::new(4, 1e-6, &[1e-6; 3]).unwrap_err();
    assert!(
        matches!(err, IntegrateError::AtolLength { len: 3, dim: 4 }),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "invalid input: atol has length 3; expected 1 or the dimension 4"
    );
    let err = Dp5Stepper::new(4, -1.0, &[1e-6]).unwrap_err();
    assert!(
        matches!(
            err,
            IntegrateError::BadTolerance {
                tolerance: Tolerance::Rtol,
                value: -1.0
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "invalid input: rtol = -1 must be finite and >= 0"
    );
    let err = Dp5Stepper::new(4, 1e-6, &[1e-6, 1e-6, -2.0, 1e-6]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid input: atol[2] = -2 must be finite and >= 0"
    );
    let err = Dp5Stepper::new(4, 0.0, &[0.0]).unwrap_err();
    assert!(
        matches!(err, IntegrateError::NoTolerance { component: 0 }),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "invalid input: rtol = 0 and atol[0] = 0: no error tolerance"
    );
    assert!(matches!(
        Dp5Stepper::new(0, 1e-6, &[1e-6]),
        Err(IntegrateError::ZeroDimension)
    ));
}

#[test]
fn tiny_final_interval_is_integrated() {
    // A span below 16·eps·|t| is still one legitimate (clipped) step.
    let x0 = [0.5];
    let t0 = 1.0;
    let t1 = t0 + 2.0 * f64::EPSILON;
    let (tr, stats) = integrate(&mut Logistic, t0, &x0, &[t1], &Options::dp5(1e-8, 1e-8)).unwrap();
    assert_eq!(tr.t, [t1]);
    assert!((tr.row(0)[0] - 0.5).abs() < 1e-14);
    assert_eq!(stats.steps, 1);
}
