//! Symbolic differentiation.

use crate::expr::ast::{BinOp, Expr, Func};
use crate::expr::simplify::{add, call, div, mul, neg, pow, sub};

impl Expr {
    /// Structural derivative d/d(var), with light simplification (0 and 1
    /// folding, constant folding of pure-number subtrees) so results stay
    /// small. A subtree that does not mention `var` differentiates to exactly
    /// `Num(0.0)`; `pi` is a constant unless `var` is `"pi"`.
    ///
    /// Recursion depth equals the tree depth, so this is safe on parsed input.
    pub fn diff(&self, var: &str) -> Expr {
        if !self.depends_on(var) {
            return Expr::Num(0.0);
        }
        match self {
            Expr::Num(_) => Expr::Num(0.0),
            Expr::Sym(s) => Expr::Num(if s == var { 1.0 } else { 0.0 }),
            Expr::Neg(a) => neg(a.diff(var)),
            Expr::Call(f, u) => {
                let du = u.diff(var);
                let u = || (**u).clone();
                let two = || Expr::Num(2.0);
                let one = || Expr::Num(1.0);
                match f {
                    Func::Sin => mul(call(Func::Cos, u()), du),
                    Func::Cos => mul(neg(call(Func::Sin, u())), du),
                    Func::Tan => div(du, pow(call(Func::Cos, u()), two())),
                    Func::Exp => mul(call(Func::Exp, u()), du),
                    Func::Ln => div(du, u()),
                    Func::Sqrt => div(du, mul(two(), call(Func::Sqrt, u()))),
                    // Almost everywhere: |u|' = sign(u) u', sign' = 0.
                    Func::Abs => mul(call(Func::Sign, u()), du),
                    Func::Sign => Expr::Num(0.0),
                    Func::Tanh => mul(sub(one(), pow(call(Func::Tanh, u()), two())), du),
                    Func::Cosh => mul(call(Func::Sinh, u()), du),
                    Func::Sinh => mul(call(Func::Cosh, u()), du),
                    Func::Atan => div(du, add(one(), pow(u(), two()))),
                    Func::Asin => div(du, call(Func::Sqrt, sub(one(), pow(u(), two())))),
                    // Almost everywhere: 1 inside (−1, 1), 0 outside.
                    Func::Sat => mul(
                        div(
                            sub(
                                call(Func::Sign, add(u(), one())),
                                call(Func::Sign, sub(u(), one())),
                            ),
                            two(),
                        ),
                        du,
                    ),
                    Func::BesselJ0 => mul(neg(call(Func::BesselJ1, u())), du),
                    // J₁' = J₀ − J₁/u (undefined as written at u = 0, where the limit is ½).
                    Func::BesselJ1 => mul(
                        sub(
                            call(Func::BesselJ0, u()),
                            div(call(Func::BesselJ1, u()), u()),
                        ),
                        du,
                    ),
                }
            }
            Expr::Bin(op, a, b) => {
                let (u, v) = (&**a, &**b);
                match op {
                    BinOp::Add => add(u.diff(var), v.diff(var)),
                    BinOp::Sub => sub(u.diff(var), v.diff(var)),
                    BinOp::Mul => add(mul(u.diff(var), v.clone()), mul(u.clone(), v.diff(var))),
                    BinOp::Div if !v.depends_on(var) => div(u.diff(var), v.clone()),
                    BinOp::Div => div(
                        sub(mul(u.diff(var), v.clone()), mul(u.clone(), v.diff(var))),
                        pow(v.clone(), Expr::Num(2.0)),
                    ),
                    BinOp::Pow => diff_pow(u, v, var),
                }
            }
        }
    }
}

/// d(u^v): power rule when the exponent is free of `var`, exponential rule
/// when the base is, general rule otherwise.
fn diff_pow(u: &Expr, v: &Expr, var: &str) -> Expr {
    let u_dep = u.depends_on(var);
    let v_dep = v.depends_on(var);
    if !v_dep {
        // Simplify first so that a literal like `-2` (parsed as `Neg(2)`)
        // counts as a number and `c - 1` folds.
        let c = v.simplify();
        let lowered = match c {
            Expr::Num(c) => Expr::Num(c - 1.0),
            _ => sub(c.clone(), Expr::Num(1.0)),
        };
        return mul(mul(c, pow(u.clone(), lowered)), u.diff(var));
    }
    let this = pow(u.clone(), v.clone());
    let ln_u = call(Func::Ln, u.clone());
    if !u_dep {
        return mul(mul(this, ln_u), v.diff(var));
    }
    mul(
        this,
        add(
            mul(v.diff(var), ln_u),
            div(mul(v.clone(), u.diff(var)), u.clone()),
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::parse::parse;

    fn p(src: &str) -> Expr {
        parse(src).unwrap().expr
    }

    fn eval_at(e: &Expr, vars: &[(&str, f64)]) -> f64 {
        e.eval(&|s| vars.iter().find(|(n, _)| *n == s).map(|(_, v)| *v))
            .unwrap()
    }

    /// Compare d/d(var) at `point` against a central finite difference.
    fn check(src: &str, var: &str, point: &[(&str, f64)]) {
        let e = p(src);
        let d = e.diff(var);
        let exact = eval_at(&d, point);
        let x0 = point.iter().find(|(n, _)| *n == var).unwrap().1;
        let h = 1e-5 * x0.abs().max(1.0);
        let at = |x: f64| {
            let moved: Vec<(&str, f64)> = point
                .iter()
                .map(|&(n, v)| (n, if n == var { x } else { v }))
                .collect();
            eval_at(&e, &moved)
        };
        let fd = (at(x0 + h) - at(x0 - h)) / (2.0 * h);
        let tol = 1e-6 * exact.abs().max(1.0);
        assert!(
            (fd - exact).abs() <= tol,
            "d/d{var} {src} = {d} at {point:?}: exact {exact}, fd {fd}"
        );
    }

    use crate::test_rng::Rng;

    #[test]
    fn every_function_against_finite_differences() {
        let mut rng = Rng::new(7);
        for f in Func::ALL {
            // An inner function of x and y keeps the chain rule in play; it
            // stays in (0.25, 1.3), inside every function's smooth domain; asin and sat get half
            // of it, inside (−1, 1).
            let scale = if matches!(f, Func::Asin | Func::Sat) {
                0.5
            } else {
                1.0
            };
            let src = format!("{}({scale}*(0.5*x + 0.2*y^2 + 0.1*x*y))", f.name());
            for _ in 0..20 {
                let point = [("x", rng.range(0.5, 1.5)), ("y", rng.range(0.1, 1.0))];
                check(&src, "x", &point);
                check(&src, "y", &point);
            }
        }
    }

    #[test]
    fn abs_and_sign_away_from_zero() {
        for x in [-1.7, -0.3, 0.4, 2.5] {
            check("abs(x^3 - x)", "x", &[("x", x)]);
            check("sign(x)*x^2", "x", &[("x", x)]);
        }
    }

    #[test]
    fn powers_against_finite_differences() {
        let mut rng = Rng::new(11);
        for src in [
            "x^y",
            "2^x",
            "x^x",
            "x^3",
            "x^-2",
            "x^0.5",
            "x^(y+1)",
            "(x*y)^pi",
            "pi^(x*y)",
            "x/y",
            "(x+1)/(y^2+x)",
            "-x*y - x/3",
            "exp(-x^2)/sqrt(y)",
        ] {
            for _ in 0..20 {
                let point = [("x", rng.range(0.3, 2.0)), ("y", rng.range(0.3, 2.0))];
                check(src, "x", &point);
                check(src, "y", &point);
            }
        }
    }

    #[test]
    fn examples_against_finite_differences() {
        let mut rng = Rng::new(3);
        let cases: [(&str, &[&str]); 3] = [
            (
                "-(alpha/m)*x - (beta/m)*x_dot",
                &["x", "x_dot", "alpha", "m"],
            ),
            (
                "(g/L)*sin(theta) - beta/(m*L)*theta_dot^3",
                &["theta", "theta_dot", "L", "beta"],
            ),
            (
                "-k_d1*abs(phi_dot)*z_dot + g - k_L*phi_dot^2",
                &["phi_dot", "z_dot", "k_L", "g"],
            ),
        ];
        for (src, vars) in cases {
            let syms = p(src).symbols();
            for _ in 0..20 {
                let point: Vec<(&str, f64)> = syms
                    .iter()
                    .map(|s| {
                        (
                            s.as_str(),
                            rng.range(0.2, 3.0) * if rng.unit() < 0.5 { -1.0 } else { 1.0 },
                        )
                    })
                    .map(|(s, v)| {
                        if s == "m" || s == "L" {
                            (s, v.abs())
                        } else {
                            (s, v)
                        }
                    })
                    .collect();
                for var in vars {
                    check(src, var, &point);
                }
            }
        }
    }

    #[test]
    fn independent_expression_has_exact_zero_derivative() {
        for src in ["y*sin(z) + 3", "pi", "2^y", "abs(y)/ln(z)", "7"] {
            match p(src).diff("x") {
                Expr::Num(v) => assert_eq!(v.to_bits(), 0.0f64.to_bits(), "{src}"),
                other => panic!("{src}: {other}"),
            }
        }
    }

    #[test]
    fn derivatives_are_small() {
        let cases = [
            ("x", "1"),
            ("sin(x)", "cos(x)"),
            ("cos(x)", "-sin(x)"),
            ("3*x", "3"),
            ("x^2", "2*x"),
            ("x^3", "3*x^2"),
            ("x^-2", "-2*x^-3"),
            ("x^a", "a*x^(a - 1)"),
            ("tan(x)", "1/cos(x)^2"),
            ("ln(x)", "1/x"),
            ("sqrt(x)", "1/(2*sqrt(x))"),
            ("abs(x)", "sign(x)"),
            ("sign(x)", "0"),
            ("tanh(x)", "1 - tanh(x)^2"),
            ("atan(x)", "1/(1 + x^2)"),
            ("exp(2*x)", "exp(2*x)*2"),
            ("2^x", "2^x*0.6931471805599453"),
            ("2^(x*y)", "2^(x*y)*0.6931471805599453*y"),
            ("-(alpha/m)*x - (beta/m)*x_dot", "-(alpha/m)"),
        ];
        for (src, want) in cases {
            assert_eq!(p(src).diff("x").to_string(), want, "{src}");
        }
    }
}
