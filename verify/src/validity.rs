//! Validity indicators: dimensionless numbers, from the model alone, that say how far a loop is
//! from the regime where first-order averaging describes it (issue 9, part 4).
//!
//! The one idea: pulled back along the dither, the loop is y' = F(θ, y), and averaging needs F
//! to change little within one dither period T. ∂F/∂y mixes units (q, q̇, û), but its cycles —
//! products of entries around a closed path, to the power one over its length — are rates, so
//! T times each is unit free. Each [`Term`] is one such cycle (damping, stiffness, learning loop
//! gain, learning rate), the plant's resonance with the dither, or the plant's speed against the
//! dither; [`Reading`] names the largest against [`HOLDS_BELOW`] and [`FAILS_FROM`]. The table of
//! terms, why these thresholds and what they measured on the shipped models are in
//! `docs/verify.md`; `verify/tests/it/validity.rs` pins the rank correlation with check 3's
//! errors.

use nalgebra::{Complex, DMatrix};
use vocesc_core::average::QuadratureAverage;
use vocesc_core::{EscLaw, Model, Plant};

/// Below this largest number, "averaging holds" (why: docs/verify.md).
pub const HOLDS_BELOW: f64 = 0.1;
/// From this largest number on, "averaging does not hold" (why: docs/verify.md).
pub const FAILS_FROM: f64 = 1.0;
/// Phases s = cos(jπ/PHASES), j = 0..=PHASES, at which the orbit terms are evaluated.
pub const PHASES: usize = 32;

/// One named dimensionless number.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// Stable identifier (JSON key): `damping`, `stiffness`, `loop_gain`, `learning`,
    /// `resonance`.
    pub id: &'static str,
    /// What it is, in words, with its formula.
    pub name: &'static str,
    /// The value (maximum over the representative states and phases).
    pub value: f64,
    /// Where the maximum is attained ("initial state, s = −1").
    pub at: String,
}

/// The plain-words reading of the largest number.
#[derive(Clone, Debug, PartialEq)]
pub enum Reading {
    /// Largest number < [`HOLDS_BELOW`].
    Holds,
    /// Between the thresholds; the largest term is named.
    Marginal {
        /// The largest term's name.
        term: &'static str,
    },
    /// Largest number ≥ [`FAILS_FROM`], because of this term.
    DoesNotHold {
        /// The largest term's name.
        term: &'static str,
        /// The other terms at or above [`FAILS_FROM`], largest first.
        also: Vec<&'static str>,
    },
}

impl std::fmt::Display for Reading {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reading::Holds => write!(f, "averaging holds"),
            Reading::Marginal { term } => write!(f, "marginal (largest: {term})"),
            Reading::DoesNotHold { term, also } => {
                write!(f, "does not hold, because of {term}")?;
                if !also.is_empty() {
                    write!(f, " (also ≥ {FAILS_FROM}: {})", also.join(", "))?;
                }
                Ok(())
            }
        }
    }
}

/// The indicators of one model at one dither frequency.
#[derive(Clone, Debug, PartialEq)]
pub struct Validity {
    /// The dither frequency ω (rad/s).
    pub omega: f64,
    /// T = 2π/ω (s).
    pub period: f64,
    /// Every term.
    pub terms: Vec<Term>,
    /// Index of the largest term in `terms`.
    pub largest: usize,
    /// The reading.
    pub reading: Reading,
}

impl Validity {
    /// The largest number.
    pub fn largest_value(&self) -> f64 {
        self.terms[self.largest].value
    }

    /// A term by id.
    pub fn term(&self, id: &str) -> Option<&Term> {
        self.terms.iter().find(|t| t.id == id)
    }
}

/// The indicators of a model at its own ω.
pub fn indicators(model: &Model) -> vocesc_core::Result<Validity> {
    indicators_at(model, model.gains.omega.value)
}

/// A running maximum with where it was attained.
struct Max {
    value: f64,
    at: String,
}

impl Max {
    fn new() -> Self {
        Max {
            value: 0.0,
            at: "everywhere 0".into(),
        }
    }
    fn offer(&mut self, v: f64, at: impl FnOnce() -> String) {
        // NaN counts as infinite: a number that cannot be formed is no evidence of validity.
        let v = if v.is_nan() { f64::INFINITY } else { v };
        if v > self.value {
            self.value = v;
            self.at = at();
        }
    }
}

/// Spectral radius of a square complex matrix by Gelfand's formula ρ = lim ‖M^p‖^{1/p} with
/// p = 2^20 (repeated squaring, renormalized each time; Frobenius norm): the overestimate is at
/// most a factor (√n·cond)^{1/2^20}, and a Jordan block's polynomial growth p^{1/p} is as small.
pub fn spectral_radius(m: &DMatrix<Complex<f64>>) -> f64 {
    let mut a = m.clone();
    let c = a.norm();
    if c == 0.0 || !c.is_finite() {
        return c;
    }
    a /= Complex::from(c);
    let mut log = c.ln();
    let squarings = 20;
    for _ in 0..squarings {
        a = &a * &a;
        let c = a.norm();
        if c == 0.0 {
            return 0.0;
        }
        if !c.is_finite() {
            return f64::INFINITY;
        }
        a /= Complex::from(c);
        log = 2.0 * log + c.ln();
    }
    (log / f64::from(1u32 << squarings)).exp()
}

fn real(n: usize, entries: &[f64]) -> DMatrix<Complex<f64>> {
    DMatrix::from_row_iterator(n, n, entries.iter().map(|&v| Complex::from(v)))
}

/// Central-difference step for a coordinate of size x.
fn step(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// ∂f/∂q (row-major n×n) and ∂f/∂q̇ at z = (q, q̇) by central differences; `None` when a stencil
/// straddles a kink of f.
fn jacobians(plant: &mut Plant, z: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = plant.n();
    let kinks = plant.kink_count();
    let mut k0 = vec![0.0; kinks];
    let mut k1 = vec![0.0; kinks];
    plant.kinks(z, &mut k0);
    let (mut dq, mut dv) = (vec![0.0; n * n], vec![0.0; n * n]);
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut x = z.to_vec();
    for j in 0..2 * n {
        let h = step(z[j]);
        for (sign, out) in [(1.0, &mut fp), (-1.0, &mut fm)] {
            x[j] = z[j] + sign * h;
            plant.kinks(&x, &mut k1);
            if k0.iter().zip(&k1).any(|(a, b)| a * b <= 0.0 && a != b) {
                return None;
            }
            plant.f(&x, out);
        }
        x[j] = z[j];
        let block = if j < n { &mut dq } else { &mut dv };
        for i in 0..n {
            block[i * n + j % n] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    Some((dq, dv))
}

/// ∂⟨f⟩/∂q and ∂⟨f⟩/∂q̇ at (q, q̇) by central differences of core's phase mean.
fn mean_jacobians(avg: &mut QuadratureAverage, n: usize, z: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut dq, mut dv) = (vec![0.0; n * n], vec![0.0; n * n]);
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut x = z.to_vec();
    for j in 0..2 * n {
        let h = step(z[j]);
        x[j] = z[j] + h;
        avg.mean_f(&x[..n], &x[n..], &mut fp);
        x[j] = z[j] - h;
        avg.mean_f(&x[..n], &x[n..], &mut fm);
        x[j] = z[j];
        let block = if j < n { &mut dq } else { &mut dv };
        for i in 0..n {
            block[i * n + j % n] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    (dq, dv)
}

/// ω_n: the largest |λ| of the linearized plant q̈ = ∂⟨f⟩/∂q·q + ∂⟨f⟩/∂q̇·q̇ (its fastest mode;
/// √κ for a spring κ with light damping). ∞ when the eigenvalues cannot be computed.
pub fn plant_rate(n: usize, dfq: &[f64], dfv: &[f64]) -> f64 {
    let m = nalgebra::DMatrix::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => 0.0,
        (true, false) => f64::from(u8::from(j - n == i)),
        (false, true) => dfq[(i - n) * n + j],
        (false, false) => dfv[(i - n) * n + (j - n)],
    });
    crate::linalg::eigenvalues(&m).map_or(f64::INFINITY, |e| {
        e.iter().fold(0.0, |r, l| r.max(l.norm()))
    })
}

/// The resonance number ρ((K − ω²I + iωB)⁻¹(K + iωB)), K = −∂⟨f⟩/∂q, B = −∂⟨f⟩/∂q̇.
pub fn resonance(n: usize, dfq: &[f64], dfv: &[f64], omega: f64) -> f64 {
    let i_w = Complex::new(0.0, omega);
    let kb = DMatrix::from_fn(n, n, |r, c| {
        -Complex::from(dfq[r * n + c]) - i_w * dfv[r * n + c]
    });
    let p = &kb - DMatrix::<Complex<f64>>::identity(n, n) * Complex::from(omega * omega);
    match p.lu().solve(&kb) {
        Some(r) => spectral_radius(&r),
        None => f64::INFINITY,
    }
}

/// The indicators of a model at dither frequency `omega` (the model's other gains and
/// parameters as written). Costs a few thousand evaluations of f: no simulation.
pub fn indicators_at(model: &Model, omega: f64) -> vocesc_core::Result<Validity> {
    let mut plant = Plant::new(model)?;
    let law = EscLaw::from_model(model)?.with_omega(omega)?;
    let mut avg =
        QuadratureAverage::from_parts(plant.clone(), law.clone(), model.simulation.average_nodes);
    let n = plant.n();
    let period = law.period();
    let (a, c, k) = (law.a().to_vec(), law.c().to_vec(), law.k());
    let x0 = model.initial_state();
    let q_star: Vec<f64> = (0..n)
        .map(|i| model.minimizer[i].unwrap_or(x0[i]))
        .collect();
    let mut states: Vec<(&str, Vec<f64>)> = vec![("initial state", x0[..2 * n].to_vec())];
    let mut at_min = q_star.clone();
    at_min.resize(2 * n, 0.0);
    if at_min != states[0].1 {
        states.push(("minimizer, q̇ = 0", at_min));
    }

    let (mut damping, mut stiffness, mut loop_gain, mut learning, mut reso) =
        (Max::new(), Max::new(), Max::new(), Max::new(), Max::new());
    let mut speed = Max::new();
    let mut grad = vec![0.0; n];
    let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
    for (label, z) in &states {
        let (q, v) = z.split_at(n);
        // ∇J and ∇²J (central differences of core's ∇J).
        plant.grad_j(q, &mut grad);
        let mut hess = vec![0.0; n * n];
        let mut qq = q.to_vec();
        for j in 0..n {
            let h = step(q[j]);
            qq[j] = q[j] + h;
            plant.grad_j(&qq, &mut gp);
            qq[j] = q[j] - h;
            plant.grad_j(&qq, &mut gm);
            qq[j] = q[j];
            for i in 0..n {
                hess[i * n + j] = (gp[i] - gm[i]) / (2.0 * h);
            }
        }
        let c_grad: f64 = c.iter().zip(&grad).map(|(c, g)| c * g).sum();
        loop_gain.offer(period * (k * c_grad).abs().sqrt(), || {
            format!("{label}, s = ±1")
        });
        // H·C, then (q̇ + A s)ᵀ H C along the phases.
        let hc: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| hess[i * n + j] * c[j]).sum())
            .collect();
        let mut zs = z.clone();
        for jp in 0..=PHASES {
            let s = (jp as f64 * std::f64::consts::PI / PHASES as f64).cos();
            for i in 0..n {
                zs[n + i] = v[i] + a[i] * s;
            }
            let w: f64 = (0..n).map(|i| zs[n + i] * hc[i]).sum();
            learning.offer(period * (k * s * w).abs().cbrt(), || {
                format!("{label}, s = {s:.2}")
            });
            if let Some((dq, dv)) = jacobians(&mut plant, &zs) {
                damping.offer(period * spectral_radius(&real(n, &dv)), || {
                    format!("{label}, s = {s:.2}")
                });
                stiffness.offer(period * spectral_radius(&real(n, &dq)).sqrt(), || {
                    format!("{label}, s = {s:.2}")
                });
            }
        }
        let (mq, mv) = mean_jacobians(&mut avg, n, z);
        damping.offer(period * spectral_radius(&real(n, &mv)), || {
            format!("{label}, phase mean ∂⟨f⟩/∂q̇")
        });
        reso.offer(resonance(n, &mq, &mv, omega), || label.to_string());
        speed.offer(2.0 * plant_rate(n, &mq, &mv) / omega, || label.to_string());
    }
    let terms = vec![
        Term {
            id: "damping",
            name: "damping/drag T·ρ(∂f/∂q̇)",
            value: damping.value,
            at: damping.at,
        },
        Term {
            id: "stiffness",
            name: "stiffness T·√ρ(∂f/∂q)",
            value: stiffness.value,
            at: stiffness.at,
        },
        Term {
            id: "loop_gain",
            name: "learning loop gain T·√(k·|C·∇J|)",
            value: loop_gain.value,
            at: loop_gain.at,
        },
        Term {
            id: "learning",
            name: "learning rate T·(k·|s(q̇ + As)ᵀ∇²J·C|)^(1/3)",
            value: learning.value,
            at: learning.at,
        },
        Term {
            id: "resonance",
            name: "resonance ρ((K − ω² + iωB)⁻¹(K + iωB))",
            value: reso.value,
            at: reso.at,
        },
        Term {
            id: "plant_speed",
            name: "plant faster than the dither 2ω_n/ω",
            value: speed.value,
            at: speed.at,
        },
    ];
    let largest = (0..terms.len())
        .max_by(|&i, &j| terms[i].value.total_cmp(&terms[j].value))
        .unwrap_or(0);
    let top = terms[largest].value;
    let reading = if top < HOLDS_BELOW {
        Reading::Holds
    } else if top < FAILS_FROM {
        Reading::Marginal {
            term: terms[largest].name,
        }
    } else {
        let mut others: Vec<&Term> = terms
            .iter()
            .enumerate()
            .filter(|&(i, t)| i != largest && t.value >= FAILS_FROM)
            .map(|(_, t)| t)
            .collect();
        others.sort_by(|a, b| b.value.total_cmp(&a.value));
        Reading::DoesNotHold {
            term: terms[largest].name,
            also: others.iter().map(|t| t.name).collect(),
        }
    };
    Ok(Validity {
        omega,
        period,
        terms,
        largest,
        reading,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear plant q̈ = −κq − βq̇ + u with J = (q − 1)², started at (q0, v0).
    fn linear(
        kappa: f64,
        beta: f64,
        (c, a, k, omega): (f64, f64, f64, f64),
        q0: f64,
        v0: f64,
    ) -> Model {
        let text = format!(
            "name = \"linear\"\n\
             [parameters]\nkappa = {kappa}\nbeta = {beta}\n\
             [plant]\ncoordinates = [\"x\"]\nf = [\"-kappa*x - beta*x_dot\"]\nJ = \"(x - 1)^2\"\n\
             minimizer = {{ x = 1 }}\n\
             [esc]\nc = [{c}]\na = [{a}]\nk = {k}\nomega = {omega}\n\
             [initial]\nq = [{q0}]\nq_dot = [{v0}]\nu_hat = 0\n\
             [simulation]\nt_end = 10\nsamples = 101\nintegrator = \"rk4\"\n"
        );
        Model::parse(&text, "linear.toml", "linear").unwrap()
    }

    fn close(got: f64, want: f64, what: &str) {
        assert!(
            (got - want).abs() <= 1e-6 * want.abs().max(1e-12),
            "{what}: got {got}, want {want}"
        );
    }

    /// Every term against its closed form for the linear plant: damping β·T, stiffness √κ·T,
    /// loop gain T·√(2k|c|·|q0 − 1|) (largest at the initial state), learning
    /// T·(2k|c|·(|v0| + |a|))^⅓ (s = ±1 at the initial state), resonance
    /// |κ + iωβ| / |κ − ω² + iωβ|.
    #[test]
    fn linear_plant_matches_closed_forms() {
        for (kappa, beta, gains, q0, v0) in [
            (20.0, 2.0, (3.0, 0.3, 5.0, 50.0), 3.0, 0.0),
            (10.0, 5.0, (6.0, 1.0, 0.72, 3.2), 2.0, -1.0),
            (4.0, 0.1, (-2.0, -0.5, 1.5, 2.1), -0.5, 0.7),
        ] {
            let (c, a, k, omega) = gains;
            let v = indicators(&linear(kappa, beta, gains, q0, v0)).unwrap();
            let t = std::f64::consts::TAU / omega;
            close(v.period, t, "period");
            close(v.term("damping").unwrap().value, beta * t, "damping");
            close(
                v.term("stiffness").unwrap().value,
                kappa.sqrt() * t,
                "stiffness",
            );
            let lg = t * (2.0 * k * c.abs() * (q0 - 1.0f64).abs()).sqrt();
            close(v.term("loop_gain").unwrap().value, lg, "loop gain");
            let lr = t * (2.0 * k * c.abs() * (v0.abs() + a.abs())).cbrt();
            close(v.term("learning").unwrap().value, lr, "learning");
            let num = Complex::new(kappa, omega * beta).norm();
            let den = Complex::new(kappa - omega * omega, omega * beta).norm();
            close(v.term("resonance").unwrap().value, num / den, "resonance");
            let top = v.terms.iter().map(|t| t.value).fold(0.0, f64::max);
            assert_eq!(v.largest_value(), top);
        }
    }

    /// The reading follows the thresholds and names the largest term.
    #[test]
    fn reading_names_the_largest_term() {
        // mass_spring-like at ω = 50: the loop gain at the initial state (0.97) leads.
        let v = indicators(&linear(20.0, 2.0, (3.0, 0.3, 5.0, 50.0), 3.0, 0.0)).unwrap();
        assert_eq!(v.terms[v.largest].id, "loop_gain");
        assert!(matches!(v.reading, Reading::Marginal { term } if term.contains("loop gain")));
        // At 100ω every term is below 0.1.
        let v = indicators_at(&linear(20.0, 2.0, (3.0, 0.3, 5.0, 50.0), 3.0, 0.0), 5000.0).unwrap();
        assert_eq!(v.reading, Reading::Holds);
        // Near resonance, heavily damped: does not hold.
        let v = indicators(&linear(10.0, 5.0, (6.0, 1.0, 0.72, 3.2), 2.0, -1.0)).unwrap();
        assert!(
            matches!(v.reading, Reading::DoesNotHold { .. }),
            "{}",
            v.reading
        );
    }

    /// Gelfand's formula against known spectra (a rotation-scaling, a Jordan block, zero).
    #[test]
    fn spectral_radius_of_known_matrices() {
        let r = spectral_radius(&real(2, &[0.0, -3.0, 3.0, 0.0]));
        assert!((r - 3.0).abs() < 1e-6 * 3.0, "{r}");
        let r = spectral_radius(&real(2, &[2.0, 100.0, 0.0, 2.0]));
        assert!((r - 2.0).abs() < 1e-4 * 2.0, "{r}");
        let r = spectral_radius(&real(2, &[-5.0, 1.0, 0.0, 3.0]));
        assert!((r - 5.0).abs() < 1e-6 * 5.0, "{r}");
        assert_eq!(spectral_radius(&real(2, &[0.0, 1.0, 0.0, 0.0])), 0.0);
    }

    /// The friction kink: the pointwise derivative of μ·sign(q̇) is skipped where the stencil
    /// straddles the kink, and the phase-mean damping 2μ/(πA) (describing function) counts.
    #[test]
    fn coulomb_friction_counts_through_the_phase_mean() {
        let m = Model::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../models/friction_drag.toml"
        ))
        .unwrap();
        let v = indicators(&m).unwrap();
        let t = std::f64::consts::TAU / 40.0;
        // At q̇ = 0, A = 0.5: d⟨μ·sign⟩/dq̇ = 2μ/(πA), d⟨(c_d/m)·q̇|q̇|⟩/dq̇ = (c_d/m)·2A·⟨|s|⟩
        // = (c_d/m)·4A/π; the pointwise drag 2(c_d/m)|q̇ + As| ≤ 0.15 is smaller.
        let pi = std::f64::consts::PI;
        let want = 2.0 * 0.5 / (pi * 0.5) + 0.15 * 4.0 * 0.5 / pi;
        close(v.term("damping").unwrap().value, want * t, "damping");
        assert!(v.term("damping").unwrap().at.contains("phase mean"));
    }
}
