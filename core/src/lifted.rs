//! The lifted trajectory: the averaged solution mapped back to the closed loop, ripple included,
//! and the ripple it predicts at the averaged equilibrium.
//!
//! The one idea: x_lift(t) = Φ_{sin ωt}(z(t) + w(ωt, z(t))/ω), with Φ the exact flow of the dither
//! field, z the averaged solution and w the zero-mean antiderivative in θ of the transformed
//! field (a discrete Fourier transform over [`DEFAULT_PHASES`] phases). It converges at second
//! order in 1/ω where the bare average converges at first; docs/numerics.md has the derivation.

use crate::average::{Autonomous, QuadratureAverage};
use crate::error::{Error, Result};
use crate::esc::EscLaw;
use crate::integrate::{integrate, IntegrateError, Options, Trajectory};
use crate::model::Model;
use crate::plant::Plant;

/// Default number of phase samples N of the Fourier transform of F.
pub const DEFAULT_PHASES: usize = 64;

/// Phases at which the ripple prediction takes max − min of w.
pub const RIPPLE_GRID: usize = 512;

/// The transformed field of one loop and its near-identity correction.
#[derive(Clone, Debug)]
pub struct Lift {
    n: usize,
    plant: Plant,
    law: EscLaw,
    phases: usize,
    /// cos(m θ_j), sin(m θ_j) for m = 1..=H, row m − 1, column j.
    cos_table: Vec<f64>,
    sin_table: Vec<f64>,
    inputs: Vec<f64>,
    f_out: Vec<f64>,
    grad: Vec<f64>,
    samples: Vec<f64>,
}

/// The Fourier coefficients of w(·, y) at one state y: w_c(θ) = Σ_m (a_{c,m} sin mθ − b_{c,m}
/// cos mθ)/m for each state component c.
#[derive(Clone, Debug, PartialEq)]
pub struct Correction {
    dim: usize,
    harmonics: usize,
    /// a_{c,m}, row c, column m − 1.
    a: Vec<f64>,
    /// b_{c,m}, row c, column m − 1.
    b: Vec<f64>,
}

impl Correction {
    /// w(θ, y), written into `out` (len 2n + 1).
    pub fn eval(&self, theta: f64, out: &mut [f64]) {
        self.eval_harmonics(|m| crate::trig::sin_cos(m as f64 * theta), out);
    }

    /// [`Correction::eval`] with (sin mθ, cos mθ) for m = 1, 2, … from `phase`.
    #[inline(always)]
    fn eval_harmonics(&self, phase: impl Fn(usize) -> (f64, f64), out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for m in 1..=self.harmonics {
            let (s, c) = phase(m);
            let inv = 1.0 / m as f64;
            for (k, o) in out.iter_mut().enumerate().take(self.dim) {
                let idx = k * self.harmonics + m - 1;
                *o += (self.a[idx] * s - self.b[idx] * c) * inv;
            }
        }
    }

    /// Number of harmonics kept (N/2 − 1).
    pub fn harmonics(&self) -> usize {
        self.harmonics
    }
}

impl Lift {
    /// The lift of a plant under a law, with `phases` samples of θ (at least 8).
    pub fn new(plant: Plant, law: EscLaw, phases: usize) -> Result<Lift> {
        if plant.n() != law.n() {
            return Err(Error::GainLengths {
                c: law.n(),
                a: plant.n(),
            });
        }
        if phases < 8 {
            return Err(Error::InvalidSetting {
                setting: "phases",
                value: phases as f64,
                expected: "at least 8 phase samples",
            });
        }
        let n = plant.n();
        // The Nyquist harmonic N/2 has no sine part on the grid; it is left out.
        let h = phases / 2 - 1;
        let mut cos_table = Vec::with_capacity(h * phases);
        let mut sin_table = Vec::with_capacity(h * phases);
        for m in 1..=h {
            for j in 0..phases {
                let th = std::f64::consts::TAU * (m * j) as f64 / phases as f64;
                cos_table.push(th.cos());
                sin_table.push(th.sin());
            }
        }
        Ok(Lift {
            n,
            plant,
            law,
            phases,
            cos_table,
            sin_table,
            inputs: vec![0.0; 2 * n],
            f_out: vec![0.0; n],
            grad: vec![0.0; n],
            samples: vec![0.0; phases * (2 * n + 1)],
        })
    }

    /// The lift of a model file's loop (its parameters and gains).
    pub fn from_model(model: &Model, phases: usize) -> Result<Lift> {
        Lift::new(Plant::new(model)?, EscLaw::from_model(model)?, phases)
    }

    /// The law.
    pub fn law(&self) -> &EscLaw {
        &self.law
    }

    /// State dimension 2n + 1.
    pub fn dim(&self) -> usize {
        2 * self.n + 1
    }

    /// The exact flow of the dither field for time s: Φ_s(q, v, û) = (q, v + A s, û + k J(q) s),
    /// written into `out`.
    pub fn dither_flow(&mut self, s: f64, x: &[f64], out: &mut [f64]) {
        let n = self.n;
        let j = self.plant.j(&x[..n]);
        out[..n].copy_from_slice(&x[..n]);
        for i in 0..n {
            out[n + i] = x[n + i] + self.law.a()[i] * s;
        }
        out[2 * n] = x[2 * n] + self.law.k() * j * s;
    }

    /// The transformed field F(θ, y) at sin θ = s, written into `out`.
    pub fn transformed_field(&mut self, s: f64, y: &[f64], out: &mut [f64]) {
        let n = self.n;
        let j = self.plant.j(&y[..n]);
        let mut grad = std::mem::take(&mut self.grad);
        self.plant.grad_j(&y[..n], &mut grad);
        self.field_with(s, y, j, &grad, out);
        self.grad = grad;
    }

    /// F at sin θ = s with J(q) and ∇J(q) already evaluated (they do not depend on θ).
    fn field_with(&mut self, s: f64, y: &[f64], j: f64, grad: &[f64], out: &mut [f64]) {
        let n = self.n;
        let a = self.law.a();
        self.inputs[..n].copy_from_slice(&y[..n]);
        for i in 0..n {
            self.inputs[n + i] = y[n + i] + a[i] * s;
        }
        self.plant.f(&self.inputs, &mut self.f_out);
        let u = y[2 * n] + self.law.k() * j * s;
        let mut g_dot_v = 0.0;
        for i in 0..n {
            out[i] = self.inputs[n + i];
            out[n + i] = self.f_out[i] + self.law.c()[i] * u;
            g_dot_v += grad[i] * self.inputs[n + i];
        }
        out[2 * n] = -self.law.k() * s * g_dot_v;
    }

    /// Sample F(θ_j, y) at θ_j = 2πj/N into `self.samples` (row j).
    fn sample(&mut self, y: &[f64]) {
        let (n, dim) = (self.n, self.dim());
        let j = self.plant.j(&y[..n]);
        let mut grad = std::mem::take(&mut self.grad);
        self.plant.grad_j(&y[..n], &mut grad);
        let mut samples = std::mem::take(&mut self.samples);
        for (k, row) in samples.chunks_exact_mut(dim).enumerate() {
            let s = (std::f64::consts::TAU * k as f64 / self.phases as f64).sin();
            self.field_with(s, y, j, &grad, row);
        }
        self.samples = samples;
        self.grad = grad;
    }

    /// ⟨F⟩(y), the phase mean of the transformed field by the N-point rule in θ.
    pub fn mean_field(&mut self, y: &[f64], out: &mut [f64]) {
        self.sample(y);
        let dim = self.dim();
        out.iter_mut().for_each(|o| *o = 0.0);
        for row in self.samples.chunks_exact(dim) {
            for (o, v) in out.iter_mut().zip(row) {
                *o += v;
            }
        }
        out.iter_mut().for_each(|o| *o /= self.phases as f64);
    }

    /// The Fourier coefficients of the correction w(·, y).
    pub fn correction(&mut self, y: &[f64]) -> Correction {
        self.sample(y);
        let (dim, np) = (self.dim(), self.phases);
        let h = np / 2 - 1;
        let scale = 2.0 / np as f64;
        let mut a = vec![0.0; dim * h];
        let mut b = vec![0.0; dim * h];
        for m in 0..h {
            let (ct, st) = (
                &self.cos_table[m * np..(m + 1) * np],
                &self.sin_table[m * np..(m + 1) * np],
            );
            for c in 0..dim {
                let (mut sa, mut sb) = (0.0, 0.0);
                for k in 0..np {
                    let v = self.samples[k * dim + c];
                    sa += v * ct[k];
                    sb += v * st[k];
                }
                a[c * h + m] = scale * sa;
                b[c * h + m] = scale * sb;
            }
        }
        Correction {
            dim,
            harmonics: h,
            a,
            b,
        }
    }

    /// The start of the averaged system that lifts to x0: z(0) = x0 − w(0, x0)/ω (Φ_0 is the
    /// identity).
    pub fn averaged_start(&mut self, x0: &[f64]) -> Vec<f64> {
        let w = self.correction(x0);
        let mut w0 = vec![0.0; self.dim()];
        w.eval(0.0, &mut w0);
        let omega = self.law.omega();
        x0.iter().zip(&w0).map(|(x, w)| x - w / omega).collect()
    }

    /// w(θ, y) at one phase, written into `out`: the same sum as [`Correction::eval`] of
    /// [`Lift::correction`], rearranged as Σ_j K(θ − θ_j)·F(θ_j, y) with the kernel
    /// K(φ) = (2/N) Σ_m sin(mφ)/m, which costs N·H operations instead of (2n + 1)·N·H.
    pub fn correction_at(&mut self, theta: f64, y: &[f64], out: &mut [f64]) {
        self.sample(y);
        let (dim, np) = (self.dim(), self.phases);
        let h = np / 2 - 1;
        let mut kernel = vec![0.0; np];
        for m in 0..h {
            let (s, c) = crate::trig::sin_cos((m + 1) as f64 * theta);
            let inv = 2.0 / (np * (m + 1)) as f64;
            let (ct, st) = (
                &self.cos_table[m * np..(m + 1) * np],
                &self.sin_table[m * np..(m + 1) * np],
            );
            for ((k, cj), sj) in kernel.iter_mut().zip(ct).zip(st) {
                *k += (s * cj - c * sj) * inv;
            }
        }
        out.iter_mut().for_each(|o| *o = 0.0);
        for (row, k) in self.samples.chunks_exact(dim).zip(&kernel) {
            for (o, v) in out.iter_mut().zip(row) {
                *o += k * v;
            }
        }
    }

    /// One lifted state x_lift(t) = Φ_{sin ωt}(z + w(ωt, z)/ω), written into `out`.
    pub fn lift_state(&mut self, t: f64, z: &[f64], out: &mut [f64]) {
        let omega = self.law.omega();
        let mut y = vec![0.0; self.dim()];
        self.correction_at(omega * t, z, &mut y);
        for (y, z) in y.iter_mut().zip(z) {
            *y = z + *y / omega;
        }
        self.dither_flow(crate::trig::sin(omega * t), &y, out);
    }

    /// The lift of a sampled averaged trajectory (one that started at
    /// [`Lift::averaged_start`]), on the same times.
    pub fn lift(&mut self, averaged: &Trajectory) -> Trajectory {
        let dim = self.dim();
        let mut out = Trajectory {
            dim,
            t: averaged.t.clone(),
            x: vec![0.0; averaged.x.len()],
        };
        for (k, (t, z)) in averaged.iter().enumerate() {
            self.lift_state(t, z, &mut out.x[k * dim..(k + 1) * dim]);
        }
        out
    }

    /// Predicted peak-to-peak ripple of each q_i over one period at an averaged equilibrium z*:
    /// max − min over [`RIPPLE_GRID`] phases of w_{q,i}(θ, z*)/ω.
    pub fn predicted_ripple(&mut self, z_star: &[f64]) -> Vec<f64> {
        let (n, omega) = (self.n, self.law.omega());
        let w = self.correction(z_star);
        let mut row = vec![0.0; self.dim()];
        let mut lo = vec![f64::INFINITY; n];
        let mut hi = vec![f64::NEG_INFINITY; n];
        let table = ripple_phases(w.harmonics);
        let h = w.harmonics;
        for k in 0..RIPPLE_GRID {
            w.eval_harmonics(|m| table[k * h + m - 1], &mut row);
            for i in 0..n {
                lo[i] = lo[i].min(row[i] / omega);
                hi[i] = hi[i].max(row[i] / omega);
            }
        }
        hi.iter().zip(&lo).map(|(h, l)| h - l).collect()
    }
}

/// (sin mθ_k, cos mθ_k) at θ_k = 2πk/[`RIPPLE_GRID`] for m = 1..=`harmonics` (row k), computed
/// as [`Correction::eval`] computes them, once per process and harmonic count: every run's
/// predicted ripple takes the same 512·h values, which were most of its cost.
fn ripple_phases(harmonics: usize) -> std::sync::Arc<Vec<(f64, f64)>> {
    use std::sync::{Arc, Mutex};
    /// One table: the harmonic count and its values.
    type Table = (usize, Arc<Vec<(f64, f64)>>);
    static TABLES: Mutex<Vec<Table>> = Mutex::new(Vec::new());
    let mut tables = TABLES
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((_, t)) = tables.iter().find(|(h, _)| *h == harmonics) {
        return Arc::clone(t);
    }
    let table: Arc<Vec<(f64, f64)>> = Arc::new(
        (0..RIPPLE_GRID)
            .flat_map(|k| {
                let theta = std::f64::consts::TAU * k as f64 / RIPPLE_GRID as f64;
                (1..=harmonics).map(move |m| crate::trig::sin_cos(m as f64 * theta))
            })
            .collect(),
    );
    tables.push((harmonics, Arc::clone(&table)));
    table
}

/// Options of the averaged system's integrator for a lift: the same as the simulator's averaged
/// run (adaptive DP5, rtol 1e-10, atol 1e-12), so the lift's error is the theory's, not the
/// integrator's.
pub fn averaged_options(bound: f64) -> Options {
    Options::dp5(1e-10, 1e-12).with_bound(bound)
}

/// A run's lifted trajectory ([`lift_within`]) and how its averaged system was integrated.
#[derive(Clone, Debug)]
pub struct LiftedRun {
    /// The averaged trajectory z.
    pub averaged: Trajectory,
    /// The lifted trajectory x_lift.
    pub lifted: Trajectory,
    /// Set when the adaptive method exceeded its budget and z was integrated again with
    /// fixed-step RK4: how, in words.
    pub fallback: Option<String>,
}

/// The lifted trajectory of `model` on `times` within a step budget ([`crate::simulate::Run::lift`]
/// for a run's): adaptive DP5 ([`averaged_options`]) for at most `budget` steps and rejected
/// attempts, then, past it, fixed-step RK4 with step `h`, which cannot stall.
pub fn lift_within(
    model: &Model,
    nodes: usize,
    times: &[f64],
    bound: f64,
    budget: u64,
    h: f64,
) -> std::result::Result<LiftedRun, IntegrateError> {
    let adaptive = averaged_options(bound).with_max_steps(budget);
    match lifted_trajectory(model, nodes, times, &adaptive) {
        Ok((averaged, lifted)) => Ok(LiftedRun {
            averaged,
            lifted,
            fallback: None,
        }),
        Err(IntegrateError::TooManySteps { t, .. }) => {
            let fixed = Options::rk4(h).with_bound(bound);
            let (averaged, lifted) = lifted_trajectory(model, nodes, times, &fixed)?;
            Ok(LiftedRun {
                averaged,
                lifted,
                fallback: Some(format!(
                    "the lift's averaged system was integrated with fixed-step RK4 (h = {h:.4e} \
                     s, the loop's step) after adaptive DP5 exceeded its budget of {budget} steps \
                     at t = {t:.6} s"
                )),
            })
        }
        Err(e) => Err(e),
    }
}

/// The lifted trajectory of `model`'s loop (at the model's ω) on `times`: the exact
/// first-order average ([`QuadratureAverage`], `nodes` nodes) integrated from the shifted start
/// [`Lift::averaged_start`] with `opts`, then lifted. Returns the averaged trajectory z and
/// the lift.
pub fn lifted_trajectory(
    model: &Model,
    nodes: usize,
    times: &[f64],
    opts: &Options,
) -> std::result::Result<(Trajectory, Trajectory), IntegrateError> {
    let invalid = |e: Error| IntegrateError::Setup(std::sync::Arc::new(e));
    let mut lift = Lift::from_model(model, DEFAULT_PHASES).map_err(invalid)?;
    let mut avg = QuadratureAverage::new(model, nodes).map_err(invalid)?;
    let z0 = lift.averaged_start(&model.initial_state());
    let (z, _) = integrate(&mut Autonomous(&mut avg), 0.0, &z0, times, opts)?;
    let lifted = lift.lift(&z);
    Ok((z, lifted))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::average::AveragedField;
    use crate::model::Model;
    use crate::simulate::{simulate, RunOptions};

    fn model(stem: &str) -> Model {
        let text = std::fs::read_to_string(format!(
            "{}/../models/{stem}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        Model::parse(&text, &format!("{stem}.toml"), stem).unwrap()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    /// ⟨F⟩ is core's quadrature average (an independent implementation: Gauss–Chebyshev in s).
    #[test]
    fn mean_of_f_is_the_quadrature_average() {
        for stem in ["mass_spring", "inverted_pendulum_cubic", "flapper"] {
            let m = model(stem);
            let mut lift = Lift::from_model(&m, DEFAULT_PHASES).unwrap();
            let mut quad = QuadratureAverage::new(&m, 32).unwrap();
            let dim = lift.dim();
            let mut rng = crate::test_rng::Rng::new(7);
            for _ in 0..20 {
                let y: Vec<f64> = (0..dim).map(|_| rng.range(-2.0, 2.0)).collect();
                let (mut a, mut b) = (vec![0.0; dim], vec![0.0; dim]);
                lift.mean_field(&y, &mut a);
                quad.field(&y, &mut b);
                // Smooth f: both rules are exact; the flapper's |φ̇| kink converges as O(N⁻²).
                let tol = if stem == "flapper" { 1e-2 } else { 1e-11 };
                for (x, w) in a.iter().zip(&b) {
                    assert!(close(*x, *w, tol), "{stem}: {a:?} vs {b:?} at {y:?}");
                }
            }
        }
    }

    /// Two coordinates and a J of both (no shipped model has one: their J reads one
    /// coordinate), so each ∂J/∂q_i·(v_i + A_i s) term of F's û row is exercised: ⟨F⟩ against
    /// the quadrature average, and the û row of the mean against its hand form
    /// −k Σ_i ∂J/∂q_i·A_i/2 (⟨s⟩ = 0, ⟨s²⟩ = 1/2).
    #[test]
    fn mean_of_f_with_j_of_every_coordinate() {
        let text = r#"
[parameters]
[plant]
coordinates = ["p", "r"]
f = ["-2*p - 0.5*p_dot + r", "-r - r_dot^3"]
J = "(p - 1)^2 + 3*(r + 0.5)^2"
[esc]
c = [1, -2]
a = [0.4, 0.7]
k = 1.5
omega = 40
[initial]
q = [0, 0]
[simulation]
t_end = 1
"#;
        let m = Model::parse(text, "two.toml", "two").unwrap();
        let mut lift = Lift::from_model(&m, DEFAULT_PHASES).unwrap();
        let mut quad = QuadratureAverage::new(&m, 32).unwrap();
        let mut rng = crate::test_rng::Rng::new(11);
        for _ in 0..20 {
            let y: Vec<f64> = (0..5).map(|_| rng.range(-2.0, 2.0)).collect();
            let (mut a, mut b) = (vec![0.0; 5], vec![0.0; 5]);
            lift.mean_field(&y, &mut a);
            quad.field(&y, &mut b);
            for (x, w) in a.iter().zip(&b) {
                assert!(close(*x, *w, 1e-11), "{a:?} vs {b:?} at {y:?}");
            }
            let grad = [2.0 * (y[0] - 1.0), 6.0 * (y[1] + 0.5)];
            let want = -1.5 * (grad[0] * 0.4 + grad[1] * 0.7) / 2.0;
            assert!(
                close(a[4], want, 1e-12),
                "û row {} vs {want} at {y:?}",
                a[4]
            );
        }
    }

    /// Linear plant f = −κ q − β v, J = (q − r)²: by hand, F − ⟨F⟩ has only sin θ and cos 2θ
    /// terms and its zero-mean antiderivative is
    /// w_q = −a cos θ, w_v = (β a − c k J) cos θ, w_û = k J' v cos θ + (k J' a/4) sin 2θ.
    #[test]
    fn correction_of_a_linear_plant_is_the_hand_derivation() {
        let m = model("mass_spring");
        // β/m, x_desired and the gains of mass_spring.toml (κ = α/m does not enter w).
        let (beta, r) = (2.0, 1.0);
        let (a, c, k) = (0.3, 3.0, 5.0);
        let mut lift = Lift::from_model(&m, DEFAULT_PHASES).unwrap();
        let mut out = [0.0; 3];
        for y in [[0.4, -1.2, 2.5], [3.0, 0.0, 0.0], [-1.0, 2.0, -3.0]] {
            let w = lift.correction(&y);
            let (j, dj) = ((y[0] - r) * (y[0] - r), 2.0 * (y[0] - r));
            for theta in [0.0, 0.3, 1.7, 4.0] {
                w.eval(theta, &mut out);
                let want = [
                    -a * theta.cos(),
                    (beta * a - c * k * j) * theta.cos(),
                    k * dj * y[1] * theta.cos() + k * dj * a / 4.0 * (2.0 * theta).sin(),
                ];
                for (g, h) in out.iter().zip(want) {
                    assert!(
                        close(*g, h, 1e-12),
                        "{out:?} vs {want:?} at {y:?}, θ {theta}"
                    );
                }
            }
        }
    }

    /// The kernel form of w at one phase is the Fourier sum (the lift uses the first).
    #[test]
    fn correction_at_one_phase_is_the_fourier_sum() {
        let m = model("inverted_pendulum_cubic");
        let mut lift = Lift::from_model(&m, DEFAULT_PHASES).unwrap();
        let y = [0.7, -1.3, 2.0];
        let w = lift.correction(&y);
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        for theta in [0.0, 0.4, 2.9, 5.5] {
            w.eval(theta, &mut a);
            lift.correction_at(theta, &y, &mut b);
            for (x, v) in a.iter().zip(&b) {
                assert!(close(*x, *v, 1e-12), "{a:?} vs {b:?} at θ {theta}");
            }
        }
    }

    /// The predicted ripple is the leading-order 2|A_i|/ω, on every coordinate.
    #[test]
    fn predicted_ripple_is_two_a_over_omega() {
        for stem in ["mass_spring", "inverted_pendulum", "flapper"] {
            let m = model(stem);
            let mut lift = Lift::from_model(&m, DEFAULT_PHASES).unwrap();
            let law = lift.law().clone();
            let got = lift.predicted_ripple(&m.initial_state());
            // One per coordinate (a zip over an empty result would pass vacuously).
            assert_eq!(got.len(), m.n(), "{stem}: {got:?}");
            for (g, a) in got.iter().zip(law.a()) {
                let want = 2.0 * a.abs() / law.omega();
                assert!(close(*g, want, 1e-9), "{stem}: {got:?} vs {want}");
            }
            // The shared phase table gives the bits of `Correction::eval` at every grid phase,
            // also for the table's second user, a state off the equilibrium and other harmonic
            // counts (a table of its own each).
            for (phases, z) in [
                (DEFAULT_PHASES, m.initial_state()),
                (16, m.initial_state()),
                (
                    DEFAULT_PHASES,
                    m.initial_state().iter().map(|v| v + 0.3).collect(),
                ),
                (12, m.initial_state()),
            ] {
                let mut lift = Lift::from_model(&m, phases).unwrap();
                let w = lift.correction(&z);
                let n = m.n();
                let mut row = vec![0.0; lift.dim()];
                let (mut lo, mut hi) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n]);
                for k in 0..RIPPLE_GRID {
                    w.eval(
                        std::f64::consts::TAU * k as f64 / RIPPLE_GRID as f64,
                        &mut row,
                    );
                    for i in 0..n {
                        lo[i] = lo[i].min(row[i] / law.omega());
                        hi[i] = hi[i].max(row[i] / law.omega());
                    }
                }
                let want: Vec<f64> = hi.iter().zip(&lo).map(|(h, l)| h - l).collect();
                let got = lift.predicted_ripple(&z);
                assert_eq!(
                    got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "{stem}: {got:?} against {want:?}"
                );
            }
        }
    }

    /// max over the common samples and the components `cols` of |x − x_approx|.
    fn max_error(cols: std::ops::Range<usize>, full: &Trajectory, approx: &Trajectory) -> f64 {
        full.iter()
            .zip(approx.iter())
            .flat_map(|((_, a), (_, b))| cols.clone().map(move |i| (a[i] - b[i]).abs()))
            .fold(0.0, f64::max)
    }

    /// Against the full loop (RK4) at ω, 2ω, 4ω: the lift converges at second order, in q and
    /// in the whole state, the bare average at first order in q. In q alone the w/ω term
    /// (−A cos ωt/ω, 6e-3 here) is buried under the O(1/ω²) error at these ω (c·k·J = 60 at the
    /// start); in q̇ and û it is not (they carry the O(1) dither motion and its O(1/ω)
    /// correction), so the whole-state order tells a lift without w/ω apart.
    #[test]
    fn lifted_trajectory_converges_at_second_order() {
        let base = model("mass_spring");
        let (mut lifted_q, mut lifted_x, mut bare) = (Vec::new(), Vec::new(), Vec::new());
        for factor in [1.0, 2.0, 4.0] {
            let mut opts = RunOptions::from_model(&base);
            opts.omega *= factor;
            opts.t_end = 5.0;
            opts.samples = 501;
            let run = simulate(&base, &opts).unwrap();
            // The run's own lift: within its budget, so adaptive, at the run's ω.
            let lifted = run.lift(&run.full.output.t).unwrap();
            assert!(lifted.fallback.is_none(), "{:?}", lifted.fallback);
            let lift = lifted.lifted;
            lifted_q.push(max_error(0..1, &run.full.output, &lift));
            lifted_x.push(max_error(0..3, &run.full.output, &lift));
            bare.push(max_error(0..1, &run.full.output, &run.averaged.output));
        }
        let order = |e: &[f64], i: usize| (e[i] / e[i + 1]).log2();
        for i in 0..2 {
            for (what, e) in [("q", &lifted_q), ("state", &lifted_x)] {
                let p = order(e, i);
                assert!((1.8..=2.6).contains(&p), "lifted {what} {e:?}: order {p}");
            }
            let q = order(&bare, i);
            assert!((0.7..=1.3).contains(&q), "bare {bare:?}: order {q}");
        }
    }

    /// Past its step budget the lift's averaged system is integrated again with fixed-step RK4,
    /// and the lift says so. On mass_spring over 5 s (adaptive DP5 takes ~1,400 steps), a budget
    /// of 10 steps stops the adaptive attempt; the fixed-step lifts at h = 0.025 and 0.0125 s must
    /// then differ from the unbudgeted adaptive one (rtol 1e-10, an independent integrator of the
    /// same system) by RK4's error, falling 16-fold per halving of h (fourth order).
    #[test]
    fn the_lift_falls_back_to_fixed_steps_past_its_budget() {
        let m = model("mass_spring");
        let opts = RunOptions::from_model(&m);
        let times: Vec<f64> = (0..=500).map(|i| 0.01 * i as f64).collect();
        let lift = |budget: u64, h: f64| {
            lift_within(&m, opts.average_nodes, &times, opts.bound, budget, h).unwrap()
        };
        let free = lift(u64::MAX, 0.05);
        assert!(free.fallback.is_none(), "{:?}", free.fallback);
        let mut errors = Vec::new();
        for h in [0.025, 0.0125] {
            let fixed = lift(10, h);
            let how = fixed.fallback.expect("no fallback within 10 steps");
            assert!(
                how.contains("fixed-step RK4") && how.contains("budget of 10 steps"),
                "{how}"
            );
            errors.push(max_error(0..3, &free.lifted, &fixed.lifted));
        }
        let ratio = errors[0] / errors[1];
        assert!(
            (12.0..=20.0).contains(&ratio) && errors[0] < 1e-3,
            "fixed-step errors {errors:?}: ratio {ratio}, not RK4's 16"
        );
    }
}
