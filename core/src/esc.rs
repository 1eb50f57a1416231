//! The ESC law of paper eq. (3), written once, and the closed loop it makes with a plant.
//!
//! With one dither d(t) = ω·cos ωt the loop is
//!
//! q̈ = f(q, q̇) + u,  u = C·û + A·d(t),  dû/dt = k·J(q)·d(t),  state x = (q, q̇, û),
//!
//! i.e. ẋ = Z(x) + Ŷ(x)·d(t) with the drift Z = (q̇, f + C û, 0) and the dither field
//! Ŷ = (0, A, k J). [`EscLaw`] holds the gains and gives u, dû/dt, du/dt and the exact increment
//! of û over a step with J held or linear; [`ClosedLoop`] joins it to a compiled [`Plant`]. The
//! simulator, the FMU slaves and verify's numerical checks all call these; verify's symbolic
//! derivation of the brackets is the one independent restatement, on purpose.

use crate::error::{Error, Result};
use crate::integrate::{OdeSystem, UPCOMING};
use crate::model::Model;
use crate::plant::Plant;

/// sin ωt and cos ωt at one time (a step's end is the next step's start, so callers cache it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase {
    /// The time.
    pub t: f64,
    /// sin ωt.
    pub sin: f64,
    /// cos ωt.
    pub cos: f64,
}

/// The objective J over a step, J(s) = j0 + j1·(s − t0) on [t0, t0 + h] (j1 = 0: held).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearInput {
    /// Value at the step start.
    pub j0: f64,
    /// Slope.
    pub j1: f64,
}

/// The gains of eq. (3): C, A (one entry per coordinate), the learning rate k and the dither
/// frequency ω.
#[derive(Clone, Debug, PartialEq)]
pub struct EscLaw {
    c: Vec<f64>,
    a: Vec<f64>,
    k: f64,
    omega: f64,
}

impl EscLaw {
    /// A law with these gains; C and A must have one entry per coordinate, all gains finite and
    /// ω positive.
    pub fn new(c: Vec<f64>, a: Vec<f64>, k: f64, omega: f64) -> Result<EscLaw> {
        if c.len() != a.len() {
            return Err(Error::GainLengths {
                c: c.len(),
                a: a.len(),
            });
        }
        let finite = c.iter().chain(&a).chain([&k]).all(|v| v.is_finite());
        if !finite {
            return Err(Error::NonFiniteGain);
        }
        if !(omega.is_finite() && omega > 0.0) {
            return Err(Error::InvalidSetting {
                setting: "omega",
                value: omega,
                expected: "a positive dither frequency in rad/s",
            });
        }
        Ok(EscLaw { c, a, k, omega })
    }

    /// The gains of a model file (validated when the model was read).
    pub fn from_model(model: &Model) -> Result<EscLaw> {
        let g = &model.gains;
        EscLaw::new(g.c_values(), g.a_values(), g.k.value, g.omega.value)
    }

    /// The same law with another dither frequency.
    pub fn with_omega(&self, omega: f64) -> Result<EscLaw> {
        EscLaw::new(self.c.clone(), self.a.clone(), self.k, omega)
    }

    /// Number of coordinates n.
    pub fn n(&self) -> usize {
        self.c.len()
    }

    /// C.
    pub fn c(&self) -> &[f64] {
        &self.c
    }

    /// A.
    pub fn a(&self) -> &[f64] {
        &self.a
    }

    /// The learning rate k.
    pub fn k(&self) -> f64 {
        self.k
    }

    /// The dither frequency ω (rad/s).
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// The dither period T = 2π/ω.
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU / self.omega
    }

    /// The phase at t.
    #[inline]
    pub fn phase(&self, t: f64) -> Phase {
        let (sin, cos) = crate::trig::sin_cos(self.omega * t);
        Phase { t, sin, cos }
    }

    /// The dither signal d(t) = ω·cos ωt.
    #[inline(always)]
    pub fn dither(&self, t: f64) -> f64 {
        self.omega * crate::trig::cos(self.omega * t)
    }

    /// d at a phase already computed.
    #[inline(always)]
    pub fn dither_at(&self, p: Phase) -> f64 {
        self.omega * p.cos
    }

    /// The force on coordinate i, u_i = c_i·û + a_i·d.
    #[inline(always)]
    pub fn force(&self, i: usize, u_hat: f64, d: f64) -> f64 {
        self.c[i] * u_hat + self.a[i] * d
    }

    /// The closed-loop acceleration of coordinate i, q̈_i = f_i + c_i·û + a_i·d (eq. 3, summed
    /// in this order).
    #[inline(always)]
    pub fn acceleration(&self, i: usize, f_i: f64, u_hat: f64, d: f64) -> f64 {
        f_i + self.c[i] * u_hat + self.a[i] * d
    }

    /// The learning law dû/dt = k·J·d.
    #[inline(always)]
    pub fn u_hat_rate(&self, j: f64, d: f64) -> f64 {
        self.k * j * d
    }

    /// du_i/dt = c_i·dû/dt − a_i·ω²·sin ωt, given dû/dt at the same phase.
    #[inline]
    pub fn force_rate(&self, i: usize, u_hat_rate: f64, p: Phase) -> f64 {
        self.c[i] * u_hat_rate - self.a[i] * self.omega * self.omega * p.sin
    }

    /// û(t0 + h) − û(t0) for J linear over the step, exactly:
    /// k·∫ (j0 + j1·(s − t0))·ω·cos ωs ds
    ///   = k·[ j0·(sin ωt1 − sin ωt0) + j1·(h·sin ωt1 + (cos ωt1 − cos ωt0)/ω) ]
    /// (the second term by parts).
    #[inline]
    pub fn increment(&self, input: LinearInput, p0: Phase, p1: Phase) -> f64 {
        let h = p1.t - p0.t;
        let mut d = input.j0 * (p1.sin - p0.sin);
        if input.j1 != 0.0 {
            d += input.j1 * (h * p1.sin + (p1.cos - p0.cos) / self.omega);
        }
        self.k * d
    }
}

/// A closed loop whose control force on the plant (the u in q̈ = f + u) can be read off, for
/// effort metrics; the proposed ESC and the baselines implement it.
pub trait Controlled: OdeSystem {
    /// Number of coordinates n.
    fn coordinates(&self) -> usize;
    /// The force vector u(t, x) entering q̈ (len n).
    fn force(&mut self, t: f64, x: &[f64], u: &mut [f64]);
}

/// Entries of [`ClosedLoop`]'s cache of ω·cos ωt.
const DITHER_CACHE: usize = 4;

/// The ESC closed loop of eq. (3) as an ODE: a compiled plant under an [`EscLaw`].
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    plant: Plant,
    law: EscLaw,
    fj_out: Vec<f64>,
    /// The last [`DITHER_CACHE`] (t, ω·cos ωt), a ring whose next slot is `dither_next`: RK4's
    /// midpoint stages share t, a step's end is the next step's start, and a side step to a
    /// sample between grid points starts where the next grid step starts again (three entries
    /// back), so those times are not evaluated twice.
    dither_cache: [(f64, f64); DITHER_CACHE],
    dither_next: usize,
    /// ω·cos ωt at the times a stepper announced ([`OdeSystem::upcoming`]), consumed in order
    /// from `ahead_next`.
    ahead: [(f64, f64); UPCOMING],
    ahead_len: usize,
    ahead_next: usize,
}

impl ClosedLoop {
    /// The loop of a model file, with its parameters and gains.
    pub fn new(model: &Model) -> Result<Self> {
        ClosedLoop::from_parts(Plant::new(model)?, EscLaw::from_model(model)?)
    }

    /// A plant under a law of the same dimension.
    pub fn from_parts(plant: Plant, law: EscLaw) -> Result<Self> {
        if plant.n() != law.n() {
            return Err(Error::GainLengths {
                c: law.n(),
                a: plant.n(),
            });
        }
        let n = plant.n();
        Ok(ClosedLoop {
            plant,
            law,
            fj_out: vec![0.0; n + 1],
            dither_cache: [(f64::NAN, f64::NAN); DITHER_CACHE],
            dither_next: 0,
            ahead: [(f64::NAN, f64::NAN); UPCOMING],
            ahead_len: 0,
            ahead_next: 0,
        })
    }

    /// Number of coordinates.
    pub fn n(&self) -> usize {
        self.plant.n()
    }

    /// The law.
    pub fn law(&self) -> &EscLaw {
        &self.law
    }

    /// The plant.
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The control force u = C·û + A·ω·cos ωt at time t for state x (written into `u`, len n).
    pub fn control(&self, t: f64, x: &[f64], u: &mut [f64]) {
        let d = self.law.dither(t);
        let u_hat = x[2 * self.n()];
        for (i, u) in u.iter_mut().enumerate() {
            *u = self.law.force(i, u_hat, d);
        }
    }

    /// The drift Z(x) = (q̇, f(q, q̇) + C û, 0) (eq. 3), written into `out` (len 2n + 1).
    pub fn drift(&mut self, x: &[f64], out: &mut [f64]) {
        let n = self.n();
        out[..n].copy_from_slice(&x[n..2 * n]);
        self.plant.f(&x[..2 * n], &mut out[n..2 * n]);
        for i in 0..n {
            out[n + i] += self.law.c[i] * x[2 * n];
        }
        out[2 * n] = 0.0;
    }

    /// The dither field Ŷ(x) = (0, A, k J(q)) that multiplies ω·cos ωt (eq. 3), written into
    /// `out` (len 2n + 1).
    pub fn dither_field(&mut self, x: &[f64], out: &mut [f64]) {
        let n = self.n();
        out[..n].iter_mut().for_each(|o| *o = 0.0);
        out[n..2 * n].copy_from_slice(&self.law.a);
        out[2 * n] = self.law.k * self.plant.j(&x[..n]);
    }

    /// ω·cos ωt, from the cache when t repeats (NaN never matches, so an empty slot is never
    /// read).
    #[inline(always)]
    fn dither(&mut self, t: f64) -> f64 {
        if self.ahead_next < self.ahead_len {
            let (s, d) = self.ahead[self.ahead_next];
            if t == s {
                self.ahead_next += 1;
                return d;
            }
        }
        // Newest first: a step's start is the last step's end, RK4's second midpoint the first.
        for back in 1..=DITHER_CACHE {
            let (s, d) = self.dither_cache[(self.dither_next + DITHER_CACHE - back) % DITHER_CACHE];
            if t == s {
                return d;
            }
        }
        let d = self.law.dither(t);
        self.dither_cache[self.dither_next] = (t, d);
        self.dither_next = (self.dither_next + 1) % DITHER_CACHE;
        d
    }
}

impl OdeSystem for ClosedLoop {
    fn dim(&self) -> usize {
        2 * self.n() + 1
    }

    #[inline(always)]
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.n();
        let d = self.dither(t);
        let u_hat = x[2 * n];
        self.plant.f_and_j(&x[..2 * n], &mut self.fj_out);
        let (pos, rest) = dx.split_at_mut(n);
        let (acc, rate) = rest.split_at_mut(n);
        // One zipped loop for both halves, free of bounds checks: a lone copy loop would become
        // a memcpy call, which costs more than the handful of values it moves.
        let terms = self.fj_out.iter().zip(&self.law.c).zip(&self.law.a);
        for ((p, a), (&v, ((&f_i, &c_i), &a_i))) in
            pos.iter_mut().zip(acc).zip(x[n..2 * n].iter().zip(terms))
        {
            *p = v;
            // EscLaw::acceleration, in its order.
            *a = f_i + c_i * u_hat + a_i * d;
        }
        rate[0] = self.law.u_hat_rate(self.fj_out[n], d);
    }

    /// The dithers of all announced times in one loop: each cos is independent of the others,
    /// so they pipeline (the same values as one at a time).
    #[inline]
    fn upcoming(&mut self, times: &[f64]) {
        let m = times.len().min(UPCOMING);
        for (slot, &t) in self.ahead.iter_mut().zip(&times[..m]) {
            *slot = (t, self.law.dither(t));
        }
        self.ahead_len = m;
        self.ahead_next = 0;
    }
}

impl Controlled for ClosedLoop {
    fn coordinates(&self) -> usize {
        self.n()
    }
    fn force(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        self.control(t, x, u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mass_spring() -> Model {
        Model::parse(
            include_str!("../../models/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap()
    }

    /// The right-hand side against the mass-spring loop written out by hand (paper eq. mass).
    #[test]
    fn rhs_is_paper_eq_3() {
        let m = mass_spring();
        let mut sys = ClosedLoop::new(&m).unwrap();
        let mut dx = [0.0; 3];
        for (t, x) in [
            (0.0, [3.0, 0.0, 0.0]),
            (0.37, [0.4, -1.2, 2.5]),
            (0.37, [1.0, 2.0, 3.0]),
        ] {
            sys.rhs(t, &x, &mut dx);
            let d = 50.0 * (50.0 * t).cos();
            let want = [
                x[1],
                -20.0 * x[0] - 2.0 * x[1] + 3.0 * x[2] + 0.3 * d,
                5.0 * (x[0] - 1.0) * (x[0] - 1.0) * d,
            ];
            for (g, w) in dx.iter().zip(want) {
                assert!(
                    (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                    "{dx:?} vs {want:?}"
                );
            }
        }
        let mut u = [0.0];
        sys.control(0.1, &[0.0, 0.0, 2.0], &mut u);
        assert!((u[0] - (6.0 + 0.3 * 50.0 * 5f64.cos())).abs() < 1e-12);
    }

    /// The dither cache returns what an empty cache computes, to the bit, over the times RK4
    /// asks for (stages, a side step to a sample and back to the grid, a time seen five calls
    /// ago, which has left the ring): one loop reused against a fresh loop per call.
    #[test]
    fn the_dither_cache_changes_no_bit() {
        let m = mass_spring();
        let mut reused = ClosedLoop::new(&m).unwrap();
        let x = [0.4, -1.2, 2.5];
        let times = [
            0.0, 0.05, 0.05, 0.1, // a grid step
            0.1, 0.12, 0.12, 0.14, // a side step to a sample at 0.14
            0.1, 0.15, 0.15, 0.2, // the next grid step starts at 0.1 again
            0.05, 0.3, 0.05, -0.0, 0.0, 1e-300, 0.2,
        ];
        for (i, &t) in times.iter().enumerate() {
            let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
            reused.rhs(t, &x, &mut a);
            ClosedLoop::new(&m).unwrap().rhs(t, &x, &mut b);
            assert_eq!(
                a.map(f64::to_bits),
                b.map(f64::to_bits),
                "call {i}, t = {t}"
            );
        }
    }

    /// The cache is a ring of the last four times: RK4's step reads t, t + h/2 (twice), t + h,
    /// and a side step starts again at t, so four distinct times must all stay cached and the
    /// fifth replaces the oldest.
    #[test]
    fn the_dither_cache_keeps_the_last_four_times() {
        let m = mass_spring();
        let mut sys = ClosedLoop::new(&m).unwrap();
        let x = [0.4, -1.2, 2.5];
        let mut dx = [0.0; 3];
        let cached = |sys: &ClosedLoop| {
            let mut t: Vec<f64> = sys.dither_cache.iter().map(|&(t, _)| t).collect();
            t.sort_by(f64::total_cmp);
            t
        };
        for t in [0.1, 0.2, 0.3, 0.4] {
            sys.rhs(t, &x, &mut dx);
        }
        assert_eq!(cached(&sys), vec![0.1, 0.2, 0.3, 0.4]);
        // A repeated time hits and moves nothing; a new one replaces the oldest, 0.1.
        sys.rhs(0.2, &x, &mut dx);
        sys.rhs(0.5, &x, &mut dx);
        assert_eq!(cached(&sys), vec![0.2, 0.3, 0.4, 0.5]);
        for &(t, d) in &sys.dither_cache {
            assert_eq!(d.to_bits(), sys.law.dither(t).to_bits());
        }
    }

    /// Midpoint-rule quadrature of k·J(s)·ω·cos ωs: an independent reference.
    fn quadrature(law: &EscLaw, input: LinearInput, t0: f64, t1: f64) -> f64 {
        let m = 200_000;
        let h = (t1 - t0) / m as f64;
        (0..m)
            .map(|i| {
                let s = t0 + (i as f64 + 0.5) * h;
                law.k() * (input.j0 + input.j1 * (s - t0)) * law.dither(s) * h
            })
            .sum()
    }

    /// d(t) = ω·cos ωt, whether computed from t or from a phase computed before (the FMU's ESC
    /// slave uses the latter): the same bits.
    #[test]
    fn the_dither_is_omega_cos_omega_t_from_t_or_from_its_phase() {
        let omega = 50.0;
        let law = EscLaw::new(vec![1.0], vec![0.1], 5.0, omega).unwrap();
        for t in [0.0, 0.01, 0.3, 1.7, 25.0] {
            let want = law.dither(t);
            // libm's cos, within two ulps (core's trig is within about one, then ω multiplies).
            let libm = omega * (omega * t).cos();
            assert!(
                (want - libm).abs() <= 2.0 * f64::EPSILON * libm.abs().max(omega * 1e-3),
                "t = {t}: {want} vs {libm}"
            );
            assert_eq!(
                law.dither_at(law.phase(t)).to_bits(),
                want.to_bits(),
                "t = {t}"
            );
        }
        // At t = 0 the dither is at its peak ω.
        assert_eq!(law.dither_at(law.phase(0.0)), omega);
    }

    /// T = 2π/ω, the period the validity indicators and the FMUs' step checks use.
    #[test]
    fn the_period_is_two_pi_over_omega() {
        for omega in [50.0, 0.25, 2.0 * std::f64::consts::PI * 26.3] {
            let law = EscLaw::new(vec![1.0], vec![0.1], 5.0, omega).unwrap();
            let t = law.period();
            assert!(
                (t * omega - std::f64::consts::TAU).abs() < 1e-14,
                "ω = {omega}: T = {t}"
            );
            // One period later the dither is where it was.
            let (a, b) = (law.phase(1.0), law.phase(1.0 + t));
            assert!(
                (a.sin - b.sin).abs() < 1e-12 && (a.cos - b.cos).abs() < 1e-12,
                "ω = {omega}: T = {t}"
            );
        }
    }

    #[test]
    fn increment_matches_quadrature_for_held_and_linear_j() {
        let law = EscLaw::new(vec![1.0], vec![0.1], 5.0, 50.0).unwrap();
        for (j0, j1, t0, t1) in [
            (4.0, 0.0, 0.3, 0.41),
            (1.5, -2.0, 1.0, 1.2),
            (0.0, 3.0, 2.0, 2.013),
        ] {
            let input = LinearInput { j0, j1 };
            let exact = law.increment(input, law.phase(t0), law.phase(t1));
            let q = quadrature(&law, input, t0, t1);
            assert!((exact - q).abs() < 1e-9, "{exact} vs {q}");
        }
    }

    #[test]
    fn rates_are_derivatives_of_the_increment_and_the_force() {
        let law = EscLaw::new(vec![0.7], vec![0.3], 2.0, 50.0).unwrap();
        let input = LinearInput { j0: 0.7, j1: 0.0 };
        let (t, e) = (0.37, 1e-6);
        let d = law.increment(input, law.phase(t - e), law.phase(t + e)) / (2.0 * e);
        let r = law.u_hat_rate(0.7, law.dither(t));
        assert!((d - r).abs() < 1e-6 * r.abs().max(1.0), "{d} vs {r}");
        // du/dt by central differences of u(t) = c·û(t) + a·d(t) with û following the increment.
        let u = |s: f64| {
            let u_hat = 1.0 + law.increment(input, law.phase(t), law.phase(s));
            law.force(0, u_hat, law.dither(s))
        };
        let numeric = (u(t + e) - u(t - e)) / (2.0 * e);
        let closed = law.force_rate(0, r, law.phase(t));
        assert!(
            (numeric - closed).abs() < 1e-5 * closed.abs(),
            "{numeric} vs {closed}"
        );
    }

    #[test]
    fn bad_gains_are_errors() {
        assert!(EscLaw::new(vec![1.0], vec![1.0, 2.0], 1.0, 1.0).is_err());
        assert!(EscLaw::new(vec![1.0], vec![1.0], f64::NAN, 1.0).is_err());
        assert!(EscLaw::new(vec![1.0], vec![1.0], 1.0, 0.0).is_err());
    }
}
