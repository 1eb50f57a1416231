//! The plant of a model file as a co-simulation slave: q̈ = f(q, q̇) + u with u linear over a
//! communication step, outputs q, q̇ and J(q). f, J and ∇J are core's [`Plant`], compiled for
//! the values of [`Model::resolve_parameters`]; a step is core's adaptive DP5 ([`integrate`],
//! method = 0) or fixed [`Rk4Stepper`] substeps (method = 1).

use vocesc_core::expr::Tape;
use vocesc_core::integrate::{integrate, IntegrateError, OdeSystem, Options, Rk4Stepper};
use vocesc_core::{Model, Plant};

use super::{Slave, Stepped, Values};
use crate::state::{error, CallError};
use crate::variables::{plant, Table};

/// q̈ = f + u0 + u1·(t − anchor) over x = (q, q̇).
#[derive(Clone, Debug)]
pub struct PlantSystem {
    plant: Plant,
    f: Vec<f64>,
    /// u at the anchor time.
    pub u0: Vec<f64>,
    /// du/dt over the step.
    pub u1: Vec<f64>,
    /// Time the u polynomial is anchored at.
    pub anchor: f64,
    stepper: Rk4Stepper,
    next: Vec<f64>,
}

impl PlantSystem {
    /// The system of a compiled plant, with u = 0.
    pub fn new(plant: Plant) -> PlantSystem {
        let n = plant.n();
        PlantSystem {
            plant,
            f: vec![0.0; n],
            u0: vec![0.0; n],
            u1: vec![0.0; n],
            anchor: 0.0,
            stepper: Rk4Stepper::new(2 * n),
            next: vec![0.0; 2 * n],
        }
    }

    /// The compiled plant.
    pub fn plant(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// Advance x over [t, t + h] in `substeps` RK4 steps. Returns false if the state left the
    /// finite numbers.
    pub fn advance(&mut self, t: f64, h: f64, substeps: u32, x: &mut [f64]) -> bool {
        let hs = h / substeps as f64;
        let mut stepper = std::mem::replace(&mut self.stepper, Rk4Stepper::new(0));
        let mut next = std::mem::take(&mut self.next);
        let mut ok = true;
        for i in 0..substeps {
            let ti = t + i as f64 * hs;
            if stepper.step(self, ti, hs, x, &mut next).is_err() {
                ok = false;
                break;
            }
            x.copy_from_slice(&next);
            if !x.iter().all(|v| v.is_finite()) {
                ok = false;
                break;
            }
        }
        self.stepper = stepper;
        self.next = next;
        ok
    }
}

/// The error control of one DP5 communication step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Most step attempts (accepted and rejected) in the step.
    pub max_steps: u64,
}

impl PlantSystem {
    /// Advance x over [t, t + h] with core's adaptive DP5 (automatic first step, every
    /// step's local error within rtol·|x| + atol, divergence bound
    /// [`vocesc_core::integrate::DEFAULT_BOUND`]). The substeps are chosen from the state
    /// alone, so the result depends on nothing outside the FMU state (bit-exact round trips).
    /// On failure `x` is unchanged and the reason is a [`Stepped::Discarded`].
    pub fn advance_dp5(
        &mut self,
        t: f64,
        h: f64,
        tol: Tolerances,
        x: &mut [f64],
    ) -> Result<(), Stepped> {
        let opts = Options::dp5(tol.rtol, tol.atol).with_max_steps(tol.max_steps);
        match integrate(self, t, x, &[t + h], &opts) {
            Ok((traj, _)) => match traj.last() {
                Some((_, end)) => {
                    x.copy_from_slice(end);
                    Ok(())
                }
                None => Err(Stepped::Discarded {
                    why: "the DP5 driver returned no state".into(),
                    terminate: true,
                }),
            },
            Err(e) => {
                let terminate = matches!(e, IntegrateError::Diverged { .. });
                let advice = if terminate {
                    "no shorter step helps"
                } else {
                    "retry from a saved FMU state with a shorter step, or raise max_steps / rtol"
                };
                Err(Stepped::Discarded {
                    why: format!(
                        "the step from t = {t} over h = {h} cannot be taken to rtol = {}, \
                         atol = {}: {e}; the plant stays at t = {t} ({advice})",
                        tol.rtol, tol.atol
                    ),
                    terminate,
                })
            }
        }
    }
}

impl OdeSystem for PlantSystem {
    fn dim(&self) -> usize {
        2 * self.plant.n()
    }

    #[inline]
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.plant.n();
        self.plant.f(x, &mut self.f);
        let ds = t - self.anchor;
        for i in 0..n {
            dx[i] = x[n + i];
            dx[n + i] = self.f[i] + self.u0[i] + self.u1[i] * ds;
        }
    }
}

/// The plant slave: the model, and its system compiled for the current parameter values.
#[derive(Clone, Debug)]
pub struct PlantSlave {
    model: Model,
    system: Option<Box<PlantSystem>>,
    /// ∂f_i/∂x_j over x = (q, q̇), row-major n × 2n: core's structural derivatives of f,
    /// compiled with the system (parameters folded in).
    jacobian: Option<Tape>,
    /// The parameter values the system was compiled for.
    built_for: Vec<f64>,
}

impl PlantSlave {
    /// The slave of a model; compiled on first use.
    pub fn new(model: Model) -> PlantSlave {
        PlantSlave {
            model,
            system: None,
            jacobian: None,
            built_for: Vec::new(),
        }
    }

    /// The compiled system for the current parameters (rebuilt if they changed); dependent
    /// parameters are written back re-evaluated.
    fn system(&mut self, v: &mut Values<'_>) -> Result<&mut PlantSystem, CallError> {
        let n = v.table.n;
        let first = plant::parameter(n, 0);
        let count = self.model.parameters.len();
        // Compared in place: this runs every step and must not allocate.
        let current = &v.reals[first..first + count];
        if self.system.is_none() || self.built_for[..] != *current {
            let values = self
                .model
                .resolve_parameters(&|p| Some(v.reals[first + p]))
                .map_err(|e| CallError::new(e.to_string()))?;
            v.reals[first..first + count].copy_from_slice(&values);
            let compiled = Plant::with_parameters(&self.model, &values)
                .map_err(|e| CallError::new(e.to_string()))?;
            let inputs = self.model.f_inputs();
            let over: Vec<&str> = inputs.iter().map(String::as_str).collect();
            let partials: Vec<_> = self
                .model
                .f
                .iter()
                .flat_map(|f| over.iter().map(move |x| f.diff(x)))
                .collect();
            let jacobian = compiled
                .compile(&partials, &over, "the Jacobian of f")
                .map_err(|e| CallError::new(e.to_string()))?;
            self.jacobian = Some(jacobian);
            self.system = Some(Box::new(PlantSystem::new(compiled)));
            self.built_for = values;
        }
        Ok(self.system.as_mut().expect("built above"))
    }

    fn outputs(&mut self, mut v: Values<'_>) -> Result<(), CallError> {
        let n = v.table.n;
        let mut q = [0.0f64; 8];
        let j = if n <= q.len() {
            for (i, qi) in q[..n].iter_mut().enumerate() {
                *qi = v.reals[plant::q(n, i)];
            }
            self.system(&mut v)?.plant().j(&q[..n])
        } else {
            let q: Vec<f64> = (0..n).map(|i| v.reals[plant::q(n, i)]).collect();
            self.system(&mut v)?.plant().j(&q)
        };
        v.reals[plant::j(n)] = j;
        Ok(())
    }
}

fn state(v: &Values<'_>) -> Vec<f64> {
    let n = v.table.n;
    let mut x: Vec<f64> = (0..n).map(|i| v.reals[plant::q(n, i)]).collect();
    x.extend((0..n).map(|i| v.reals[plant::q_dot(n, i)]));
    x
}

impl Slave for PlantSlave {
    fn internal(&self, table: &Table) -> usize {
        table.n + 1 // du_i/dt, anchor time of u
    }

    fn invalidate(&mut self) {
        self.system = None;
        self.jacobian = None;
    }

    fn refresh(&mut self, v: Values<'_>, _t: f64, before_steps: bool) -> Result<(), CallError> {
        let n = v.table.n;
        if before_steps {
            for i in 0..n {
                v.reals[plant::q(n, i)] = v.reals[plant::q_start(n, i)];
                v.reals[plant::q_dot(n, i)] = v.reals[plant::q_dot_start(n, i)];
            }
        }
        self.outputs(v)
    }

    fn step(&mut self, mut v: Values<'_>, t0: f64, h: f64) -> Result<Stepped, CallError> {
        let n = v.table.n;
        let r = v.table.n_reals;
        let substeps = v.ints[plant::SUBSTEPS];
        let method = v.ints[plant::METHOD];
        let np = self.model.parameters.len();
        let tolerances = Tolerances {
            rtol: v.reals[plant::rtol(n, np)],
            atol: v.reals[plant::atol(n, np)],
            max_steps: v.ints[plant::MAX_STEPS] as u64,
        };
        // The step's state lives in the reals; copy into a stack buffer for small n.
        let mut buf = [0.0f64; 16];
        let mut heap;
        let x: &mut [f64] = if 2 * n <= buf.len() {
            &mut buf[..2 * n]
        } else {
            heap = vec![0.0; 2 * n];
            &mut heap[..]
        };
        for i in 0..n {
            x[i] = v.reals[plant::q(n, i)];
            x[n + i] = v.reals[plant::q_dot(n, i)];
        }
        let anchor = v.reals[r + n];
        let sys = self.system(&mut v)?;
        for i in 0..n {
            sys.u0[i] = v.reals[plant::u(i)] + v.reals[r + i] * (t0 - anchor);
            sys.u1[i] = v.reals[r + i];
        }
        sys.anchor = t0;
        if method == plant::METHOD_RK4 {
            if !sys.advance(t0, h, substeps as u32, x) {
                return error(format!(
                    "the plant state left the finite numbers in the step from t = {t0}"
                ));
            }
        } else if let Err(why) = sys.advance_dp5(t0, h, tolerances, x) {
            // The values in `v` are untouched: the instance stays at t0.
            return Ok(why);
        }
        let j = sys.plant().j(&x[..n]);
        v.reals[plant::j(n)] = j;
        for i in 0..n {
            v.reals[plant::q(n, i)] = x[i];
            v.reals[plant::q_dot(n, i)] = x[n + i];
        }
        Ok(Stepped::Done)
    }

    fn reanchor_inputs(&self, v: Values<'_>, t: f64) {
        let n = v.table.n;
        let r = v.table.n_reals;
        let anchor = v.reals[r + n];
        for i in 0..n {
            v.reals[plant::u(i)] += v.reals[r + i] * (t - anchor);
        }
        v.reals[r + n] = t;
    }

    fn slope_slot(&self, table: &Table, vr: u32) -> usize {
        table.n_reals + vr as usize
    }

    fn output_derivative(
        &mut self,
        mut v: Values<'_>,
        t: f64,
        vr: usize,
    ) -> Result<f64, CallError> {
        let n = v.table.n;
        let r = v.table.n_reals;
        let x = state(&v);
        let anchor = v.reals[r + n];
        let u: Vec<f64> = (0..n)
            .map(|i| v.reals[plant::u(i)] + v.reals[r + i] * (t - anchor))
            .collect();
        let p = self.system(&mut v)?.plant();
        Ok(if vr == plant::j(n) {
            let mut grad = vec![0.0; n];
            p.grad_j(&x[..n], &mut grad);
            (0..n).map(|i| grad[i] * x[n + i]).sum()
        } else if vr < plant::q_dot(n, 0) {
            x[n + vr - plant::q(n, 0)]
        } else {
            let i = vr - plant::q_dot(n, 0);
            let mut f = vec![0.0; n];
            p.f(&x, &mut f);
            f[i] + u[i]
        })
    }

    /// The states are q and q̇ (q̇_i = dq_i/dt), der(q̇_i) = f_i(q, q̇) + u_i: ∂/∂x from core's
    /// symbolic derivatives of f, ∂der(q̇_i)/∂u_j = δ_ij, ∂J/∂q = ∇J, the outputs q and q̇ are
    /// the states themselves.
    fn jacobian(
        &mut self,
        mut v: Values<'_>,
        _t: f64,
        unknowns: &[usize],
        knowns: &[usize],
        out: &mut [f64],
    ) -> Result<(), CallError> {
        let n = v.table.n;
        let np = self.model.parameters.len();
        let x = state(&v);
        let mut grad = vec![0.0; n];
        self.system(&mut v)?.plant().grad_j(&x[..n], &mut grad);
        let mut df = vec![0.0; 2 * n * n];
        self.jacobian
            .as_mut()
            .expect("built with the system")
            .eval(&x, &mut df);
        let (q, der) = (plant::q(n, 0), plant::der_q_dot(n, np, 0));
        let (u0, j) = (plant::u(0), plant::j(n));
        for (r, &a) in unknowns.iter().enumerate() {
            for (c, &b) in knowns.iter().enumerate() {
                out[r * knowns.len() + c] = if (q..q + 2 * n).contains(&a) {
                    // q_i, q̇_i: the state itself.
                    if a == b {
                        1.0
                    } else {
                        0.0
                    }
                } else if a == j {
                    if (q..q + n).contains(&b) {
                        grad[b - q]
                    } else {
                        0.0
                    }
                } else if (der..der + n).contains(&a) {
                    let i = a - der;
                    if (q..q + 2 * n).contains(&b) {
                        // x = (q, q̇) is laid out as the value references q.., q̇.. are.
                        df[i * 2 * n + (b - q)]
                    } else if (u0..u0 + n).contains(&b) {
                        if b - u0 == i {
                            1.0
                        } else {
                            0.0
                        }
                    } else {
                        0.0
                    }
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

    const SPRING: &str = r#"
[parameters]
m = 2
k = 8
w = "sqrt(k/m)"
[plant]
coordinates = ["x"]
f = ["-w^2*x"]
J = "(x - 1)^2"
[esc]
c = [1]
a = [0.1]
k = 1
omega = 10
[initial]
q = [1]
q_dot = [0]
u_hat = 0
[simulation]
t_end = 1
samples = 11
"#;

    fn system(k: f64) -> PlantSystem {
        let model = Model::parse(SPRING, "spring.toml", "spring").unwrap();
        let values = model
            .resolve_parameters(&|p| (p == 1).then_some(k))
            .unwrap();
        PlantSystem::new(Plant::with_parameters(&model, &values).unwrap())
    }

    #[test]
    fn dependent_parameters_follow_their_inputs() {
        let model = Model::parse(SPRING, "spring.toml", "spring").unwrap();
        let given = [2.0, 18.0, 0.0];
        let v = model.resolve_parameters(&|p| Some(given[p])).unwrap();
        assert_eq!(v, vec![2.0, 18.0, 3.0]);
    }

    #[test]
    fn free_oscillation_matches_cosine_and_rk4_order() {
        // x'' = -4x, x(0)=1: x = cos 2t. RK4 error at t=1 drops ~16x when substeps double.
        let mut errs = Vec::new();
        for m in [10, 20] {
            let mut sys = system(8.0);
            let mut x = vec![1.0, 0.0];
            assert!(sys.advance(0.0, 1.0, m, &mut x));
            errs.push((x[0] - 2f64.cos()).abs());
        }
        let ratio = errs[0] / errs[1];
        assert!((12.0..20.0).contains(&ratio), "{errs:?}");
    }

    #[test]
    fn constant_force_shifts_the_equilibrium() {
        // x'' = -4x + 4, x(0)=1, x'(0)=0 stays at 1 (to rounding).
        let mut sys = system(8.0);
        sys.u0[0] = 4.0;
        let mut x = vec![1.0, 0.0];
        assert!(sys.advance(0.0, 1.0, 50, &mut x));
        assert!((x[0] - 1.0).abs() < 1e-14 && x[1].abs() < 1e-13, "{x:?}");
    }
}
