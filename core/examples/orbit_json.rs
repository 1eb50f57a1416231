//! Print a model's periodic orbit (issue 30) as one JSON object. Used by
//! `tests/oracles/test_orbit_scipy.py`, which solves for the same orbit with scipy's DOP853 and
//! root finder.
//!
//! Usage: `cargo run -p vocesc-core --example orbit_json -- MODEL.toml [--omega W] [--tolerance T] [--samples S] [--rtol R]
//! [--atol A]`;
//! prints `{"omega", "period", "start", "mean", "min", "max", "ripple", "drift", "multipliers"
//! ([re, im] pairs, largest modulus first), "max_multiplier", "decay_rate", "stability",
//! "residual", "iterations", "jacobian", "settings": {"rtol", "atol", "tolerance"}}`, where
//! `drift` has one entry per coordinate, null unless it is cyclic.

use serde_json::json;
use vocesc_core::orbit::{find_orbit, warm_up, PeriodMap, Settings};
use vocesc_core::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: orbit_json MODEL.toml [--omega W] [--tolerance T] [--samples S] [--rtol R] [--atol A]")?;
    let mut settings = Settings::default();
    let mut omega = None;
    while let Some(flag) = args.next() {
        let value: f64 = args.next().ok_or("a flag needs a value")?.parse()?;
        match flag.as_str() {
            "--omega" => omega = Some(value),
            "--tolerance" => settings.tolerance = value,
            "--samples" => settings.samples = value as usize,
            "--rtol" => settings.rtol = value,
            "--atol" => settings.atol = value,
            other => return Err(format!("unknown flag {other}").into()),
        }
    }
    let model = Model::load(&path)?;
    let mut map = PeriodMap::new(&model, settings.options())?;
    if let Some(w) = omega {
        map.set_law(map.law().with_omega(w)?);
    }
    let guess = warm_up(&mut map, &model, 100)?;
    let o = find_orbit(&mut map, &guess, &settings)?;
    let out = json!({
        "omega": o.omega,
        "period": o.period,
        "start": o.start,
        "mean": o.mean,
        "min": o.min,
        "max": o.max,
        "ripple": o.ripple(),
        "drift": o.drift,
        "multipliers": o.multipliers.iter().map(|m| [m.re, m.im]).collect::<Vec<_>>(),
        "max_multiplier": o.max_multiplier,
        "decay_rate": o.decay_rate,
        "stability": o.stability.words(),
        "residual": o.residual,
        "iterations": o.iterations,
        "jacobian": o.jacobian.words(),
        "settings": {"rtol": settings.rtol, "atol": settings.atol, "tolerance": settings.tolerance},
    });
    println!("{out}");
    Ok(())
}
