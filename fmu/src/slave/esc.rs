//! The ESC controller of paper eq. (3) as a co-simulation slave: input J (held or linear over a
//! step, from fmi2SetRealInputDerivatives), outputs u and û. All arithmetic is core's
//! [`EscLaw`]: û advances by its exact increment, u = c·û + a·d(t).

use vocesc_core::esc::{LinearInput, Phase};
use vocesc_core::EscLaw;

use super::{Slave, Stepped, Values};
use crate::state::{error, CallError};
use crate::variables::{esc, Table};

/// The controller's caches: the law built from the gain parameters, and the phase at the
/// current time (a step's end is the next one's start).
#[derive(Clone, Debug, Default)]
pub struct EscSlave {
    law: Option<EscLaw>,
    phase: Option<Phase>,
}

impl EscSlave {
    /// A slave with empty caches.
    pub fn new() -> EscSlave {
        EscSlave::default()
    }

    /// The law of the current gains (built once after every change of the parameters).
    fn law(&mut self, v: &Values<'_>) -> Result<&EscLaw, CallError> {
        if self.law.is_none() {
            let n = v.table.n;
            let omega = v.reals[esc::omega(n)];
            if !(omega.is_finite() && omega > 0.0) {
                return error(format!("omega must be positive and finite, got {omega}"));
            }
            let c = (0..n).map(|i| v.reals[esc::c(n, i)]).collect();
            let a = (0..n).map(|i| v.reals[esc::a(n, i)]).collect();
            let law = EscLaw::new(c, a, v.reals[esc::k(n)], omega)
                .map_err(|e| CallError::new(e.to_string()))?;
            self.law = Some(law);
        }
        Ok(self.law.as_ref().expect("built above"))
    }

    fn phase(law: &EscLaw, cache: &mut Option<Phase>, t: f64) -> Phase {
        match cache {
            Some(p) if p.t == t => *p,
            _ => {
                let p = law.phase(t);
                *cache = Some(p);
                p
            }
        }
    }

    /// J over a step starting at t0.
    fn input(v: &Values<'_>, t0: f64) -> LinearInput {
        let r = v.table.n_reals;
        let (j1, anchor) = (v.reals[r], v.reals[r + 1]);
        LinearInput {
            j0: v.reals[esc::J] + j1 * (t0 - anchor),
            j1,
        }
    }

    fn outputs(&mut self, v: Values<'_>, t: f64) -> Result<(), CallError> {
        let n = v.table.n;
        self.law(&v)?;
        let law = self.law.as_ref().expect("built above");
        let p = Self::phase(law, &mut self.phase, t);
        let d = law.dither_at(p);
        let u_hat = v.reals[esc::u_hat(n)];
        for i in 0..n {
            v.reals[esc::u(i)] = law.force(i, u_hat, d);
        }
        Ok(())
    }
}

impl Slave for EscSlave {
    fn internal(&self, _table: &Table) -> usize {
        2 // dJ/dt, anchor time of J
    }

    fn invalidate(&mut self) {
        self.law = None;
        self.phase = None;
    }

    fn refresh(&mut self, v: Values<'_>, t: f64, before_steps: bool) -> Result<(), CallError> {
        let n = v.table.n;
        self.law(&v)?;
        if before_steps {
            v.reals[esc::u_hat(n)] = v.reals[esc::u_hat_start(n)];
        }
        self.outputs(v, t)
    }

    fn step(&mut self, v: Values<'_>, t0: f64, h: f64) -> Result<Stepped, CallError> {
        let n = v.table.n;
        let input = Self::input(&v, t0);
        self.law(&v)?;
        let law = self.law.as_ref().expect("built above");
        let p0 = Self::phase(law, &mut self.phase, t0);
        let t1 = t0 + h;
        let p1 = law.phase(t1);
        let u_hat = v.reals[esc::u_hat(n)] + law.increment(input, p0, p1);
        if !u_hat.is_finite() {
            return error(format!("u_hat became {u_hat} in the step from t = {t0}"));
        }
        v.reals[esc::u_hat(n)] = u_hat;
        self.phase = Some(p1);
        self.outputs(v, t1)?;
        Ok(Stepped::Done)
    }

    fn reanchor_inputs(&self, v: Values<'_>, t: f64) {
        let r = v.table.n_reals;
        let (j1, anchor) = (v.reals[r], v.reals[r + 1]);
        v.reals[esc::J] += j1 * (t - anchor);
        v.reals[r + 1] = t;
    }

    fn slope_slot(&self, table: &Table, _vr: u32) -> usize {
        table.n_reals
    }

    fn output_derivative(&mut self, v: Values<'_>, t: f64, vr: usize) -> Result<f64, CallError> {
        let n = v.table.n;
        let j = Self::input(&v, t).j0;
        self.law(&v)?;
        let law = self.law.as_ref().expect("built above");
        let p = Self::phase(law, &mut self.phase, t);
        let rate = law.u_hat_rate(j, law.dither_at(p));
        Ok(if vr == esc::u_hat(n) {
            rate
        } else {
            law.force_rate(vr - esc::u(0), rate, p)
        })
    }

    /// Eq. (3) at a communication point: u_i = c_i·û + a_i·d(t) gives ∂u_i/∂û = c_i, the
    /// output û is the state (∂û/∂û = 1), dû/dt = k·J·d(t) gives ∂(dû/dt)/∂J = k·d(t); every
    /// other partial is 0 (no output depends on J directly).
    fn jacobian(
        &mut self,
        v: Values<'_>,
        t: f64,
        unknowns: &[usize],
        knowns: &[usize],
        out: &mut [f64],
    ) -> Result<(), CallError> {
        let n = v.table.n;
        self.law(&v)?;
        let law = self.law.as_ref().expect("built above");
        let d = law.dither_at(Self::phase(law, &mut self.phase, t));
        for (r, &u) in unknowns.iter().enumerate() {
            for (c, &k) in knowns.iter().enumerate() {
                out[r * knowns.len() + c] = if u == esc::der_u_hat(n) && k == esc::J {
                    law.k() * d
                } else if u == esc::u_hat(n) && k == esc::u_hat(n) {
                    1.0
                } else if (esc::u(0)..esc::u(n)).contains(&u) && k == esc::u_hat(n) {
                    law.c()[u - esc::u(0)]
                } else {
                    0.0
                };
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(k: f64, omega: f64) -> EscLaw {
        EscLaw::new(vec![1.0], vec![0.1], k, omega).unwrap()
    }

    /// Midpoint-rule quadrature of k·J(s)·ω·cos ωs: an independent reference.
    fn quadrature(k: f64, omega: f64, input: LinearInput, t0: f64, t1: f64) -> f64 {
        let m = 200_000;
        let h = (t1 - t0) / m as f64;
        (0..m)
            .map(|i| {
                let s = t0 + (i as f64 + 0.5) * h;
                k * (input.j0 + input.j1 * (s - t0)) * omega * (omega * s).cos() * h
            })
            .sum()
    }

    #[test]
    fn constant_and_linear_inputs_match_quadrature() {
        let g = law(5.0, 50.0);
        for (j0, j1, t0, t1) in [
            (4.0, 0.0, 0.3, 0.41),
            (1.5, -2.0, 1.0, 1.2),
            (0.0, 3.0, 2.0, 2.013),
        ] {
            let input = LinearInput { j0, j1 };
            let exact = g.increment(input, g.phase(t0), g.phase(t1));
            let q = quadrature(5.0, 50.0, input, t0, t1);
            assert!((exact - q).abs() < 1e-9, "{exact} vs {q}");
        }
    }

    #[test]
    fn rate_is_the_derivative_of_the_increment() {
        let g = law(2.0, 50.0);
        let input = LinearInput { j0: 0.7, j1: 0.0 };
        let (t, e) = (0.37, 1e-6);
        let d = g.increment(input, g.phase(t - e), g.phase(t + e)) / (2.0 * e);
        let r = g.u_hat_rate(0.7, g.dither_at(g.phase(t)));
        assert!((d - r).abs() < 1e-6 * r.abs().max(1.0));
    }
}
