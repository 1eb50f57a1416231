//! The closed-form averaged system (paper eq. x̄-dot, generalized to every even order that does
//! not vanish) as a compiled vector field, pluggable into core's simulator.

use vocesc_core::average::AveragedField;
use vocesc_core::expr::{Expr, Tape};
use vocesc_core::{Model, Plant};

/// The name an error from [`Plant::compile`] is about, or its text (for "unknown name `x`"
/// messages).
pub fn unknown_name(e: &vocesc_core::Error) -> String {
    match e {
        vocesc_core::Error::UnknownName { name, .. } => name.clone(),
        other => other.to_string(),
    }
}

/// The closed-form averaged field x̄' = Z + Σ_{j even} (⟨sin^j⟩/j!)·ad_Ŷ^j Z.
#[derive(Clone, Debug)]
pub struct ClosedForm {
    tape: Tape,
    dim: usize,
    label: String,
}

impl ClosedForm {
    /// Compile the averaged components (as derived by [`crate::bracket::derive`]) over the state
    /// names of `model` with core's [`Plant::compile`].
    pub fn new(
        model: &Model,
        components: &[Expr],
        label: &str,
    ) -> Result<Self, Box<vocesc_core::Error>> {
        let names = model.state_names();
        let inputs: Vec<&str> = names.iter().map(String::as_str).collect();
        Ok(ClosedForm {
            tape: Plant::new(model)?.compile(components, &inputs, "the averaged system")?,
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
