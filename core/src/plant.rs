//! The plant of a model file, compiled once: q̈ = f(q, q̇) + u, the objective J(q) and its
//! gradient ∇J(q) (paper eq. 2 and assumption A3), with every parameter resolved to a number.
//!
//! Every consumer evaluates the plant through this type: the simulator's closed loop
//! ([`crate::esc::ClosedLoop`]), the averaged systems, the baselines, the plant FMU (which sets
//! its own parameter values) and verify's numerical checks. Inputs are named: f takes
//! (q, q̇) in the order of [`Model::f_inputs`], J and ∇J take q.

use crate::error::{Error, Result};
use crate::expr::{Expr, Tape};
use crate::model::Model;

/// The compiled plant of one model, for one set of parameter values.
#[derive(Clone, Debug)]
pub struct Plant {
    n: usize,
    /// Names of f's inputs: q…, q̇… .
    inputs: Vec<String>,
    /// Parameter names and their resolved values, in file order.
    names: Vec<String>,
    values: Vec<f64>,
    /// f_1..f_n then J over (q, q̇): the closed loop needs both at every right-hand side, and one
    /// pass shares their common subexpressions.
    fj: Tape,
    /// f_1..f_n over (q, q̇).
    f: Tape,
    /// J over q.
    j: Tape,
    /// ∂J/∂q_1..∂J/∂q_n over q (structural derivatives of J).
    grad_j: Tape,
}

impl Plant {
    /// The plant with the model file's own parameter values.
    pub fn new(model: &Model) -> Result<Plant> {
        let values: Vec<f64> = model.parameters.iter().map(|p| p.value).collect();
        Plant::with_parameters(model, &values)
    }

    /// The plant with the values of every parameter given (in file order), e.g. as resolved by
    /// [`Model::resolve_parameters`].
    pub fn with_parameters(model: &Model, values: &[f64]) -> Result<Plant> {
        if values.len() != model.parameters.len() {
            return Err(Error::ParameterCount {
                model: model.name.clone(),
                given: values.len(),
                expected: model.parameters.len(),
            });
        }
        let names: Vec<String> = model.parameters.iter().map(|p| p.name.clone()).collect();
        let inputs = model.f_inputs();
        let state: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let q: Vec<&str> = model.coordinates.iter().map(String::as_str).collect();
        let mut fj = model.f.clone();
        fj.push(model.j.clone());
        let compile = |exprs: &[Expr], over: &[&str], what: &str| {
            compile_with(&names, values, exprs, over, what)
        };
        let plant = Plant {
            n: model.n(),
            fj: compile(&fj, &state, "f and J")?,
            f: compile(&model.f, &state, "f")?,
            j: compile(std::slice::from_ref(&model.j), &q, "J")?,
            grad_j: compile(&model.grad_j(), &q, "the gradient of J")?,
            inputs,
            names,
            values: values.to_vec(),
        };
        Ok(plant)
    }

    /// Compile expressions of this plant's parameters and the given input names into one tape
    /// (parameters folded in as constants). `what` names the expressions in the error.
    pub fn compile(&self, exprs: &[Expr], inputs: &[&str], what: &str) -> Result<Tape> {
        compile_with(&self.names, &self.values, exprs, inputs, what)
    }

    /// Number of coordinates n.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Names of f's inputs, q… then q̇… .
    pub fn inputs(&self) -> &[String] {
        &self.inputs
    }

    /// The resolved value of every parameter, in file order.
    pub fn parameter_values(&self) -> &[f64] {
        &self.values
    }

    /// f(q, q̇) and J(q) at x = (q, q̇): `out[..n]` = f, `out[n]` = J.
    #[inline(always)]
    pub fn f_and_j(&mut self, x: &[f64], out: &mut [f64]) {
        self.fj.eval(x, out);
    }

    /// f(q, q̇) at x = (q, q̇), written into `out` (len n).
    #[inline(always)]
    pub fn f(&mut self, x: &[f64], out: &mut [f64]) {
        self.f.eval(x, out);
    }

    /// J(q).
    #[inline]
    pub fn j(&mut self, q: &[f64]) -> f64 {
        let mut out = [0.0];
        self.j.eval(q, &mut out);
        out[0]
    }

    /// ∇J(q), written into `out` (len n).
    #[inline]
    pub fn grad_j(&mut self, q: &[f64], out: &mut [f64]) {
        self.grad_j.eval(q, out);
    }
}

/// Compile `exprs` over `inputs` with the named parameter values folded in.
fn compile_with(
    names: &[String],
    values: &[f64],
    exprs: &[Expr],
    inputs: &[&str],
    what: &str,
) -> Result<Tape> {
    let lookup = |name: &str| names.iter().position(|p| p == name).map(|p| values[p]);
    Tape::compile(exprs, inputs, &lookup).map_err(|e| Error::UnknownName {
        name: e.0,
        what: what.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPRING: &str = include_str!("../../tests/fixtures/spring_dependent.toml");

    #[test]
    fn evaluates_f_j_and_gradient_by_hand() {
        let model = Model::parse(SPRING, "spring.toml", "spring").unwrap();
        let mut p = Plant::new(&model).unwrap();
        let x = [0.5, -2.0];
        let mut out = [0.0; 2];
        p.f_and_j(&x, &mut out);
        assert_eq!(out, [-4.0 * 0.5 + 1.0, 0.25]);
        let mut f = [0.0];
        p.f(&x, &mut f);
        assert_eq!(f[0], out[0]);
        assert_eq!(p.j(&[3.0]), 4.0);
        let mut g = [0.0];
        p.grad_j(&[3.0], &mut g);
        assert_eq!(g, [4.0]);
    }

    #[test]
    fn overridden_parameters_reach_dependent_ones_and_f() {
        let model = Model::parse(SPRING, "spring.toml", "spring").unwrap();
        let values = model
            .resolve_parameters(&|p| (p == 1).then_some(18.0))
            .unwrap();
        assert_eq!(values, vec![2.0, 18.0, 3.0]);
        let mut p = Plant::with_parameters(&model, &values).unwrap();
        let mut f = [0.0];
        p.f(&[1.0, 0.0], &mut f);
        assert_eq!(f[0], -9.0);
        assert!(matches!(
            Plant::with_parameters(&model, &[1.0]),
            Err(Error::ParameterCount {
                given: 1,
                expected: 3,
                ..
            })
        ));
    }
}
