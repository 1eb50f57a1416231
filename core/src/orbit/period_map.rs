//! The period map P(x₀): the closed loop integrated over one dither period from phase 0, with its
//! Jacobian DP from the variational equations δẋ = ∂F/∂x(t, x)·δx (core's symbolic ∂f, ∇J).

use nalgebra::DMatrix;

use crate::error::Result;
use crate::esc::{ClosedLoop, EscLaw};
use crate::expr::Tape;
use crate::integrate::{integrate, IntegrateError, OdeSystem, Options, Trajectory};
use crate::model::Model;
use crate::plant::Plant;

/// The closed loop and its variational equations, state (x, Φ) with Φ column-major d × d.
#[derive(Clone, Debug)]
pub(crate) struct Variational {
    pub(crate) closed: ClosedLoop,
    /// ∂f_i/∂(q, q̇)_j, row-major n × 2n, over (q, q̇).
    jac_f: Tape,
    /// ∇J over q.
    grad_j: Tape,
    jf: Vec<f64>,
    gj: Vec<f64>,
}

impl Variational {
    fn new(model: &Model, plant: Plant, law: EscLaw) -> Result<Self> {
        let inputs = model.f_inputs();
        let names: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let q: Vec<&str> = model.coordinates.iter().map(String::as_str).collect();
        let partials: Vec<_> = model
            .f
            .iter()
            .flat_map(|f| inputs.iter().map(move |v| f.diff(v)))
            .collect();
        let jac_f = plant.compile(&partials, &names, "the Jacobian of f")?;
        let grad_j = plant.compile(&model.grad_j(), &q, "the gradient of J")?;
        let n = model.n();
        Ok(Variational {
            closed: ClosedLoop::from_parts(plant, law)?,
            jac_f,
            grad_j,
            jf: vec![0.0; 2 * n * n],
            gj: vec![0.0; n],
        })
    }

    fn d(&self) -> usize {
        2 * self.closed.n() + 1
    }
}

impl OdeSystem for Variational {
    fn dim(&self) -> usize {
        let d = self.d();
        d + d * d
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.closed.n();
        let d = 2 * n + 1;
        self.closed.rhs(t, &x[..d], &mut dx[..d]);
        self.jac_f.eval(&x[..2 * n], &mut self.jf);
        self.grad_j.eval(&x[..n], &mut self.gj);
        let law = self.closed.law();
        let kd = law.k() * law.dither(t);
        for col in 0..d {
            let phi = &x[d + col * d..d + (col + 1) * d];
            let out = &mut dx[d + col * d..d + (col + 1) * d];
            for i in 0..n {
                out[i] = phi[n + i];
                let row = &self.jf[i * 2 * n..(i + 1) * 2 * n];
                let mut acc = law.c()[i] * phi[2 * n];
                for (r, p) in row.iter().zip(&phi[..2 * n]) {
                    acc += r * p;
                }
                out[n + i] = acc;
            }
            let mut du = 0.0;
            for (g, p) in self.gj.iter().zip(&phi[..n]) {
                du += g * p;
            }
            out[2 * n] = kd * du;
        }
    }
}

/// The loop over one period, with and without its variational equations.
#[derive(Clone, Debug)]
pub struct PeriodMap {
    system: Variational,
    options: Options,
    /// The positions of cyclic coordinates (neither f nor J depends on them).
    cyclic: Vec<bool>,
    /// How DP is computed.
    method: JacobianMethod,
}

/// How the period map's Jacobian DP is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacobianMethod {
    /// The variational equations with core's symbolic ∂f and ∇J: f and J are continuous.
    Variational,
    /// Central differences of P: f or J jumps (a `sign` of the state), where the variational
    /// equations miss the jump's saltation term.
    FiniteDifferences,
}

impl JacobianMethod {
    /// In words.
    pub fn words(&self) -> &'static str {
        match self {
            JacobianMethod::Variational => "variational equations",
            JacobianMethod::FiniteDifferences => "central differences of P (f or J jumps)",
        }
    }
}

/// Whether `e` jumps somewhere in the state: a `sign` of an argument that depends on `inputs`.
fn jumps(e: &crate::expr::Expr, inputs: &[String]) -> bool {
    use crate::expr::{Expr, Func};
    match e {
        Expr::Num(_) | Expr::Sym(_) => false,
        Expr::Neg(a) => jumps(a, inputs),
        Expr::Bin(_, a, b) => jumps(a, inputs) || jumps(b, inputs),
        Expr::Call(func, a) => {
            (*func == Func::Sign && inputs.iter().any(|v| a.depends_on(v))) || jumps(a, inputs)
        }
    }
}

/// Why the period map could not be evaluated.
#[derive(Clone, Debug, thiserror::Error)]
pub enum MapError {
    /// The loop diverged (or the integrator gave up) within the period.
    #[error("the loop diverged within the period started from {start:?}: {source}")]
    Diverged {
        /// The start of the period.
        start: Vec<f64>,
        /// The integrator's error, with the time it failed at.
        source: Box<IntegrateError>,
    },
    /// The loop could not be set up (a plant or law error).
    #[error("{0}")]
    Setup(String),
}

impl PeriodMap {
    /// The period map of `model`'s loop, integrated with `options`.
    pub fn new(model: &Model, options: Options) -> Result<Self> {
        let plant = Plant::new(model)?;
        let law = EscLaw::from_model(model)?;
        let cyclic = cyclic_coordinates(model);
        let inputs = model.f_inputs();
        let method = if model.f.iter().chain([&model.j]).any(|e| jumps(e, &inputs)) {
            JacobianMethod::FiniteDifferences
        } else {
            JacobianMethod::Variational
        };
        Ok(PeriodMap {
            system: Variational::new(model, plant, law)?,
            options,
            cyclic,
            method,
        })
    }

    /// The same map with another law (other gains, another ω).
    pub fn set_law(&mut self, law: EscLaw) {
        let plant = self.system.closed.plant_mut().clone();
        // The dimensions match: the law came from this map's own with_* methods.
        if let Ok(closed) = ClosedLoop::from_parts(plant, law) {
            self.system.closed = closed;
        }
    }

    /// The law.
    pub fn law(&self) -> &EscLaw {
        self.system.closed.law()
    }

    /// The integrator settings.
    pub fn options(&self) -> &Options {
        &self.options
    }

    /// The state dimension d = 2n + 1.
    pub fn dim(&self) -> usize {
        self.system.d()
    }

    /// Which coordinates are cyclic.
    pub fn cyclic(&self) -> &[bool] {
        &self.cyclic
    }

    /// The period T = 2π/ω.
    pub fn period(&self) -> f64 {
        self.law().period()
    }

    /// P(x₀): the state one period after x₀ at dither phase 0.
    pub fn apply(&mut self, x0: &[f64]) -> std::result::Result<Vec<f64>, MapError> {
        let t = self.period();
        let (traj, _) =
            integrate(&mut self.system.closed, 0.0, x0, &[t], &self.options).map_err(|source| {
                MapError::Diverged {
                    start: x0.to_vec(),
                    source: Box::new(source),
                }
            })?;
        Ok(last_row(&traj))
    }

    /// How DP is computed.
    pub fn jacobian_method(&self) -> JacobianMethod {
        self.method
    }

    /// P(x₀) and DP(x₀) (d × d), by [`PeriodMap::jacobian_method`].
    pub fn apply_with_jacobian(
        &mut self,
        x0: &[f64],
    ) -> std::result::Result<(Vec<f64>, DMatrix<f64>), MapError> {
        match self.method {
            JacobianMethod::Variational => self.variational(x0),
            JacobianMethod::FiniteDifferences => {
                let px = self.apply(x0)?;
                Ok((px, self.finite_differences(x0)?))
            }
        }
    }

    /// DP(x₀) by central differences of P, step 1e-6·(1 + |x₀_j|) in component j.
    pub fn finite_differences(
        &mut self,
        x0: &[f64],
    ) -> std::result::Result<DMatrix<f64>, MapError> {
        let d = self.dim();
        let mut jac = DMatrix::zeros(d, d);
        let mut x = x0.to_vec();
        for j in 0..d {
            let h = 1e-6 * (1.0 + x0[j].abs());
            x[j] = x0[j] + h;
            let plus = self.apply(&x)?;
            x[j] = x0[j] - h;
            let minus = self.apply(&x)?;
            x[j] = x0[j];
            for i in 0..d {
                jac[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
        Ok(jac)
    }

    /// P(x₀) and DP(x₀) from the variational equations.
    pub fn variational(
        &mut self,
        x0: &[f64],
    ) -> std::result::Result<(Vec<f64>, DMatrix<f64>), MapError> {
        let d = self.dim();
        let mut start = vec![0.0; d + d * d];
        start[..d].copy_from_slice(x0);
        for i in 0..d {
            start[d + i * d + i] = 1.0;
        }
        let t = self.period();
        let (traj, _) =
            integrate(&mut self.system, 0.0, &start, &[t], &self.options).map_err(|source| {
                MapError::Diverged {
                    start: x0.to_vec(),
                    source: Box::new(source),
                }
            })?;
        let end = last_row(&traj);
        let jac = DMatrix::from_column_slice(d, d, &end[d..]);
        Ok((end[..d].to_vec(), jac))
    }

    /// One period from x₀ sampled at `samples` + 1 equally spaced times (0 and T included), with
    /// each state component's integral over [0, t] appended (the period mean is the last row's
    /// integrals over T).
    pub fn sample(
        &mut self,
        x0: &[f64],
        samples: usize,
    ) -> std::result::Result<Trajectory, MapError> {
        let d = self.dim();
        let t_end = self.period();
        let times: Vec<f64> = (0..=samples)
            .map(|i| t_end * i as f64 / samples as f64)
            .collect();
        let mut start = x0.to_vec();
        start.resize(2 * d, 0.0);
        let closed = &mut self.system.closed;
        let mut sys = crate::integrate::FnSystem::new(2 * d, |t, x: &[f64], dx: &mut [f64]| {
            closed.rhs(t, &x[..d], &mut dx[..d]);
            dx[d..].copy_from_slice(&x[..d]);
        });
        // The integrals grow with time (a cyclic coordinate's without bound): no bound on them
        // beyond the loop's own.
        integrate(&mut sys, 0.0, &start, &times, &self.options)
            .map(|(traj, _)| traj)
            .map_err(|source| MapError::Diverged {
                start: x0.to_vec(),
                source: Box::new(source),
            })
    }
}

fn last_row(traj: &Trajectory) -> Vec<f64> {
    traj.last().map(|(_, x)| x.to_vec()).unwrap_or_default()
}

/// Whether each coordinate of `model` is cyclic: neither f nor J depends on its position.
pub fn cyclic_coordinates(model: &Model) -> Vec<bool> {
    model
        .coordinates
        .iter()
        .map(|q| !model.j.depends_on(q) && !model.f.iter().any(|e| e.depends_on(q)))
        .collect()
}
