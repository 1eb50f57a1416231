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

/// Whether `e` calls abs, sign or sat.
fn has_kink(e: &Expr) -> bool {
    use vocesc_core::expr::Func;
    match e {
        Expr::Num(_) | Expr::Sym(_) => false,
        Expr::Neg(a) => has_kink(a),
        Expr::Bin(_, a, b) => has_kink(a) || has_kink(b),
        Expr::Call(f, a) => matches!(f, Func::Abs | Func::Sign | Func::Sat) || has_kink(a),
    }
}

/// The closed-form averaged field x̄' = Z + Σ_{j even} (⟨sin^j⟩/j!)·ad_Ŷ^j Z.
#[derive(Clone, Debug)]
pub struct ClosedForm {
    /// abs/sign/sat of the state somewhere in the components.
    piecewise: bool,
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
        let piecewise = components.iter().any(has_kink);
        Ok(ClosedForm {
            piecewise,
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
    fn piecewise_smooth(&self) -> bool {
        self.piecewise
    }
    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        self.tape.eval(x, dx);
    }
}

/// The averaged system verify integrates and shows: the Taylor form where it is the average
/// ([`crate::bracket::Derivation::taylor_is_average`]), else the exact average ⟨F⟩ (its
/// quadrature terms by Gauss–Chebyshev nodes), so that a divergent series is never integrated
/// as if it were the averaged system.
#[derive(Clone, Debug)]
pub enum Averaged {
    /// The Taylor form Z + Σ ⟨sin^j⟩/j!·ad^j Z.
    Taylor(ClosedForm),
    /// The exact first-order average.
    Exact(Box<crate::exact::ExactField>),
}

impl Averaged {
    /// The averaged system of `derivation` over `model` (gains named as derived): `taylor` when
    /// the series is the average, else the exact average. Fails when the exact average could
    /// not be formed (the text says why) or does not compile.
    pub fn of(
        model: &Model,
        derivation: &crate::bracket::Derivation,
        taylor: ClosedForm,
    ) -> Result<Averaged, String> {
        if derivation.taylor_is_average() {
            return Ok(Averaged::Taylor(taylor));
        }
        let exact = derivation.exact.as_ref().map_err(|e| {
            format!(
                "{}, and the exact average was not formed: {e}",
                derivation.series.problem().unwrap_or_default()
            )
        })?;
        crate::exact::ExactField::new(model, exact)
            .map(|e| Averaged::Exact(Box::new(e)))
            .map_err(|e| format!("the exact average does not compile: {e}"))
    }

    fn inner(&mut self) -> &mut dyn AveragedField {
        match self {
            Averaged::Taylor(t) => t,
            Averaged::Exact(e) => e.as_mut(),
        }
    }
}

impl AveragedField for Averaged {
    fn describe(&self) -> String {
        match self {
            Averaged::Taylor(t) => t.describe(),
            Averaged::Exact(e) => e.describe(),
        }
    }
    fn dim(&self) -> usize {
        match self {
            Averaged::Taylor(t) => t.dim(),
            Averaged::Exact(e) => e.dim(),
        }
    }
    fn piecewise_smooth(&self) -> bool {
        match self {
            Averaged::Taylor(t) => t.piecewise_smooth(),
            Averaged::Exact(e) => e.piecewise_smooth(),
        }
    }
    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        self.inner().field(x, dx);
    }
}
