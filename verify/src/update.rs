//! `--update-expectations`: accept the current run's numbers and derived equations into the
//! model file's `[verify.expect]` tables, keeping every comment and the layout (toml_edit edits
//! values in place). It never loosens a declaration: tolerances are kept as written, a
//! sub-criterion that newly fails is not added to `failing`, and a check that newly fails gets
//! no table; each such refusal is reported instead, for a person to decide.

use toml_edit::{DocumentMut, Item, Value};

use crate::pins::PinVerdict;
use crate::Verification;

/// What an update changed and what it refused.
#[derive(Debug, Default)]
pub struct Update {
    /// The new file text.
    pub text: String,
    /// One line per value changed: `[verify.expect.<check>] <name>: old → new`.
    pub changed: Vec<String>,
    /// One line per change it would not make on its own.
    pub refused: Vec<String>,
}

/// A number as the model files write measured values: 4 significant digits, `inf`/`nan` as TOML
/// has them.
fn rounded(v: f64) -> Value {
    if !v.is_finite() {
        return Value::from(v);
    }
    if v == 0.0 {
        return Value::from(0.0);
    }
    let digits = 3 - v.abs().log10().floor() as i32;
    let text = if (0..=17).contains(&digits) {
        format!("{v:.*}", digits as usize)
    } else {
        format!("{v:.3e}")
    };
    Value::from(text.parse::<f64>().unwrap_or(v))
}

/// Replace the value of `item` by `new`, keeping its decoration (spaces, comments).
fn set(item: &mut Item, new: Value) {
    if let Some(v) = item.as_value_mut() {
        let decor = v.decor().clone();
        *v = new;
        *v.decor_mut() = decor;
    }
}

/// The model file `text` with `v`'s measured numbers and derived pins accepted.
pub fn update(text: &str, v: &Verification) -> Result<Update, toml_edit::TomlError> {
    let mut doc: DocumentMut = text.parse()?;
    let mut out = Update::default();
    for (r, o) in &v.results {
        let Some(e) = v.expectations.list.iter().find(|e| e.check == r.id) else {
            if !o.ok() {
                out.refused.push(format!(
                    "check {} ({}) fails and declares nothing: not declared on its own (add a \
                     [verify.expect.{}] table by hand if this failure is a real finding)",
                    r.number, r.id, r.id
                ));
            }
            continue;
        };
        let table = &mut doc["verify"]["expect"][r.id];
        for n in &e.numbers {
            let name = &n.name;
            let Some(measured) = r.number(name) else {
                continue;
            };
            let slot = &mut table["numbers"][name.as_str()]["value"];
            let old = slot
                .as_value()
                .and_then(|x| x.as_float().or(x.as_integer().map(|i| i as f64)));
            let new = rounded(measured);
            let same = match (old, new.as_float()) {
                (Some(a), Some(b)) => a == b || (a.is_nan() && b.is_nan()),
                _ => false,
            };
            if !same {
                out.changed.push(format!(
                    "[verify.expect.{}] {name}: {} → {}",
                    r.id,
                    old.map_or("?".into(), |a| a.to_string()),
                    new
                ));
                set(slot, new);
            }
        }
        // `failing` may lose a sub-criterion that now holds (a fix), never gain one.
        let now: Vec<&str> = r
            .criteria
            .iter()
            .filter(|c| !c.holds)
            .map(|c| c.id)
            .collect();
        let declared: Vec<&str> = e.failing.iter().map(|(f, _)| f.as_str()).collect();
        for c in now.iter().filter(|c| !declared.contains(c)) {
            out.refused.push(format!(
                "[verify.expect.{}] sub-criterion {c} now fails: not added to `failing` on its own",
                r.id
            ));
        }
        let kept: Vec<&str> = declared
            .iter()
            .copied()
            .filter(|d| now.contains(d))
            .collect();
        if kept.len() < declared.len() && !kept.is_empty() {
            if let Some(list) = table["failing"]
                .as_value_mut()
                .and_then(|x| x.as_array_mut())
            {
                list.retain(|x| x.as_str().is_some_and(|s| kept.contains(&s)));
                out.changed.push(format!(
                    "[verify.expect.{}] failing: {} → {}",
                    r.id,
                    declared.join(", "),
                    kept.join(", ")
                ));
            }
        } else if kept.is_empty() && !declared.is_empty() {
            out.refused.push(format!(
                "[verify.expect.{}]: every declared sub-criterion now holds; remove the table by \
                 hand",
                r.id
            ));
        }
    }
    for p in &v.pins {
        if let PinVerdict::Differs { .. } = p.verdict {
            let derived = p.derived.clone();
            let slot = &mut doc["verify"]["expect"][p.what.as_str()][p.state.as_str()];
            out.changed.push(format!(
                "[verify.expect.{}] {}: \"{}\" → \"{derived}\"",
                p.what, p.state, p.expected
            ));
            set(slot, Value::from(derived));
        }
    }
    out.text = doc.to_string();
    Ok(out)
}

/// The lines that differ between `old` and `new` (which have the same layout), as `-`/`+`
/// pairs with their line numbers.
pub fn diff(file: &str, old: &str, new: &str) -> String {
    let mut out = String::new();
    for (i, (a, b)) in old.lines().zip(new.lines()).enumerate() {
        if a != b {
            out.push_str(&format!("{file}:{}\n- {a}\n+ {b}\n", i + 1));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Measured values are written to 4 significant digits, as the model files declare them.
    #[test]
    fn values_keep_four_significant_digits() {
        for (v, want) in [
            (0.264537, 0.2645),
            (188.7712, 188.8),
            (-0.0023521, -0.002352),
            (1.045e-9, 1.045e-9),
        ] {
            let got = rounded(v).as_float().unwrap();
            assert!((got - want).abs() <= 1e-12 * want.abs(), "{v}: {got}");
        }
        assert!(rounded(f64::INFINITY).as_float().unwrap().is_infinite());
    }
}
