//! Pinned equations: the averaged system, the exact average or a bracket ad^j Z as a paper
//! prints it, written in the model file (`[verify.expect.averaged]`, `exact_average`,
//! `ad<j>`), against the derivation. Equality is the exact normal form's ([`crate::normal`]),
//! so a pin equal up to reordering and factoring agrees, and a pin that differs says by what:
//! the simplified difference, expected − derived.

use vocesc_core::expr::{parse, sub, Expr};
use vocesc_core::{Model, ModelError, SourceLocation};

use crate::bracket::Derivation;
use crate::normal::{same, Poly};

/// How one pinned equation compares with the derivation.
#[derive(Clone, Debug, PartialEq)]
pub enum PinVerdict {
    /// Equal by the normal form.
    Equal,
    /// Not equal: expected − derived, simplified.
    Differs {
        /// The difference, printed in the model syntax.
        difference: String,
    },
    /// The derivation has no such expression to compare with, or the normal form could not
    /// decide; why.
    Undecided(String),
}

/// One pinned equation and its verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct Pin {
    /// `averaged`, `exact_average` or `ad<j>`.
    pub what: String,
    /// The state whose component is pinned.
    pub state: String,
    /// Where the expression is written.
    pub location: SourceLocation,
    /// The expression as written.
    pub expected: String,
    /// The derived expression, printed.
    pub derived: String,
    /// The verdict.
    pub verdict: PinVerdict,
}

impl Pin {
    /// Whether the pin agrees.
    pub fn ok(&self) -> bool {
        self.verdict == PinVerdict::Equal
    }

    /// The pin's failure in one line, located: `file:line: averaged.u_hat: …`.
    pub fn failure(&self) -> Option<String> {
        let at = format!(
            "{}:{}: [verify.expect.{}] {}",
            self.location.file, self.location.line, self.what, self.state
        );
        match &self.verdict {
            PinVerdict::Equal => None,
            PinVerdict::Differs { difference } => Some(format!(
                "{at} differs from the derivation: expected − derived = {difference} (derived: \
                 {})",
                self.derived
            )),
            PinVerdict::Undecided(why) => Some(format!("{at} cannot be compared: {why}")),
        }
    }
}

/// A located error in a pin (exit 2): at the pin's expression, `offset` bytes into it.
fn located(at: &SourceLocation, offset: usize, message: String) -> Box<ModelError> {
    let mut location = at.clone();
    // The value's location is its opening quote: the expression starts one column later.
    location.column += 1 + offset;
    location.width = 1;
    Box::new(ModelError { location, message })
}

/// The derived components of `what`, one per state, or why there are none.
fn derived(derivation: &Derivation, what: &str, dim: usize) -> Result<Vec<Expr>, String> {
    match what {
        "averaged" => Ok(derivation.averaged.clone()),
        "exact_average" => match &derivation.exact {
            Ok(e) if e.is_closed() => Ok(e.closed.clone()),
            Ok(_) => Err(
                "the exact average has terms averaged numerically (no closed form), \
                          so it cannot be pinned as an expression"
                    .into(),
            ),
            Err(e) => Err(format!("the exact average could not be formed: {e}")),
        },
        _ => {
            let j: usize = what[2..]
                .parse()
                .map_err(|_| format!("no bracket `{what}`"))?;
            if j == 0 {
                return Err("brackets start at ad1".into());
            }
            match derivation.orders.iter().find(|o| o.j == j) {
                Some(o) => Ok(o.exprs.clone()),
                // Past the order where the series vanished, every bracket is 0.
                None if derivation.vanishing.is_some_and(|v| v < j) => {
                    Ok(vec![Expr::Num(0.0); dim])
                }
                None => Err(format!(
                    "ad^{j} Z was not derived (the derivation stopped at order {})",
                    derivation.orders.len()
                )),
            }
        }
    }
}

/// Compare every pin of `model`'s `[verify]` section with `derivation`. A pin that does not
/// parse, names an unknown symbol or an unknown state is bad input (a located error).
pub fn check(model: &Model, derivation: &Derivation) -> Result<Vec<Pin>, Box<ModelError>> {
    let states = model.state_names();
    let mut names: Vec<String> = model.parameters.iter().map(|p| p.name.clone()).collect();
    names.extend(states.iter().cloned());
    names.push("pi".into());
    let mut out = Vec::new();
    let tables = model.verify.as_ref().map_or(&[][..], |v| &v.pins[..]);
    for table in tables {
        let what = &table.what.value;
        let components = derived(derivation, what, states.len());
        for (state, text) in &table.pins {
            let Some(i) = states.iter().position(|s| *s == state.value) else {
                return Err(Box::new(ModelError {
                    location: state.location.clone(),
                    message: format!(
                        "[verify.expect.{what}] pins `{}`, which is not a state; the states are {}",
                        state.value,
                        states.join(", ")
                    ),
                }));
            };
            let parsed = parse(&text.value).map_err(|e| {
                located(
                    &text.location,
                    e.span.start,
                    format!("[verify.expect.{what}] {}: {e}", state.value),
                )
            })?;
            if let Some((name, span)) = parsed.symbols.iter().find(|(n, _)| !names.contains(n)) {
                return Err(located(
                    &text.location,
                    span.start,
                    format!(
                        "[verify.expect.{what}] {}: unknown name `{name}`; expected a parameter \
                         (the gains are c1…, a1…, k), a state or pi",
                        state.value
                    ),
                ));
            }
            let (derived_text, verdict) = match &components {
                Err(why) => (String::new(), PinVerdict::Undecided(why.clone())),
                Ok(c) => {
                    let d = &c[i];
                    let verdict = match same(&parsed.expr, d) {
                        Ok(true) => PinVerdict::Equal,
                        Ok(false) => PinVerdict::Differs {
                            difference: match Poly::from_expr(&sub(parsed.expr.clone(), d.clone()))
                            {
                                Ok(p) => p.to_factored_expr().to_string(),
                                Err(_) => sub(parsed.expr.clone(), d.clone()).to_string(),
                            },
                        },
                        Err(why) => PinVerdict::Undecided(format!(
                            "the exact normal form does not decide this equality ({why:?})"
                        )),
                    };
                    let printed = Poly::from_expr(d)
                        .map(|p| p.to_factored_expr().to_string())
                        .unwrap_or_else(|_| d.to_string());
                    (printed, verdict)
                }
            };
            out.push(Pin {
                what: what.clone(),
                state: state.value.clone(),
                location: text.location.clone(),
                expected: text.value.clone(),
                derived: derived_text,
                verdict,
            });
        }
    }
    Ok(out)
}
