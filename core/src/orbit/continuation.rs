//! Following an orbit in ω or k: natural-parameter steps (secant predictor in ln p, Newton at
//! fixed p), pseudo-arclength in (x, ln p) where a natural step fails, and a stop, named, at a
//! fold or where a multiplier leaves or enters the unit circle.

use std::time::Instant;

use nalgebra::{Complex, DMatrix, DVector};

use super::period_map::PeriodMap;
use super::shoot::{free_indices, newton, scaled_residual, summarise, Converged, Orbit, Settings};
use crate::esc::EscLaw;

/// The parameter followed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parameter {
    /// The dither frequency ω (rad/s).
    Omega,
    /// The learning rate k.
    K,
}

impl Parameter {
    /// As written on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Parameter::Omega => "omega",
            Parameter::K => "k",
        }
    }

    /// The value in `law`.
    pub fn value(&self, law: &EscLaw) -> f64 {
        match self {
            Parameter::Omega => law.omega(),
            Parameter::K => law.k(),
        }
    }

    /// `law` with this parameter set to `v`.
    pub fn set(&self, law: &EscLaw, v: f64) -> crate::error::Result<EscLaw> {
        match self {
            Parameter::Omega => law.with_omega(v),
            Parameter::K => EscLaw::new(law.c().to_vec(), law.a().to_vec(), v, law.omega()),
        }
    }
}

/// What to follow, how far, within what budget.
#[derive(Clone, Debug, PartialEq)]
pub struct Continuation {
    /// The parameter.
    pub parameter: Parameter,
    /// The end value (the start is the starting orbit's).
    pub to: f64,
    /// Points from the start to `to`, geometrically spaced, both ends included.
    pub points: usize,
    /// Wall-clock budget in seconds.
    pub max_seconds: f64,
}

/// One orbit along the branch.
#[derive(Clone, Debug)]
pub struct BranchPoint {
    /// The parameter's value.
    pub value: f64,
    /// The orbit there.
    pub orbit: Orbit,
    /// Whether a pseudo-arclength step found it (a natural step had failed).
    pub arclength: bool,
}

/// Why the branch ends.
#[derive(Clone, Debug, PartialEq)]
pub enum BranchEnd {
    /// It reached the end value.
    Reached,
    /// The branch turns back in the parameter (a fold of cycles): no orbit continues past it.
    Fold {
        /// The estimated parameter of the turn.
        at: f64,
    },
    /// A real multiplier crossed −1 between the last two points.
    PeriodDoubling {
        /// The estimated parameter of the crossing.
        at: f64,
        /// The crossing multiplier at the last point.
        multiplier: Complex<f64>,
    },
    /// A complex pair crossed the unit circle.
    NeimarkSacker {
        /// The estimated parameter of the crossing.
        at: f64,
        /// The crossing multiplier at the last point.
        multiplier: Complex<f64>,
    },
    /// A real multiplier crossed +1 (a fold, transcritical or pitchfork of cycles).
    MultiplierAtOne {
        /// The estimated parameter of the crossing.
        at: f64,
        /// The crossing multiplier at the last point.
        multiplier: Complex<f64>,
    },
    /// Neither a natural nor an arclength step converged past `at`.
    Lost {
        /// The last parameter reached.
        at: f64,
        /// Newton's or the integrator's reason.
        reason: String,
    },
    /// The wall-clock budget ran out at `at`.
    Budget {
        /// The last parameter reached.
        at: f64,
    },
}

impl BranchEnd {
    /// In words, for a summary line.
    pub fn words(&self, parameter: Parameter) -> String {
        let p = parameter.name();
        match self {
            BranchEnd::Reached => "reached the end of the range".into(),
            BranchEnd::Fold { at } => {
                format!("fold of cycles at {p} ≈ {at:.6}: the branch turns back")
            }
            BranchEnd::PeriodDoubling { at, multiplier } => format!(
                "period doubling at {p} ≈ {at:.6} (multiplier {:.4} crossed −1)",
                multiplier.re
            ),
            BranchEnd::NeimarkSacker { at, multiplier } => format!(
                "Neimark–Sacker at {p} ≈ {at:.6} (multipliers {:.4} ± {:.4}i crossed the unit circle)",
                multiplier.re,
                multiplier.im.abs()
            ),
            BranchEnd::MultiplierAtOne { at, multiplier } => format!(
                "a real multiplier crossed +1 at {p} ≈ {at:.6} ({:.4}): fold, transcritical or pitchfork of cycles",
                multiplier.re
            ),
            BranchEnd::Lost { at, reason } => {
                format!("lost the orbit after {p} = {at:.6}: {reason}")
            }
            BranchEnd::Budget { at } => {
                format!("not resolved within the budget: stopped at {p} = {at:.6}")
            }
        }
    }
}

/// A followed branch of orbits.
#[derive(Clone, Debug)]
pub struct Branch {
    /// The parameter.
    pub parameter: Parameter,
    /// The orbits, in the order found.
    pub points: Vec<BranchPoint>,
    /// Why it ends.
    pub end: BranchEnd,
}

/// Follow `start` (an orbit of `map` at its current law) to `spec.to`. `progress` is called after
/// each point with (points done, points planned, value).
pub fn continue_orbit(
    map: &mut PeriodMap,
    start: Orbit,
    spec: &Continuation,
    settings: &Settings,
    progress: &mut dyn FnMut(usize, usize, f64),
) -> Branch {
    let clock = Instant::now();
    let parameter = spec.parameter;
    let base = map.law().clone();
    let p0 = parameter.value(&base);
    let points = spec.points.max(2);
    let targets: Vec<f64> = (1..points)
        .map(|i| p0 * (spec.to / p0).powf(i as f64 / (points - 1) as f64))
        .collect();
    let direction = (spec.to - p0).signum();
    let free = free_indices(map);
    let mut branch = Branch {
        parameter,
        points: vec![BranchPoint {
            value: p0,
            orbit: start,
            arclength: false,
        }],
        end: BranchEnd::Reached,
    };
    progress(1, points, p0);
    let mut next = 0;
    while next < targets.len() {
        let last = branch.points.last().map_or(p0, |b| b.value);
        if clock.elapsed().as_secs_f64() > spec.max_seconds {
            branch.end = BranchEnd::Budget { at: last };
            break;
        }
        let target = targets[next];
        if (target - last) * direction <= 0.0 {
            next += 1;
            continue;
        }
        let guess = predict(&branch, target, &free);
        let found = set(map, &base, parameter, target)
            .and_then(|_| newton(map, &guess, settings).map_err(|e| e.to_string()));
        let (value, solved, arclength) = match found {
            Ok(solved) => (target, solved, false),
            Err(natural) => match arclength_step(map, &base, parameter, &branch, &free, settings) {
                Ok((value, solved)) if (value - last) * direction > 0.0 => (value, solved, true),
                Ok(_) => {
                    branch.end = BranchEnd::Fold { at: last };
                    break;
                }
                Err(reason) => {
                    branch.end = BranchEnd::Lost {
                        at: last,
                        reason: format!("{natural}; pseudo-arclength: {reason}"),
                    };
                    break;
                }
            },
        };
        if set(map, &base, parameter, value).is_err() {
            branch.end = BranchEnd::Lost {
                at: last,
                reason: format!("{} = {value} is not a valid gain", parameter.name()),
            };
            break;
        }
        let orbit = match summarise(map, solved, settings) {
            Ok(o) => o,
            Err(e) => {
                branch.end = BranchEnd::Lost {
                    at: last,
                    reason: e.to_string(),
                };
                break;
            }
        };
        let previous = branch.points.last().map(|b| b.orbit.max_multiplier);
        branch.points.push(BranchPoint {
            value,
            orbit,
            arclength,
        });
        progress(branch.points.len(), points, value);
        if let Some(end) = crossing(&branch, previous) {
            branch.end = end;
            break;
        }
        if !arclength {
            next += 1;
        }
    }
    // Leave the map at the start's law.
    map.set_law(base);
    branch
}

fn set(map: &mut PeriodMap, base: &EscLaw, parameter: Parameter, v: f64) -> Result<(), String> {
    let law = parameter.set(base, v).map_err(|e| e.to_string())?;
    map.set_law(law);
    Ok(())
}

/// The secant predictor in ln p through the last two points (the last point alone at first).
fn predict(branch: &Branch, target: f64, free: &[usize]) -> Vec<f64> {
    let pts = &branch.points;
    let last = &pts[pts.len() - 1];
    let mut guess = last.orbit.start.clone();
    if pts.len() >= 2 {
        let prev = &pts[pts.len() - 2];
        let span = last.value.ln() - prev.value.ln();
        if span != 0.0 {
            let s = (target.ln() - last.value.ln()) / span;
            for &i in free {
                guess[i] += s * (last.orbit.start[i] - prev.orbit.start[i]);
            }
        }
    }
    guess
}

/// One pseudo-arclength step in (x_free, ln p) along the secant of the last two points, of the
/// secant's length; gives the parameter value and the converged orbit there.
fn arclength_step(
    map: &mut PeriodMap,
    base: &EscLaw,
    parameter: Parameter,
    branch: &Branch,
    free: &[usize],
    settings: &Settings,
) -> Result<(f64, Converged), String> {
    let pts = &branch.points;
    if pts.len() < 2 {
        return Err("needs two points on the branch".into());
    }
    let (a, b) = (&pts[pts.len() - 2], &pts[pts.len() - 1]);
    let m = free.len();
    let pack = |p: &BranchPoint| -> DVector<f64> {
        DVector::from_fn(m + 1, |r, _| {
            if r < m {
                p.orbit.start[free[r]]
            } else {
                p.value.ln()
            }
        })
    };
    let (ya, yb) = (pack(a), pack(b));
    let secant = &yb - &ya;
    let length = secant.norm();
    if length == 0.0 {
        return Err("the last two points coincide".into());
    }
    let tangent = secant / length;
    let predicted = &yb + &tangent * length;
    let mut y = predicted.clone();
    let mut x = b.orbit.start.clone();
    let eps = 1e-6;
    for it in 0..settings.max_iterations {
        for r in 0..m {
            x[free[r]] = y[r];
        }
        let p = y[m].exp();
        set(map, base, parameter, p)?;
        let (px, jac) = map.apply_with_jacobian(&x).map_err(|e| e.to_string())?;
        let res = scaled_residual(free, &x, &px);
        let along = tangent.dot(&(&y - &predicted));
        if res <= settings.tolerance && along.abs() <= settings.tolerance * (1.0 + y.norm()) {
            return Ok((
                p,
                Converged {
                    x,
                    px,
                    jacobian: jac,
                    residual: res,
                    iterations: it,
                },
            ));
        }
        set(map, base, parameter, (y[m] + eps).exp())?;
        let pp = map.apply(&x).map_err(|e| e.to_string())?;
        let mut aug = DMatrix::zeros(m + 1, m + 1);
        let mut rhs = DVector::zeros(m + 1);
        for r in 0..m {
            for c in 0..m {
                aug[(r, c)] = jac[(free[r], free[c])] - if r == c { 1.0 } else { 0.0 };
            }
            aug[(r, m)] = (pp[free[r]] - px[free[r]]) / eps;
            rhs[r] = -(px[free[r]] - x[free[r]]);
        }
        for c in 0..=m {
            aug[(m, c)] = tangent[c];
        }
        rhs[m] = -along;
        let step = aug
            .lu()
            .solve(&rhs)
            .ok_or("the arclength system is singular")?;
        if step.iter().any(|v| !v.is_finite()) {
            return Err("the arclength step is not finite".into());
        }
        y += step;
    }
    Err(format!(
        "{} iterations without convergence",
        settings.max_iterations
    ))
}

/// The end a multiplier crossing of the unit circle between the last two points gives, if any.
fn crossing(branch: &Branch, previous: Option<f64>) -> Option<BranchEnd> {
    let last = branch.points.last()?;
    let before = previous?;
    let now = last.orbit.max_multiplier;
    if !(before.is_finite() && now.is_finite()) || ((before - 1.0) * (now - 1.0)) > 0.0 {
        return None;
    }
    let pts = &branch.points;
    let (pa, pb) = (pts[pts.len() - 2].value, last.value);
    let at = if now != before {
        pa + (pb - pa) * (1.0 - before) / (now - before)
    } else {
        pb
    };
    // The crossing multiplier: the one nearest the unit circle at the point past the crossing
    // (the largest one when the orbit lost stability).
    let mu = *last
        .orbit
        .multipliers
        .iter()
        .min_by(|a, b| (a.norm() - 1.0).abs().total_cmp(&(b.norm() - 1.0).abs()))?;
    Some(if mu.im.abs() > 1e-6 * mu.norm().max(1e-300) {
        BranchEnd::NeimarkSacker { at, multiplier: mu }
    } else if mu.re < 0.0 {
        BranchEnd::PeriodDoubling { at, multiplier: mu }
    } else {
        BranchEnd::MultiplierAtOne { at, multiplier: mu }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::orbit::{find_orbit, PeriodMap};

    fn mass_spring() -> crate::Model {
        crate::Model::parse(
            include_str!("../../../models/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap()
    }

    /// One pseudo-arclength step along mass_spring's branch in ω (from orbits at 50 and 49 rad/s)
    /// lands on the branch: at the ω it returns, plain Newton at fixed ω (the natural corrector,
    /// another code path) finds the same orbit, and the step is about as long as the secant.
    #[test]
    fn an_arclength_step_lands_on_the_branch() {
        let model = mass_spring();
        let settings = Settings::default();
        let mut map = PeriodMap::new(&model, settings.options()).unwrap();
        let base = map.law().clone();
        let guess = [1.0, 0.0, 20.0 / 3.0];
        let mut points = Vec::new();
        for w in [50.0, 49.0] {
            map.set_law(base.with_omega(w).unwrap());
            let orbit = find_orbit(&mut map, &guess, &settings).unwrap();
            points.push(BranchPoint {
                value: w,
                orbit,
                arclength: false,
            });
        }
        let branch = Branch {
            parameter: Parameter::Omega,
            points,
            end: BranchEnd::Reached,
        };
        let free = free_indices(&map);
        let (w, solved) =
            arclength_step(&mut map, &base, Parameter::Omega, &branch, &free, &settings).unwrap();
        // The secant in (x, ln ω) is dominated by ln ω here, so the step goes about as far again.
        assert!((w - 49.0 * 49.0 / 50.0).abs() < 0.05, "ω = {w}");
        map.set_law(base.with_omega(w).unwrap());
        let natural = find_orbit(&mut map, &guess, &settings).unwrap();
        for (a, b) in solved.x.iter().zip(&natural.start) {
            assert!((a - b).abs() < 1e-8 * (1.0 + b.abs()), "{a} vs {b}");
        }
        assert!(solved.residual <= settings.tolerance);
    }
}
