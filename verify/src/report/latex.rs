//! Expressions as LaTeX (`--latex`).

use vocesc_core::expr::{BinOp, Expr, Func};

const GREEK: [&str; 24] = [
    "alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota", "kappa",
    "lambda", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "upsilon", "phi", "chi", "psi",
    "omega", "Omega",
];

fn base_name(s: &str) -> String {
    if GREEK.contains(&s) {
        format!("\\{s}")
    } else if s.chars().count() == 1 {
        s.to_string()
    } else {
        format!("\\mathrm{{{s}}}")
    }
}

/// A model name as LaTeX: `x_dot` → `\dot{x}`, `u_hat` → `\hat{u}`, `k_d1` → `k_{d1}`,
/// `theta_desired` → `\theta_{\mathrm{desired}}`.
pub fn name(s: &str) -> String {
    if let Some(base) = s.strip_suffix("_dot") {
        return format!("\\dot{{{}}}", name(base));
    }
    if let Some(base) = s.strip_suffix("_hat") {
        return format!("\\hat{{{}}}", name(base));
    }
    match s.split_once('_') {
        Some((h, t)) if !h.is_empty() && !t.is_empty() => {
            let sub = if t.chars().count() <= 2 {
                t.replace('_', "")
            } else {
                format!("\\mathrm{{{}}}", t.replace('_', "\\_"))
            };
            format!("{}_{{{sub}}}", base_name(h))
        }
        _ => base_name(&s.replace('_', "\\_")),
    }
}

fn number(v: f64) -> String {
    let text = format!("{v}");
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) {
        let sci = format!("{v:e}");
        if let Some((m, e)) = sci.split_once('e') {
            return if m == "1" {
                format!("10^{{{e}}}")
            } else {
                format!("{m} \\times 10^{{{e}}}")
            };
        }
    }
    text
}

const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const PREFIX: u8 = 3;
const POWER: u8 = 4;
const ATOM: u8 = 5;

fn prec(e: &Expr) -> u8 {
    match e {
        Expr::Num(v) if *v < 0.0 => PREFIX,
        Expr::Num(_) | Expr::Sym(_) | Expr::Call(..) => ATOM,
        Expr::Neg(_) => PREFIX,
        Expr::Bin(BinOp::Add | BinOp::Sub, ..) => SUM,
        Expr::Bin(BinOp::Mul, ..) => PRODUCT,
        // A fraction is typeset as a block.
        Expr::Bin(BinOp::Div, ..) => ATOM,
        Expr::Bin(BinOp::Pow, ..) => POWER,
    }
}

fn group(e: &Expr, parens: bool) -> String {
    if parens {
        format!("\\left({}\\right)", latex(e))
    } else {
        latex(e)
    }
}

fn starts_with_digit(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_digit())
}

/// `e` as LaTeX math.
pub fn latex(e: &Expr) -> String {
    match e {
        Expr::Num(v) => number(*v),
        Expr::Sym(s) => name(s),
        Expr::Neg(a) => format!("-{}", group(a, prec(a) == SUM || prec(a) == PREFIX)),
        Expr::Call(f, a) => match f {
            Func::Abs => format!("\\left|{}\\right|", latex(a)),
            Func::Sqrt => format!("\\sqrt{{{}}}", latex(a)),
            Func::Exp => format!("e^{{{}}}", latex(a)),
            Func::Sign => format!("\\operatorname{{sign}}\\left({}\\right)", latex(a)),
            Func::Atan => format!("\\arctan\\left({}\\right)", latex(a)),
            Func::Asin => format!("\\arcsin\\left({}\\right)", latex(a)),
            Func::Sat => format!("\\operatorname{{sat}}\\left({}\\right)", latex(a)),
            Func::BesselJ0 => format!("J_0\\left({}\\right)", latex(a)),
            Func::BesselJ1 => format!("J_1\\left({}\\right)", latex(a)),
            f => format!("\\{}\\left({}\\right)", f.name(), latex(a)),
        },
        Expr::Bin(op, a, b) => match op {
            BinOp::Add => format!("{} + {}", latex(a), group(b, prec(b) == PREFIX)),
            BinOp::Sub => format!(
                "{} - {}",
                latex(a),
                group(b, prec(b) <= SUM || prec(b) == PREFIX)
            ),
            BinOp::Mul => {
                let l = group(a, prec(a) < PRODUCT);
                let r = group(b, prec(b) <= SUM || prec(b) == PREFIX);
                let sep = if starts_with_digit(&r) {
                    " \\cdot "
                } else {
                    "\\,"
                };
                format!("{l}{sep}{r}")
            }
            BinOp::Div => format!("\\frac{{{}}}{{{}}}", latex(a), latex(b)),
            BinOp::Pow => format!("{}^{{{}}}", group(a, prec(a) < ATOM), latex(b)),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vocesc_core::expr::parse;

    fn tex(src: &str) -> String {
        latex(&parse(src).unwrap().expr)
    }

    #[test]
    fn names() {
        assert_eq!(name("theta_dot"), "\\dot{\\theta}");
        assert_eq!(name("u_hat"), "\\hat{u}");
        assert_eq!(name("k_d1"), "k_{d1}");
        assert_eq!(name("x_desired"), "x_{\\mathrm{desired}}");
        assert_eq!(name("beta"), "\\beta");
    }

    #[test]
    fn expressions() {
        assert_eq!(tex("-(alpha/m)*x"), "-\\frac{\\alpha}{m}\\,x");
        assert_eq!(tex("(x - 1)^2"), "\\left(x - 1\\right)^{2}");
        assert_eq!(tex("k*abs(phi_dot)"), "k\\,\\left|\\dot{\\phi}\\right|");
        assert_eq!(tex("2*x*3"), "2\\,x \\cdot 3");
        assert_eq!(tex("5.322e-13*a"), "5.322 \\times 10^{-13}\\,a");
    }
}
