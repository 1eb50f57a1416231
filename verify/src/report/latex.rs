//! The derivation as a standalone LaTeX document (`--latex FILE`), in the paper's notation:
//! the drift 𝒵 and the dither field 𝒴̂ of eq. (3) as component lists, the brackets
//! ad^j_𝒴̂ 𝒵, and the averaged system ẋ̄ = … of eq. (x_bar_dot) over the barred state.
//!
//! Expressions come from the canonical printer ([`crate::canon`]): numbers, then parameters and
//! gains, then the state. Names follow the paper: `c1` → c_1, `k_d1` → k_{d1}, `x_dot` → ẋ,
//! `u_hat` → û, `phi` → φ, `x_desired` → x_{desired}. Long right-hand sides are broken across
//! lines inside `align*` (a term never is: the break points are the signs of a sum, also of a
//! long parenthesized sum, whose parentheses are then `\Bigl( … \Bigr)`); the widths are
//! estimated, and `verify/tests/it/latex.rs` compiles every shipped model's document with
//! pdflatex and fails on any overfull box.

use std::fmt::Write;

use vocesc_core::expr::{Expr, Func};

use crate::canon::{Factor, Printer, Sum, Term};
use crate::rational::Rational;
use crate::Verification;

const GREEK: [&str; 35] = [
    "alpha",
    "beta",
    "gamma",
    "delta",
    "epsilon",
    "varepsilon",
    "zeta",
    "eta",
    "theta",
    "vartheta",
    "iota",
    "kappa",
    "lambda",
    "mu",
    "nu",
    "xi",
    "pi",
    "rho",
    "sigma",
    "tau",
    "upsilon",
    "phi",
    "varphi",
    "chi",
    "psi",
    "omega",
    "Gamma",
    "Delta",
    "Theta",
    "Lambda",
    "Xi",
    "Pi",
    "Sigma",
    "Phi",
    "Omega",
];

/// Widest estimated line, in widths of a letter (the text block of the document is about 80).
const LINE: f64 = 58.0;

/// A parenthesized sum wider than this is broken across lines when its line is too long.
const WIDE_GROUP: f64 = 30.0;

/// LaTeX with its estimated width (letters).
#[derive(Clone, Debug, Default)]
struct Tex {
    s: String,
    w: f64,
}

impl Tex {
    fn new(s: impl Into<String>, w: f64) -> Tex {
        Tex { s: s.into(), w }
    }
    fn push(&mut self, o: &Tex) {
        self.s.push_str(&o.s);
        self.w += o.w;
    }
}

/// A base name: Greek letters as commands, one letter as is, a letter with trailing digits as a
/// subscript (`c1` → `c_{1}`), anything longer upright.
fn base(s: &str) -> (String, f64) {
    if GREEK.contains(&s) {
        return (format!("\\{s}"), 1.0);
    }
    let digits = s.len() - s.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    if digits > 0 && digits < s.len() {
        let (h, d) = s.split_at(s.len() - digits);
        let (b, w) = base(h);
        return (format!("{b}_{{{d}}}"), w + 0.7 * digits as f64);
    }
    if s.chars().count() == 1 {
        (s.to_string(), 1.0)
    } else {
        (format!("\\mathrm{{{s}}}"), s.len() as f64)
    }
}

fn name_tex(s: &str, bar: bool) -> Tex {
    if let Some(b) = s.strip_suffix("_dot") {
        let t = name_tex(b, bar);
        return Tex::new(format!("\\dot{{{}}}", t.s), t.w);
    }
    if let Some(b) = s.strip_suffix("_hat") {
        let t = name_tex(b, bar);
        return Tex::new(format!("\\hat{{{}}}", t.s), t.w);
    }
    let plain = match s.split_once('_') {
        Some((h, t)) if !h.is_empty() && !t.is_empty() => {
            let (b, w) = base(h);
            let t = t.replace('_', "");
            let (sub, sw) = if t.chars().count() <= 3 {
                (t.clone(), t.len() as f64)
            } else {
                (format!("\\mathrm{{{t}}}"), t.len() as f64)
            };
            Tex::new(format!("{b}_{{{sub}}}"), w + 0.7 * sw)
        }
        _ => {
            let (b, w) = base(&s.replace('_', ""));
            Tex::new(b, w)
        }
    };
    if bar {
        Tex::new(format!("\\bar{{{}}}", plain.s), plain.w)
    } else {
        plain
    }
}

/// A model name as LaTeX: `x_dot` → `\dot{x}`, `u_hat` → `\hat{u}`, `k_d1` → `k_{d1}`,
/// `c1` → `c_{1}`, `theta_desired` → `\theta_{\mathrm{desired}}`.
pub fn name(s: &str) -> String {
    name_tex(s, false).s
}

/// Renders canonical expressions; with `bar`, the state names are barred (the averaged system).
#[derive(Clone, Copy)]
struct Render<'a> {
    states: &'a [String],
    bar: bool,
    /// Inside a denominator: fractions are written `a/b` (no fraction inside a fraction).
    inline: bool,
}

fn number(v: f64) -> Tex {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) {
        let sci = format!("{v:e}");
        if let Some((m, e)) = sci.split_once('e') {
            return if m == "1" {
                Tex::new(format!("10^{{{e}}}"), 2.0 + 0.7 * e.len() as f64)
            } else {
                Tex::new(
                    format!("{m} \\times 10^{{{e}}}"),
                    m.len() as f64 + 4.0 + 0.7 * e.len() as f64,
                )
            };
        }
    }
    let t = format!("{v}");
    let w = t.len() as f64;
    Tex::new(t, w)
}

fn paren(t: &Tex) -> Tex {
    Tex::new(format!("\\left({}\\right)", t.s), t.w + 1.6)
}

impl Render<'_> {
    fn sym(&self, s: &str) -> Tex {
        name_tex(s, self.bar && self.states.iter().any(|n| n == s))
    }

    fn call(&self, f: Func, a: &Sum) -> Tex {
        let x = self.sum(a);
        let named = |n: &str, w: f64| Tex::new(format!("{n}{}", paren(&x).s), w + x.w + 1.6);
        match f {
            Func::Abs => Tex::new(format!("\\left|{}\\right|", x.s), x.w + 1.0),
            Func::Sqrt => Tex::new(format!("\\sqrt{{{}}}", x.s), x.w + 1.5),
            Func::Exp => Tex::new(format!("e^{{{}}}", x.s), 1.0 + 0.7 * x.w),
            Func::Sign => named("\\operatorname{sign}", 4.0),
            Func::Sat => named("\\operatorname{sat}", 3.0),
            Func::Atan => named("\\arctan", 6.0),
            Func::Asin => named("\\arcsin", 6.0),
            Func::BesselJ0 => named("J_0", 1.7),
            Func::BesselJ1 => named("J_1", 1.7),
            f => named(&format!("\\{}", f.name()), f.name().len() as f64),
        }
    }

    /// A factor to the power `e` (> 0).
    fn factor(&self, f: &Factor, e: i64) -> Tex {
        let t = match f {
            Factor::Sym(s) => self.sym(s),
            Factor::Float(v) => number(*v),
            Factor::Call(func, a) => self.call(*func, a),
            Factor::Pow(b, x) => {
                let (b, x) = (self.sum(b), self.sum(x));
                return Tex::new(
                    format!("{}^{{{}}}", paren(&b).s, x.s),
                    b.w + 1.6 + 0.7 * x.w,
                );
            }
            Factor::Group(s) => paren(&self.sum(s)),
        };
        if e == 1 {
            return t;
        }
        let t = match f {
            // `\sin(x)^2` would read as sin of x²? No, but `sign(x)^2` after a product reads
            // better braced.
            Factor::Call(Func::Abs | Func::Sqrt, _) | Factor::Group(_) | Factor::Sym(_) => t,
            _ => Tex::new(format!("{{{}}}", t.s), t.w),
        };
        Tex::new(
            format!("{}^{{{e}}}", t.s),
            t.w + 0.7 * e.to_string().len() as f64,
        )
    }

    fn product(&self, parts: &[Tex]) -> Tex {
        let mut out = Tex::default();
        for p in parts {
            if !out.s.is_empty() {
                let digit_next = p.s.starts_with(|c: char| c.is_ascii_digit());
                out.push(&Tex::new(if digit_next { " \\cdot " } else { " " }, 0.3));
            }
            out.push(p);
        }
        if out.s.is_empty() {
            out = Tex::new("1", 1.0);
        }
        out
    }

    fn frac(&self, num: Tex, den: Tex) -> Tex {
        if self.inline {
            let den = if den.s.contains(' ') {
                paren(&den)
            } else {
                den
            };
            return Tex::new(format!("{}/{}", num.s, den.s), num.w + den.w + 1.0);
        }
        Tex::new(
            format!("\\frac{{{}}}{{{}}}", num.s, den.s),
            num.w.max(den.w) + 0.4,
        )
    }

    fn nested(&self) -> Render<'_> {
        Render {
            inline: true,
            ..*self
        }
    }

    /// The term without its sign, as pieces to concatenate: constants (a fraction when there is
    /// a denominator) and then the state factors; `long` (if any) is the index of a state-part
    /// group wide enough to break.
    fn term_parts<'t>(&self, t: &'t Term) -> (Vec<(Tex, Option<&'t Sum>)>, bool) {
        // A decimal such as 5.322e-13 as a number, not as a fraction of huge integers.
        let decimal = t.coef.denom() > 1000 && t.coef.is_terminating_decimal();
        let coef_num = if decimal {
            Some(number(t.coef.to_f64()))
        } else {
            (t.coef.numer() != 1).then(|| number(t.coef.numer() as f64))
        };
        let coef_den = (t.coef.denom() != 1 && !decimal).then(|| number(t.coef.denom() as f64));
        let mut cnum: Vec<Tex> = coef_num.into_iter().collect();
        let mut cden: Vec<Tex> = coef_den.into_iter().collect();
        let mut snum: Vec<(Tex, Option<&'t Sum>)> = Vec::new();
        let mut sden: Vec<Tex> = Vec::new();
        for (k, (f, e)) in t.factors.iter().enumerate() {
            let x = if *e < 0 {
                self.nested().factor(f, e.abs())
            } else {
                self.factor(f, e.abs())
            };
            let group = match f {
                Factor::Group(s) if *e == 1 => Some(s),
                _ => None,
            };
            match (k < t.constants, *e > 0) {
                (true, true) => cnum.push(x),
                (true, false) => cden.push(x),
                (false, true) => snum.push((x, group)),
                (false, false) => sden.push(x),
            }
        }
        let mut out: Vec<(Tex, Option<&'t Sum>)> = Vec::new();
        if !sden.is_empty() {
            let mut num = cnum;
            num.extend(snum.into_iter().map(|(x, _)| x));
            let mut den = cden;
            den.extend(sden);
            out.push((self.frac(self.product(&num), self.product(&den)), None));
            return (out, true);
        }
        if !cden.is_empty() {
            out.push((self.frac(self.product(&cnum), self.product(&cden)), None));
        } else if !cnum.is_empty() {
            out.push((self.product(&cnum), None));
        }
        let empty = out.is_empty() && snum.is_empty();
        out.extend(snum);
        if empty {
            out.push((Tex::new("1", 1.0), None));
        }
        (out, false)
    }

    fn term(&self, t: &Term) -> Tex {
        let (parts, _) = self.term_parts(t);
        self.product(&parts.into_iter().map(|(x, _)| x).collect::<Vec<_>>())
    }

    fn sum(&self, s: &Sum) -> Tex {
        let mut out = Tex::default();
        for chunk in self.sum_chunks(s, false) {
            out.push(&chunk);
        }
        out
    }

    /// `s` as pieces between which a line may break; with `breakable`, a wide parenthesized sum
    /// inside a term is itself broken into pieces.
    fn sum_chunks(&self, s: &Sum, breakable: bool) -> Vec<Tex> {
        if s.0.is_empty() {
            return vec![Tex::new("0", 1.0)];
        }
        let mut out = Vec::new();
        for (i, t) in s.0.iter().enumerate() {
            let sign = match (i, t.negative) {
                (0, false) => Tex::default(),
                (0, true) => Tex::new("-", 1.0),
                (_, false) => Tex::new(" + ", 2.2),
                (_, true) => Tex::new(" - ", 2.2),
            };
            let mut pieces = if breakable {
                self.term_chunks(t)
            } else {
                vec![self.term(t)]
            };
            let mut first = sign;
            first.push(&pieces[0]);
            pieces[0] = first;
            out.extend(pieces);
        }
        out
    }

    /// A term as pieces: one, or, when it has a wide parenthesized sum, the text before it with
    /// `\Bigl(`, the sum's pieces, and `\Bigr)` with the text after it.
    fn term_chunks(&self, t: &Term) -> Vec<Tex> {
        let (parts, _) = self.term_parts(t);
        let wide = parts
            .iter()
            .position(|(x, g)| g.is_some() && x.w > WIDE_GROUP);
        let Some(k) = wide else {
            return vec![self.product(&parts.into_iter().map(|(x, _)| x).collect::<Vec<_>>())];
        };
        let before: Vec<Tex> = parts[..k].iter().map(|(x, _)| x.clone()).collect();
        let after: Vec<Tex> = parts[k + 1..].iter().map(|(x, _)| x.clone()).collect();
        let inner = self.sum_chunks(parts[k].1.expect("a group"), true);
        let mut head = if before.is_empty() {
            Tex::default()
        } else {
            let mut h = self.product(&before);
            h.push(&Tex::new(" ", 0.3));
            h
        };
        head.push(&Tex::new("\\Bigl(", 0.8));
        let mut out = Vec::new();
        let n = inner.len();
        for (i, mut c) in inner.into_iter().enumerate() {
            if i == 0 {
                let mut h = head.clone();
                h.push(&c);
                c = h;
            }
            if i + 1 == n {
                c.push(&Tex::new("\\Bigr)", 0.8));
                if !after.is_empty() {
                    c.push(&Tex::new(" ", 0.3));
                    c.push(&self.product(&after));
                }
            }
            out.push(c);
        }
        out
    }

    /// `lhs &= rhs` lines of an `align*`, broken before a sign where the estimated width of a
    /// line would pass [`LINE`].
    fn equation(&self, out: &mut String, lhs: &str, s: &Sum) {
        let whole = self.sum(s);
        let chunks = if whole.w > LINE {
            self.sum_chunks(s, true)
        } else {
            vec![whole]
        };
        let mut line = String::new();
        let mut width = 0.0;
        let mut lines = Vec::new();
        for c in chunks {
            if width > 0.0 && width + c.w > LINE {
                lines.push(std::mem::take(&mut line));
                width = 0.0;
            }
            if width == 0.0 && !lines.is_empty() {
                // A sign opening a continued line stays a binary operator.
                line.push_str("{}");
                width = 4.0;
            }
            line.push_str(&c.s);
            width += c.w;
        }
        lines.push(line);
        let _ = write!(out, "  {lhs} &= {}", lines[0].trim_start());
        for l in &lines[1..] {
            let _ = write!(out, " \\\\\n  &\\qquad {}", l.trim_start());
        }
    }
}

/// LaTeX of one expression (model syntax in, canonical form out); state names barred with `bar`.
pub fn expression(p: &Printer, e: &vocesc_core::expr::Expr, bar: bool) -> String {
    let r = Render {
        states: p.states(),
        bar,
        inline: false,
    };
    match p.canonical(e) {
        Some(s) => r.sum(&s).s,
        None => format!("\\text{{{}}}", e.to_string().replace('_', "\\_")),
    }
}

/// The left-hand side ẋ̄ of the averaged system for one state name.
fn averaged_lhs(s: &str) -> String {
    let barred = name_tex(s, true).s;
    match barred.strip_prefix("\\dot{") {
        Some(rest) => format!("\\ddot{{{rest}"),
        None => format!("\\dot{{{barred}}}"),
    }
}

fn weight_tex(w: Rational) -> String {
    if w.denom() == 1 {
        w.numer().to_string()
    } else {
        format!("\\frac{{{}}}{{{}}}", w.numer(), w.denom())
    }
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\textbackslash{}")
        .replace('_', "\\_")
        .replace('&', "\\&")
        .replace('%', "\\%")
        .replace('#', "\\#")
        .replace('$', "\\$")
}

/// Running text with the few symbols verify's sentences use (±, π, θ, ≤, ≥) in math mode.
fn text_tex(s: &str) -> String {
    [
        ("±", "$\\pm$"),
        ("π", "$\\pi$"),
        ("θ", "$\\theta$"),
        ("≤", "$\\le$"),
        ("≥", "$\\ge$"),
    ]
    .iter()
    .fold(escape(s), |t, (u, tex)| t.replace(u, tex))
}

/// The whole derivation of `v` as a standalone LaTeX document (article, amsmath).
pub fn document(v: &Verification) -> String {
    let d = &v.derivation;
    let p = Printer::of(&v.model);
    let names = &d.fields.state;
    let plain = Render {
        states: p.states(),
        bar: false,
        inline: false,
    };
    let barred = Render { bar: true, ..plain };
    let mut out = String::new();
    out.push_str(
        "\\documentclass[11pt]{article}\n\\usepackage[margin=2.5cm]{geometry}\n\
         \\usepackage{amsmath,amssymb}\n\\allowdisplaybreaks\n\\begin{document}\n",
    );
    let _ = writeln!(
        out,
        "\\section*{{Averaged system of {}}}\n\\noindent Model file \\texttt{{{}}}.\\par\\medskip",
        escape(&v.model.name),
        escape(
            &std::path::Path::new(&v.model.file)
                .file_name()
                .map_or(v.model.file.clone(), |f| f.to_string_lossy().into_owned())
        )
    );
    let state_list = names.iter().map(|n| name(n)).collect::<Vec<_>>().join(", ");
    let _ = writeln!(
        out,
        "State $\\mathbf{{x}} = ({state_list})$; $\\dot{{\\mathbf{{x}}}} = \\mathcal{{Z}}(\\mathbf{{x}}) + \
         \\hat{{\\mathcal{{Y}}}}(\\mathbf{{x}})\\,\\omega\\cos\\omega t$ (paper eq.~(3)), \
         $\\operatorname{{ad}}_{{\\hat{{\\mathcal{{Y}}}}}}\\mathcal{{Z}} = [\\hat{{\\mathcal{{Y}}}}, \\mathcal{{Z}}] \
         = \\frac{{\\partial \\mathcal{{Z}}}}{{\\partial \\mathbf{{x}}}}\\hat{{\\mathcal{{Y}}}} - \
         \\frac{{\\partial \\hat{{\\mathcal{{Y}}}}}}{{\\partial \\mathbf{{x}}}}\\mathcal{{Z}}$. \
         Components are listed by state."
    );
    let field = |out: &mut String, title: &str, sym: &str, exprs: &[vocesc_core::expr::Expr]| {
        let _ = writeln!(out, "\n\\paragraph{{{title}}}\n\\begin{{align*}}");
        let n = exprs.len();
        for (k, (s, e)) in names.iter().zip(exprs).enumerate() {
            let lhs = format!("{sym}_{{{}}}", name(s));
            match p.canonical(e) {
                Some(c) => plain.equation(out, &lhs, &c),
                None => {
                    let _ = write!(out, "  {lhs} &= {}", expression(&p, e, false));
                }
            }
            out.push_str(if k + 1 < n { " \\\\\n" } else { "\n" });
        }
        out.push_str("\\end{align*}\n");
    };
    field(&mut out, "Drift", "\\mathcal{Z}", &d.fields.z);
    field(
        &mut out,
        "Dither field (times $\\omega\\cos\\omega t$)",
        "\\hat{\\mathcal{Y}}",
        &d.fields.y,
    );
    let ad = |j: usize| {
        format!("\\operatorname{{ad}}^{{{j}}}_{{\\hat{{\\mathcal{{Y}}}}}}\\mathcal{{Z}}")
    };
    for o in &d.orders {
        if o.vanishes() {
            let _ = writeln!(
                out,
                "\n\\paragraph{{Order {}}} $\\displaystyle {} \\equiv 0${}.",
                o.j,
                ad(o.j),
                if d.almost_everywhere {
                    " almost everywhere ($d|u| = \\operatorname{sign}(u)\\,du$, $d\\operatorname{sign} = 0$)"
                } else {
                    ""
                }
            );
        } else {
            field(
                &mut out,
                &format!("Order {}", o.j),
                &format!("\\bigl({}\\bigr)", ad(o.j)),
                &o.exprs,
            );
        }
    }
    let mut series = String::from("\\mathcal{Z}");
    for (j, w) in &d.weights {
        let _ = write!(series, " + {}\\,{}", weight_tex(*w), ad(*j));
    }
    let averaged = |out: &mut String, title: String, exprs: &[vocesc_core::expr::Expr]| {
        let _ = writeln!(out, "\n\\paragraph{{{title}}}\n\\begin{{align*}}");
        let n = exprs.len();
        for (k, (s, e)) in names.iter().zip(exprs).enumerate() {
            let lhs = averaged_lhs(s);
            match p.canonical(e) {
                Some(c) => barred.equation(out, &lhs, &c),
                None => {
                    let _ = write!(out, "  {lhs} &= {}", expression(&p, e, true));
                }
            }
            out.push_str(if k + 1 < n { " \\\\\n" } else { "\n" });
        }
        out.push_str("\\end{align*}\n");
    };
    let taylor_title = format!(
        "Averaged system $\\dot{{\\bar{{\\mathbf{{x}}}}}} = {series}${}",
        if d.truncated() {
            format!(", the series cut at order {}", d.max_order)
        } else {
            String::new()
        }
    );
    let problem = d.series.problem();
    let taylor_title = match (&problem, &d.exact) {
        (Some(why), Ok(_)) => format!(
            "Taylor form {}, not the averaged system: {}",
            taylor_title.trim_start_matches("Averaged system "),
            text_tex(why)
        ),
        _ => taylor_title,
    };
    averaged(&mut out, taylor_title, &d.averaged);
    if let Ok(e) = &d.exact {
        let title = format!(
            "{} $\\dot{{\\bar{{\\mathbf{{x}}}}}} = \\langle F\\rangle$ \
             ($\\operatorname{{sat}}$ clamps to $[-1, 1]$)",
            if problem.is_some() {
                "Averaged system: the exact first-order average"
            } else {
                "Exact first-order average"
            }
        );
        if e.is_closed() {
            averaged(&mut out, title, &e.printed());
        } else {
            // The closed part, then each term without a closed form as its phase mean.
            let phase = |name: &str| {
                (name == crate::exact::PHASE).then(|| {
                    vocesc_core::expr::call(vocesc_core::expr::Func::Sin, Expr::sym("theta"))
                })
            };
            let _ = writeln!(out, "\n\\paragraph{{{title}}}\n\\begin{{align*}}");
            let n = names.len();
            for (k, (s, c)) in names.iter().zip(e.printed()).enumerate() {
                let mut rhs = Vec::new();
                if !matches!(c, Expr::Num(v) if v == 0.0) {
                    rhs.push(expression(&p, &c, true));
                }
                for t in e.terms.iter().filter(|t| t.component == k) {
                    if let crate::exact::Method::Quadrature { .. } = t.method {
                        rhs.push(format!(
                            "\\bigl\\langle {} \\bigr\\rangle_{{\\theta}}",
                            expression(&p, &t.term.substitute(&phase), true)
                        ));
                    }
                }
                if rhs.is_empty() {
                    rhs.push("0".into());
                }
                // One term a line: a phase mean is long.
                let _ = write!(
                    out,
                    "  {} &= {}",
                    averaged_lhs(s),
                    rhs.join(" \\\\\n  &\\quad + ")
                );
                out.push_str(if k + 1 < n { " \\\\\n" } else { "\n" });
            }
            out.push_str("\\end{align*}\n");
            out.push_str(
                "where $\\langle g\\rangle_\\theta = \\frac{1}{2\\pi}\\int_0^{2\\pi} g\\,d\\theta$ \
                 is computed by Gauss--Chebyshev quadrature (64 nodes in $\\sin\\theta$).\n",
            );
        }
    }
    out.push_str("\\end{document}\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use vocesc_core::expr::parse;

    fn tex(src: &str) -> String {
        let p = Printer::new(
            &[
                "alpha".into(),
                "m".into(),
                "k_d1".into(),
                "c1".into(),
                "k".into(),
            ],
            &["x".into(), "phi_dot".into(), "u_hat".into()],
        );
        expression(&p, &parse(src).unwrap().expr, false)
    }

    #[test]
    fn names() {
        assert_eq!(name("theta_dot"), "\\dot{\\theta}");
        assert_eq!(name("u_hat"), "\\hat{u}");
        assert_eq!(name("k_d1"), "k_{d1}");
        assert_eq!(name("c1"), "c_{1}");
        assert_eq!(name("a12"), "a_{12}");
        assert_eq!(name("I_F"), "I_{F}");
        assert_eq!(name("x_desired"), "x_{\\mathrm{desired}}");
        assert_eq!(name("beta"), "\\beta");
        assert_eq!(name("Omega"), "\\Omega");
        assert_eq!(name("mass"), "\\mathrm{mass}");
        assert_eq!(averaged_lhs("x"), "\\dot{\\bar{x}}");
        assert_eq!(averaged_lhs("x_dot"), "\\ddot{\\bar{x}}");
        assert_eq!(averaged_lhs("u_hat"), "\\dot{\\hat{\\bar{u}}}");
    }

    #[test]
    fn expressions() {
        assert_eq!(tex("-(alpha/m)*x"), "-\\frac{\\alpha}{m} x");
        assert_eq!(tex("k*(x - 1)^2"), "k \\left(x - 1\\right)^{2}");
        assert_eq!(
            tex("k_d1*abs(phi_dot)*c1"),
            "k_{d1} c_{1} \\left|\\dot{\\phi}\\right|"
        );
        assert_eq!(tex("2*x*3"), "6 x");
        assert_eq!(tex("5.322e-13*alpha"), "5.322 \\times 10^{-13} \\alpha");
        assert_eq!(
            tex("(x + u_hat)/m"),
            "\\frac{1}{m} \\left(x + \\hat{u}\\right)"
        );
    }
}
