//! What a sweep varies: a name of the model file (a gain, a `[parameters]` entry, an initial
//! value, as `vocesc sweep --help` lists them) and the values it takes (`lo:hi:lin|log:n` or a
//! list `a,b,c`). A case is the model file with the varied entries replaced by numbers, so
//! everything written in terms of a varied parameter moves with it, as if the file had been
//! edited.

use vocesc_core::Model;

use super::error::{Result, SweepError};

/// Where a varied value lives in the model file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Slot {
    /// `[esc] key` (`k`, `omega`) or `[esc] key[index]` (`c`, `a`; 0-based here).
    Esc {
        /// The key.
        key: &'static str,
        /// The coordinate, for `c` and `a`.
        index: Option<usize>,
    },
    /// `[parameters] name`.
    Parameter(String),
    /// `[initial] key` (`u_hat`) or `[initial] key[index]` (`q`, `q_dot`; 0-based here).
    Initial {
        /// The key.
        key: &'static str,
        /// The coordinate, for `q` and `q_dot`.
        index: Option<usize>,
    },
}

const ESC_SCALARS: [&str; 2] = ["k", "omega"];
const ESC_VECTORS: [&str; 2] = ["c", "a"];
const INITIAL_VECTORS: [&str; 2] = ["q", "q_dot"];

impl Slot {
    fn bare(&self) -> String {
        match self {
            Slot::Esc { key, index } | Slot::Initial { key, index } => match index {
                Some(i) => format!("{key}[{}]", i + 1),
                None => key.to_string(),
            },
            Slot::Parameter(p) => p.clone(),
        }
    }

    fn qualified(&self) -> String {
        let section = match self {
            Slot::Esc { .. } => "esc",
            Slot::Parameter(_) => "parameters",
            Slot::Initial { .. } => "initial",
        };
        format!("{section}.{}", self.bare())
    }

    /// The name a sweep shows (CSV column, figure axis): bare for gains and parameters unless
    /// that is ambiguous in `model`, always `initial.` for initial values.
    pub fn name(&self, model: &Model) -> String {
        if matches!(self, Slot::Initial { .. }) {
            return self.qualified();
        }
        let bare = self.bare();
        match resolve_all(model, None, &split_index(&bare).0, split_index(&bare).1) {
            Ok(c) if c.len() == 1 => bare,
            _ => self.qualified(),
        }
    }

    /// The model file's own value.
    pub fn value_in(&self, model: &Model) -> f64 {
        match self {
            Slot::Esc { key, index } => match (*key, index) {
                ("k", _) => model.gains.k.value,
                ("omega", _) => model.gains.omega.value,
                ("c", Some(i)) => model.gains.c[*i].value,
                (_, Some(i)) => model.gains.a[*i].value,
                _ => f64::NAN,
            },
            Slot::Parameter(p) => model.parameter(p).unwrap_or(f64::NAN),
            Slot::Initial { key, index } => match (*key, index) {
                ("q", Some(i)) => model.initial.q[*i],
                ("q_dot", Some(i)) => model.initial.q_dot[*i],
                _ => model.initial.u_hat,
            },
        }
    }

    /// Write `value` into the model file's table (created where the file leaves it to its
    /// default: `q_dot` is zeros, `u_hat` is 0).
    pub fn set(&self, doc: &mut toml::Table, n: usize, value: f64) {
        let (section, key, index) = match self {
            Slot::Esc { key, index } => ("esc", key.to_string(), *index),
            Slot::Parameter(p) => ("parameters", p.clone(), None),
            Slot::Initial { key, index } => ("initial", key.to_string(), *index),
        };
        let entry = doc
            .entry(section.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(table) = entry.as_table_mut() else {
            // Not a table: the file was not valid; the model file's own check reports it.
            return;
        };
        let v = toml::Value::Float(value);
        match index {
            None => {
                table.insert(key, v);
            }
            Some(i) => {
                let entry = table
                    .entry(key)
                    .or_insert_with(|| toml::Value::Array(vec![toml::Value::Float(0.0); n]));
                // The file was valid, so the array has n entries; anything else is left for the
                // model file's own check to report.
                if let Some(slot) = entry.as_array_mut().and_then(|a| a.get_mut(i)) {
                    *slot = v;
                }
            }
        }
    }
}

impl Slot {
    /// Write `value` straight into `model` where that gives the model that parsing the edited
    /// file gives: k, `c[i]` and `a[i]`, which the file then holds as numbers (read back to the same
    /// f64: [`Slot::set`] writes TOML floats, whose text round-trips) and which parsing checks
    /// no further. `false` for every other slot: ω is range-checked and moves a baseline, a
    /// parameter moves every expression written in its terms, and an initial value is
    /// resolved with the file; those cases parse their file.
    pub fn set_in_model(&self, model: &mut Model, value: f64) -> bool {
        let number = vocesc_core::model::Value {
            expr: vocesc_core::expr::Expr::Num(value),
            value,
        };
        let slot = match self {
            Slot::Esc {
                key: "k",
                index: None,
            } => Some(&mut model.gains.k),
            Slot::Esc {
                key: "c",
                index: Some(i),
            } => model.gains.c.get_mut(*i),
            Slot::Esc {
                key: "a",
                index: Some(i),
            } => model.gains.a.get_mut(*i),
            _ => None,
        };
        match slot {
            Some(v) => {
                *v = number;
                true
            }
            None => false,
        }
    }
}

/// `name[3]` -> ("name", Some(3)) (1-based as written); `name` -> ("name", None).
fn split_index(s: &str) -> (String, Option<usize>) {
    if let Some(open) = s.find('[') {
        if let Some(inner) = s[open + 1..].strip_suffix(']') {
            if let Ok(i) = inner.trim().parse::<usize>() {
                return (s[..open].trim().to_string(), Some(i));
            }
            return (s.to_string(), None);
        }
    }
    (s.trim().to_string(), None)
}

/// Every slot that `prefix`, `key` and the 1-based `index` can mean in `model`.
fn resolve_all(
    model: &Model,
    prefix: Option<&str>,
    key: &str,
    index: Option<usize>,
) -> Result<Vec<Slot>> {
    let n = model.n();
    // A 1-based coordinate; a vector key without index means its only entry when n = 1.
    let coordinate = |index: Option<usize>| match index {
        Some(i) if (1..=n).contains(&i) => Some(Some(i - 1)),
        None if n == 1 => Some(Some(0)),
        _ => None,
    };
    let mut found = Vec::new();
    if prefix.is_none() || prefix == Some("esc") {
        if let Some(k) = ESC_SCALARS.iter().find(|&&k| k == key) {
            if index.is_none() {
                found.push(Slot::Esc {
                    key: k,
                    index: None,
                });
            }
        }
        if let Some(k) = ESC_VECTORS.iter().find(|&&k| k == key) {
            if let Some(i) = coordinate(index) {
                found.push(Slot::Esc { key: k, index: i });
            }
        }
    }
    if (prefix.is_none() || prefix == Some("parameters"))
        && index.is_none()
        && model.parameter(key).is_some()
    {
        found.push(Slot::Parameter(key.to_string()));
    }
    if prefix.is_none() || prefix == Some("initial") {
        if key == "u_hat" && index.is_none() {
            found.push(Slot::Initial {
                key: "u_hat",
                index: None,
            });
        }
        if let Some(k) = INITIAL_VECTORS.iter().find(|&&k| k == key) {
            if let Some(i) = coordinate(index) {
                found.push(Slot::Initial { key: k, index: i });
            }
        }
    }
    Ok(found)
}

/// Every name of `model` that a sweep can vary, as [`Slot::name`] shows it.
pub fn valid_names(model: &Model) -> Vec<String> {
    let n = model.n();
    let mut slots: Vec<Slot> = ESC_SCALARS
        .iter()
        .map(|k| Slot::Esc {
            key: k,
            index: None,
        })
        .collect();
    for k in ESC_VECTORS {
        slots.extend((0..n).map(|i| Slot::Esc {
            key: k,
            index: Some(i),
        }));
    }
    slots.extend(
        model
            .parameters
            .iter()
            .map(|p| Slot::Parameter(p.name.clone())),
    );
    for k in INITIAL_VECTORS {
        slots.extend((0..n).map(|i| Slot::Initial {
            key: k,
            index: Some(i),
        }));
    }
    slots.push(Slot::Initial {
        key: "u_hat",
        index: None,
    });
    slots.iter().map(|s| s.name(model)).collect()
}

/// The slot a `--vary` name means in `model`.
pub fn resolve(model: &Model, name: &str) -> Result<Slot> {
    let name = name.trim();
    let (prefix, rest) = match name.split_once('.') {
        Some((p, r)) if ["esc", "parameters", "initial"].contains(&p) => (Some(p), r),
        _ => (None, name),
    };
    let (key, index) = split_index(rest);
    let mut found = resolve_all(model, prefix, &key, index)?;
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(SweepError::UnknownName {
            name: name.to_string(),
            model: model.name.clone(),
            valid: valid_names(model),
        }),
        _ => Err(SweepError::Ambiguous {
            name: name.to_string(),
            model: model.name.clone(),
            candidates: found.iter().map(Slot::qualified).collect(),
        }),
    }
}

/// How the values of a range are spaced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Spacing {
    /// Evenly.
    Lin,
    /// Evenly in log |v|.
    Log,
    /// As listed.
    List,
}

/// One `--vary NAME=RANGE`: the slot and its values, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Vary {
    /// Where the value goes.
    pub slot: Slot,
    /// The name shown ([`Slot::name`]).
    pub name: String,
    /// The range as written.
    pub range: String,
    /// How the values are spaced (the figure uses log axes for log ranges).
    pub spacing: Spacing,
    /// The values.
    pub values: Vec<f64>,
    /// The model file's own value.
    pub own: f64,
}

/// Most values one `--vary` may take.
pub const MAX_VALUES: usize = 100_000;

/// Parse `NAME=RANGE` against `model`.
pub fn parse_vary(model: &Model, arg: &str) -> Result<Vary> {
    let (name, range) = arg.split_once('=').ok_or_else(|| SweepError::VaryShape {
        arg: arg.to_string(),
    })?;
    if name.trim().is_empty() || range.trim().is_empty() {
        return Err(SweepError::VaryShape {
            arg: arg.to_string(),
        });
    }
    let slot = resolve(model, name)?;
    let shown = slot.name(model);
    let range = range.trim().to_string();
    let bad = |reason: String| SweepError::BadRange {
        name: shown.clone(),
        range: range.clone(),
        reason,
    };
    let number = |s: &str, what: &str| -> Result<f64> {
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(v) => Err(bad(format!("{what} {v} is not finite"))),
            Err(_) => Err(bad(format!("{what} {:?} is not a number", s.trim()))),
        }
    };
    let (spacing, values) = if range.contains(':') {
        let parts: Vec<&str> = range.split(':').collect();
        if parts.len() != 4 {
            return Err(bad(
                "expected lo:hi:lin:n or lo:hi:log:n, e.g. 1:100:log:16".into(),
            ));
        }
        let lo = number(parts[0], "lo")?;
        let hi = number(parts[1], "hi")?;
        let spacing = match parts[2].trim() {
            "lin" => Spacing::Lin,
            "log" => Spacing::Log,
            s => return Err(bad(format!("spacing {s:?} is neither lin nor log"))),
        };
        let n: usize = parts[3]
            .trim()
            .parse()
            .map_err(|_| bad(format!("n {:?} is not a whole number", parts[3].trim())))?;
        if n == 0 {
            return Err(bad("n = 0: the range is empty".into()));
        }
        if n > MAX_VALUES {
            return Err(bad(format!("n = {n} is more than {MAX_VALUES}")));
        }
        if n > 1 && lo == hi {
            return Err(bad(format!(
                "lo = hi = {lo} with n = {n}: the range is empty"
            )));
        }
        if n == 1 && lo != hi {
            return Err(bad(
                "n = 1 but lo != hi: write the one value as lo:lo:lin:1 or as a list".into(),
            ));
        }
        if spacing == Spacing::Log && (lo == 0.0 || hi == 0.0 || lo.signum() != hi.signum()) {
            return Err(bad(format!(
                "a log range cannot reach or cross 0 (lo = {lo}, hi = {hi}); use lin"
            )));
        }
        (spacing, spaced(lo, hi, n, spacing))
    } else {
        let values = range
            .split(',')
            .map(|s| number(s, "value"))
            .collect::<Result<Vec<f64>>>()?;
        if values.len() > MAX_VALUES {
            return Err(bad(format!("more than {MAX_VALUES} values")));
        }
        for (i, v) in values.iter().enumerate() {
            if values[..i].contains(v) {
                return Err(bad(format!("{v} is listed twice")));
            }
        }
        (Spacing::List, values)
    };
    Ok(Vary {
        own: slot.value_in(model),
        slot,
        name: shown,
        range,
        spacing,
        values,
    })
}

/// n values from lo to hi (both exact), evenly or log-evenly spaced.
fn spaced(lo: f64, hi: f64, n: usize, spacing: Spacing) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    let last = (n - 1) as f64;
    (0..n)
        .map(|i| {
            if i == 0 {
                lo
            } else if i + 1 == n {
                hi
            } else {
                let f = i as f64 / last;
                match spacing {
                    Spacing::Log => {
                        let (a, b) = (lo.abs().ln(), hi.abs().ln());
                        lo.signum() * (a + (b - a) * f).exp()
                    }
                    _ => lo + (hi - lo) * f,
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(text: &str) -> Model {
        Model::parse(text, "test.toml", "test").unwrap()
    }

    const ONE: &str = include_str!("../../models/mass_spring.toml");
    const FLAPPER: &str = include_str!("../../models/flapper.toml");

    #[test]
    fn names_resolve_as_the_model_file_names_them() {
        let m = model(ONE);
        let cases = [
            (
                "k",
                Slot::Esc {
                    key: "k",
                    index: None,
                },
            ),
            (
                "esc.omega",
                Slot::Esc {
                    key: "omega",
                    index: None,
                },
            ),
            (
                "c",
                Slot::Esc {
                    key: "c",
                    index: Some(0),
                },
            ),
            (
                "a[1]",
                Slot::Esc {
                    key: "a",
                    index: Some(0),
                },
            ),
            ("alpha", Slot::Parameter("alpha".into())),
            (
                "initial.q[1]",
                Slot::Initial {
                    key: "q",
                    index: Some(0),
                },
            ),
            (
                "q_dot",
                Slot::Initial {
                    key: "q_dot",
                    index: Some(0),
                },
            ),
            (
                "u_hat",
                Slot::Initial {
                    key: "u_hat",
                    index: None,
                },
            ),
        ];
        for (name, slot) in cases {
            assert_eq!(resolve(&m, name).unwrap(), slot, "{name}");
        }
        let f = model(FLAPPER);
        assert_eq!(
            resolve(&f, "c[2]").unwrap(),
            Slot::Esc {
                key: "c",
                index: Some(1)
            }
        );
        for bad in ["c", "c[0]", "c[3]", "kk", "parameters.k", "initial.k"] {
            assert!(
                matches!(resolve(&f, bad), Err(SweepError::UnknownName { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn a_parameter_named_like_a_gain_must_be_qualified() {
        let text = ONE.replace("\nbeta = 2 ", "\nk = 2\nbeta = 2 ");
        let m = model(&text);
        let e = resolve(&m, "k").unwrap_err().to_string();
        assert!(e.contains("esc.k or parameters.k"), "{e}");
        assert_eq!(
            resolve(&m, "parameters.k").unwrap(),
            Slot::Parameter("k".into())
        );
        assert_eq!(Slot::Parameter("k".into()).name(&m), "parameters.k");
        assert!(valid_names(&m).contains(&"esc.k".to_string()));
    }

    #[test]
    fn ranges_hit_both_ends_and_reject_what_is_empty() {
        let m = model(ONE);
        let v = parse_vary(&m, "k=1:100:log:3").unwrap();
        assert_eq!(v.values, [1.0, 10.000000000000002, 100.0]);
        assert_eq!(v.own, 5.0);
        let v = parse_vary(&m, "omega=10:20:lin:3").unwrap();
        assert_eq!(v.values, [10.0, 15.0, 20.0]);
        let v = parse_vary(&m, "c=1,2.5,4").unwrap();
        assert_eq!(v.values, [1.0, 2.5, 4.0]);
        let v = parse_vary(&m, "u_hat=-1:-100:log:2").unwrap();
        assert_eq!(v.values, [-1.0, -100.0]);
        for (arg, needle) in [
            ("k=1:100:log:0", "n = 0"),
            ("k=0:100:log:4", "cannot reach or cross 0"),
            ("k=-1:1:log:4", "cannot reach or cross 0"),
            ("k=3:3:lin:4", "empty"),
            ("k=1:2:lin", "expected lo:hi"),
            ("k=1:2:cubic:3", "neither lin nor log"),
            ("k=1:x:lin:3", "\"x\" is not a number"),
            ("k=1,2,1", "listed twice"),
            ("k=1:inf:lin:3", "not finite"),
        ] {
            let e = parse_vary(&m, arg).unwrap_err().to_string();
            assert!(e.contains(needle), "{arg}: {e}");
        }
        assert!(matches!(
            parse_vary(&m, "k"),
            Err(SweepError::VaryShape { .. })
        ));
    }

    /// A value written into the model file and read back is the same number, bit for bit.
    #[test]
    fn values_survive_the_model_file_round_trip() {
        let m = model(ONE);
        let base: toml::Table = toml::from_str(ONE).unwrap();
        let slot = resolve(&m, "k").unwrap();
        for v in [0.1 + 0.2, 1e-300, 5e-324, f64::MAX, -7.25, 12.5, 3.0] {
            let mut doc = base.clone();
            slot.set(&mut doc, 1, v);
            let m2 = Model::parse(&toml::to_string(&doc).unwrap(), "t", "t").unwrap();
            assert_eq!(m2.gains.k.value.to_bits(), v.to_bits(), "{v}");
        }
        let slot = resolve(&m, "initial.q_dot[1]").unwrap();
        let mut doc = base.clone();
        doc["initial"].as_table_mut().unwrap().remove("q_dot");
        slot.set(&mut doc, 1, 0.5);
        let m2 = Model::parse(&toml::to_string(&doc).unwrap(), "t", "t").unwrap();
        assert_eq!(m2.initial.q_dot, [0.5]);
    }
}
