//! Independent checks of `vocesc_core::orbit` (issue 30, item 7): every number the orbit module
//! reports is set against something it did not compute.
//!
//! - a long plain simulation (`integrate` on [`ClosedLoop`], DOP853 at rtol 1e-12, not the period
//!   map's augmented system) started on the orbit repeats it, period after period; its mean is a
//!   trapezoid sum and its ripple a max − min over 2¹⁶ samples of the last period;
//! - DP from the variational equations against central differences of P written here;
//! - on mass_spring, the orbit against the asymptotics derived below (orders in 1/ω);
//! - the Floquet rate against the contraction of perturbed long runs, also where f jumps
//!   (models/zoo/coulomb.toml: sign friction, DP by central differences);
//! - continuation against independent solves at the same ω; lightly_damped's unstable branch
//!   (no crossing, end `Reached`) and mass_spring's Neimark–Sacker in k (averaging's Routh–Hurwitz
//!   k = 400/9) against direct measurements of max|μ| from perturbed runs.

use vocesc_core::integrate::{integrate, Options};
use vocesc_core::orbit::{
    continue_orbit, find_orbit, warm_up, BranchEnd, Continuation, JacobianMethod, Orbit, Parameter,
    PeriodMap, Settings,
};
use vocesc_core::{ClosedLoop, EscLaw, Model, Plant};

fn model(name: &str) -> Model {
    let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Model::load(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The orbit of `model` at `omega` (the model's own when None), from a 100-period warm-up.
fn orbit_at(model: &Model, omega: Option<f64>) -> (PeriodMap, Orbit) {
    orbit_with(model, omega, &Settings::default())
}

fn orbit_with(model: &Model, omega: Option<f64>, settings: &Settings) -> (PeriodMap, Orbit) {
    let mut map = PeriodMap::new(model, settings.options()).expect("the model compiles");
    if let Some(w) = omega {
        map.set_law(map.law().with_omega(w).expect("a valid ω"));
    }
    let guess = warm_up(&mut map, model, 100).expect("the warm-up runs");
    let orbit = find_orbit(&mut map, &guess, settings).expect("an orbit is found");
    (map, orbit)
}

/// The plain closed loop of `model` with `law`.
fn closed_loop(model: &Model, law: &EscLaw) -> ClosedLoop {
    ClosedLoop::from_parts(Plant::new(model).expect("compiles"), law.clone()).expect("matches")
}

/// Tight DOP853 for the reference runs: a tenth of the orbit's own tolerance.
fn tight() -> Options {
    Options::dop853(1e-12, 1e-14)
}

/// Samples per period of the reference runs' last period.
const FINE: usize = 1 << 16;

/// A run of `periods` periods from `x0`: the states at every period boundary, and the last
/// period at `FINE + 1` equally spaced phases (both ends included).
struct LongRun {
    boundaries: Vec<Vec<f64>>,
    last: Vec<Vec<f64>>,
}

fn long_run(model: &Model, law: &EscLaw, x0: &[f64], periods: usize, opts: &Options) -> LongRun {
    let mut closed = closed_loop(model, law);
    let t = law.period();
    let mut times: Vec<f64> = (1..periods).map(|k| k as f64 * t).collect();
    let t0 = (periods - 1) as f64 * t;
    times.extend((1..=FINE).map(|i| t0 + t * i as f64 / FINE as f64));
    let (traj, _) = integrate(&mut closed, 0.0, x0, &times, opts).expect("the run completes");
    let rows: Vec<Vec<f64>> = (0..traj.len()).map(|i| traj.row(i).to_vec()).collect();
    let mut boundaries = rows[..periods - 1].to_vec();
    boundaries.push(rows[rows.len() - 1].clone());
    let mut last = vec![rows[periods - 2].clone()];
    last.extend_from_slice(&rows[periods - 1..]);
    LongRun { boundaries, last }
}

/// Trapezoid mean of column `c` over equally spaced samples of one period (exponentially
/// accurate for a smooth periodic function, exact on the linear part of a drifting one).
fn trapezoid_mean(samples: &[Vec<f64>], c: usize) -> f64 {
    let m = samples.len() - 1;
    let inner: f64 = samples[1..m].iter().map(|r| r[c]).sum();
    (inner + 0.5 * (samples[0][c] + samples[m][c])) / m as f64
}

/// max − min of column `c` over the samples: at 2¹⁶ samples a period, a smooth extremum of
/// amplitude R is missed by at most R·(π/2¹⁶)²/2 ≈ 1.1e-9·R.
fn sampled_ripple(samples: &[Vec<f64>], c: usize) -> f64 {
    let (lo, hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
            (lo.min(r[c]), hi.max(r[c]))
        });
    hi - lo
}

/// Check (a) on one model: after `periods` periods the run is back at the start (cyclic
/// positions advanced by periods·drift) and its last period has the orbit's mean and ripple, each
/// within `tol`·(1 + |scale|) where scale is the component's largest value over the period.
fn repeats(name: &str, settings: &Settings, periods: usize, tol: f64) {
    let m = model(name);
    let (map, orbit) = orbit_with(&m, None, settings);
    println!(
        "{name}: residual {:.2e}, max|μ| {}",
        orbit.residual, orbit.max_multiplier
    );
    let run = long_run(&m, map.law(), &orbit.start, periods, &tight());
    let d = orbit.start.len();
    let n = orbit.drift.len();
    let advance = |i: usize, k: usize| -> f64 {
        if i < n {
            orbit.drift[i].map_or(0.0, |s| s * k as f64)
        } else {
            0.0
        }
    };
    for (k, x) in run.boundaries.iter().enumerate() {
        for (i, xi) in x.iter().enumerate() {
            let want = orbit.start[i] + advance(i, k + 1);
            let scale = 1.0 + orbit.max[i].abs().max(orbit.min[i].abs());
            assert!(
                (xi - want).abs() <= tol * scale,
                "{name}: component {i} after {} periods: {xi} vs the orbit's {want}",
                k + 1,
            );
        }
    }
    for i in 0..d {
        let scale = 1.0 + orbit.max[i].abs().max(orbit.min[i].abs());
        let mean = trapezoid_mean(&run.last, i) - advance(i, periods - 1);
        let ripple = sampled_ripple(&run.last, i);
        println!(
            "{name} [{i}]: mean {mean:.15} vs {:.15} (Δ {:.2e}); ripple {ripple:.15} vs {:.15} (Δ {:.2e})",
            orbit.mean[i],
            mean - orbit.mean[i],
            orbit.ripple()[i],
            ripple - orbit.ripple()[i]
        );
        assert!(
            (mean - orbit.mean[i]).abs() <= tol * scale,
            "{name}: mean of component {i}: the run's {mean} vs the orbit's {}",
            orbit.mean[i]
        );
        assert!(
            (ripple - orbit.ripple()[i]).abs() <= tol * scale,
            "{name}: ripple of component {i}: the run's {ripple} vs the orbit's {}",
            orbit.ripple()[i]
        );
    }
    // At identical phases: the orbit's dense period against the run's last period.
    let rows = orbit.period_samples.len() - 1;
    let stride = FINE / rows;
    assert_eq!(stride * rows, FINE, "the orbit's samples divide the run's");
    for r in 0..=rows {
        let (a, b) = (orbit.period_samples.row(r), &run.last[r * stride]);
        for i in 0..d {
            let scale = 1.0 + orbit.max[i].abs().max(orbit.min[i].abs());
            let want = a[i] + advance(i, periods - 1);
            assert!(
                (b[i] - want).abs() <= tol * scale,
                "{name}: component {i} at phase {r}/{rows}: run {} vs orbit {want}",
                b[i]
            );
        }
    }
}

#[test]
fn a_long_run_on_the_mass_spring_orbit_repeats_it() {
    repeats("mass_spring", &Settings::default(), 200, 1e-8);
}

#[test]
fn a_long_run_on_the_flapper_orbit_repeats_it() {
    // Newton to 1e-10, not the default 1e-9: the flapper's slow pair μ = 0.99962 ± 0.00557i has
    // |1 − μ| = 0.0056, so a residual r leaves the start off by about r/|1 − μ|. At the default
    // (residual 3.3e-10) the run drifts 9.3e-8 from the start in û (1.4e-8 of its scale) and
    // this check fails; at 1e-10 (residual 1.6e-12) every difference is below 1e-8 of scale.
    // And 4096 samples, not 1024: the wing drag's |φ̇|φ̇ puts strong harmonics into φ̇, whose
    // peak the 1024-sample parabola misses by 1.8e-6 (9.9e-9 of its scale, 185 rad/s: at the
    // bound's edge).
    let settings = Settings {
        tolerance: 1e-10,
        samples: 4096,
        ..Settings::default()
    };
    repeats("flapper", &settings, 200, 1e-8);
}

/// Central differences of P, written here: column j at step h·(1 + |x_j|).
fn central(map: &mut PeriodMap, x0: &[f64], h: f64) -> Vec<Vec<f64>> {
    let d = x0.len();
    let mut cols = Vec::new();
    for j in 0..d {
        let hj = h * (1.0 + x0[j].abs());
        let mut x = x0.to_vec();
        x[j] = x0[j] + hj;
        let plus = map.apply(&x).expect("P runs");
        x[j] = x0[j] - hj;
        let minus = map.apply(&x).expect("P runs");
        cols.push((0..d).map(|i| (plus[i] - minus[i]) / (2.0 * hj)).collect());
    }
    cols
}

fn variational_against_differences(name: &str) -> f64 {
    let m = model(name);
    let (_, orbit) = orbit_at(&m, None);
    let settings = Settings {
        rtol: 1e-13,
        atol: 1e-15,
        ..Settings::default()
    };
    let mut fine = PeriodMap::new(&m, settings.options()).expect("compiles");
    assert_eq!(
        fine.jacobian_method(),
        JacobianMethod::Variational,
        "{name}"
    );
    // Off the orbit as well as on it: the variational equations hold everywhere.
    let mut worst: f64 = 0.0;
    for shift in [0.0, 1e-2] {
        let x0: Vec<f64> = orbit
            .start
            .iter()
            .map(|v| v + shift * (1.0 + v.abs()))
            .collect();
        let (_, dp) = fine.apply_with_jacobian(&x0).expect("DP runs");
        let h = 1e-4;
        let d1 = central(&mut fine, &x0, h);
        let d2 = central(&mut fine, &x0, 2.0 * h);
        let px = fine.apply(&x0).expect("P runs");
        for j in 0..x0.len() {
            for i in 0..x0.len() {
                // Truncation h²/6·|P'''| estimated from the two steps (D(2h) − D(h) = 3·h²/6·P''');
                // the difference quotient's rounding and integration error, 100·rtol·(1 + |P_i|)
                // over h; DP's own integration error, 100·rtol·(1 + |DP_ij|).
                let trunc = (d2[j][i] - d1[j][i]).abs() / 3.0;
                let noise = 100.0 * 1e-13 * (1.0 + px[i].abs()) / (h * (1.0 + x0[j].abs()));
                let own = 100.0 * 1e-13 * (1.0 + dp[(i, j)].abs());
                let tol = 2.0 * trunc + noise + own;
                let err = (dp[(i, j)] - d1[j][i]).abs();
                worst = worst.max(err / tol);

                assert!(
                    err <= tol,
                    "{name}: DP[{i}][{j}] = {} vs differences {} (tolerance {tol:.2e})",
                    dp[(i, j)],
                    d1[j][i]
                );
            }
        }
    }
    println!("{name}: worst |DP − differences| / tolerance = {worst:.3}");
    worst
}

/// (b) DP from the variational equations against central differences of P written here (steps
/// h and 2h, h = 1e-4·(1 + |x_j|), P at rtol 1e-13), on the orbit and 1% off it, entry by entry
/// within 2·(truncation, from the two steps) + 100·rtol·(1 + |P_i|)/h + 100·rtol·(1 + |DP_ij|).
/// Worst error / tolerance measured: mass_spring 0.033, flapper 0.49 (|φ̇|'s kinks), two_mass_sensor
/// < 0.001 (its errors ≤ 8e-12 against a noise allowance of 1e-7). A 0.1% error in DP's û row
/// fails it.
#[test]
fn variational_dp_agrees_with_central_differences() {
    for name in ["mass_spring", "flapper", "zoo/two_mass_sensor"] {
        variational_against_differences(name);
    }
}

/// The spectral radius of the response of `periods` periods to ±`eps` perturbations of `x0`
/// along each axis (a direct D(P^K) from plain long runs), its K-th root.
fn measured_radius(
    model: &Model,
    law: &EscLaw,
    x0: &[f64],
    periods: usize,
    eps: f64,
    opts: &Options,
) -> f64 {
    let d = x0.len();
    let end = |x: &[f64]| -> Vec<f64> {
        let mut closed = closed_loop(model, law);
        let t = law.period() * periods as f64;
        let (traj, _) = integrate(&mut closed, 0.0, x, &[t], opts).expect("runs");
        traj.last().map(|(_, x)| x.to_vec()).expect("one row")
    };
    let mut m = nalgebra::DMatrix::zeros(d, d);
    for j in 0..d {
        let mut x = x0.to_vec();
        x[j] = x0[j] + eps;
        let plus = end(&x);
        x[j] = x0[j] - eps;
        let minus = end(&x);
        for i in 0..d {
            m[(i, j)] = (plus[i] - minus[i]) / (2.0 * eps);
        }
    }
    let rho = m
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    rho.powf(1.0 / periods as f64)
}

/// The contraction rate fitted (least squares) to K·ln ρ(D P^K)^{1/K} against K·T.
fn fitted_rate(model: &Model, law: &EscLaw, x0: &[f64], ks: &[usize], opts: &Options) -> f64 {
    let pts: Vec<(f64, f64)> = ks
        .iter()
        .map(|&k| {
            let r = measured_radius(model, law, x0, k, 1e-6, opts);
            (k as f64 * law.period(), k as f64 * r.ln())
        })
        .collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / n, sy / n);
    let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    -num / den
}

/// (d) The Floquet rate −ln max|μ|/T against the contraction of ±1e-6 perturbations over
/// 50 … 200 periods of plain runs. mass_spring (DP from the variational equations): measured
/// relative difference 3.6e-6, pinned ≤ 1e-4. coulomb (sign friction: DP by central differences
/// of P, which carry the saltation at each velocity reversal the variational equations would
/// miss): pinned ≤ 1e-3 — core's differences have step 1e-6 at rtol 1e-11, so DP's entries carry
/// ~1e-5, i.e. ~4e-4 of this rate (T = 0.157 s, rate 0.163 1/s); the runs here are at rtol 1e-12
/// (1e-13 cannot step across the jump).
#[test]
fn floquet_rate_matches_perturbed_long_runs() {
    for (name, method, opts, tol) in [
        (
            "mass_spring",
            JacobianMethod::Variational,
            Options::dop853(1e-13, 1e-15),
            1e-4,
        ),
        (
            "zoo/coulomb",
            JacobianMethod::FiniteDifferences,
            Options::dop853(1e-12, 1e-14),
            1e-3,
        ),
    ] {
        let m = model(name);
        let (map, orbit) = orbit_at(&m, None);
        assert_eq!(orbit.jacobian, method, "{name}");
        let rate = fitted_rate(&m, map.law(), &orbit.start, &[50, 100, 150, 200], &opts);
        let rel = (orbit.decay_rate - rate) / rate;
        println!(
            "{name}: decay rate {} vs fitted {rate} (rel {rel:.2e}); max|μ| {}",
            orbit.decay_rate, orbit.max_multiplier
        );
        assert!(
            rel.abs() <= tol,
            "{name}: decay rate {} vs the perturbed runs' {rate} (rel {rel:.2e}, tolerance {tol:e})",
            orbit.decay_rate
        );
    }
}

/// The averaged linearization's slowest rate on mass_spring. The averaged system (the model
/// file's pinned form) x' = ẋ, ẋ' = −20x − 2ẋ + 3û, û' = −k·a·(x − 1) = −1.5(x − 1) has the
/// characteristic polynomial λ³ + 2λ² + 20λ + 4.5; its real root, by Newton from 0 (the complex
/// pair has Re ≈ −0.89, well apart), is the slowest.
fn averaged_rate() -> f64 {
    let mut l = 0.0f64;
    for _ in 0..50 {
        let p = ((l + 2.0) * l + 20.0) * l + 4.5;
        let dp = (3.0 * l + 4.0) * l + 20.0;
        l -= p / dp;
    }
    -l
}

/// (c) On mass_spring the orbit tends to averaging's predictions as ω grows, at derived orders.
///
/// With y = x − 1, v = û − 20/3, τ = ωt and ε = 1/ω the loop is
/// ω²y'' = −20y − 2ωy' + 3v + 0.3ω cos τ, v' = 5y² cos τ.
///
/// - **Mean offset: exactly 0.** The map (y, ẏ, v, τ) → (−y, −ẏ, −v, τ + π) takes the loop to
///   itself (cos(τ + π) = −cos τ, y² even), so the isolated orbit has y(τ + π) = −y(τ),
///   v(τ + π) = −v(τ): only odd harmonics, means 0. Pinned: |mean x − 1|, |mean û − 20/3| and
///   the half-period state against the mirrored start, at Newton's tolerance (1e-9 of scale);
///   no power of ω.
/// - **Ripple of x: 2A/ω·(1 + (α − β²/2)/ω² + O(ω⁻⁴)), p = 2.** Expanding y = Σ εᵏ yₖ:
///   y₁ = −A cos τ, y₂ = 2A sin τ (from −2ẏ), y₃ = −16A cos τ (from −20y₁ − 2y₂'), while v
///   starts at ε² (v₂ = kA²(sin τ − sin³τ/3)) and enters y only at ε⁴. The first harmonic's
///   amplitude is A/ω·√((1 + 16/ω²)² + 4/ω²) = A/ω·(1 + 18/ω² + …); odd harmonics make
///   peak-to-peak = 2·max, so the third harmonic enters at relative ω⁻⁴. To that order it is the
///   forced linear response (A/ω)/√((1 − α/ω²)² + β²/ω²) = (A/ω)(1 + 18/ω² + 286/ω⁴ + …).
///   Pinned: e_r = ripple·ω/(2A) − 1 against 18/ω² + 286/ω⁴ within 0.01/ω², and the observed
///   order log₂(e_r(ω)/e_r(2ω)) = 2 ± 0.02 (measured 2.0070, 2.0018, 2.0004, 2.0001 at
///   ω = 50·2^j, j = 0 … 4; e_r·ω² = 18.117, 18.029, 18.007, 18.002, 18.0005). At ω = 800 the
///   minimum of x lies 0.4 samples before phase 0 (lag ≈ 2/ω): this case caught the ripple's
///   end samples going unrefined (e_r·ω² was 17.000, the ripple short by 1.2e-9).
/// - **Ripple of û: (4/3)kA²/ω²·(1 + O(ω⁻²)), p = 2.** v₂ = kA²(sin τ − sin³τ/3) has
///   extrema ±2/3 at τ = ±π/2; v₃ = (4/3)kA² cos³τ vanishes there, so the ε correction to the
///   extrema is second order. Pinned: the observed order 2 ± 0.02 (measured 2.0098, 2.0030,
///   2.0018, 1.9984) and e_u·ω² = 34.0 ± 0.4 (measured 34.31, 34.08, 34.01, 33.96, 34.00; the
///   coefficient is measured, not derived).
/// - **Floquet rate → the averaged linearization's, error O(ω⁻²).** The O(1/ω) term of
///   second-order averaging is ⟨[∫g, g]⟩ over the oscillating part g, whose pieces are
///   sin^j τ·(brackets); a sine-only odd part against a cosine-only even part (or their
///   integrals) has zero mean, so the 1/ω term vanishes and the first correction is ω⁻².
///   Pinned: observed order 2 ± 0.02 (measured 2.0052, 2.0013, 2.0003, 2.0001) and
///   (rate − λ_avg)·ω² = 3.74 ± 0.03 (measured 3.760, 3.747, 3.743, 3.743, 3.742), λ_avg =
///   0.229669 1/s.
#[test]
fn mass_spring_orbit_tends_to_averaging() {
    let m = model("mass_spring");
    let (a, k, alpha, beta): (f64, f64, f64, f64) = (0.3, 5.0, 20.0, 2.0);
    let lam = averaged_rate();
    let (mut er, mut eu, mut ed) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..5 {
        let w = 50.0 * f64::powi(2.0, j);
        let (map, o) = orbit_at(&m, Some(w));
        // Newton stops at a scaled residual r ≤ 1e-9, which leaves the start off by up to about
        // r/(1 − max|μ|) (max|μ| = 0.971 at ω = 50, closer to 1 above).
        let acc = 2.0 * Settings::default().tolerance / (1.0 - o.max_multiplier);
        assert!(
            (o.mean[0] - 1.0).abs() <= acc,
            "ω {w}: mean x {}",
            o.mean[0]
        );
        assert!(
            (o.mean[2] - 20.0 / 3.0).abs() <= acc * (1.0 + 20.0 / 3.0),
            "ω {w}: mean û {}",
            o.mean[2]
        );
        // The half-wave symmetry itself, by a plain run of half a period.
        let mut closed = closed_loop(&m, map.law());
        let (half, _) =
            integrate(&mut closed, 0.0, &o.start, &[0.5 * o.period], &tight()).expect("runs");
        let half = half.last().expect("a row").1.to_vec();
        let mirrored = [2.0 - o.start[0], -o.start[1], 40.0 / 3.0 - o.start[2]];
        for i in 0..3 {
            assert!(
                (half[i] - mirrored[i]).abs() <= acc * (1.0 + mirrored[i].abs()),
                "ω {w}: component {i} at T/2 is {} vs the mirrored start {}",
                half[i],
                mirrored[i]
            );
        }
        let r = o.ripple();
        let e_r = r[0] * w / (2.0 * a) - 1.0;
        let e_u = r[2] * w * w / (4.0 / 3.0 * k * a * a) - 1.0;
        let e_d = o.decay_rate - lam;
        println!(
            "ω {w}: mean x − 1 = {:.2e}, mean û − 20/3 = {:.2e}; e_r·ω² {:.5}, e_u·ω² {:.4}, e_d·ω² {:.4}",
            o.mean[0] - 1.0,
            o.mean[2] - 20.0 / 3.0,
            e_r * w * w,
            e_u * w * w,
            e_d * w * w,
        );
        let c2 = alpha - beta * beta / 2.0;
        let c4 = 3.0 / 8.0 * (2.0 * alpha - beta * beta).powi(2) - alpha * alpha / 2.0;
        assert!(
            (e_r - c2 / (w * w) - c4 / w.powi(4)).abs() <= 0.01 / (w * w),
            "ω {w}: ripple of x {} is 2A/ω·(1 + {e_r:.6e}), derived 1 + 18/ω² + 286/ω⁴",
            r[0]
        );
        assert!(
            (e_u * w * w - 34.0).abs() <= 0.4,
            "ω {w}: (ripple of û / (4kA²/3ω²) − 1)·ω² = {}",
            e_u * w * w
        );
        assert!(
            (e_d * w * w - 3.74).abs() <= 0.03,
            "ω {w}: (Floquet rate − averaged rate)·ω² = {}",
            e_d * w * w
        );
        er.push(e_r);
        eu.push(e_u);
        ed.push(e_d);
    }
    for j in 0..4 {
        let orders = [
            (er[j] / er[j + 1]).log2(),
            (eu[j] / eu[j + 1]).log2(),
            (ed[j] / ed[j + 1]).log2(),
        ];
        println!("orders (ripple x, ripple û, decay rate): {orders:.4?}");
        for (what, p) in ["ripple of x", "ripple of û", "Floquet rate"]
            .iter()
            .zip(orders)
        {
            assert!(
                (p - 2.0).abs() <= 0.02,
                "{what}: observed order {p} at ω = {} → {}, derived 2",
                50 << j,
                100 << j
            );
        }
    }
}

/// (e) Continuation on mass_spring from ω = 50 down to 12.5 (64 points): the branch reaches the
/// end, stable throughout, and its points agree with independent solves (warm-up from the
/// model's initial state, Newton) at the same ω. On models/zoo/lightly_damped.toml (averaged loop
/// unstable: λ³ + 0.02λ² + 25λ + 2 has a complex pair with Re ≈ +0.03) the orbit at ω = 80 is
/// unstable and stays so from ω = 20 to 320: no multiplier crosses the unit circle, so the named
/// end must be `Reached`, and a direct measurement of max|μ| from perturbed runs confirms |μ| > 1
/// at both ends.
#[test]
fn continuation_agrees_with_independent_solves() {
    let settings = Settings::default();
    let m = model("mass_spring");
    let (mut map, orbit) = orbit_at(&m, None);
    let spec = Continuation {
        parameter: Parameter::Omega,
        to: 12.5,
        points: 64,
        max_seconds: 60.0,
    };
    let branch = continue_orbit(&mut map, orbit, &spec, &settings, &mut |_, _, _| {});
    assert_eq!(branch.end, BranchEnd::Reached);
    assert_eq!(branch.points.len(), 64);
    assert!((branch.points[63].value - 12.5).abs() < 1e-9);
    for idx in [0usize, 21, 42, 63] {
        let p = &branch.points[idx];
        // From averaging's equilibrium (1, 0, 20/3), not the branch: the model's own start
        // (x = 3) diverges below ω ≈ 21.
        let mut fresh = PeriodMap::new(&m, settings.options()).expect("compiles");
        fresh.set_law(fresh.law().with_omega(p.value).expect("a valid ω"));
        let o = find_orbit(&mut fresh, &[1.0, 0.0, 20.0 / 3.0], &settings).expect("found");
        for i in 0..3 {
            let diff = (p.orbit.start[i] - o.start[i]).abs();
            println!(
                "mass_spring ω {}: component {i} differs by {diff:.2e}",
                p.value
            );
            assert!(
                diff <= 1e-7 * (1.0 + o.start[i].abs()),
                "ω {}: the branch's start {:?} vs an independent solve's {:?}",
                p.value,
                p.orbit.start,
                o.start
            );
        }
        assert!((p.orbit.max_multiplier - o.max_multiplier).abs() <= 1e-7);
        assert!(p.orbit.max_multiplier < 1.0);
    }

    let m = model("zoo/lightly_damped");
    let opts = Options::dop853(1e-13, 1e-15);
    for to in [20.0, 320.0] {
        let (mut map, orbit) = orbit_at(&m, None);
        let spec = Continuation {
            parameter: Parameter::Omega,
            to,
            points: 32,
            max_seconds: 60.0,
        };
        let branch = continue_orbit(&mut map, orbit, &spec, &settings, &mut |_, _, _| {});
        assert_eq!(branch.end, BranchEnd::Reached, "lightly_damped → ω {to}");
        assert!(branch.points.iter().all(|p| p.orbit.max_multiplier > 1.0));
        let last = branch.points.last().expect("points");
        let law = map.law().with_omega(last.value).expect("valid ω");
        let direct = measured_radius(&m, &law, &last.orbit.start, 40, 1e-6, &opts);
        println!(
            "lightly_damped ω {}: max|μ| {} vs measured {direct}",
            last.value, last.orbit.max_multiplier
        );
        assert!(direct > 1.0);
        assert!((direct - last.orbit.max_multiplier).abs() <= 1e-6);
    }
}

/// (e) A known bifurcation: mass_spring continued in k at ω = 50. The averaged linearization
/// λ³ + 2λ² + 20λ + c·a·k (c·a = 0.9) loses stability by Routh–Hurwitz where 2·20 = 0.9k,
/// k = 400/9 ≈ 44.44, through a complex pair (λ = ±i√20): the orbit's complex multiplier pair
/// leaves the unit circle near there, a Neimark–Sacker bifurcation. The named end is checked
/// against that and against direct measurements of max|μ| from perturbed runs on either side.
#[test]
fn continuation_in_k_ends_at_neimark_sacker() {
    let settings = Settings::default();
    let m = model("mass_spring");
    let (mut map, orbit) = orbit_at(&m, None);
    let spec = Continuation {
        parameter: Parameter::K,
        to: 80.0,
        points: 64,
        max_seconds: 60.0,
    };
    let branch = continue_orbit(&mut map, orbit, &spec, &settings, &mut |_, _, _| {});
    println!(
        "k branch: {} points, end {:?}",
        branch.points.len(),
        branch.end
    );
    let BranchEnd::NeimarkSacker { at, multiplier } = branch.end else {
        panic!("expected a Neimark–Sacker end, got {:?}", branch.end);
    };
    assert!(multiplier.im.abs() > 0.1, "{multiplier}");
    let n = branch.points.len();
    let opts = Options::dop853(1e-13, 1e-15);
    for p in &branch.points[n - 2..] {
        let law = map.law().clone();
        let law = EscLaw::new(law.c().to_vec(), law.a().to_vec(), p.value, law.omega()).unwrap();
        let direct = measured_radius(&m, &law, &p.orbit.start, 40, 1e-6, &opts);
        println!(
            "k {}: max|μ| {} vs measured {direct}",
            p.value, p.orbit.max_multiplier
        );
        assert!((direct - p.orbit.max_multiplier).abs() <= 1e-6);
    }
    let (before, after) = (&branch.points[n - 2], &branch.points[n - 1]);
    assert!(before.orbit.max_multiplier < 1.0 && after.orbit.max_multiplier > 1.0);
    assert!(before.value < at && at < after.value);
    // At the named k, an independent solve and perturbed runs put max|μ| on the unit circle
    // (to the end's linear interpolation between points 1.9 apart in k: measured 1 + 1e-5).
    let law = map.law().clone();
    let law = EscLaw::new(law.c().to_vec(), law.a().to_vec(), at, law.omega()).unwrap();
    let mut fresh = PeriodMap::new(&m, settings.options()).expect("compiles");
    fresh.set_law(law.clone());
    let o = find_orbit(&mut fresh, &[1.0, 0.0, 20.0 / 3.0], &settings).expect("found");
    let direct = measured_radius(&m, &law, &o.start, 40, 1e-6, &opts);
    println!(
        "Neimark–Sacker at k ≈ {at} (averaged: {}); max|μ| there measured {direct}",
        400.0 / 9.0
    );
    assert!((direct - 1.0).abs() <= 2e-4, "max|μ| at k = {at}: {direct}");
    // Averaging's k = 400/9, moved by O(1/ω²) at ω = 50 (measured −0.63%).
    assert!((at - 400.0 / 9.0).abs() <= 0.01 * 400.0 / 9.0);
}
