//! Validation: a raw model file (see [`super::schema`]) becomes a [`Model`], section by section.
//! Every value is read through [`super::read`], so every problem is reported at its file, line
//! and column with what was expected.

use super::baseline::build_baseline;
use super::map::build_map;
use super::read::{
    check_names, check_new_name, list, positive_float, positive_int, scalar, scalar_vec, Cx, Scope,
};
use super::schema::*;
use super::verify::build_verify;
use super::*;
use crate::error::{Error, Result};
use crate::expr;

/// Validate model text. `file` is used in messages, `default_name` when the file has no `name`.
pub(super) fn parse(text: &str, file: &str, default_name: &str) -> Result<Model> {
    let mut cx = Cx {
        file,
        src: text,
        vars: Vec::new(),
    };
    if text.len() > MAX_FILE_BYTES {
        return Err(Error::FileTooLarge {
            path: file.to_string(),
            bytes: text.len() as u64,
            limit: MAX_FILE_BYTES,
        });
    }
    let raw: RawModel = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let message = e.message().trim_end().replace('\n', "; ");
        cx.err(span, message)
    })?;
    for c in raw.plant.coordinates.get_ref() {
        cx.vars.push(c.get_ref().clone());
        cx.vars.push(format!("{}{VELOCITY_SUFFIX}", c.get_ref()));
    }
    build(&cx, raw, default_name)
}

/// Parameters, in file order; each may use the ones above it.
fn build_parameters(cx: &Cx, raw: &RawModel) -> Result<Vec<Parameter>> {
    let mut parameters: Vec<Parameter> = Vec::new();
    for (name, value) in &raw.parameters {
        let taken: Vec<&str> = parameters.iter().map(|p| p.name.as_str()).collect();
        check_new_name(cx, name, "parameter", &taken)?;
        let what = format!("parameter `{}`", name.get_ref());
        let v = scalar(cx, value, &parameters, &what).map_err(|e| {
            // A name that is defined further down deserves a more precise hint.
            if let (Error::Model(m), RawScalar::Expr(text)) = (&e, value.get_ref()) {
                if let Ok(p) = expr::parse(text) {
                    for (sym, _) in &p.symbols {
                        let later = raw.parameters.keys().any(|k| k.get_ref() == sym)
                            && !parameters.iter().any(|q| &q.name == sym);
                        if later && m.message.contains(&format!("`{sym}`")) {
                            return cx.err(
                                value.span(),
                                format!("{what} uses `{sym}`, which is defined below it; parameters may only use parameters defined above them"),
                            );
                        }
                    }
                }
            }
            e
        })?;
        parameters.push(Parameter {
            name: name.get_ref().clone(),
            expr: v.expr,
            value: v.value,
        });
    }

    Ok(parameters)
}

/// Coordinate names (each also names its velocity `<q>_dot`).
fn build_coordinates(cx: &Cx, plant: &RawPlant, parameters: &[Parameter]) -> Result<Vec<String>> {
    let coords = plant.coordinates.get_ref();
    if coords.is_empty() {
        return Err(cx.err(
            plant.coordinates.span(),
            "plant.coordinates is empty; expected at least one coordinate name such as [\"x\"]",
        ));
    }
    let mut coordinates: Vec<String> = Vec::new();
    for c in coords {
        let mut taken: Vec<String> = parameters.iter().map(|p| p.name.clone()).collect();
        for q in &coordinates {
            taken.push(q.clone());
            taken.push(format!("{q}{VELOCITY_SUFFIX}"));
        }
        let taken: Vec<&str> = taken.iter().map(String::as_str).collect();
        check_new_name(cx, c, "coordinate", &taken)?;
        let vel = format!("{}{VELOCITY_SUFFIX}", c.get_ref());
        if taken.contains(&vel.as_str()) || parameters.iter().any(|p| p.name == vel) {
            return Err(cx.err(
                c.span(),
                format!(
                    "the velocity name `{vel}` of coordinate `{}` is already used",
                    c.get_ref()
                ),
            ));
        }
        coordinates.push(c.get_ref().clone());
    }
    Ok(coordinates)
}

/// What the `[plant]` table defines besides the coordinates.
struct PlantParts {
    f: Vec<Expr>,
    j: Expr,
    minimizer: Vec<Option<f64>>,
    units: Units,
}

/// f(q, q̇), J(q), the minimizer q* and the units of `[plant]`.
fn build_plant(
    cx: &Cx,
    plant: &RawPlant,
    parameters: &[Parameter],
    coordinates: &[String],
) -> Result<PlantParts> {
    let n = coordinates.len();
    let velocities: Vec<String> = coordinates
        .iter()
        .map(|q| format!("{q}{VELOCITY_SUFFIX}"))
        .collect();
    if plant.f.get_ref().len() != n {
        return Err(cx.err(
            plant.f.span(),
            format!(
                "plant.f has {} entries, expected {n} (one acceleration per coordinate: {})",
                plant.f.get_ref().len(),
                list(&coordinates.iter().map(String::as_str).collect::<Vec<_>>())
            ),
        ));
    }
    let scope_f = Scope {
        parameters,
        positions: coordinates,
        velocities: velocities.clone(),
        allow_velocities: true,
        allow_positions: true,
    };
    let mut f = Vec::with_capacity(n);
    for (i, s) in plant.f.get_ref().iter().enumerate() {
        let what = format!("plant.f[{}] (acceleration of `{}`)", i + 1, coordinates[i]);
        let parsed = cx.parse_expr(s, &what)?;
        check_names(cx, s, &parsed, &scope_f, &what)?;
        f.push(parsed.expr);
    }

    // J(q).
    let scope_j = Scope {
        allow_velocities: false,
        ..scope_f
    };
    let parsed_j = cx.parse_expr(&plant.j, "plant.J")?;
    check_names(cx, &plant.j, &parsed_j, &scope_j, "plant.J")?;
    let j = parsed_j.expr;

    // Minimizer q*.
    let mut minimizer = vec![None; n];
    if let Some(m) = &plant.minimizer {
        for (name, value) in m.get_ref() {
            let Some(i) = coordinates.iter().position(|q| q == name.get_ref()) else {
                return Err(cx.err(
                    name.span(),
                    format!(
                        "plant.minimizer names `{}`, which is not a coordinate; expected one of {}",
                        name.get_ref(),
                        list(&coordinates.iter().map(String::as_str).collect::<Vec<_>>())
                    ),
                ));
            };
            let what = format!("plant.minimizer.{}", name.get_ref());
            minimizer[i] = Some(scalar(cx, value, parameters, &what)?.value);
        }
    }

    let mut units = Units {
        time: "s".into(),
        coordinates: vec![None; n],
    };
    if let Some(u) = &plant.units {
        for (name, unit) in u {
            if name.get_ref() == "t" {
                units.time = unit.clone();
            } else if let Some(i) = coordinates.iter().position(|q| q == name.get_ref()) {
                units.coordinates[i] = Some(unit.clone());
            } else {
                return Err(cx.err(
                    name.span(),
                    format!(
                        "plant.units names `{}`; expected `t` or a coordinate",
                        name.get_ref()
                    ),
                ));
            }
        }
    }

    Ok(PlantParts {
        f,
        j,
        minimizer,
        units,
    })
}

/// C, A, k and ω of `[esc]`.
fn build_gains(cx: &Cx, esc: &RawEsc, n: usize, parameters: &[Parameter]) -> Result<Gains> {
    let gains = Gains {
        c: scalar_vec(cx, &esc.c, n, parameters, "esc.c")?,
        a: scalar_vec(cx, &esc.a, n, parameters, "esc.a")?,
        k: scalar(cx, &esc.k, parameters, "esc.k")?,
        omega: scalar(cx, &esc.omega, parameters, "esc.omega")?,
    };
    if gains.omega.value <= 0.0 {
        return Err(cx.err(
            esc.omega.span(),
            format!(
                "esc.omega must be positive (rad/s), got {}",
                gains.omega.value
            ),
        ));
    }

    Ok(gains)
}

/// q(0), q̇(0) and û(0) of `[initial]`.
fn build_initial(
    cx: &Cx,
    init: &RawInitial,
    n: usize,
    parameters: &[Parameter],
) -> Result<Initial> {
    let q0 = scalar_vec(cx, &init.q, n, parameters, "initial.q")?;
    let q_dot0 = match &init.q_dot {
        Some(v) => scalar_vec(cx, v, n, parameters, "initial.q_dot")?
            .into_iter()
            .map(|v| v.value)
            .collect(),
        None => vec![0.0; n],
    };
    let u_hat0 = match &init.u_hat {
        Some(v) => scalar(cx, v, parameters, "initial.u_hat")?.value,
        None => 0.0,
    };

    Ok(Initial {
        q: q0.into_iter().map(|v| v.value).collect(),
        q_dot: q_dot0,
        u_hat: u_hat0,
    })
}

/// `[simulation]`: horizon, samples, integrator, bound, averaging nodes.
fn build_simulation(cx: &Cx, sim: &RawSimulation, parameters: &[Parameter]) -> Result<Simulation> {
    let t_end = scalar(cx, &sim.t_end, parameters, "simulation.t_end")?.value;
    if t_end <= 0.0 {
        return Err(cx.err(
            sim.t_end.span(),
            format!("simulation.t_end must be positive (seconds), got {t_end}"),
        ));
    }
    let samples = match &sim.samples {
        Some(s) => positive_int(cx, s, "simulation.samples", 2, 10_000_000)? as usize,
        None => 2001,
    };
    let kind = sim
        .integrator
        .as_ref()
        .map_or(RawIntegrator::Rk4, |s| *s.get_ref());
    let integrator = match kind {
        RawIntegrator::Rk4 => {
            for (opt, name) in [(&sim.rtol, "rtol"), (&sim.atol, "atol")] {
                if let Some(v) = opt {
                    return Err(cx.err(
                        v.span(),
                        format!("simulation.{name} applies to integrator = \"dp5\"; rk4 takes steps_per_period"),
                    ));
                }
            }
            IntegratorChoice::Rk4 {
                steps_per_period: match &sim.steps_per_period {
                    Some(s) => Some(positive_int(
                        cx,
                        s,
                        "simulation.steps_per_period",
                        4,
                        100_000_000,
                    )?),
                    None => None,
                },
            }
        }
        RawIntegrator::Dp5 | RawIntegrator::Dop853 => {
            if let Some(s) = &sim.steps_per_period {
                let name = if matches!(kind, RawIntegrator::Dp5) {
                    "dp5"
                } else {
                    "dop853"
                };
                return Err(cx.err(
                    s.span(),
                    format!("simulation.steps_per_period applies to integrator = \"rk4\"; {name} takes rtol and atol"),
                ));
            }
            let rtol = match &sim.rtol {
                Some(v) => positive_float(cx, v, "simulation.rtol")?,
                None => 1e-8,
            };
            let atol = match &sim.atol {
                Some(v) => positive_float(cx, v, "simulation.atol")?,
                None => 1e-10,
            };
            if matches!(kind, RawIntegrator::Dp5) {
                IntegratorChoice::Dp5 { rtol, atol }
            } else {
                IntegratorChoice::Dop853 { rtol, atol }
            }
        }
    };
    let bound = match &sim.bound {
        Some(v) => positive_float(cx, v, "simulation.bound")?,
        None => 1e8,
    };
    let average_nodes = match &sim.average_nodes {
        Some(v) => positive_int(cx, v, "simulation.average_nodes", 4, 1 << 16)? as usize,
        None => DEFAULT_AVERAGE_NODES,
    };

    Ok(Simulation {
        t_end,
        samples,
        integrator,
        bound,
        average_nodes,
    })
}

/// `[parameter_info]`: every key must name a parameter.
fn build_parameter_info(
    cx: &Cx,
    raw: &RawModel,
    parameters: &[Parameter],
) -> Result<Vec<ParameterInfo>> {
    let mut info = vec![ParameterInfo::default(); parameters.len()];
    for (name, i) in &raw.parameter_info {
        let Some(p) = parameters.iter().position(|p| &p.name == name.get_ref()) else {
            let names: Vec<&str> = parameters.iter().map(|p| p.name.as_str()).collect();
            return Err(cx.err(
                name.span(),
                format!(
                    "parameter_info names `{}`, which is not a parameter (parameters: {})",
                    name.get_ref(),
                    list(&names)
                ),
            ));
        };
        info[p] = ParameterInfo {
            unit: i.unit.clone(),
            description: i.description.clone(),
        };
    }
    Ok(info)
}

fn build(cx: &Cx, raw: RawModel, default_name: &str) -> Result<Model> {
    let parameters = build_parameters(cx, &raw)?;
    let parameter_info = build_parameter_info(cx, &raw, &parameters)?;
    let coordinates = build_coordinates(cx, &raw.plant, &parameters)?;
    let n = coordinates.len();
    let PlantParts {
        f,
        j,
        minimizer,
        units,
    } = build_plant(cx, &raw.plant, &parameters, &coordinates)?;
    let gains = build_gains(cx, &raw.esc, n, &parameters)?;
    let initial = build_initial(cx, &raw.initial, n, &parameters)?;
    let simulation = build_simulation(cx, &raw.simulation, &parameters)?;
    let baseline = match &raw.baseline {
        Some(b) => Some(build_baseline(cx, b, &parameters, n, gains.omega.value)?),
        None => None,
    };
    let map = match &raw.map {
        Some(m) => build_map(cx, m, &parameters)?,
        None => MapDefaults::default(),
    };
    let name = raw
        .name
        .as_ref()
        .map_or_else(|| default_name.to_string(), |s| s.get_ref().clone());
    Ok(Model {
        name,
        description: raw.description.clone().unwrap_or_default(),
        file: cx.file.to_string(),
        parameters,
        parameter_info,
        coordinates,
        f,
        j,
        minimizer,
        gains,
        initial,
        simulation,
        units,
        baseline,
        verify: raw
            .verify
            .as_ref()
            .map(|v| build_verify(cx, v))
            .transpose()?,
        map,
    })
}
