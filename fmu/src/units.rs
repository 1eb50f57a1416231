//! Units the model file implies but does not write: J's, by dimensional analysis of its
//! expression, and k's, 1/(unit of J). A dimension is a vector of FMI base-unit exponents;
//! anything undecided or inconsistent gives no unit rather than a wrong one (docs/fmu.md).

use vocesc_core::expr::{BinOp, Expr, Func};
use vocesc_core::Model;

/// SI base-unit exponents of a unit written as `a.b/c2` (factors m, s, kg, A, K, mol, cd, rad,
/// N; an integer exponent after a factor; everything after `/` in the denominator), in the
/// order of FMI's BaseUnit attributes; `None` if a factor is not one of these.
pub fn base_unit(unit: &str) -> Option<[(&'static str, i32); 8]> {
    let mut e = [
        ("kg", 0),
        ("m", 0),
        ("s", 0),
        ("A", 0),
        ("K", 0),
        ("mol", 0),
        ("cd", 0),
        ("rad", 0),
    ];
    let mut add = |name: &str, k: i32| e.iter_mut().find(|(n, _)| *n == name).map(|p| p.1 += k);
    for (i, part) in unit.split('/').enumerate() {
        let sign = if i == 0 { 1 } else { -1 };
        for factor in part.split(['.', '*']) {
            // `1` (a pure number, or the numerator of `1/s`) adds nothing.
            if factor == "1" && i == 0 {
                continue;
            }
            let split = factor.find(|c: char| c.is_ascii_digit() || c == '-');
            let (name, exp) = match split {
                Some(at) => (&factor[..at], factor[at..].parse::<i32>().ok()?),
                None => (factor, 1),
            };
            let k = sign * exp;
            match name {
                "N" => {
                    add("kg", k)?;
                    add("m", k)?;
                    add("s", -2 * k)?;
                }
                n => add(n, k)?,
            }
        }
    }
    Some(e)
}

/// Base-unit exponents in the order of FMI's BaseUnit attributes.
pub type Dim = [i32; 8];

const NAMES: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

/// The dimension of a unit string, if every factor is a base unit (or N).
pub fn dim_of(unit: &str) -> Option<Dim> {
    base_unit(unit).map(|e| e.map(|(_, k)| k))
}

/// A unit string for a dimension: `m2`, `m/s2`, `1/m2`, `1` for a pure number; parsed back by
/// [`dim_of`].
pub fn unit_string(d: &Dim) -> String {
    let part = |sign: i32| -> Vec<String> {
        NAMES
            .iter()
            .zip(d)
            .filter(|(_, &e)| e * sign > 0)
            .map(|(n, &e)| match e.abs() {
                1 => n.to_string(),
                k => format!("{n}{k}"),
            })
            .collect()
    };
    let (num, den) = (part(1), part(-1));
    let num = if num.is_empty() {
        "1".to_string()
    } else {
        num.join(".")
    };
    if den.is_empty() {
        num
    } else {
        format!("{num}/{}", den.join("."))
    }
}

/// The reciprocal dimension.
pub fn inverse(d: &Dim) -> Dim {
    d.map(|e| -e)
}

/// What is known of a subexpression's dimension.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Known {
    Dim(Dim),
    Unknown,
}

/// The dimension of `e` over `model`'s symbols, if it is decided and consistent.
pub fn expr_dim(e: &Expr, model: &Model) -> Option<Dim> {
    match walk(e, model)? {
        Known::Dim(d) => Some(d),
        Known::Unknown => None,
    }
}

fn symbol(name: &str, model: &Model) -> Known {
    if name == "pi" {
        return Known::Dim([0; 8]);
    }
    let time = dim_of(&model.units.time);
    for (i, q) in model.coordinates.iter().enumerate() {
        let unit = model.units.coordinates.get(i).cloned().flatten();
        let d = unit.as_deref().and_then(dim_of);
        if name == q {
            return d.map_or(Known::Unknown, Known::Dim);
        }
        if name == model.velocity(i) {
            return match (d, time) {
                (Some(d), Some(t)) => Known::Dim(std::array::from_fn(|k| d[k] - t[k])),
                _ => Known::Unknown,
            };
        }
    }
    for (p, par) in model.parameters.iter().enumerate() {
        if par.name == name {
            let info = model.parameter_info.get(p);
            return info
                .and_then(|i| i.unit.as_deref())
                .and_then(dim_of)
                .map_or(Known::Unknown, Known::Dim);
        }
    }
    Known::Unknown
}

/// `None`: inconsistent (a sum of different dimensions, a quantity in an exponent).
fn walk(e: &Expr, model: &Model) -> Option<Known> {
    use Known::*;
    Some(match e {
        Expr::Num(_) => Dim([0; 8]),
        Expr::Sym(s) => symbol(s, model),
        Expr::Neg(a) => walk(a, model)?,
        Expr::Bin(op, a, b) => {
            let (x, y) = (walk(a, model)?, walk(b, model)?);
            match op {
                BinOp::Add | BinOp::Sub => match (x, y) {
                    (Dim(p), Dim(q)) if p != q => return None,
                    (Dim(p), _) | (_, Dim(p)) => Dim(p),
                    _ => Unknown,
                },
                BinOp::Mul | BinOp::Div => match (x, y) {
                    (Dim(p), Dim(q)) => {
                        let s = if *op == BinOp::Mul { 1 } else { -1 };
                        Dim(std::array::from_fn(|k| p[k] + s * q[k]))
                    }
                    _ => Unknown,
                },
                BinOp::Pow => match (x, b.as_ref()) {
                    (Dim(p), Expr::Num(k)) if k.fract() == 0.0 && k.abs() <= 64.0 => {
                        Dim(p.map(|e| e * *k as i32))
                    }
                    (Dim(p), _) if p == [0; 8] => Dim(p),
                    (Unknown, _) => Unknown,
                    _ => return None,
                },
            }
        }
        Expr::Call(f, a) => match (f, walk(a, model)?) {
            (Func::Abs, k) => k,
            (Func::Sqrt, Dim(p)) if p.iter().all(|e| e % 2 == 0) => Dim(p.map(|e| e / 2)),
            (Func::Sqrt, Dim(_)) => return None,
            (Func::Sqrt, Unknown) => Unknown,
            // sin, exp, tanh, sign, sat, ...: a pure number.
            _ => Dim([0; 8]),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(extra: &str) -> Model {
        let text = format!(
            "name = \"t\"\n[parameters]\nm = 1\nx_desired = 1\nc0 = 2\n\
             [plant]\ncoordinates = [\"x\"]\nf = [\"-x/m\"]\nJ = \"{extra}\"\n\
             units = {{ x = \"m\" }}\n\
             [parameter_info]\nm = {{ unit = \"kg\" }}\n\
             [esc]\nc = [1]\na = [0.1]\nk = 1\nomega = 10\n\
             [initial]\nq = [0]\nq_dot = [0]\nu_hat = 0\n\
             [simulation]\nt_end = 1\nsamples = 11\n"
        );
        Model::parse(&text, "t.toml", "t").unwrap()
    }

    fn j_unit(j: &str) -> Option<String> {
        let m = model(j);
        expr_dim(&m.j, &m).map(|d| unit_string(&d))
    }

    #[test]
    fn objective_units() {
        assert_eq!(j_unit("(x - x_desired)^2").as_deref(), Some("m2"));
        assert_eq!(j_unit("m*x^2/2").as_deref(), Some("kg.m2"));
        assert_eq!(j_unit("sqrt((x - x_desired)^2)").as_deref(), Some("m"));
        assert_eq!(j_unit("abs(x)/m").as_deref(), Some("m/kg"));
        assert_eq!(j_unit("1 - cos(x/x_desired)").as_deref(), Some("1"));
        // Undecided: c0 has no unit and multiplies.
        assert_eq!(j_unit("c0*x^2"), None);
        // Inconsistent: m + m2.
        assert_eq!(j_unit("x + x^2"), None);
        assert_eq!(j_unit("x^x"), None);
    }

    /// Every shipped model declares a unit for each parameter, and with those units each
    /// acceleration f[i] has the unit of q[i]/s² and J a unit at all. The radian counts as SI
    /// defines it (rad = m/m = 1): `(g/L)*sin(theta)` is 1/s² where `theta_dot` terms are
    /// rad/s².
    #[test]
    fn shipped_models_have_consistent_units() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../models");
        let mut seen = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().and_then(|e| e.to_str()) != Some("toml") {
                continue;
            }
            let mut model = Model::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let name = path.display().to_string();
            for (p, par) in model.parameters.iter().enumerate() {
                let unit = model.parameter_info.get(p).and_then(|i| i.unit.clone());
                assert!(unit.is_some(), "{name}: parameter {} has no unit", par.name);
            }
            // rad = 1 (SI): drop the radian from every unit before the analysis.
            let strip = |u: &str| -> String {
                let parts: Vec<String> = u
                    .split('/')
                    .map(|part| {
                        let f: Vec<&str> =
                            part.split('.').filter(|f| !f.starts_with("rad")).collect();
                        f.join(".")
                    })
                    .collect();
                let num = if parts[0].is_empty() { "1" } else { &parts[0] };
                match parts.get(1).filter(|d| !d.is_empty()) {
                    Some(den) => format!("{num}/{den}"),
                    None => num.to_string(),
                }
            };
            for info in &mut model.parameter_info {
                info.unit = info.unit.as_deref().map(strip);
            }
            for u in model.units.coordinates.iter_mut().flatten() {
                *u = strip(u);
            }
            let no_rad = |d: Dim| -> Dim {
                let mut d = d;
                d[7] = 0;
                d
            };
            let time = dim_of(&model.units.time).unwrap();
            for (i, (q, f)) in model.coordinates.iter().zip(&model.f).enumerate() {
                let unit = model.units.coordinates[i]
                    .as_deref()
                    .unwrap_or_else(|| panic!("{name}: {q} has no unit"));
                let dq = dim_of(unit).unwrap();
                let want: Dim = std::array::from_fn(|k| dq[k] - 2 * time[k]);
                let got = expr_dim(f, &model).unwrap_or_else(|| {
                    panic!("{name}: the units of f[{i}] are inconsistent or unknown")
                });
                assert_eq!(
                    no_rad(got),
                    no_rad(want),
                    "{name}: f[{i}] is {}, {q}'' is {}",
                    unit_string(&got),
                    unit_string(&want)
                );
            }
            assert!(
                expr_dim(&model.j, &model).is_some(),
                "{name}: J has no unit"
            );
            seen += 1;
        }
        assert_eq!(seen, 9, "the shipped models");
    }

    #[test]
    fn unit_strings_round_trip() {
        for u in ["m2", "m/s2", "1/m2", "1", "kg.m2/s2", "rad/s", "1/s"] {
            let d = dim_of(u).unwrap();
            assert_eq!(unit_string(&d), u);
        }
        assert_eq!(unit_string(&inverse(&dim_of("m2").unwrap())), "1/m2");
    }
}
