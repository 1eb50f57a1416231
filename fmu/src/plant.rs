//! The plant of a model file as a co-simulation slave: q̈ = f(q, q̇) + u with u linear over a
//! communication step, RK4 substeps inside it; outputs q, q̇ and J(q).

use vocesc_core::expr::Tape;
use vocesc_core::integrate::{OdeSystem, Rk4Stepper};
use vocesc_core::Model;

use crate::variables::is_dependent;

/// Parameter values for every model parameter: independent ones as given, dependent ones
/// re-evaluated from their expressions in file order.
pub fn resolve_parameters(model: &Model, given: &[f64]) -> Result<Vec<f64>, String> {
    let mut values: Vec<f64> = Vec::with_capacity(model.parameters.len());
    for (p, par) in model.parameters.iter().enumerate() {
        let v = if is_dependent(model, p) {
            let env = |name: &str| {
                model.parameters[..p]
                    .iter()
                    .position(|q| q.name == name)
                    .map(|q| values[q])
            };
            par.expr
                .eval(&env)
                .map_err(|s| format!("parameter `{}` uses unknown `{s}`", par.name))?
        } else {
            given[p]
        };
        if !v.is_finite() {
            return Err(format!("parameter `{}` evaluates to {v}", par.name));
        }
        values.push(v);
    }
    Ok(values)
}

/// q̈ = f + u over x = (q, q̇), with the compiled f, J and ∇J.
#[derive(Clone, Debug)]
pub struct PlantSystem {
    n: usize,
    /// f_1..f_n, J, ∂J/∂q_1..∂J/∂q_n over (q, q̇).
    tape: Tape,
    out: Vec<f64>,
    /// u at the step start.
    pub u0: Vec<f64>,
    /// du/dt over the step.
    pub u1: Vec<f64>,
    /// Time the u polynomial is anchored at.
    pub anchor: f64,
    stepper: Rk4Stepper,
    next: Vec<f64>,
}

impl PlantSystem {
    /// Compile the plant of `model` with the given values of all its parameters.
    pub fn new(model: &Model, parameters: &[f64]) -> Result<PlantSystem, String> {
        let n = model.n();
        let mut exprs = model.f.clone();
        exprs.push(model.j.clone());
        exprs.extend(model.grad_j());
        let inputs = model.f_inputs();
        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let lookup = |name: &str| {
            model
                .parameters
                .iter()
                .position(|p| p.name == name)
                .map(|p| parameters[p])
        };
        let tape = Tape::compile(&exprs, &inputs, &lookup)
            .map_err(|e| format!("cannot compile the plant: unknown symbol `{}`", e.0))?;
        Ok(PlantSystem {
            n,
            tape,
            out: vec![0.0; 2 * n + 1],
            u0: vec![0.0; n],
            u1: vec![0.0; n],
            anchor: 0.0,
            stepper: Rk4Stepper::new(2 * n),
            next: vec![0.0; 2 * n],
        })
    }

    /// Evaluate f, J, ∇J at x = (q, q̇); returns (f, J, ∇J).
    pub fn eval(&mut self, x: &[f64]) -> (&[f64], f64, &[f64]) {
        self.tape.eval(x, &mut self.out);
        let n = self.n;
        (&self.out[..n], self.out[n], &self.out[n + 1..])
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

impl OdeSystem for PlantSystem {
    fn dim(&self) -> usize {
        2 * self.n
    }

    #[inline]
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.n;
        self.tape.eval(x, &mut self.out);
        let ds = t - self.anchor;
        for i in 0..n {
            dx[i] = x[n + i];
            dx[n + i] = self.out[i] + self.u0[i] + self.u1[i] * ds;
        }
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

    #[test]
    fn dependent_parameters_follow_their_inputs() {
        let model = Model::parse(SPRING, "spring.toml", "spring").unwrap();
        let v = resolve_parameters(&model, &[2.0, 18.0, 0.0]).unwrap();
        assert_eq!(v, vec![2.0, 18.0, 3.0]);
    }

    #[test]
    fn free_oscillation_matches_cosine_and_rk4_order() {
        // x'' = -4x, x(0)=1: x = cos 2t. RK4 error at t=1 drops ~16x when substeps double.
        let model = Model::parse(SPRING, "spring.toml", "spring").unwrap();
        let params = resolve_parameters(&model, &[2.0, 8.0, 0.0]).unwrap();
        let mut errs = Vec::new();
        for m in [10, 20] {
            let mut sys = PlantSystem::new(&model, &params).unwrap();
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
        let model = Model::parse(SPRING, "spring.toml", "spring").unwrap();
        let params = resolve_parameters(&model, &[2.0, 8.0, 0.0]).unwrap();
        let mut sys = PlantSystem::new(&model, &params).unwrap();
        sys.u0[0] = 4.0;
        let mut x = vec![1.0, 0.0];
        assert!(sys.advance(0.0, 1.0, 50, &mut x));
        assert!((x[0] - 1.0).abs() < 1e-14 && x[1].abs() < 1e-13, "{x:?}");
    }
}
