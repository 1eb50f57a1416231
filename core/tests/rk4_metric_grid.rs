//! A run's metric grid (T/128 back from t_end, `simulate::metric_times`) falls on the RK4 steps at
//! 128 steps per period, whatever t_end is: the RK4 grid is laid back from the last sample time,
//! so no metric sample costs a side step. (Here, not in the integrator's unit tests: it joins
//! `integrate` and `simulate`, and core's modules keep no import cycle.)

use vocesc_core::integrate::{integrate, FnSystem, Options};
use vocesc_core::simulate::metric_times;

#[test]
fn the_metric_grid_falls_on_the_steps_at_128_steps_per_period() {
    let omega = 3200.0;
    let period = std::f64::consts::TAU / omega;
    for t_end in [25.0, 5.0, 1.234] {
        let times = metric_times(t_end, period);
        let h = period / 128.0;
        // x'' = −x from (1, 0): x = cos t, x' = −sin t.
        let mut sys = FnSystem::new(2, |_t: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = -x[0];
        });
        let (tr, stats) = integrate(&mut sys, 0.0, &[1.0, 0.0], &times, &Options::rk4(h)).unwrap();
        assert_eq!(tr.len(), times.len());
        assert_eq!(stats.steps, times.len() as u64, "t_end {t_end}");
        assert_eq!(
            stats.rhs_evals,
            4 * stats.steps,
            "t_end {t_end}: no side step"
        );
        let (t, x) = tr.last().unwrap();
        assert_eq!(t, t_end);
        let err = (x[0] - t_end.cos()).abs().max((x[1] + t_end.sin()).abs());
        assert!(err < 1e-9, "t_end {t_end}: error {err:e}");
    }
}
