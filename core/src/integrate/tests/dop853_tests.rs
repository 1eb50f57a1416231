//! DOP853 stepper, dense output and adaptive driver, against problems with exact solutions.

use super::problems::{
    kepler_exact, max_abs_diff, order, oscillator_exact, Blowup, Counting, Decay, Harmonic, Kepler,
    Logistic, NanAfterHalf, Oscillator, DECAY_LAMBDA, OSC_X0,
};
use crate::integrate::{
    integrate, Dop853Stepper, FnSystem, IntegrateError, Method, Options, Violation,
};
use std::f64::consts::PI;

/// Global error at `t_end` of `n` fixed DOP853 steps (the stepper driven directly, every step
/// continued from the last: FSAL).
fn fixed_step_error<S: crate::integrate::OdeSystem>(
    sys: &mut S,
    x0: &[f64],
    t_end: f64,
    n: u32,
    exact: &[f64],
) -> f64 {
    let mut st = Dop853Stepper::new(x0.len(), 1e-6, &[1e-6]).unwrap();
    let h = t_end / f64::from(n);
    let mut x = x0.to_vec();
    let mut out = vec![0.0; x0.len()];
    for i in 0..n {
        st.step(sys, f64::from(i) * h, h, &x, &mut out).unwrap();
        x.copy_from_slice(&out);
    }
    max_abs_diff(&x, exact)
}

/// Orders measured from errors at n, 2n, 4n, ... steps.
fn orders(errs: &[f64]) -> Vec<f64> {
    errs.windows(2).map(|w| order(w[0], w[1])).collect()
}

#[test]
fn fixed_step_convergence_is_eighth_order_on_decay() {
    let t_end = 10.0;
    let exact = [(DECAY_LAMBDA * t_end).exp()];
    let errs: Vec<f64> = [4, 8, 16]
        .iter()
        .map(|&n| fixed_step_error(&mut Decay, &[1.0], t_end, n, &exact))
        .collect();
    let p = orders(&errs);
    eprintln!("dop853 decay: errors {errs:?}, orders {p:.3?}");
    // Measured 4.70e-8 at 4 steps (h = 2.5); 32 steps would reach rounding (2e-15).
    assert!((2e-8..=1e-7).contains(&errs[0]), "{errs:?}");
    for &q in &p {
        assert!((7.5..=8.8).contains(&q), "orders {p:?}, errors {errs:?}");
    }
}

#[test]
fn fixed_step_convergence_is_eighth_order_on_the_harmonic_oscillator() {
    // Ten periods; the error is mostly phase, which an order-8 method makes O(h^8).
    let t_end = 20.0 * PI;
    let exact = [t_end.cos(), -t_end.sin()];
    let errs: Vec<f64> = [40, 80, 160, 320]
        .iter()
        .map(|&n| fixed_step_error(&mut Harmonic, &[1.0, 0.0], t_end, n, &exact))
        .collect();
    let p = orders(&errs);
    eprintln!("dop853 harmonic: errors {errs:?}, orders {p:.3?}");
    // Measured 1.36e-4 at 40 steps (h = π/2).
    assert!((5e-5..=3e-4).contains(&errs[0]), "{errs:?}");
    for &q in &p {
        assert!((7.5..=8.8).contains(&q), "orders {p:?}, errors {errs:?}");
    }
}

/// Local errors of one step of size h from the exact solution of the driven oscillator (a
/// non-autonomous problem, so the node-dependent conditions count too), at several starts:
/// (step end, the returned error estimate, the dense output at θ = 0.5, at θ ∈ {0.2, 0.7, 0.9}).
fn local_errors(h: f64) -> [f64; 4] {
    // rtol = 0, atol = 1: the returned norm is the unscaled combined estimate.
    let mut st = Dop853Stepper::new(2, 0.0, &[1.0]).unwrap();
    let (mut out, mut y) = ([0.0; 2], [0.0; 2]);
    let mut worst = [0.0f64; 4];
    for &t in &[0.3, 1.7, 2.9, 4.4] {
        let e = st
            .step(&mut Oscillator, t, h, &oscillator_exact(t), &mut out)
            .unwrap();
        worst[0] = worst[0].max(max_abs_diff(&out, &oscillator_exact(t + h)));
        worst[1] = worst[1].max(e);
        st.dense(&mut Oscillator, 0.5, &mut y).unwrap();
        worst[2] = worst[2].max(max_abs_diff(&y, &oscillator_exact(t + 0.5 * h)));
        for theta in [0.2, 0.7, 0.9] {
            st.dense(&mut Oscillator, theta, &mut y).unwrap();
            worst[3] = worst[3].max(max_abs_diff(&y, &oscillator_exact(t + theta * h)));
        }
    }
    worst
}

/// The local errors at h = 0.8, 0.4, 0.2, 0.1 (0.05 reaches rounding) and their orders.
fn local_orders(which: usize) -> (Vec<f64>, Vec<f64>) {
    let errs: Vec<f64> = (0..4)
        .map(|k| local_errors(0.8 / f64::powi(2.0, k))[which])
        .collect();
    let p = orders(&errs);
    (errs, p)
}

#[test]
fn step_local_error_is_ninth_order() {
    // Eighth-order method: local error O(h^9). Measured 3.83e-6 at h = 0.8, orders 8.97,
    // 9.07, 9.08.
    let (errs, p) = local_orders(0);
    eprintln!("dop853 step local: {errs:?}, orders {p:?}");
    assert!((2e-6..=8e-6).contains(&errs[0]), "{errs:?}");
    assert!(p.iter().all(|q| (8.7..=9.4).contains(q)), "{p:?}");
}

#[test]
fn error_estimate_is_eighth_order() {
    // h‖e5‖²/√(‖e5‖² + 0.01‖e3‖²) with e5 = O(h^5), e3 = O(h^3) is O(h^8). Measured 2.50e-5
    // at h = 0.8, orders 8.10, 8.09, 8.06.
    let (errs, p) = local_orders(1);
    eprintln!("dop853 estimate: {errs:?}, orders {p:?}");
    assert!((1.2e-5..=5e-5).contains(&errs[0]), "{errs:?}");
    assert!(p.iter().all(|q| (7.7..=8.4).contains(q)), "{p:?}");
}

#[test]
fn dense_output_is_seventh_order_at_midpoints() {
    // A seventh-order interpolant has local error O(h^8) inside the step. Measured at θ = 0.5:
    // 2.09e-5 at h = 0.8, orders 8.21, 8.09, 8.04.
    let (errs, p) = local_orders(2);
    eprintln!("dop853 dense θ = 0.5: {errs:?}, orders {p:?}");
    assert!((1e-5..=4e-5).contains(&errs[0]), "{errs:?}");
    assert!(p.iter().all(|q| (7.7..=8.5).contains(q)), "{p:?}");
    let (errs, p) = local_orders(3);
    eprintln!("dop853 dense θ = 0.2, 0.7, 0.9: {errs:?}, orders {p:?}");
    assert!(p.iter().all(|q| (7.7..=8.5).contains(q)), "{p:?}");
}

#[test]
fn dense_output_hits_step_ends() {
    let mut st = Dop853Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let x0 = kepler_exact(0.0);
    let mut out = [0.0; 4];
    let mut y = [0.0; 4];
    st.step(&mut Kepler, 0.0, 0.3, &x0, &mut out).unwrap();
    st.dense(&mut Kepler, 0.0, &mut y).unwrap();
    assert_eq!(y, x0);
    st.dense(&mut Kepler, 1.0, &mut y).unwrap();
    assert!(max_abs_diff(&y, &out) < 1e-15);
    assert_eq!(st.last_step(), Some((0.0, 0.3)));
}

#[test]
fn stepper_reuses_stages_and_dense_costs_three_once() {
    let mut sys = Counting {
        inner: Kepler,
        evals: 0,
    };
    let mut st = Dop853Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let mut x = kepler_exact(0.0);
    let mut out = [0.0; 4];
    let h = 0.1;
    // 12 stages and f at the end.
    st.step(&mut sys, 0.0, h, &x, &mut out).unwrap();
    assert_eq!(sys.evals, 13);
    // Retried from the same start: k1 reused.
    st.step(&mut sys, 0.0, h / 2.0, &x, &mut out).unwrap();
    assert_eq!(sys.evals, 25);
    let mut y = [0.0; 4];
    st.dense(&mut sys, 0.5, &mut y).unwrap();
    st.dense(&mut sys, 0.25, &mut y).unwrap();
    assert_eq!(sys.evals, 28);
    let mut t = h / 2.0;
    x = out;
    // Continued from the end: f there is the next k1 (FSAL), 12 per step.
    for _ in 0..10 {
        st.step(&mut sys, t, h, &x, &mut out).unwrap();
        t += h;
        x = out;
    }
    assert_eq!(sys.evals, 28 + 120);
    // The same numbers as a fresh stepper per step.
    let mut fresh = Dop853Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let mut x2 = kepler_exact(0.0);
    let mut o2 = [0.0; 4];
    fresh.step(&mut Kepler, 0.0, h / 2.0, &x2, &mut o2).unwrap();
    let mut t2 = h / 2.0;
    x2 = o2;
    for _ in 0..10 {
        fresh.reset();
        fresh.step(&mut Kepler, t2, h, &x2, &mut o2).unwrap();
        t2 += h;
        x2 = o2;
    }
    assert_eq!(x, x2);
}

const TOLS: [f64; 4] = [1e-6, 1e-8, 1e-10, 1e-12];

#[test]
fn error_is_proportional_to_tolerance_and_steps_scale_like_tol_to_minus_one_eighth() {
    // The driven oscillator over 20 s, 200 samples (most from dense output). Measured: error
    // 3.14, 3.10, 2.53, 2.39 × tol; 43, 73, 123, 216 steps.
    let times: Vec<f64> = (1..=200).map(|i| f64::from(i) * 0.1).collect();
    let mut steps = Vec::new();
    for &tol in &TOLS {
        let (tr, stats) = integrate(
            &mut Oscillator,
            0.0,
            &OSC_X0,
            &times,
            &Options::dop853(tol, tol),
        )
        .unwrap();
        assert_eq!(tr.t, times);
        let err = tr
            .iter()
            .map(|(t, x)| max_abs_diff(x, &oscillator_exact(t)))
            .fold(0.0, f64::max);
        eprintln!(
            "dop853 oscillator tol {tol:e}: err {err:.3e} ({:.2} tol), {} steps, {} rejected",
            err / tol,
            stats.steps,
            stats.rejected
        );
        assert!((1.5..=6.0).contains(&(err / tol)), "tol {tol:e}: {err:e}");
        steps.push(stats.steps as f64);
    }
    for w in steps.windows(2) {
        // 100^(1/8) ≈ 1.78 times the steps per 100x tighter tolerance.
        let ratio = w[1] / w[0];
        assert!(
            (1.55..=2.0).contains(&ratio),
            "step ratio {ratio}: {steps:?}"
        );
    }
}

#[test]
fn kepler_counts_evaluations_fsal() {
    let x0 = kepler_exact(0.0);
    let t_end = 2.0 * PI;
    for &tol in &[1e-7, 1e-10] {
        let (tr, stats) =
            integrate(&mut Kepler, 0.0, &x0, &[t_end], &Options::dop853(tol, tol)).unwrap();
        // One evaluation at load, one for the first step guess, 11 per attempt and f at the end
        // of each accepted step; no sample inside a step, so no dense stages.
        assert_eq!(
            stats.rhs_evals,
            2 + 11 * (stats.steps + stats.rejected) + stats.steps
        );
        // Kepler's phase error grows along the orbit: measured 9.8 and 45 × tol.
        let err = max_abs_diff(tr.row(0), &kepler_exact(t_end));
        assert!(err <= 100.0 * tol && err >= tol, "tol {tol:e}: {err:e}");
    }
}

#[test]
fn dense_samples_are_as_good_as_step_ends() {
    let x0 = kepler_exact(0.0);
    let times: Vec<f64> = (0..=200).map(|i| f64::from(i) * 2.0 * PI / 200.0).collect();
    for &tol in &[1e-7, 1e-10] {
        let opts = Options::dop853(tol, tol);
        let (tr, stats) = integrate(&mut Kepler, 0.0, &x0, &times, &opts).unwrap();
        assert_eq!(tr.t, times);
        let worst = tr
            .iter()
            .map(|(t, x)| max_abs_diff(x, &kepler_exact(t)))
            .fold(0.0, f64::max);
        let (end, end_stats) = integrate(&mut Kepler, 0.0, &x0, &[2.0 * PI], &opts).unwrap();
        let end_err = max_abs_diff(end.row(0), &kepler_exact(2.0 * PI));
        eprintln!(
            "dop853 kepler dense tol {tol:e}: worst sample {worst:.3e}, end-only {end_err:.3e}, {} steps",
            stats.steps
        );
        // The samples do not change the steps; each step that holds a sample strictly inside
        // costs 3 more evaluations (measured: all but a few of the 17 or 36 steps).
        assert_eq!(
            (stats.steps, stats.rejected),
            (end_stats.steps, end_stats.rejected)
        );
        let extra = stats.rhs_evals - end_stats.rhs_evals;
        eprintln!(
            "  dense stages: {extra} evaluations over {} steps",
            stats.steps
        );
        assert!(extra % 3 == 0 && extra <= 3 * stats.steps && extra >= 3 * (stats.steps - 3));
        assert!(
            worst <= 2.0 * end_err,
            "tol {tol:e}: worst {worst:e} vs {end_err:e}"
        );
    }
}

#[test]
fn far_fewer_evaluations_than_dp5_at_tight_tolerance() {
    let x0 = kepler_exact(0.0);
    let t = [2.0 * PI];
    let (a, sa) = integrate(&mut Kepler, 0.0, &x0, &t, &Options::dop853(1e-11, 1e-11)).unwrap();
    let (b, sb) = integrate(&mut Kepler, 0.0, &x0, &t, &Options::dp5(1e-11, 1e-11)).unwrap();
    let (ea, eb) = (
        max_abs_diff(a.row(0), &kepler_exact(t[0])),
        max_abs_diff(b.row(0), &kepler_exact(t[0])),
    );
    eprintln!(
        "kepler 1e-11: dop853 {} evals err {ea:.2e}; dp5 {} evals err {eb:.2e}",
        sa.rhs_evals, sb.rhs_evals
    );
    assert!(ea <= eb, "{ea:e} vs {eb:e}");
    // Measured 686 vs 1718 evaluations.
    assert!(
        sa.rhs_evals * 2 <= sb.rhs_evals,
        "{} vs {}",
        sa.rhs_evals,
        sb.rhs_evals
    );
}

#[test]
fn failures_and_bad_input_are_reported_like_dp5() {
    // Blow-up of x' = x² at t = 1.
    let err = integrate(
        &mut Blowup,
        0.0,
        &[1.0],
        &[0.5, 2.0],
        &Options::dop853(1e-8, 1e-8).with_bound(1e6),
    )
    .unwrap_err();
    match &err {
        IntegrateError::Diverged { t, partial, .. } => {
            assert!((t - 1.0).abs() < 1e-3, "t = {t}");
            assert_eq!(partial.t, [0.5]);
            eprintln!("dop853 blowup at {t}, x(0.5) = {}", partial.row(0)[0]);
            assert!((partial.row(0)[0] - 2.0).abs() < 1e-7);
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
    let err = integrate(
        &mut Logistic,
        0.0,
        &[0.01],
        &[10.0],
        &Options::dop853(1e-10, 1e-10).with_max_steps(5),
    )
    .unwrap_err();
    assert!(
        matches!(err, IntegrateError::TooManySteps { max_steps: 5, ref stats, .. } if stats.steps + stats.rejected == 5),
        "{err:?}"
    );
    let with = |h_init, h_max, atol: Vec<f64>| Options {
        method: Method::Dop853 {
            rtol: 1e-8,
            atol,
            h_init,
            h_max,
        },
        ..Options::dop853(1e-8, 1e-8)
    };
    let run = |o: &Options| integrate(&mut Kepler, 0.0, &kepler_exact(0.0), &[1.0], o);
    assert!(matches!(
        run(&with(Some(0.0), 1.0, vec![1e-8])),
        Err(IntegrateError::NotPositiveFinite { what: "h_init", .. })
    ));
    assert!(matches!(
        run(&with(None, -1.0, vec![1e-8])),
        Err(IntegrateError::NotPositive { what: "h_max", .. })
    ));
    assert!(matches!(
        run(&with(None, 1.0, vec![1e-8; 3])),
        Err(IntegrateError::AtolLength { len: 3, dim: 4 })
    ));
    // h_max caps the steps.
    let (_, capped) = run(&with(None, 0.01, vec![1e-8])).unwrap();
    assert!(capped.steps >= 100, "{}", capped.steps);
    let mut st = Dop853Stepper::new(4, 1e-6, &[1e-6]).unwrap();
    let mut y = [0.0; 4];
    assert!(matches!(
        st.dense(&mut Kepler, 0.5, &mut y),
        Err(IntegrateError::DenseBeforeStep)
    ));
}

#[test]
fn nan_and_step_size_underflow_are_reported_like_dp5() {
    // f is NaN past t = 0.5: every step across it fails, down to the smallest.
    match integrate(
        &mut NanAfterHalf,
        0.0,
        &[1.0],
        &[0.25, 0.75],
        &Options::dop853(1e-6, 1e-6),
    )
    .unwrap_err()
    {
        IntegrateError::Diverged {
            t, what, partial, ..
        } => {
            assert!((t - 0.5).abs() < 1e-9, "t = {t}");
            assert!(
                matches!(what, Violation::EveryAttemptNonFinite { .. }),
                "{what:?}"
            );
            assert_eq!(partial.t, [0.25]);
            assert!((partial.row(0)[0] - (-0.25f64).exp()).abs() < 1e-6);
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
    // A jump in the forcing that this tolerance cannot step over.
    let mut jump = FnSystem::new(1, |t: f64, _x: &[f64], dx: &mut [f64]| {
        dx[0] = if t > 0.5 { 1.0 } else { 0.0 };
    });
    match integrate(
        &mut jump,
        0.0,
        &[1.0],
        &[0.1, 1.0],
        &Options::dop853(1e-20, 1e-20),
    )
    .unwrap_err()
    {
        IntegrateError::StepSizeTooSmall { t, h, partial, .. } => {
            assert!((t - 0.5).abs() < 1e-9, "t = {t}");
            assert!(h < 1e-14, "h = {h}");
            assert_eq!(partial.t, [0.1]);
        }
        other => panic!("expected StepSizeTooSmall, got {other:?}"),
    }
}
