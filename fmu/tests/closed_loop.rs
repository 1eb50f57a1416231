//! The closed loop of both FMUs through their C API (a Jacobi master with first-order hold:
//! values and time derivatives exchanged at each communication point) against core's in-process
//! simulation of paper eq. (3): period means of q within 1e-2 at step T/100, and the
//! co-simulation error shrinking ~4x (first-order hold: O(h²)) when the step is halved.

use std::path::Path;

mod common;

use common::{der, get, set, Fmu};

use fmu::ffi::*;
use fmu::variables::{esc, plant, Kind};

fn load(kind: Kind, model: &Path, dir: &Path) -> Fmu {
    Fmu::initialized(c"loop", kind, model, dir)
}

/// Max over the run of |period mean of q (master, per_period samples a period) − core's|.
fn deviation(stem: &str, per_period: usize) -> f64 {
    let path = common::model(stem);
    let model = vocesc_core::Model::load(&path).unwrap();
    assert_eq!(model.n(), 1);
    let run = vocesc_core::simulate(&model, &vocesc_core::RunOptions::from_model(&model)).unwrap();
    let reference = vocesc_core::metrics::period_means(&run.full.fine, 0);

    let scratch = common::scratch(&format!("vocesc-fmu-loop-{stem}-{per_period}-"));
    let dir = scratch.path();
    let e = load(Kind::Esc, &path, &dir.join("esc"));
    let p = load(Kind::Plant, &path, &dir.join("plant"));
    let h = model.period() / per_period as f64;
    let steps = (model.simulation.t_end / h).round() as usize;
    let mut q = vec![get(&p, plant::q(1, 0))];
    for k in 0..steps {
        let t = k as f64 * h;
        // J first: the ESC's du/dt at t uses the J just measured.
        set(&e, esc::J, get(&p, plant::j(1)), der(&p, plant::j(1)));
        set(&p, plant::u(0), get(&e, esc::u(0)), der(&e, esc::u(0)));
        unsafe {
            assert_eq!(fmi2DoStep(e.0, t, h, 1), 0);
            assert_eq!(fmi2DoStep(p.0, t, h, 1), 0);
        }
        q.push(get(&p, plant::q(1, 0)));
    }

    // Trailing trapezoid period means; the reference (smooth) is interpolated linearly.
    let mut worst: f64 = 0.0;
    for k in per_period..q.len() {
        let w = &q[k - per_period..=k];
        let mean = (0.5 * (w[0] + w[per_period]) + w[1..per_period].iter().sum::<f64>())
            / per_period as f64;
        let t = k as f64 * h;
        let i = reference.partition_point(|(tr, _)| *tr < t);
        if i == 0 || i >= reference.len() {
            continue;
        }
        let ((t0, m0), (t1, m1)) = (reference[i - 1], reference[i]);
        let r = m0 + (m1 - m0) * (t - t0) / (t1 - t0);
        worst = worst.max((mean - r).abs());
    }
    worst
}

#[test]
fn closed_loop_of_both_fmus_reproduces_core_and_converges_with_the_step() {
    for stem in ["mass_spring", "inverted_pendulum"] {
        let d100 = deviation(stem, 100);
        let d200 = deviation(stem, 200);
        println!("{stem}: max period-mean deviation {d100:.3e} at T/100, {d200:.3e} at T/200");
        assert!(d100 < 1e-2, "{stem}: {d100}");
        assert!(
            d200 < 0.5 * d100,
            "{stem}: halving the step gave {d100} -> {d200}"
        );
    }
}
