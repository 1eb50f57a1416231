//! RK4 stepper and fixed-grid driver.

use super::problems::{max_abs_diff, order, oscillator_exact, Counting, Oscillator, OSC_X0};
use crate::integrate::{integrate, FnSystem, OdeSystem, Options, Rk4Stepper};

fn final_error(h: f64, t_end: f64) -> f64 {
    let (tr, _) = integrate(&mut Oscillator, 0.0, &OSC_X0, &[t_end], &Options::rk4(h)).unwrap();
    let (t, x) = tr.last().unwrap();
    assert_eq!(t, t_end);
    max_abs_diff(x, &oscillator_exact(t_end))
}

#[test]
fn global_error_is_fourth_order() {
    let errs: Vec<f64> = (0..4)
        .map(|k| final_error(0.1 / f64::powi(2.0, k), 10.0))
        .collect();
    for w in errs.windows(2) {
        let p = order(w[0], w[1]);
        eprintln!("rk4 grid: err {:.3e} -> {:.3e}, order {p:.3}", w[0], w[1]);
        assert!(
            (3.8..=4.2).contains(&p),
            "observed order {p}, errors {errs:?}"
        );
    }
}

#[test]
fn off_grid_samples_are_fourth_order() {
    // 6 + 1/3 is off every grid 0.1/2^k, at a different fraction of a step each time.
    let s = 6.0 + 1.0 / 3.0;
    let errs: Vec<f64> = (0..4)
        .map(|k| {
            let h = 0.1 / f64::powi(2.0, k);
            // The last time, 10, is a grid point of every h, so the grid starts at t0 and s is
            // reached by a side step.
            let (tr, stats) =
                integrate(&mut Oscillator, 0.0, &OSC_X0, &[s, 10.0], &Options::rk4(h)).unwrap();
            assert_eq!(stats.rhs_evals, 4 * (stats.steps + 1), "one side step");
            max_abs_diff(tr.row(0), &oscillator_exact(s))
        })
        .collect();
    for w in errs.windows(2) {
        let p = order(w[0], w[1]);
        eprintln!(
            "rk4 off-grid: err {:.3e} -> {:.3e}, order {p:.3}",
            w[0], w[1]
        );
        assert!(
            (3.8..=4.2).contains(&p),
            "observed order {p}, errors {errs:?}"
        );
    }
}

#[test]
fn sampling_does_not_change_grid_solution() {
    let opts = Options::rk4(0.01);
    let (plain, _) = integrate(&mut Oscillator, 0.0, &OSC_X0, &[10.0], &opts).unwrap();
    let many = [
        0.0, 0.0, 0.013, 0.5, 1.0, 1.2345, 3.333_333, 5.0, 5.0, 7.775, 9.999_99, 10.0,
    ];
    let (sampled, stats) = integrate(&mut Oscillator, 0.0, &OSC_X0, &many, &opts).unwrap();
    assert_eq!(sampled.t, many);
    let a = plain.last().unwrap().1;
    let b = sampled.last().unwrap().1;
    assert_eq!(
        a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    // A grid sample in the middle also matches a run that stops there.
    let (at5, _) = integrate(&mut Oscillator, 0.0, &OSC_X0, &[5.0], &opts).unwrap();
    assert_eq!(at5.row(0), sampled.row(7));
    assert_eq!(sampled.row(0), &OSC_X0);
    // 1000 grid steps plus one side step for each of the 5 off-grid samples.
    assert_eq!(stats.steps, 1000);
    assert_eq!(stats.rejected, 0);
    assert_eq!(stats.rhs_evals, 4 * (1000 + 5));
}

#[test]
fn sample_within_snap_tolerance_is_the_grid_point() {
    let opts = Options::rk4(0.01);
    let times = [1.0 - 1e-13, 1.0, 1.0 + 1e-13];
    let (tr, stats) = integrate(&mut Oscillator, 0.0, &OSC_X0, &times, &opts).unwrap();
    assert_eq!(tr.t, times);
    assert_eq!(tr.row(0), tr.row(1));
    assert_eq!(tr.row(2), tr.row(1));
    assert_eq!(stats.rhs_evals, 4 * 100);
    // Just outside the tolerance it is a genuine (tiny) side step.
    let (tr2, stats2) = integrate(&mut Oscillator, 0.0, &OSC_X0, &[1.0 + 1e-9], &opts).unwrap();
    assert_ne!(tr2.row(0), tr.row(1));
    assert_eq!(stats2.rhs_evals, 4 * 101);
}

#[test]
fn sample_at_t0_is_x0_without_work() {
    let x0 = [0.3, -0.7];
    let (tr, stats) =
        integrate(&mut Oscillator, 2.0, &x0, &[2.0, 2.0], &Options::rk4(0.1)).unwrap();
    assert_eq!(tr.len(), 2);
    assert_eq!(tr.row(1), &x0);
    assert_eq!(stats.rhs_evals, 0);
}

#[test]
fn grid_times_come_from_the_index() {
    // Records every stage time; with t0 = 0.1, h = 0.1 accumulation would drift
    // (0.1 + 0.1 + ... != 0.1 + i*0.1 in floating point).
    let mut seen = Vec::new();
    let mut sys = FnSystem::new(1, |t: f64, _x: &[f64], dx: &mut [f64]| {
        seen.push(t);
        dx[0] = 0.0;
    });
    let (t0, h) = (0.1, 0.1);
    integrate(&mut sys, t0, &[0.0], &[t0 + 50.0 * h], &Options::rk4(h)).unwrap();
    for i in 0..50u64 {
        let ti = t0 + i as f64 * h;
        assert_eq!(seen[4 * i as usize], ti, "step {i} start");
        assert_eq!(
            seen[4 * i as usize + 3],
            t0 + (i + 1) as f64 * h,
            "step {i} end"
        );
    }
}

#[test]
fn single_step_matches_taylor_polynomial() {
    // For y' = y one RK4 step is exactly the degree-4 Taylor polynomial of e^h.
    let mut sys = FnSystem::new(1, |_t: f64, x: &[f64], dx: &mut [f64]| dx[0] = x[0]);
    let mut st = Rk4Stepper::new(1);
    let h = 0.1;
    let mut out = [0.0];
    st.step(&mut sys, 0.0, h, &[1.0], &mut out).unwrap();
    let taylor = 1.0 + h + h * h / 2.0 + h * h * h / 6.0 + h * h * h * h / 24.0;
    assert!((out[0] - taylor).abs() < 1e-15, "{} vs {taylor}", out[0]);
}

#[test]
fn single_step_is_exact_for_cubic_quadrature() {
    // y' = 4t³ reduces RK4 to Simpson's rule, exact for cubics, so stage times must be right.
    let mut sys = FnSystem::new(1, |t: f64, _x: &[f64], dx: &mut [f64]| {
        dx[0] = 4.0 * t * t * t
    });
    let mut st = Rk4Stepper::new(1);
    let mut out = [0.0];
    st.step(&mut sys, 0.3, 0.2, &[0.0], &mut out).unwrap();
    let exact = 0.5f64.powi(4) - 0.3f64.powi(4);
    assert!((out[0] - exact).abs() < 1e-15, "{} vs {exact}", out[0]);
}

#[test]
fn stepper_counts_four_evaluations() {
    let mut sys = Counting {
        inner: Oscillator,
        evals: 0,
    };
    let mut st = Rk4Stepper::new(2);
    let mut out = [0.0; 2];
    st.step(&mut sys, 0.0, 0.1, &OSC_X0, &mut out).unwrap();
    assert_eq!(sys.evals, 4);
}

#[test]
fn works_through_dyn_system() {
    let mut osc = Oscillator;
    let sys: &mut dyn OdeSystem = &mut osc;
    let (tr, _) = integrate(sys, 0.0, &OSC_X0, &[1.0], &Options::rk4(0.01)).unwrap();
    assert!(max_abs_diff(tr.row(0), &oscillator_exact(1.0)) < 1e-9);
}

/// The driver's dimension-specialised stepper does the same arithmetic in the same order as
/// `Rk4Stepper`: a hand-driven `Rk4Stepper` loop gives bit-equal states, for a dimension that
/// takes the specialised path (3) and one that does not (12).
#[test]
fn specialised_driver_matches_the_general_stepper_bit_for_bit() {
    for dim in [3usize, 12] {
        let rhs = move |t: f64, x: &[f64], dx: &mut [f64]| {
            for i in 0..dim {
                dx[i] = -(i as f64 + 1.0) * x[i] + (t * (i as f64 + 2.0)).sin() * x[(i + 1) % dim];
            }
        };
        let x0: Vec<f64> = (0..dim).map(|i| 1.0 / (i as f64 + 1.0)).collect();
        let h = 0.01;
        let steps = 300u64;
        let t_end = steps as f64 * h;
        let mut sys = FnSystem::new(dim, rhs);
        let (tr, _) = integrate(&mut sys, 0.0, &x0, &[t_end], &Options::rk4(h)).unwrap();
        let mut stepper = Rk4Stepper::new(dim);
        let mut x = x0.clone();
        let mut next = vec![0.0; dim];
        let mut sys = FnSystem::new(dim, rhs);
        for i in 0..steps {
            // The grid's own end time for the last stage, as the driver uses.
            let (t, t_next) = (i as f64 * h, (i + 1) as f64 * h);
            stepper.step_to(&mut sys, t, h, t_next, &x, &mut next);
            std::mem::swap(&mut x, &mut next);
        }
        let got: Vec<u64> = tr.row(0).iter().map(|v| v.to_bits()).collect();
        let want: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
        assert_eq!(got, want, "dim {dim}");
    }
}

/// The grid is laid back from the last sample time: a run to a time that is not a whole number
/// of steps takes the short step first (from t0 to the first grid point after it) and ends on a
/// grid point, with no side step; its error is still fourth order.
#[test]
fn the_grid_ends_at_the_last_sample_and_the_short_step_comes_first() {
    let mut seen = Vec::new();
    let mut sys = FnSystem::new(1, |t: f64, _x: &[f64], dx: &mut [f64]| {
        seen.push(t);
        dx[0] = 0.0;
    });
    let (h, t_end) = (0.1, 1.05);
    let (_, stats) = integrate(&mut sys, 0.0, &[0.0], &[t_end], &Options::rk4(h)).unwrap();
    // 11 steps: 0 → 0.05 (short), then 0.05 + i·0.1 up to 1.05; no side step.
    assert_eq!(stats.steps, 11);
    assert_eq!(stats.rhs_evals, 4 * 11);
    // The grid is anchor + i·h with anchor = t_end − 11·h (as the driver computes it).
    let anchor = t_end - 11.0 * h;
    let first_end = anchor + h;
    assert!((first_end - 0.05).abs() < 1e-15);
    assert_eq!(seen[0], 0.0);
    assert_eq!(seen[1], 0.5 * first_end, "the short step's midpoint");
    assert_eq!(seen[3], first_end);
    assert_eq!(seen[4], first_end, "the second step starts on the grid");
    assert_eq!(seen[43], anchor + 11.0 * h);
    assert!((seen[43] - t_end).abs() < 1e-15);

    // Fourth order at a time off every grid from 0, 6 + 1/3, now the last sample.
    let s = 6.0 + 1.0 / 3.0;
    let errs: Vec<f64> = (0..4)
        .map(|k| {
            let h = 0.1 / f64::powi(2.0, k);
            let (tr, stats) =
                integrate(&mut Oscillator, 0.0, &OSC_X0, &[1.0, s], &Options::rk4(h)).unwrap();
            // 1.0 is off this grid (6 + 1/3 − 1 is not a multiple of h): one side step.
            assert_eq!(stats.rhs_evals, 4 * (stats.steps + 1));
            assert_eq!(stats.steps, (s / h).ceil() as u64);
            assert!(max_abs_diff(tr.row(0), &oscillator_exact(1.0)) < h.powi(4) / 10.0);
            max_abs_diff(tr.row(1), &oscillator_exact(s))
        })
        .collect();
    for w in errs.windows(2) {
        let p = order(w[0], w[1]);
        assert!(
            (3.8..=4.2).contains(&p),
            "observed order {p}, errors {errs:?}"
        );
    }
}
