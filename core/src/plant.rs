//! The plant of a model file, compiled once: q̈ = f(q, q̇) + u, the objective J(q) and its
//! gradient ∇J(q) (paper eq. 2 and assumption A3), with every parameter resolved to a number.
//!
//! Every consumer evaluates the plant through this type: the simulator's closed loop
//! ([`crate::esc::ClosedLoop`]), the averaged systems, the baselines, the plant FMU (which sets
//! its own parameter values) and verify's numerical checks. Inputs are named: f takes
//! (q, q̇) in the order of [`Model::f_inputs`], J and ∇J take q.

use crate::error::{Error, Result};
use crate::expr::{BinOp, Expr, Func, Tape};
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
    /// The kink arguments of f along the dither path ([`velocity_kinks`]) over (q, q̇).
    kinks: Tape,
    kink_count: usize,
    /// The kink arguments, then the soft ones ([`velocity_soft_kinks`]), over (q, q̇): where
    /// the phase is split.
    breaks: Tape,
    /// ∂g/∂q̇_i of each of those arguments g (row-major: argument, then velocity).
    break_slopes: Tape,
    /// Per argument of `breaks`: whether it is affine in the velocities (then it is monotone
    /// along the folded dither path v + A·sin φ, φ ∈ [−π/2, π/2]).
    break_monotone: Vec<bool>,
    soft_count: usize,
    /// The degree of f as a polynomial in the velocities (None: not a polynomial in them).
    velocity_degree: Option<u32>,
    /// The expressions of f and of ∇J, for systems that compile their own tapes from them (the
    /// averaged field's one tape, [`crate::average::QuadratureAverage`]).
    f_exprs: Vec<Expr>,
    grad_j_exprs: Vec<Expr>,
}

/// The arguments g of f's kinks that a velocity dither can cross: every `abs(g)` and `sign(g)`
/// whose g depends on a velocity, and `g − 1`, `g + 1` for every such `sat(g)`; each once.
/// f is smooth in the velocities away from the zeros of these.
pub fn velocity_kinks(f: &[Expr], velocities: &[String]) -> Vec<Expr> {
    fn walk(e: &Expr, vel: &[String], out: &mut Vec<Expr>) {
        match e {
            Expr::Num(_) | Expr::Sym(_) => {}
            Expr::Neg(a) => walk(a, vel, out),
            Expr::Bin(_, a, b) => {
                walk(a, vel, out);
                walk(b, vel, out);
            }
            Expr::Call(func, a) => {
                walk(a, vel, out);
                if !vel.iter().any(|v| a.depends_on(v)) {
                    return;
                }
                let mut push = |g: Expr| {
                    if !out.contains(&g) {
                        out.push(g);
                    }
                };
                match func {
                    Func::Abs | Func::Sign => push((**a).clone()),
                    Func::Sat => {
                        push(crate::expr::sub((**a).clone(), Expr::Num(1.0)));
                        push(crate::expr::add((**a).clone(), Expr::Num(1.0)));
                    }
                    _ => {}
                }
            }
        }
    }
    let mut out = Vec::new();
    for e in f {
        walk(e, velocities, &mut out);
    }
    out
}

/// The arguments of f's steep smooth terms along the dither path ("soft kinks"): for every call
/// of a function other than abs/sign/sat whose argument g depends on a velocity (tanh, atan, exp,
/// sin, …), g itself and the base b of every power b^p inside g that depends on a velocity (the
/// centre v/v_s of exp(−(v/v_s)²)); the denominator of a quotient and the base of a power with a
/// non-integer or negative exponent, when they depend on a velocity. Each once. f is a polynomial
/// in the velocities (away from the kinks of [`velocity_kinks`]) exactly when this is empty.
pub fn velocity_soft_kinks(f: &[Expr], velocities: &[String]) -> Vec<Expr> {
    fn dep(e: &Expr, vel: &[String]) -> bool {
        vel.iter().any(|v| e.depends_on(v))
    }
    fn push(g: &Expr, out: &mut Vec<Expr>) {
        if !out.contains(g) {
            out.push(g.clone());
        }
    }
    fn bases(e: &Expr, vel: &[String], out: &mut Vec<Expr>) {
        match e {
            Expr::Num(_) | Expr::Sym(_) => {}
            Expr::Neg(a) | Expr::Call(_, a) => bases(a, vel, out),
            Expr::Bin(op, a, b) => {
                if *op == BinOp::Pow && dep(a, vel) {
                    push(a, out);
                }
                bases(a, vel, out);
                bases(b, vel, out);
            }
        }
    }
    fn walk(e: &Expr, vel: &[String], out: &mut Vec<Expr>) {
        match e {
            Expr::Num(_) | Expr::Sym(_) => {}
            Expr::Neg(a) => walk(a, vel, out),
            Expr::Bin(op, a, b) => {
                walk(a, vel, out);
                walk(b, vel, out);
                let integer_power = matches!(**b, Expr::Num(p) if p >= 0.0 && p.fract() == 0.0);
                match op {
                    BinOp::Div if dep(b, vel) => push(b, out),
                    BinOp::Pow if dep(b, vel) => {
                        push(b, out);
                        if dep(a, vel) {
                            push(a, out);
                        }
                    }
                    BinOp::Pow if dep(a, vel) && !integer_power => push(a, out),
                    _ => {}
                }
            }
            Expr::Call(func, a) => {
                walk(a, vel, out);
                if !dep(a, vel) || matches!(func, Func::Abs | Func::Sign | Func::Sat) {
                    return;
                }
                push(a, out);
                bases(a, vel, out);
            }
        }
    }
    let mut out = Vec::new();
    for e in f {
        walk(e, velocities, &mut out);
    }
    out
}

/// Whether `g` is affine in the `velocities` (each ∂g/∂v is free of them): then g(q, v + A·sin φ)
/// is monotone in φ on [−π/2, π/2] and changes sign there at most once.
pub fn affine_in(g: &Expr, velocities: &[String]) -> bool {
    velocities.iter().all(|v| {
        let d = g.diff(v);
        !velocities.iter().any(|w| d.depends_on(w))
    })
}

/// The degree of `e` as a polynomial in the `velocities`, None when it is not one (a velocity
/// inside a function, a denominator or a non-integer power).
pub fn velocity_degree(e: &Expr, velocities: &[String]) -> Option<u32> {
    let dep = |e: &Expr| velocities.iter().any(|v| e.depends_on(v));
    if !dep(e) {
        return Some(0);
    }
    match e {
        Expr::Num(_) => Some(0),
        Expr::Sym(_) => Some(1),
        Expr::Neg(a) => velocity_degree(a, velocities),
        Expr::Bin(op, a, b) => {
            let (da, db) = (
                velocity_degree(a, velocities),
                velocity_degree(b, velocities),
            );
            match op {
                BinOp::Add | BinOp::Sub => Some(da?.max(db?)),
                BinOp::Mul => da?.checked_add(db?),
                BinOp::Div if !dep(b) => da,
                BinOp::Pow => match **b {
                    Expr::Num(p) if p >= 0.0 && p.fract() == 0.0 && p <= 1e6 => {
                        da?.checked_mul(p as u32)
                    }
                    _ => None,
                },
                _ => None,
            }
        }
        Expr::Call(..) => None,
    }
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
        let velocities: Vec<String> = (0..model.n()).map(|i| model.velocity(i)).collect();
        let kinks = velocity_kinks(&model.f, &velocities);
        let soft = velocity_soft_kinks(&model.f, &velocities);
        let mut breaks = kinks.clone();
        breaks.extend(soft.iter().cloned());
        let slopes: Vec<Expr> = breaks
            .iter()
            .flat_map(|g| velocities.iter().map(|v| g.diff(v)))
            .collect();
        let velocity_degree = model
            .f
            .iter()
            .map(|e| velocity_degree(e, &velocities))
            .try_fold(0u32, |d, e| Some(d.max(e?)));
        let plant = Plant {
            n: model.n(),
            kinks: compile(&kinks, &state, "the kinks of f")?,
            kink_count: kinks.len(),
            break_slopes: compile(&slopes, &state, "the slopes of the kinks of f")?,
            break_monotone: breaks.iter().map(|g| affine_in(g, &velocities)).collect(),
            breaks: compile(&breaks, &state, "the kinks of f")?,
            soft_count: soft.len(),
            velocity_degree,
            fj: compile(&fj, &state, "f and J")?,
            f: compile(&model.f, &state, "f")?,
            j: compile(std::slice::from_ref(&model.j), &q, "J")?,
            grad_j: compile(&model.grad_j(), &q, "the gradient of J")?,
            f_exprs: model.f.clone(),
            grad_j_exprs: model.grad_j(),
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

    /// The expressions of f_1..f_n over (q, q̇).
    pub fn f_exprs(&self) -> &[Expr] {
        &self.f_exprs
    }

    /// The expressions of ∂J/∂q_1..∂J/∂q_n over q.
    pub fn grad_j_exprs(&self) -> &[Expr] {
        &self.grad_j_exprs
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

    /// f at `m` points at once ([`Tape::eval_batch`]): `x[i*m + j]` is state entry i at point j;
    /// f_i at point j goes to `out[i*m + j]`. The same bits as [`Plant::f`] at each point.
    pub fn f_batch(&mut self, m: usize, x: &[f64], out: &mut [f64]) {
        self.f.eval_batch(m, x, out);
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

    /// Number of kink arguments of f that a velocity dither can cross ([`velocity_kinks`]);
    /// 0 when f is smooth in the velocities.
    pub fn kink_count(&self) -> usize {
        self.kink_count
    }

    /// The kink arguments at x = (q, q̇), written into `out` (len [`Plant::kink_count`]): f is
    /// smooth in q̇ where none of them changes sign.
    #[inline]
    pub fn kinks(&mut self, x: &[f64], out: &mut [f64]) {
        self.kinks.eval(x, out);
    }

    /// Number of soft kink arguments of f ([`velocity_soft_kinks`]); 0 when f is a polynomial in
    /// the velocities away from its kinks.
    pub fn soft_kink_count(&self) -> usize {
        self.soft_count
    }

    /// The degree of f as a polynomial in the velocities, None when it is not one (a velocity
    /// inside any function, abs/sign/sat included, or in a denominator).
    pub fn velocity_degree(&self) -> Option<u32> {
        self.velocity_degree
    }

    /// Whether each break argument ([`Plant::breaks`]) is affine in the velocities, hence
    /// monotone along the folded dither path.
    pub fn break_monotone(&self) -> &[bool] {
        &self.break_monotone
    }

    /// The kink arguments, then the soft kink arguments, at x = (q, q̇) (len
    /// [`Plant::kink_count`] + [`Plant::soft_kink_count`]): where the phase mean is split.
    #[inline]
    pub fn breaks(&mut self, x: &[f64], out: &mut [f64]) {
        self.breaks.eval(x, out);
    }

    /// ∂g/∂q̇_i of each break argument g at x, row-major (argument, then velocity).
    #[inline]
    pub fn break_slopes(&mut self, x: &[f64], out: &mut [f64]) {
        self.break_slopes.eval(x, out);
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
    fn kinks_are_the_velocity_arguments_of_abs_sign_and_sat() {
        let p = |s: &str| crate::expr::parse(s).unwrap().expr;
        let vel = vec!["x_dot".to_string(), "y_dot".to_string()];
        let f = [
            p("-abs(x_dot)*x_dot - 0.5*sign(x_dot) + abs(x)"),
            p("sat(2*y_dot) + abs(x_dot)"),
        ];
        let got = velocity_kinks(&f, &vel);
        let want = [p("x_dot"), p("2*y_dot - 1"), p("2*y_dot + 1")];
        assert_eq!(got.len(), 3, "{got:?}");
        for (g, w) in got.iter().zip(&want) {
            for (a, b) in [(0.3, -0.7), (-1.1, 2.0)] {
                let env = |n: &str| match n {
                    "x_dot" => Some(a),
                    "y_dot" => Some(b),
                    _ => None,
                };
                assert_eq!(g.eval(&env), w.eval(&env));
            }
        }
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
