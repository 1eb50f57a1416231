//! Single shooting: damped Newton on P(x) − x over the non-cyclic components, then the orbit's
//! period mean, ripple and Floquet multipliers.

use nalgebra::{Complex, DMatrix, DVector};

use super::period_map::{MapError, PeriodMap};
use crate::integrate::Trajectory;

/// How an orbit is solved for and summarised.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// The integrator's relative tolerance (DOP853).
    pub rtol: f64,
    /// The integrator's absolute tolerance.
    pub atol: f64,
    /// Newton stops when max_i |P(x)_i − x_i| / (1 + |x_i|) is at most this.
    pub tolerance: f64,
    /// Most Newton iterations.
    pub max_iterations: usize,
    /// Samples of the one dense period (the ripple's grid, refined by a parabola at each extremum).
    pub samples: usize,
    /// Most integrator steps in one period (a budget: a stiff or diverging loop stops here).
    pub max_steps: u64,
    /// A multiplier within this of the unit circle leaves the stability undetermined.
    pub margin: f64,
    /// Wall-clock budget of one Newton solve, in seconds: past it the solve stops, not found.
    pub max_seconds: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            rtol: 1e-11,
            atol: 1e-13,
            tolerance: 1e-9,
            max_iterations: 40,
            samples: 1024,
            max_steps: 500_000,
            margin: 1e-6,
            max_seconds: 30.0,
        }
    }
}

impl Settings {
    /// The integrator options these settings give (DOP853).
    pub fn options(&self) -> crate::integrate::Options {
        crate::integrate::Options::dop853(self.rtol, self.atol).with_max_steps(self.max_steps)
    }
}

/// Linear stability of an orbit, from its largest nontrivial multiplier.
#[derive(Clone, Debug, PartialEq)]
pub enum Stability {
    /// Every nontrivial multiplier inside the unit circle by more than the margin.
    Stable,
    /// A multiplier outside the unit circle by more than the margin.
    Unstable,
    /// The largest multiplier is within the margin of the unit circle: linearization does not
    /// decide.
    Undetermined,
}

impl Stability {
    /// In words.
    pub fn words(&self) -> &'static str {
        match self {
            Stability::Stable => "stable",
            Stability::Unstable => "unstable",
            Stability::Undetermined => "undetermined (a multiplier on the unit circle)",
        }
    }
}

/// A periodic orbit of the loop (relative, when a coordinate is cyclic).
#[derive(Clone, Debug)]
pub struct Orbit {
    /// ω of the loop.
    pub omega: f64,
    /// T = 2π/ω.
    pub period: f64,
    /// The state x* at dither phase 0 (cyclic positions as the guess had them).
    pub start: Vec<f64>,
    /// Newton's last scaled residual max_i |P(x)_i − x_i| / (1 + |x_i|) (cyclic positions left
    /// out).
    pub residual: f64,
    /// Newton iterations taken.
    pub iterations: usize,
    /// Per coordinate: its advance per period when cyclic, None otherwise.
    pub drift: Vec<Option<f64>>,
    /// Each state component's mean over the period (q…, q̇…, û).
    pub mean: Vec<f64>,
    /// Each state component's least and largest value over the period.
    pub min: Vec<f64>,
    /// See `min`.
    pub max: Vec<f64>,
    /// The nontrivial Floquet multipliers, largest modulus first.
    pub multipliers: Vec<Complex<f64>>,
    /// The largest modulus among them (NaN when there are none).
    pub max_multiplier: f64,
    /// −ln max|μ| / T: positive when perturbations decay.
    pub decay_rate: f64,
    /// From `max_multiplier` and the margin.
    pub stability: Stability,
    /// The cyclic coordinates, whose trivial multiplier 1 is set aside.
    pub trivial: Vec<usize>,
    /// DP at the orbit (d × d, all components).
    pub monodromy: DMatrix<f64>,
    /// How DP was computed.
    pub jacobian: super::period_map::JacobianMethod,
    /// One dense period: states at `samples + 1` equal steps (integrals of the states appended).
    pub period_samples: Trajectory,
    /// The settings used.
    pub settings: Settings,
}

impl Orbit {
    /// Peak-to-peak ripple of each state component over the period (a cyclic position's is its
    /// drift included).
    pub fn ripple(&self) -> Vec<f64> {
        self.max.iter().zip(&self.min).map(|(a, b)| a - b).collect()
    }
}

/// Newton did not converge.
#[derive(Clone, Debug)]
pub struct NotFound {
    /// Why it stopped.
    pub reason: String,
    /// The smallest scaled residual seen.
    pub best_residual: f64,
    /// Where.
    pub best_iterate: Vec<f64>,
    /// Iterations taken.
    pub iterations: usize,
}

/// Why no orbit came out.
#[derive(Clone, Debug, thiserror::Error)]
pub enum OrbitError {
    /// Newton did not converge.
    #[error("no periodic orbit found: {} (best residual {:.3e} after {} iterations)", .0.reason, .0.best_residual, .0.iterations)]
    NotFound(NotFound),
    /// The loop diverged within a period.
    #[error(transparent)]
    Map(#[from] MapError),
}

/// The non-cyclic state indices: Newton's unknowns and equations.
pub(crate) fn free_indices(map: &PeriodMap) -> Vec<usize> {
    let n = map.cyclic().len();
    (0..map.dim())
        .filter(|&m| !(m < n && map.cyclic()[m]))
        .collect()
}

pub(crate) fn scaled_residual(free: &[usize], x: &[f64], px: &[f64]) -> f64 {
    free.iter()
        .map(|&i| (px[i] - x[i]).abs() / (1.0 + x[i].abs()))
        .fold(0.0, f64::max)
}

/// The result of Newton's iteration.
pub(crate) struct Converged {
    pub(crate) x: Vec<f64>,
    pub(crate) px: Vec<f64>,
    pub(crate) jacobian: DMatrix<f64>,
    pub(crate) residual: f64,
    pub(crate) iterations: usize,
}

/// Damped Newton from `guess` for P(x) = x on the free components.
pub(crate) fn newton(
    map: &mut PeriodMap,
    guess: &[f64],
    settings: &Settings,
) -> Result<Converged, OrbitError> {
    let clock = std::time::Instant::now();
    let over = |clock: &std::time::Instant| clock.elapsed().as_secs_f64() > settings.max_seconds;
    let free = free_indices(map);
    let mut x = guess.to_vec();
    let mut best = NotFound {
        reason: String::new(),
        best_residual: f64::INFINITY,
        best_iterate: x.clone(),
        iterations: 0,
    };
    for it in 0..=settings.max_iterations {
        let (px, jac) = match map.apply_with_jacobian(&x) {
            Ok(v) => v,
            Err(e) if it == 0 => return Err(e.into()),
            Err(_) => {
                best.reason = "the loop diverged within a period from Newton's iterate".into();
                return Err(OrbitError::NotFound(best));
            }
        };
        let res = scaled_residual(&free, &x, &px);
        if res < best.best_residual {
            best.best_residual = res;
            best.best_iterate = x.clone();
        }
        best.iterations = it;
        if res <= settings.tolerance {
            // One more full step: near a multiplier close to 1 (the flapper's slow pair) the
            // error in x is the residual over |1 − μ|, and the step removes most of it.
            if let Some(step) = newton_step(&jac, &free, &x, &px) {
                let polished: Vec<f64> = x.iter().zip(&step).map(|(a, s)| a + s).collect();
                if let Ok(pp) = map.apply(&polished) {
                    let r = scaled_residual(&free, &polished, &pp);
                    if r < res {
                        return Ok(Converged {
                            x: polished,
                            px: pp,
                            jacobian: jac,
                            residual: r,
                            iterations: it + 1,
                        });
                    }
                }
            }
            return Ok(Converged {
                x,
                px,
                jacobian: jac,
                residual: res,
                iterations: it,
            });
        }
        if it == settings.max_iterations {
            break;
        }
        if over(&clock) {
            best.reason = format!(
                "not resolved within the budget of {} s",
                settings.max_seconds
            );
            return Err(OrbitError::NotFound(best));
        }
        let Some(step) = newton_step(&jac, &free, &x, &px) else {
            best.reason = "DP − I is singular (a multiplier at 1)".into();
            return Err(OrbitError::NotFound(best));
        };
        let mut accepted = false;
        let mut lambda = 1.0;
        for _ in 0..10 {
            if over(&clock) {
                break;
            }
            let trial: Vec<f64> = x.iter().zip(&step).map(|(a, s)| a + lambda * s).collect();
            if let Ok(pt) = map.apply(&trial) {
                let r = scaled_residual(&free, &trial, &pt);
                if r.is_finite() && r < (1.0 - 1e-4 * lambda) * res {
                    x = trial;
                    accepted = true;
                    break;
                }
            }
            lambda *= 0.5;
        }
        if !accepted {
            best.reason = "the damped Newton step found no decrease of the residual".into();
            return Err(OrbitError::NotFound(best));
        }
    }
    best.reason = format!("{} iterations without convergence", settings.max_iterations);
    Err(OrbitError::NotFound(best))
}

/// The Newton step δ on the free components of x (zero elsewhere): (DP − I) δ = −(P(x) − x).
fn newton_step(jac: &DMatrix<f64>, free: &[usize], x: &[f64], px: &[f64]) -> Option<Vec<f64>> {
    let m = free.len();
    let a = DMatrix::from_fn(m, m, |r, c| {
        jac[(free[r], free[c])] - if r == c { 1.0 } else { 0.0 }
    });
    let b = DVector::from_fn(m, |r, _| x[free[r]] - px[free[r]]);
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    let sol = a.lu().solve(&b)?;
    let mut step = vec![0.0; x.len()];
    for (r, &i) in free.iter().enumerate() {
        step[i] = sol[r];
    }
    Some(step)
}

/// Most QR sweeps of the Schur iteration for the multipliers.
const MAX_SCHUR_ITERATIONS: usize = 10_000;

/// The eigenvalues of DP restricted to the free components, largest modulus first.
pub(crate) fn multipliers(jac: &DMatrix<f64>, free: &[usize]) -> Vec<Complex<f64>> {
    let m = free.len();
    let a = DMatrix::from_fn(m, m, |r, c| jac[(free[r], free[c])]);
    if a.iter().any(|v| !v.is_finite()) || m == 0 {
        return Vec::new();
    }
    let Some(schur) = a.try_schur(f64::EPSILON, MAX_SCHUR_ITERATIONS) else {
        return Vec::new();
    };
    let mut mu: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    mu.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    mu
}

/// Solve for the orbit from `guess` and summarise it.
pub fn find_orbit(
    map: &mut PeriodMap,
    guess: &[f64],
    settings: &Settings,
) -> Result<Orbit, OrbitError> {
    let solved = newton(map, guess, settings)?;
    summarise(map, solved, settings)
}

pub(crate) fn summarise(
    map: &mut PeriodMap,
    solved: Converged,
    settings: &Settings,
) -> Result<Orbit, OrbitError> {
    let free = free_indices(map);
    let n = map.cyclic().len();
    let d = map.dim();
    let period = map.period();
    let samples = map.sample(&solved.x, settings.samples.max(8))?;
    let last = samples.row(samples.len() - 1);
    let mean: Vec<f64> = last[d..].iter().map(|s| s / period).collect();
    // A component's advance over the period: a cyclic position's drift, 0 for the others (their
    // samples are periodic, so the ends' neighbours wrap around).
    let advance: Vec<f64> = (0..d)
        .map(|i| {
            if i < n && map.cyclic()[i] {
                solved.px[i] - solved.x[i]
            } else {
                0.0
            }
        })
        .collect();
    let cyclic: Vec<bool> = (0..d).map(|i| i < n && map.cyclic()[i]).collect();
    let (min, max) = extrema(&samples, d, &advance, &cyclic);
    let mu = multipliers(&solved.jacobian, &free);
    let max_multiplier = mu.first().map_or(f64::NAN, |m| m.norm());
    // Differences of P carry the integrator's error over the step: a wider undecided band.
    let margin = match map.jacobian_method() {
        super::period_map::JacobianMethod::Variational => settings.margin,
        super::period_map::JacobianMethod::FiniteDifferences => settings.margin.max(1e-4),
    };
    let stability = if !max_multiplier.is_finite() {
        Stability::Undetermined
    } else if max_multiplier < 1.0 - margin {
        Stability::Stable
    } else if max_multiplier > 1.0 + margin {
        Stability::Unstable
    } else {
        Stability::Undetermined
    };
    let drift = (0..n)
        .map(|i| map.cyclic()[i].then(|| solved.px[i] - solved.x[i]))
        .collect();
    Ok(Orbit {
        omega: map.law().omega(),
        period,
        start: solved.x,
        residual: solved.residual,
        iterations: solved.iterations,
        drift,
        mean,
        min,
        max,
        max_multiplier,
        decay_rate: -max_multiplier.ln() / period,
        multipliers: mu,
        stability,
        trivial: (0..n).filter(|&i| map.cyclic()[i]).collect(),
        monodromy: solved.jacobian,
        jacobian: map.jacobian_method(),
        period_samples: samples,
        settings: settings.clone(),
    })
}

/// Least and largest value of the first `d` columns over the period, each sampled extremum
/// refined by the parabola through it and its two neighbours. At the ends (phase 0 = phase T) the
/// missing neighbour is the other end's, shifted by the component's `advance` over the period:
/// an extremum within half a sample of phase 0 is refined like any other. A cyclic position's
/// extremum over the closed period stays at the end when the parabola's vertex lies outside it.
fn extrema(
    samples: &Trajectory,
    d: usize,
    advance: &[f64],
    cyclic: &[bool],
) -> (Vec<f64>, Vec<f64>) {
    let rows = samples.len();
    let mut min = vec![f64::INFINITY; d];
    let mut max = vec![f64::NEG_INFINITY; d];
    for c in 0..d {
        let col: Vec<f64> = (0..rows).map(|r| samples.row(r)[c]).collect();
        let refine = |i: usize| -> f64 {
            if col.len() < 3 {
                return col[i];
            }
            let last = col.len() - 1;
            let (a, b, e) = if i == 0 {
                (col[last - 1] - advance[c], col[0], col[1])
            } else if i == last {
                (col[last - 1], col[last], col[1] + advance[c])
            } else {
                (col[i - 1], col[i], col[i + 1])
            };
            let curv = a - 2.0 * b + e;
            if curv == 0.0 {
                return b;
            }
            let s = 0.5 * (a - e) / curv;
            let outside = (i == 0 && s < 0.0) || (i == last && s > 0.0);
            if s.abs() > 1.0 || (cyclic[c] && outside) {
                return b;
            }
            b - 0.25 * (a - e) * s
        };
        let (imin, imax) = col.iter().enumerate().fold((0, 0), |(lo, hi), (i, v)| {
            (
                if *v < col[lo] { i } else { lo },
                if *v > col[hi] { i } else { hi },
            )
        });
        min[c] = refine(imin).min(col[imin]);
        max[c] = refine(imax).max(col[imax]);
    }
    (min, max)
}
