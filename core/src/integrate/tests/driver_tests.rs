//! Failure reporting, input validation and the Trajectory accessors.

use super::problems::{Blowup, Kepler, NanAfterHalf, Oscillator, OSC_X0};
use crate::integrate::{
    integrate, FnSystem, IntegrateError, Method, Options, Rk4Stepper, Stats, Tolerance, Trajectory,
};

fn tenths(n: usize) -> Vec<f64> {
    (0..=n).map(|k| k as f64 * 0.1).collect()
}

/// Checks that `partial` is exactly the leading samples of `times` before `t_fail`.
fn check_partial(partial: &Trajectory, times: &[f64], t_fail: f64) {
    assert_eq!(partial.dim, 1);
    assert_eq!(partial.t, times[..partial.len()]);
    assert_eq!(partial.x.len(), partial.len());
    assert!(partial.t.iter().all(|&t| t < t_fail));
    // Nothing computable before the failure was dropped.
    if let Some(&next) = times.get(partial.len()) {
        assert!(
            next >= t_fail - 1e-3,
            "sample {next} missing before failure at {t_fail}"
        );
    }
}

#[test]
fn rk4_blowup_is_reported_near_singularity() {
    let h = 1e-4;
    let times = tenths(20);
    let err = integrate(
        &mut Blowup,
        0.0,
        &[1.0],
        &times,
        &Options::rk4(h).with_bound(1e6),
    )
    .unwrap_err();
    match &err {
        IntegrateError::Diverged {
            t,
            what,
            partial,
            stats,
        } => {
            let what = what.to_string();
            eprintln!("rk4 blowup: t = {t}, {what}");
            assert!((t - 1.0).abs() <= 5.0 * h, "t = {t}");
            assert!(what.contains("exceeds bound 1e6"), "{what}");
            assert!(partial.len() >= 10);
            check_partial(partial, &times, *t);
            for (s, x) in partial.iter() {
                let exact = 1.0 / (1.0 - s);
                assert!(
                    (x[0] - exact).abs() <= 1e-8 * exact,
                    "t {s}: {} vs {exact}",
                    x[0]
                );
            }
            assert_eq!(stats.rhs_evals, 4 * stats.steps);
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
    assert!(err.to_string().starts_with("solution diverged at t = "));
}

#[test]
fn dp5_blowup_is_reported_at_bound_crossing() {
    let times = tenths(20);
    let opts = Options::dp5(1e-8, 1e-8).with_bound(1e6);
    match integrate(&mut Blowup, 0.0, &[1.0], &times, &opts).unwrap_err() {
        IntegrateError::Diverged {
            t, what, partial, ..
        } => {
            let what = what.to_string();
            eprintln!("dp5 blowup: t = {t} (1 - t = {:e}), {what}", 1.0 - t);
            // x = 1/(1 − t) crosses 1e6 at t = 1 − 1e-6.
            assert!((t - (1.0 - 1e-6)).abs() < 1e-7, "t = {t}");
            assert!(what.starts_with("|x[0]| = "), "{what}");
            assert_eq!(partial.len(), 10);
            check_partial(&partial, &times, t);
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
}

#[test]
fn rk4_nan_is_reported_where_it_appears() {
    let h = 1e-3;
    let times = [0.25, 0.75];
    match integrate(&mut NanAfterHalf, 0.0, &[1.0], &times, &Options::rk4(h)).unwrap_err() {
        IntegrateError::Diverged {
            t, what, partial, ..
        } => {
            assert!((t - 0.5).abs() <= 2.0 * h, "t = {t}");
            assert_eq!(what.to_string(), "x[0] = NaN");
            check_partial(&partial, &times, t);
            assert_eq!(partial.len(), 1);
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
}

#[test]
fn dp5_nan_is_reported_where_it_appears() {
    let times = [0.25, 0.75];
    let opts = Options::dp5(1e-6, 1e-6);
    match integrate(&mut NanAfterHalf, 0.0, &[1.0], &times, &opts).unwrap_err() {
        IntegrateError::Diverged {
            t,
            what,
            partial,
            stats,
        } => {
            let what = what.to_string();
            eprintln!("dp5 nan: t = {t}, {what}, {stats:?}");
            assert!((t - 0.5).abs() < 1e-9, "t = {t}");
            assert!(what.contains("NaN"), "{what}");
            assert_eq!(partial.len(), 1);
            check_partial(&partial, &times, t);
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
}

#[test]
fn dp5_step_size_underflow_at_a_jump() {
    // A jump in the forcing at t = 0.5 cannot be stepped over with this tolerance.
    let mut sys = FnSystem::new(1, |t: f64, _x: &[f64], dx: &mut [f64]| {
        dx[0] = if t > 0.5 { 1.0 } else { 0.0 };
    });
    let opts = Options::dp5(1e-20, 1e-20);
    match integrate(&mut sys, 0.0, &[1.0], &[0.1, 1.0], &opts).unwrap_err() {
        e @ IntegrateError::StepSizeTooSmall { .. } => {
            let msg = e.to_string();
            let IntegrateError::StepSizeTooSmall { t, h, partial, .. } = e else {
                unreachable!()
            };
            assert!((t - 0.5).abs() < 1e-9, "t = {t}");
            assert!(h < 1e-14, "h = {h}");
            assert_eq!(partial.t, [0.1]);
            assert!(msg.starts_with("step size underflow at t = "), "{msg}");
        }
        other => panic!("expected StepSizeTooSmall, got {other:?}"),
    }
}

#[test]
fn rk4_too_many_steps() {
    let opts = Options::rk4(0.1).with_max_steps(10);
    let err = integrate(&mut Oscillator, 0.0, &OSC_X0, &[0.55, 5.0], &opts).unwrap_err();
    assert_eq!(err.to_string(), "more than 10 steps before t = 1");
    match err {
        IntegrateError::TooManySteps {
            t,
            max_steps,
            partial,
            stats,
        } => {
            assert_eq!(t, 1.0);
            assert_eq!(max_steps, 10);
            assert_eq!(partial.t, [0.55]);
            assert_eq!(
                stats,
                Stats {
                    steps: 10,
                    rejected: 0,
                    rhs_evals: 44
                }
            );
        }
        other => panic!("expected TooManySteps, got {other:?}"),
    }
    // Exactly enough steps is fine.
    let opts = Options::rk4(0.1).with_max_steps(10);
    assert!(integrate(&mut Oscillator, 0.0, &OSC_X0, &[1.0], &opts).is_ok());
}

#[test]
fn dp5_too_many_steps() {
    let x0 = super::problems::kepler_exact(0.0);
    let opts = Options::dp5(1e-10, 1e-10).with_max_steps(20);
    match integrate(&mut Kepler, 0.0, &x0, &[0.01, 6.0], &opts).unwrap_err() {
        IntegrateError::TooManySteps {
            t, partial, stats, ..
        } => {
            assert!(t > 0.01 && t < 6.0, "t = {t}");
            assert_eq!(stats.steps + stats.rejected, 20);
            assert_eq!(partial.t, [0.01]);
        }
        other => panic!("expected TooManySteps, got {other:?}"),
    }
}

/// Asserts that `r` is the bad-input error `expected` accepts: nothing integrated, the
/// message under the "invalid input: " prefix.
fn assert_invalid(
    r: Result<(Trajectory, Stats), IntegrateError>,
    what: &str,
    expected: impl Fn(&IntegrateError) -> bool,
) {
    match r {
        Err(e) if expected(&e) => {
            eprintln!("{what}: {e}");
            assert!(
                e.partial().is_none() && e.stats().is_none(),
                "{what}: {e:?}"
            );
            assert!(e.to_string().starts_with("invalid input: "), "{what}: {e}");
        }
        other => panic!("{what}: unexpected {other:?}"),
    }
}

/// A predicate matching one shape of [`IntegrateError`].
macro_rules! is {
    ($p:pat) => {
        |e: &IntegrateError| matches!(e, $p)
    };
}

#[test]
fn invalid_inputs_are_rejected() {
    use IntegrateError as E;
    let x0 = OSC_X0;
    let rk = Options::rk4(0.01);
    let dp = Options::dp5(1e-6, 1e-6);
    let osc = &mut Oscillator;
    for opts in [&rk, &dp] {
        assert_invalid(
            integrate(osc, 0.0, &x0, &[1.0, 0.5], opts),
            "unsorted",
            is!(E::TimesNotSorted { index: 1, .. }),
        );
        assert_invalid(
            integrate(osc, 1.0, &x0, &[0.5, 2.0], opts),
            "before t0",
            is!(E::TimeBeforeStart { index: 0, .. }),
        );
        assert_invalid(
            integrate(osc, 0.0, &x0, &[f64::NAN], opts),
            "NaN time",
            is!(E::NonFiniteTime { index: 0, .. }),
        );
        assert_invalid(
            integrate(osc, 0.0, &x0, &[0.5, f64::INFINITY], opts),
            "inf time",
            is!(E::NonFiniteTime { index: 1, .. }),
        );
        assert_invalid(
            integrate(osc, 0.0, &[1.0], &[1.0], opts),
            "short x0",
            is!(E::InitialStateLength { len: 1, dim: 2 }),
        );
        assert_invalid(
            integrate(osc, 0.0, &[1.0, 2.0, 3.0], &[1.0], opts),
            "long x0",
            is!(E::InitialStateLength { len: 3, dim: 2 }),
        );
        assert_invalid(
            integrate(osc, 0.0, &[0.0, f64::NAN], &[1.0], opts),
            "NaN x0",
            is!(E::NonFiniteInitialState { component: 1, .. }),
        );
        assert_invalid(
            integrate(osc, f64::NAN, &x0, &[1.0], opts),
            "NaN t0",
            is!(E::NonFinite { what: "t0", .. }),
        );
        assert_invalid(
            integrate(osc, 0.0, &[2e12, 0.0], &[1.0], opts),
            "x0 beyond bound",
            is!(E::InitialStateOutOfBound { component: 0, .. }),
        );
        let nan_bound = opts.clone().with_bound(f64::NAN);
        assert_invalid(
            integrate(osc, 0.0, &x0, &[1.0], &nan_bound),
            "NaN bound",
            is!(E::NotPositive { what: "bound", .. }),
        );
        let zero_bound = opts.clone().with_bound(0.0);
        assert_invalid(
            integrate(osc, 0.0, &x0, &[1.0], &zero_bound),
            "zero bound",
            is!(E::NotPositive { what: "bound", .. }),
        );
    }
    for h in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert_invalid(
            integrate(osc, 0.0, &x0, &[1.0], &Options::rk4(h)),
            "bad h",
            is!(E::NotPositiveFinite {
                what: "RK4 step h",
                ..
            }),
        );
    }
    assert_invalid(
        integrate(osc, 0.0, &x0, &[1.0], &Options::rk4(1e-300)),
        "tiny h",
        is!(E::StepUnresolvable { .. }),
    );
    // A step that cannot resolve the magnitude of t.
    assert_invalid(
        integrate(osc, 1e10, &x0, &[1e10 + 1.0], &Options::rk4(1e-7)),
        "h vs t",
        is!(E::StepUnresolvable { .. }),
    );

    let dp5 = |rtol: f64, atol: Vec<f64>, h_init: Option<f64>, h_max: f64| Options {
        method: Method::Dp5 {
            rtol,
            atol,
            h_init,
            h_max,
        },
        ..Options::dp5(1e-6, 1e-6)
    };
    type Expected = fn(&IntegrateError) -> bool;
    let cases: [(Options, &str, Expected); 11] = [
        (
            dp5(1e-6, vec![1e-6; 3], None, f64::INFINITY),
            "atol length",
            is!(E::AtolLength { len: 3, dim: 2 }),
        ),
        (
            dp5(1e-6, vec![], None, f64::INFINITY),
            "empty atol",
            is!(E::AtolLength { len: 0, dim: 2 }),
        ),
        (
            dp5(-1e-6, vec![1e-6], None, f64::INFINITY),
            "negative rtol",
            is!(E::BadTolerance {
                tolerance: Tolerance::Rtol,
                ..
            }),
        ),
        (
            dp5(f64::NAN, vec![1e-6], None, f64::INFINITY),
            "NaN rtol",
            is!(E::BadTolerance {
                tolerance: Tolerance::Rtol,
                ..
            }),
        ),
        (
            dp5(1e-6, vec![-1.0], None, f64::INFINITY),
            "negative atol",
            is!(E::BadTolerance {
                tolerance: Tolerance::Atol(0),
                ..
            }),
        ),
        (
            dp5(1e-6, vec![1e-6, f64::NAN], None, f64::INFINITY),
            "NaN atol",
            is!(E::BadTolerance {
                tolerance: Tolerance::Atol(1),
                ..
            }),
        ),
        (
            dp5(0.0, vec![0.0, 1e-6], None, f64::INFINITY),
            "zero tolerance",
            is!(E::NoTolerance { component: 0 }),
        ),
        (
            dp5(1e-6, vec![1e-6], Some(0.0), f64::INFINITY),
            "zero h_init",
            is!(E::NotPositiveFinite { what: "h_init", .. }),
        ),
        (
            dp5(1e-6, vec![1e-6], Some(f64::NAN), f64::INFINITY),
            "NaN h_init",
            is!(E::NotPositiveFinite { what: "h_init", .. }),
        ),
        (
            dp5(1e-6, vec![1e-6], None, 0.0),
            "zero h_max",
            is!(E::NotPositive { what: "h_max", .. }),
        ),
        (
            dp5(1e-6, vec![1e-6], None, f64::NAN),
            "NaN h_max",
            is!(E::NotPositive { what: "h_max", .. }),
        ),
    ];
    for (opts, what, expected) in &cases {
        assert_invalid(integrate(osc, 0.0, &x0, &[1.0], opts), what, expected);
    }
    let mut empty = FnSystem::new(0, |_t: f64, _x: &[f64], _dx: &mut [f64]| {});
    assert_invalid(
        integrate(&mut empty, 0.0, &[], &[1.0], &rk),
        "zero dimension",
        is!(E::ZeroDimension),
    );
}

/// The typed errors print the messages the stringly typed ones did (the CLI and reports show
/// them).
#[test]
fn invalid_messages_keep_their_text() {
    let osc = &mut Oscillator;
    let x0 = OSC_X0;
    let msg = |r: Result<(Trajectory, Stats), IntegrateError>| r.unwrap_err().to_string();
    let rk = Options::rk4(0.1);
    let cases = [
        (
            msg(integrate(osc, 0.0, &[1.0], &[1.0], &rk)),
            "x0 has length 1 but the system dimension is 2",
        ),
        (
            msg(integrate(osc, f64::NAN, &x0, &[1.0], &rk)),
            "t0 = NaN is not finite",
        ),
        (
            msg(integrate(
                osc,
                0.0,
                &x0,
                &[1.0],
                &rk.clone().with_bound(0.0),
            )),
            "bound = 0 must be > 0",
        ),
        (
            msg(integrate(osc, 0.0, &[0.0, f64::NAN], &[1.0], &rk)),
            "x0[1] = NaN is not finite",
        ),
        (
            msg(integrate(osc, 0.0, &[-2e12, 0.0], &[1.0], &rk)),
            "|x0[0]| = 2e12 exceeds bound 1e12",
        ),
        (
            msg(integrate(osc, 0.0, &x0, &[f64::INFINITY], &rk)),
            "times[0] = inf is not finite",
        ),
        (
            msg(integrate(osc, 1.0, &x0, &[0.5], &rk)),
            "times[0] = 0.5 is before t0 = 1",
        ),
        (
            msg(integrate(osc, 0.0, &x0, &[1.0], &Options::rk4(-0.5))),
            "RK4 step h = -0.5 must be finite and > 0",
        ),
        (
            msg(integrate(
                osc,
                1e10,
                &x0,
                &[1e10 + 1.0],
                &Options::rk4(1e-7),
            )),
            "RK4 step h = 0.0000001 is too small to resolve times of magnitude 1.0000000001e10",
        ),
        // Not reachable through `integrate` (a step that small is unresolvable first).
        (
            IntegrateError::GridTooLong {
                h: 1e-13,
                t_last: 1e3,
            }
            .to_string(),
            "RK4 with h = 0.0000000000001 would need more than 2^52 steps to reach t = 1000",
        ),
        (
            IntegrateError::OutputOverflow {
                samples: 7,
                dim: usize::MAX,
            }
            .to_string(),
            "7 samples of dimension 18446744073709551615 overflow",
        ),
        (
            msg(integrate(
                osc,
                0.0,
                &x0,
                &[1.0],
                &Options::dp5(1e-6, 1e-6).with_bound(f64::NAN),
            )),
            "bound = NaN must be > 0",
        ),
    ];
    for (got, want) in cases {
        assert_eq!(got, format!("invalid input: {want}"));
    }
}

#[test]
fn invalid_message_format() {
    let err = integrate(
        &mut Oscillator,
        0.0,
        &OSC_X0,
        &[1.0, 0.5],
        &Options::rk4(0.1),
    )
    .unwrap_err();
    assert!(err.partial().is_none());
    assert!(err.stats().is_none());
    assert_eq!(
        err.to_string(),
        "invalid input: times not sorted: times[1] = 0.5 < times[0] = 1"
    );
}

#[test]
fn empty_times_integrate_nothing() {
    for opts in [Options::rk4(0.1), Options::dp5(1e-6, 1e-6)] {
        let (tr, stats) = integrate(&mut Oscillator, 0.0, &OSC_X0, &[], &opts).unwrap();
        assert!(tr.is_empty());
        assert_eq!(tr.dim, 2);
        assert_eq!(stats, Stats::default());
    }
}

#[test]
fn rk4_stepper_rejects_bad_lengths() {
    let mut st = Rk4Stepper::new(2);
    let mut out = [0.0; 2];
    let mut short = [0.0; 1];
    let osc = &mut Oscillator;
    assert!(matches!(
        st.step(osc, 0.0, 0.1, &[1.0], &mut out),
        Err(IntegrateError::StepDimensions {
            stepper: 2,
            system: 2,
            x: 1,
            out: 2
        })
    ));
    assert!(matches!(
        st.step(osc, 0.0, 0.1, &OSC_X0, &mut short),
        Err(IntegrateError::StepDimensions { x: 2, out: 1, .. })
    ));
    let err = st.step(osc, f64::NAN, 0.1, &OSC_X0, &mut out).unwrap_err();
    assert!(
        matches!(err, IntegrateError::NonFiniteStep { t, h } if t.is_nan() && h == 0.1),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "invalid input: t = NaN and h = 0.1 must be finite"
    );
    let mut wrong = Rk4Stepper::new(3);
    let mut out3 = [0.0; 3];
    let err = wrong.step(osc, 0.0, 0.1, &[0.0; 3], &mut out3).unwrap_err();
    assert!(
        matches!(
            err,
            IntegrateError::StepDimensions {
                stepper: 3,
                system: 2,
                x: 3,
                out: 3
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "invalid input: dimension mismatch: stepper 3, system 2, x 3, out 3"
    );
}

#[test]
fn trajectory_accessors() {
    let tr = Trajectory {
        dim: 2,
        t: vec![0.0, 1.0, 2.0],
        x: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
    };
    assert_eq!(tr.len(), 3);
    assert!(!tr.is_empty());
    assert_eq!(tr.row(1), &[3.0, 4.0]);
    assert_eq!(tr.get_row(3), None);
    assert_eq!(tr.column(1).collect::<Vec<_>>(), [2.0, 4.0, 6.0]);
    assert_eq!(tr.column(2).count(), 0);
    assert_eq!(tr.last(), Some((2.0, &[5.0, 6.0][..])));
    assert_eq!(tr.iter().count(), 3);
    let empty = Trajectory::default();
    assert!(empty.is_empty());
    assert_eq!(empty.last(), None);
    assert_eq!(empty.column(0).count(), 0);
    assert_eq!(empty.iter().count(), 0);
}

#[test]
fn inconsistent_trajectory_does_not_panic_in_accessors() {
    let tr = Trajectory {
        dim: 3,
        t: vec![0.0, 1.0],
        x: vec![1.0],
    };
    assert_eq!(tr.column(2).count(), 0);
    assert_eq!(tr.get_row(0), None);
    assert_eq!(tr.last(), None);
    assert_eq!(tr.iter().count(), 0);
}

/// The adaptive pairs keep small states in arrays (`StateBuf`): for each such dimension the
/// driver through arrays gives the same bits as through `Vec`s, samples inside steps, rejected
/// steps and the clipped last step included. A forced van der Pol chain of `n` states with a
/// tolerance per component, started with a step too long to pass, and kicked at t = 1.5.
#[test]
fn array_and_vec_steppers_give_the_same_bits() {
    use crate::integrate::adaptive::{drive, Embedded};
    use crate::integrate::{Dop853Stepper, Dp5Stepper, StateBuf};

    fn chain(n: usize) -> FnSystem<impl FnMut(f64, &[f64], &mut [f64])> {
        FnSystem::new(n, move |t: f64, x: &[f64], dx: &mut [f64]| {
            for i in 0..n {
                let next = x[(i + 1) % n];
                let kick = 40.0 * (30.0 * (t - 1.5)).tanh();
                dx[i] = next + 3.0 * (1.0 - x[i] * x[i]) * x[i] - 0.5 * (7.0 * t).cos() + kick;
            }
        })
    }
    fn run<P: Embedded>(mut st: P, n: usize) -> (Vec<u64>, Stats) {
        let x0: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let times: Vec<f64> = (0..=300).map(|k| k as f64 * 0.01).collect();
        let mut out = Trajectory::default();
        let opts = Options::dop853(1e-9, 1e-11);
        let mut sys = chain(n);
        let stats = drive(
            &mut st,
            &mut sys,
            0.0,
            &x0,
            &times[..],
            Some(0.5),
            0.5,
            &opts,
            &mut out,
        )
        .unwrap();
        (out.x.iter().map(|v| v.to_bits()).collect(), stats)
    }
    fn same<B: StateBuf>(n: usize) {
        let atol: Vec<f64> = (0..n).map(|i| 1e-11 * (1 + i) as f64).collect();
        for rtol in [1e-6, 1e-9] {
            let (a, sa) = run(Dop853Stepper::<B>::with_buffers(n, rtol, &atol).unwrap(), n);
            let (v, sv) = run(Dop853Stepper::new(n, rtol, &atol).unwrap(), n);
            assert!(a == v, "DOP853, n = {n}, rtol {rtol}: the samples differ");
            assert_eq!((sa.steps, sa.rejected), (sv.steps, sv.rejected));
            assert!(sa.rejected > 0, "DOP853, n = {n}: no step was rejected");
            let (a, sa) = run(Dp5Stepper::<B>::with_buffers(n, rtol, &atol).unwrap(), n);
            let (v, sv) = run(Dp5Stepper::new(n, rtol, &atol).unwrap(), n);
            assert!(a == v, "DP5, n = {n}, rtol {rtol}: the samples differ");
            assert_eq!((sa.steps, sa.rejected), (sv.steps, sv.rejected));
            assert!(sa.rejected > 0, "DP5, n = {n}: no step was rejected");
        }
    }
    same::<[f64; 3]>(3);
    same::<[f64; 5]>(5);
    same::<[f64; 7]>(7);
}

/// The starting step is Hairer, Nørsett & Wanner's (II.4) for each pair, worked by hand on
/// x' = −50x from x = 1 (rtol = atol = 1e-12, so sc = 2e-12): h0 = 0.01·d0/d1 = 2e-4, then
/// d2 = |f(x0 + h0 f0) − f0|/(sc·h0) = 0.5/(sc·h0) and h = min(100·h0, (0.01/max(d1, d2))^(1/(p+1)))
/// with p + 1 = 8 for DOP853 and 5 for DP5. Here d2 decides h, so its weights are pinned too
/// (cargo-mutants: `atol + rtol·|x0|` → `atol · rtol·|x0|` in d2 survived).
#[test]
fn the_starting_step_is_the_textbook_one() {
    use crate::integrate::adaptive::Embedded;
    use crate::integrate::{Dop853Stepper, Dp5Stepper};
    fn start<P: Embedded>(mut st: P) -> f64 {
        let mut sys = FnSystem::new(1, |_t: f64, x: &[f64], dx: &mut [f64]| dx[0] = -50.0 * x[0]);
        st.load(&mut sys, 0.0, &[1.0]);
        st.initial_step(&mut sys, f64::INFINITY, 10.0)
    }
    let sc: f64 = 2e-12;
    let (d1, h0): (f64, f64) = (50.0 / sc, 2e-4);
    let d2 = 0.5 / (sc * h0);
    assert!(d2 > d1);
    for (got, order) in [
        (
            start(Dop853Stepper::new(1, 1e-12, &[1e-12]).unwrap()),
            8.0_f64,
        ),
        (start(Dp5Stepper::new(1, 1e-12, &[1e-12]).unwrap()), 5.0),
    ] {
        let want = (100.0 * h0).min((0.01 / d2).powf(1.0 / order));
        assert!(
            (got - want).abs() <= 1e-12 * want,
            "order {order}: starting step {got:e}, by hand {want:e}"
        );
    }
}
