//! The two slaves behind the generic instance: what is computed from the values (outputs, a
//! step, output derivatives) and the caches rebuilt after the values change.

pub mod esc;
pub mod plant;

use crate::state::CallError;
use crate::variables::Table;

/// The values of an instance as a slave sees them: the Reals by value reference followed by the
/// slave's internal slots (input slopes, their anchor time), and the Integers.
pub struct Values<'a> {
    /// The variable table.
    pub table: &'a Table,
    /// Reals, then [`Slave::internal`] internal slots.
    pub reals: &'a mut [f64],
    /// Integers by value reference.
    pub ints: &'a [i32],
}

/// How a step ended that did not fail outright.
#[derive(Clone, Debug, PartialEq)]
pub enum Stepped {
    /// The values are those at t0 + h.
    Done,
    /// The step cannot be taken to tolerance; the values are still those at t0 (fmi2Discard,
    /// fmi2LastSuccessfulTime = t0).
    Discarded {
        /// Why, for the log.
        why: String,
        /// Whether no shorter step would help either (fmi2Terminated).
        terminate: bool,
    },
}

/// One kind of FMU.
pub trait Slave {
    /// Number of internal Real slots after the table's.
    fn internal(&self, table: &Table) -> usize;

    /// Drop the caches (the values were replaced: parameters set, state restored, reset).
    fn invalidate(&mut self);

    /// Before the first step (`before_steps`): put the state at its start values; then compute
    /// the outputs at time `t`.
    fn refresh(&mut self, v: Values<'_>, t: f64, before_steps: bool) -> Result<(), CallError>;

    /// Advance from t0 over h and compute the outputs at t0 + h; or leave every value as it
    /// was and say why the step cannot be taken ([`Stepped::Discarded`]).
    fn step(&mut self, v: Values<'_>, t0: f64, h: f64) -> Result<Stepped, CallError>;

    /// Re-express the input polynomials at time t (values at t, same slopes).
    fn reanchor_inputs(&self, v: Values<'_>, t: f64);

    /// The internal slot holding the slope of the Real input `vr`.
    fn slope_slot(&self, table: &Table, vr: u32) -> usize;

    /// The first derivative of the Real output (or state) `vr` at time t.
    fn output_derivative(&mut self, v: Values<'_>, t: f64, vr: usize) -> Result<f64, CallError>;

    /// The partial derivatives ∂unknown_i/∂known_j at time t, row-major into `out`
    /// (`unknowns.len()` × `knowns.len()`). Unknowns are outputs and state derivatives, knowns
    /// inputs and states (value references, checked by the caller).
    fn jacobian(
        &mut self,
        v: Values<'_>,
        t: f64,
        unknowns: &[usize],
        knowns: &[usize],
        out: &mut [f64],
    ) -> Result<(), CallError>;
}
