//! The ESC controller's variables: their value references (Reals, in this order) and their
//! declarations, built from the model file's gains, initial û and units.

use vocesc_core::Model;

use super::{coord_units, Causality, Var};
use crate::units::{expr_dim, inverse, unit_string};

/// J, the measured objective (input).
pub const J: usize = 0;
/// `u[i]` (output), i = 0..n-1.
pub fn u(i: usize) -> usize {
    1 + i
}
/// û (output).
pub fn u_hat(n: usize) -> usize {
    1 + n
}
/// Learning rate k.
pub fn k(n: usize) -> usize {
    2 + n
}
/// Dither frequency ω.
pub fn omega(n: usize) -> usize {
    3 + n
}
/// `c[i]`.
pub fn c(n: usize, i: usize) -> usize {
    4 + n + i
}
/// `a[i]`.
pub fn a(n: usize, i: usize) -> usize {
    4 + 2 * n + i
}
/// û(start).
pub fn u_hat_start(n: usize) -> usize {
    4 + 3 * n
}
/// dû/dt = k·J·d(t) (local, the derivative of the state û).
pub fn der_u_hat(n: usize) -> usize {
    5 + 3 * n
}
/// Number of Real variables.
pub fn count(n: usize) -> usize {
    6 + 3 * n
}

/// The ESC's Real variables in value-reference order, with their dependencies.
pub(super) fn variables(model: &Model) -> Vec<Var> {
    let n = model.n();
    let mut vars = signals(model);
    vars.extend(gains(model));
    vars.push(learning_law(model));
    dependencies(&mut vars, n);
    vars
}

/// J (input), u[i] and û (outputs).
fn signals(model: &Model) -> Vec<Var> {
    use Causality::*;
    let n = model.n();
    let j_unit = expr_dim(&model.j, model).map(|d| unit_string(&d));
    let mut vars = vec![Var::real("J", J, Input, 0.0, "measured objective J").with_unit(j_unit)];
    for i in 0..n {
        vars.push(
            Var::real(
                format!("u[{}]", i + 1),
                u(i),
                Output,
                0.0,
                &format!(
                    "control force on {} (an acceleration): c*u_hat + a*omega*cos(omega*t)",
                    model.coordinates[i]
                ),
            )
            .with_unit(coord_units(model, i).a),
        );
    }
    // û is a pure number: c carries the force's unit (u = c·û + a·d).
    vars.push(
        Var::real(
            "u_hat",
            u_hat(n),
            Output,
            0.0,
            "ESC estimate u_hat (a pure number: c carries the force's unit)",
        )
        .with_unit(Some("1".into())),
    );
    vars
}

/// The parameters: k, ω, c[i], a[i], û(start).
fn gains(model: &Model) -> Vec<Var> {
    use Causality::*;
    let n = model.n();
    let t_unit = &model.units.time;
    let k_unit = expr_dim(&model.j, model).map(|d| unit_string(&inverse(&d)));
    let mut vars = vec![Var::real(
        "k",
        k(n),
        Parameter,
        model.gains.k.value,
        "learning rate (unit 1/[J]: du_hat/dt = k*J*omega*cos(omega*t))",
    )
    .with_unit(k_unit)];
    let mut frequency = Var::real(
        "omega",
        omega(n),
        Parameter,
        model.gains.omega.value,
        "dither frequency; must be > 0 (min is the smallest positive normal double)",
    )
    .with_unit(Some(format!("rad/{t_unit}")));
    frequency.min = Some(f64::MIN_POSITIVE);
    vars.push(frequency);
    for (i, ci) in model.gains.c_values().iter().enumerate() {
        vars.push(
            Var::real(
                format!("c[{}]", i + 1),
                c(n, i),
                Parameter,
                *ci,
                "gain of u_hat (the unit of the force u[i])",
            )
            .with_unit(coord_units(model, i).a),
        );
    }
    for (i, ai) in model.gains.a_values().iter().enumerate() {
        // a*omega is an acceleration, so a is a velocity (rad is dimensionless).
        vars.push(
            Var::real(
                format!("a[{}]", i + 1),
                a(n, i),
                Parameter,
                *ai,
                "dither amplitude (a*omega is the dither's acceleration)",
            )
            .with_unit(coord_units(model, i).v),
        );
    }
    vars.push(
        Var::real(
            "u_hat_start",
            u_hat_start(n),
            Parameter,
            model.initial.u_hat,
            "initial u_hat",
        )
        .with_unit(Some("1".into())),
    );
    vars
}

/// dû/dt = k·J·d(t) (eq. 3), the derivative of the state û: it depends on J only at a
/// communication point.
fn learning_law(model: &Model) -> Var {
    let n = model.n();
    let mut der = Var::real(
        "der(u_hat)",
        der_u_hat(n),
        Causality::Local,
        0.0,
        "dû/dt = k*J*omega*cos(omega*t), the learning law",
    )
    .with_unit(Some(format!("1/{}", model.units.time)));
    der.derivative = Some(u_hat(n));
    der.deps = vec![J];
    der.initial_deps = vec![J, k(n), omega(n)];
    der
}

/// What the outputs depend on. Initial values: u[i] from c[i], a[i], ω, û(start); û from
/// û(start). At a communication point u_i = c_i·û + a_i·d(t) and û depend on û only.
fn dependencies(vars: &mut [Var], n: usize) {
    for i in 0..n {
        vars[u(i)].initial_deps = vec![omega(n), c(n, i), a(n, i), u_hat_start(n)];
        vars[u(i)].deps = vec![u_hat(n)];
    }
    vars[u_hat(n)].initial_deps = vec![u_hat_start(n)];
    vars[u_hat(n)].deps = vec![u_hat(n)];
}
