//! The search space: a tuned gain ([`Knob`]) with its range, read from `--vary` or defaulted,
//! and its log-spaced grid.

use vocesc_core::Model;

use crate::sweep::{vary, Slot};

/// A tuned gain and its allowed range.
#[derive(Clone, Debug, PartialEq)]
pub struct Knob {
    /// Where it lives in the model file.
    pub slot: Slot,
    /// Its name (as `--vary` writes it).
    pub name: String,
    /// The model file's value.
    pub own: f64,
    /// Lower end of the range.
    pub lo: f64,
    /// Upper end of the range.
    pub hi: f64,
}

pub(super) fn bad(msg: String) -> anyhow::Error {
    anyhow::anyhow!(msg)
}

/// Parse `NAME=lo:hi` or `NAME=value` into a knob of `model`.
pub fn parse_knob(model: &Model, arg: &str) -> anyhow::Result<Knob> {
    let (name, range) = arg
        .split_once('=')
        .ok_or_else(|| bad(format!("--vary {arg:?}: expected NAME=lo:hi or NAME=value")))?;
    let slot = vary::resolve(model, name)?;
    if !matches!(slot, Slot::Esc { .. }) {
        return Err(bad(format!(
            "--vary {arg:?}: tune varies gains of [esc] only (k, omega, a[i], c[i]); {} is not one",
            slot.name(model)
        )));
    }
    let num = |s: &str| -> anyhow::Result<f64> {
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(bad(format!(
                "--vary {arg:?}: {:?} is not a finite number",
                s.trim()
            ))),
        }
    };
    let (lo, hi) = match range.split_once(':') {
        Some((l, h)) => (num(l)?, num(h)?),
        None => {
            let v = num(range)?;
            (v, v)
        }
    };
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    if lo != hi && (lo == 0.0 || hi == 0.0 || lo.signum() != hi.signum()) {
        return Err(bad(format!(
            "--vary {arg:?}: a range cannot reach or cross 0 (it is searched on a log scale)"
        )));
    }
    Ok(Knob {
        name: slot.name(model),
        own: slot.value_in(model),
        slot,
        lo,
        hi,
    })
}

/// The default knobs: k, ω and every a_i within ×1/10…×10 of the model's values.
pub fn default_knobs(model: &Model) -> anyhow::Result<Vec<Knob>> {
    let mut names = vec!["k".to_string(), "omega".to_string()];
    names.extend((1..=model.n()).map(|i| format!("a[{i}]")));
    let mut knobs = Vec::new();
    for name in names {
        let slot = vary::resolve(model, &format!("esc.{name}"))?;
        let own = slot.value_in(model);
        if own == 0.0 {
            // A zero gain has no scale to search around; leave it as written.
            continue;
        }
        let (a, b) = (own / 10.0, own * 10.0);
        knobs.push(Knob {
            name: slot.name(model),
            own,
            slot,
            lo: a.min(b),
            hi: a.max(b),
        });
    }
    Ok(knobs)
}

/// `per` log-spaced values from lo to hi, the one nearest the model file's value replaced by it
/// (so a gain left alone is the file's number exactly).
pub fn grid(k: &Knob, per: usize) -> Vec<f64> {
    let last = (per - 1) as f64;
    let (a, b) = (k.lo.abs().ln(), k.hi.abs().ln());
    let mut v: Vec<f64> = (0..per)
        .map(|i| k.lo.signum() * (a + (b - a) * i as f64 / last).exp())
        .collect();
    v[0] = k.lo;
    v[per - 1] = k.hi;
    if k.own != 0.0 && k.own >= k.lo && k.own <= k.hi {
        let near = |x: &f64| (x / k.own).abs().ln().abs();
        if let Some(i) = (0..per).min_by(|&i, &j| near(&v[i]).total_cmp(&near(&v[j]))) {
            v[i] = k.own;
        }
    }
    v
}
