//! The closed-form averaged system (paper eq. x̄-dot, generalized to every even order that does
//! not vanish) as a compiled vector field, pluggable into core's simulator.

use vocesc_core::average::AveragedField;
use vocesc_core::expr::{Expr, Tape, UnknownSymbol};
use vocesc_core::Model;

/// Compile expressions over the full state (q, q̇, û) of `model`, parameters folded in.
pub fn compile_state(model: &Model, exprs: &[Expr]) -> Result<Tape, UnknownSymbol> {
    let names = model.state_names();
    let inputs: Vec<&str> = names.iter().map(String::as_str).collect();
    Tape::compile(exprs, &inputs, &|name| model.parameter(name))
}

/// The closed-form averaged field x̄' = Z + Σ_{j even} (⟨sin^j⟩/j!)·ad_Ŷ^j Z.
#[derive(Clone, Debug)]
pub struct ClosedForm {
    tape: Tape,
    dim: usize,
    label: String,
}

impl ClosedForm {
    /// Compile the averaged components (as derived by [`crate::bracket::derive`]).
    pub fn new(model: &Model, components: &[Expr], label: &str) -> Result<Self, UnknownSymbol> {
        Ok(ClosedForm {
            tape: compile_state(model, components)?,
            dim: components.len(),
            label: label.to_string(),
        })
    }
}

impl AveragedField for ClosedForm {
    fn describe(&self) -> String {
        self.label.clone()
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        self.tape.eval(x, dx);
    }
}
