//! Single checks on plants no shipped model is: each test builds the context of one model file
//! written here and runs one check, so the guard it pins is reached directly.

use verify::average::ClosedForm;
use verify::bracket::derive;
use verify::checks::{
    check_assumptions, check_brackets, check_equilibrium, check_higher_order, CheckResult, Context,
    NOT_CARRIED_OUT,
};
use verify::lang::Limits;
use verify::symbolic_gains;
use vocesc_core::Model;

/// A model file: a unit mass with the given f, J = (x − 2)², started at the minimizer with a
/// small dither (a = 0.1), over 5 s.
fn model(f: &str) -> Model {
    model_with(f, "(x - 2)^2")
}

/// [`model`] with another J (minimizer still x = 2).
fn model_with(f: &str, j: &str) -> Model {
    model_with_k(f, j, 0.5)
}

/// A model file written here, named `stem` (its body after the name line), with verify's
/// symbolic gains.
fn written(stem: &str, body: &str) -> Model {
    let text = format!("name = \"{stem}\"\n{body}");
    symbolic_gains(&Model::parse(&text, &format!("{stem}.toml"), stem).unwrap())
}

/// [`model_with`] and another gain k.
fn model_with_k(f: &str, j: &str, k: f64) -> Model {
    let body = format!(
        "[plant]\ncoordinates = [\"x\"]\nf = [\"{f}\"]\nJ = \"{j}\"\nminimizer = {{ x = 2 }}\n\
         [esc]\nc = [1]\na = [0.1]\nk = {k}\nomega = 40\n\
         [initial]\nq = [2]\n\
         [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n"
    );
    written("check_probe", &body)
}

/// The shipped model `stem`, with verify's symbolic gains, and with `edit` = (line, new line)
/// applied to its file first (the line must be there).
fn shipped(stem: &str, edit: Option<(&str, &str)>) -> Model {
    let mut text = std::fs::read_to_string(crate::model_path(stem)).unwrap();
    if let Some((from, to)) = edit {
        assert!(text.contains(from), "no `{from}` in models/{stem}.toml");
        text = text.replace(from, to);
    }
    symbolic_gains(&Model::parse(&text, &format!("{stem}.toml"), stem).unwrap())
}

/// Run `check` on the checks' context of `model`: its derivation, closed form and base run.
fn with_context<T>(model: &Model, check: impl FnOnce(&Context) -> T) -> T {
    let derivation = derive(model, 8, &Limits::default()).unwrap();
    let closed = ClosedForm::new(model, &derivation.averaged, "closed form").unwrap();
    let cx = Context::new(model, &derivation, closed).unwrap();
    check(&cx)
}

/// The first of a check's details that starts with `prefix`; fails the test, listing them,
/// when none does.
fn detail<'a>(r: &'a CheckResult, prefix: &str) -> &'a str {
    match r.details.iter().find(|d| d.starts_with(prefix)) {
        Some(d) => d,
        None => panic!("no detail starting with `{prefix}` in {:?}", r.details),
    }
}

/// Check 1 compares the brackets at random states of the loop's box whose difference stencils
/// (±3·STEP·(1 + |q̇|) = ±0.03 … ±0.04 m/s here) stay off the kinks of f. |sin(60 ẋ)| has a
/// kink every π/60 ≈ 0.052 m/s, so no state of a box within |ẋ| < 0.75 is more than a
/// stencil's reach from one. On a damped spring toward x = 2 the loop's speed stays below
/// 0.13 m/s (0.122 measured), so the box is within |ẋ| < 0.25: nearly every state is skipped,
/// and with fewer than half of the 64 left the check must fail and say why rather than compare
/// on the few left (or, with none, pass vacuously), after its bound of 100·64 skipped draws.
/// cargo-mutants: `points.len() < POINTS / 2` → `==` compared anyway; `skipped < 100·POINTS`
/// → `<=` drew one state past the bound.
#[test]
fn check_1_refuses_to_compare_when_the_kinks_cover_the_box() {
    let model = model("-2*(x - 2) - 2*x_dot - 0.1*abs(sin(60*x_dot))");
    let (top, r) = with_context(&model, |cx| {
        let run = cx.base.as_ref().expect("the loop runs");
        let top = run
            .full
            .output
            .column(1)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        (top, check_brackets(cx))
    });
    assert!(
        top < 0.5,
        "the loop's speed reaches {top} m/s: the box is not the one meant"
    );
    let why = r
        .criterion_named(NOT_CARRIED_OUT)
        .unwrap_or_else(|| panic!("check 1 was carried out: {:?}", r.details));
    assert!(!why.holds);
    assert!(
        why.text
            .contains("random states keep their difference stencils off the kinks of f"),
        "{}",
        why.text
    );
    // The draw is bounded: it stops after 100·64 states skipped.
    assert!(why.text.contains("(6400 skipped)"), "{}", why.text);
}

/// Check 5's A3 on a J of two coordinates, which no shipped model has (the flapper's J reads z
/// alone): J = (x − 1)² + (y − 1)²(y − 2)² on two damped springs, q* = (1, 1). By hand, ∇J = 0
/// where x = 1 and (y − 1)(y − 2)(2y − 3) = 0: besides q*, at (1, 1.5) (a saddle) and (1, 2)
/// (a second minimum, J = J*). The loop starts at y = 2.2, so the grid's box, the loop's range
/// and q* widened by half, spans y from below 1 to above 2 and holds both. A3 must fail, with
/// each of the two points in one to four cells of the grid (2 … 8 spurious cells), the first
/// (in the grid's order, lowest y first) at the saddle. cargo-mutants: `rest /= per` → `*=` in
/// the grid's index decoding put every point on the lowest y, where no cell is critical.
#[test]
fn check_5_finds_the_critical_points_of_a_j_of_two_coordinates() {
    let body = "[plant]\ncoordinates = [\"x\", \"y\"]\n\
         f = [\"-(x - 1) - x_dot\", \"-(y - 1) - y_dot\"]\n\
         J = \"(x - 1)^2 + (y - 1)^2*(y - 2)^2\"\nminimizer = { x = 1, y = 1 }\n\
         [esc]\nc = [1, 1]\na = [0.05, 0.05]\nk = 0.2\nomega = 40\n\
         [initial]\nq = [1, 2.2]\n\
         [simulation]\nt_end = 2\nsamples = 201\nintegrator = \"rk4\"\n";
    let model = written("check_probe_2d", body);
    let r = with_context(&model, check_assumptions);
    let a3 = r.criterion_named("a3").expect("A3 was judged");
    assert!(!a3.holds, "A3 holds: {}", a3.text);
    let cells = r.number("a3_spurious_critical_cells").unwrap();
    assert!(
        (2.0..=8.0).contains(&cells),
        "{cells} spurious cells: {}",
        a3.text
    );
    let first = a3
        .text
        .split("first near q = [")
        .nth(1)
        .and_then(|rest| rest.split(']').next())
        .unwrap_or_else(|| panic!("no first spurious cell in: {}", a3.text));
    let q: Vec<f64> = first.split(", ").map(|v| v.parse().unwrap()).collect();
    assert!(
        (q[0] - 1.0).abs() <= 0.02 && (q[1] - 1.5).abs() <= 0.05,
        "first spurious cell at {q:?}, expected next to the saddle (1, 1.5): {}",
        a3.text
    );
}

/// Check 6 on a nonsmooth plant (spectral path) reports the g₂ it measured: g₂ = ⟨DF·u₁⟩
/// vanishes for any F that is a function of sin θ (F(π − θ) = F(θ) makes DF even and u₁ odd
/// about θ = π/2), so what the quadrature leaves is rounding against the size of the terms it
/// averages, not an exact 0: 2.2e-16 measured on models/friction_drag.toml and 2.6e-16 on
/// models/flapper.toml, whose terms are far larger than friction_drag's: its absolute g₂ is
/// 9.8e-10. cargo-mutants: `g2_scale > 0` → `< 0` skipped every state and reported 0 without
/// having looked; `|g2| / scale` → `%` reported the absolute g₂.
#[test]
fn check_6_reports_the_g2_it_measured_on_the_spectral_path() {
    for stem in ["friction_drag", "flapper"] {
        let model = shipped(stem, None);
        let r = with_context(&model, check_higher_order);
        let g2 = r
            .number("g2_max_rel")
            .expect("the spectral path reports g2");
        assert!(
            (1e-17..=1e-13).contains(&g2),
            "{stem}: g2 relative to its terms: {g2:e}"
        );
        assert!(r.criterion_named("g2_vanishes").unwrap().holds, "{stem}");
    }
}

/// Check 6 on a nonsmooth plant (spectral path) reports max |g₃|/ω² against max |g₁|. g₁ and
/// g₃ are fields of the transformed system that do not depend on ω, so doubling ω divides the
/// number by 4, up to how much the sampled states move (the loop's slow motion is the same to
/// first order). On models/friction_drag.toml at ω = 40 and 80 rad/s (measured: 3.16e-3 and
/// 8.14e-4, ratio 0.258). cargo-mutants: `g3 / (ω·ω) / scale` → `g3 * (ω·ω) / scale`
/// multiplied it by 4 instead (ratio 4.13).
#[test]
fn check_6_g3_over_omega_squared_falls_as_one_over_omega_squared() {
    let at = |omega: &str| {
        let line = format!("\nomega = {omega} ");
        let model = shipped("friction_drag", Some(("\nomega = 40 ", &line)));
        let r = with_context(&model, check_higher_order);
        // Every 80th of the loop's 4001 output samples (4001 / 50 states, rounded down), so
        // ⌈4001/80⌉ = 51 states, by hand. cargo-mutants: `len / POINTS` → `len * POINTS` took
        // the first state only.
        assert!(
            r.details
                .iter()
                .any(|d| d.ends_with("at 51 states of the loop")),
            "{:?}",
            r.details
        );
        r.number("g3_over_omega2_max_rel")
            .expect("the spectral path reports g3/ω²")
    };
    let (once, twice) = (at("40"), at("80"));
    let ratio = twice / once;
    assert!(
        (ratio - 0.25).abs() <= 0.05,
        "g3/ω² went from {once} at ω to {twice} at 2ω: ratio {ratio}, expected 1/4"
    );
}

/// Check 1 says how many random states it skipped because a kink of f lies within their
/// difference stencil, where it skipped any: friction_drag's Coulomb term sign(ẋ) does (its
/// box holds velocities near 0), the smooth mass_spring's has no kink to skip. cargo-mutants:
/// `skipped > 0` → `== 0` wrote "0 random states skipped" for the smooth model only.
#[test]
fn check_1_reports_the_states_it_skipped_at_a_kink() {
    let skipped = |stem: &str| {
        with_context(&shipped(stem, None), check_brackets)
            .details
            .into_iter()
            .find(|d| d.contains("random states skipped"))
    };
    let kinked = skipped("friction_drag").expect("friction_drag skipped no state");
    // At least one, and fewer than the sampler's cap, 100 × its 64 states (beyond it check 1
    // reports too few states instead).
    let count: usize = kinked.split(' ').next().unwrap().parse().unwrap();
    assert!((1..6400).contains(&count), "{kinked}");
    assert!(
        kinked.ends_with(
            "random states skipped: a kink of f lies within their difference \
                          stencil (the brackets hold almost everywhere)"
        ),
        "{kinked}"
    );
    assert_eq!(skipped("mass_spring"), None);
}

/// Check 4's reference, the equilibrium of core's quadrature average, is the best of its Newton
/// starts. On the flapper (φ cyclic: seven starts for φ̇) every start reaches the same hover
/// state; the best is converged to rounding (residual 2.9e-13 measured), the worst only to
/// 7.1e-10. cargo-mutants: `res_q < best` → `>` kept the worst.
#[test]
fn check_4_keeps_the_best_newton_start_of_the_quadrature_reference() {
    let model = shipped("flapper", None);
    let r = with_context(&model, |cx| check_equilibrium(cx, None));
    let residual = r
        .number("quadrature_residual")
        .expect("a quadrature reference");
    assert!(
        (0.0..=1e-11).contains(&residual),
        "the quadrature equilibrium's residual is {residual}: {:?}",
        r.details
    );
    // The closed form has none (its residual stays at 5.86); the statement says that the exact
    // average has one, as its sub-criterion found. cargo-mutants: `res_q <= tol` → `>` in the
    // facts of the statement said "nor has the exact first-order average".
    let note = r.note.as_deref().unwrap();
    assert!(
        note.starts_with(
            "The closed-form averaged system has no equilibrium here (Newton residual"
        ) && note.contains("; the exact first-order average has one, but it is unstable"),
        "{note}"
    );
}

/// Check 4's Newton tolerance is relative to the start's residual: on mass_spring stiffened to
/// α = 1e8 the equilibrium has û* = α·q*/c = 3.3e7 and terms of size α, so the quadrature
/// average's Newton ends at a residual of 7.3e-7 (measured; rounding of 1e8-sized terms, its
/// root 7e-15 away), above 1e-8 but well within 1e-8·(1 + r0) for a start residual r0 of that
/// size. cargo-mutants: `1e-8·(1 + r0)` → `1e-8/(1 + r0)` reported "NOT found".
#[test]
fn check_4_the_newton_tolerance_scales_with_the_start_residual() {
    let model = shipped("mass_spring", Some(("alpha = 20 ", "alpha = 1e8 ")));
    let r = with_context(&model, |cx| check_equilibrium(cx, None));
    let residual = r.number("quadrature_residual").unwrap();
    assert!(
        (1e-8..=1e-5).contains(&residual),
        "quadrature residual {residual:e}"
    );
    detail(&r, "exact first-order average (quadrature, for reference): equilibrium found at [1.0000, 0.0000, 3.333e7]");
    assert!(r.criterion_named("equilibrium_found").unwrap().holds);
}

/// Check 4's Newton tolerance has an absolute floor, 1e-8, under its relative part: a start
/// that is already an equilibrium to rounding is one. With the loop refused (û(0) = 0.3 over a
/// bound of 0.2) Newton starts from the model's own state, q* = 0.1, q̇ = 0, û = 0.3, where the
/// averaged q̈ row is −3·0.1 + 0.3 = −5.6e-17 in doubles (0.1·3 rounds up) and the last,
/// û' ∝ (0.1 − x), is 0: the start's residual r0 is that rounding, below Newton's 1e-13·(1 + r0),
/// so Newton takes no step. cargo-mutants: `1e-8·(1 + r0)` → `1e-8·(1·r0)` made the tolerance
/// 1e-8·r0 < r0 and reported "NOT found".
#[test]
fn check_4_a_start_at_the_equilibrium_to_rounding_is_found() {
    let model = written(
        "check_probe_start_at_equilibrium",
        "[plant]\ncoordinates = [\"x\"]\nf = [\"-3*x - 2*x_dot\"]\nJ = \"(x - 0.1)^2\"\n\
         minimizer = { x = 0.1 }\n\
         [esc]\nc = [1]\na = [0.3]\nk = 5\nomega = 50\n\
         [initial]\nq = [0.1]\nq_dot = [0]\nu_hat = 0.3\n\
         [simulation]\nt_end = 1\nsamples = 101\nintegrator = \"rk4\"\nbound = 0.2\n",
    );
    let r = with_context(&model, |cx| check_equilibrium(cx, None));
    let residual = r.number("residual").unwrap();
    // 3·0.1 − 0.3 = 2^−54 = 5.55e-17 in doubles.
    assert!(
        (residual - (3.0 * 0.1 - 0.3)).abs() <= 1e-20,
        "start residual {residual:e}: {:?}",
        r.details
    );
    detail(&r, "equilibrium found: x̄* = [0.1000, 0.0000, 0.3000]");
    assert!(r.criterion_named("equilibrium_found").unwrap().holds);
}

/// Check 4 reports how far the averaged equilibrium sits from the minimizer. On mass_spring the
/// averaged system's last row is û' = a·k·(q* − x), by hand from Z + ¼[Ŷ,[Ŷ,Z]], so its
/// equilibrium has x = q* = 1 exactly: the offset is 0 to rounding. cargo-mutants: `x_i − q*`
/// → `x_i + q*` reported 2.
#[test]
fn check_4_the_averaged_equilibrium_sits_on_the_minimizer() {
    let model = shipped("mass_spring", None);
    let r = with_context(&model, |cx| check_equilibrium(cx, None));
    let offset = r.number("q_offset_from_minimizer").expect("an offset");
    assert!(
        (0.0..=1e-9).contains(&offset),
        "offset {offset}: {:?}",
        r.details
    );
}

/// Check 4 does not take an asymptote for an equilibrium. With J = e^(x−2) (no minimizer) the
/// averaged system's last row is û' = −(a k/2)·e^(x−2), by hand from Z + ¼[Ŷ,[Ŷ,Z]] (J's
/// derivative is J itself), which has no zero: Newton runs down x toward −∞, where the residual
/// falls below its tolerance (2.6e-12 at x̄ = −24, measured) while the root of the row's
/// linearization stays a unit away (F/F' = 1). Before the distance was asked, check 4 called
/// that point a stable equilibrium (eigenvalue −3.9e-13).
#[test]
fn check_4_an_asymptote_is_no_equilibrium() {
    let model = written(
        "check_probe_asymptote",
        "[plant]\ncoordinates = [\"x\"]\nf = [\"-20*x - 2*x_dot\"]\nJ = \"exp(x - 2)\"\n\
         [esc]\nc = [3]\na = [0.3]\nk = 5\nomega = 50\n\
         [initial]\nq = [3]\n\
         [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n",
    );
    let r = with_context(&model, |cx| check_equilibrium(cx, None));
    let found = r
        .criterion_named("equilibrium_found")
        .expect("the sub-criterion");
    assert!(!found.holds, "{}: {:?}", found.text, r.details);
    let residual = r.number("residual").unwrap();
    // Within Newton's tolerance (1e-8·(1 + r0)), yet not 0: 3.3e-12 measured on this horizon.
    assert!(
        (1e-14..=1e-8).contains(&residual),
        "the residual is within tolerance: {residual}"
    );
    let distance = r.number("newton_distance").unwrap();
    assert!(
        (distance - 1.0).abs() < 1e-6,
        "F/F' of e^x is 1: {distance}"
    );
    let quad = r.number("quadrature_newton_distance").unwrap();
    assert!(
        (quad - 1.0).abs() < 1e-4,
        "the quadrature average's too: {quad}"
    );
    let note = r.note.as_deref().unwrap();
    assert!(
        note.contains("no equilibrium here: Newton's residual"),
        "{note}"
    );
    assert!(
        note.contains("nor has the exact first-order average"),
        "{note}"
    );
}

/// Check 4 on a stable plant: mass_spring's averaged system linearizes, by hand, to
/// x' = v, v' = −20x − 2v + 3û, û' = −1.5x (α = 20, β = 2, m = 1, c = 3, a·k = 0.3·5), with
/// characteristic polynomial λ³ + 2λ² + 20λ + 4.5: a real root near −0.23 and a complex pair
/// near −0.89 ± 4.34i, so the slowest decay rate is minus the real root. The largest real part
/// must be that root, and the report must call the equilibrium stable with that rate.
/// cargo-mutants: `found && max_re < 0` → `== 0` called it "NOT asymptotically stable".
#[test]
fn check_4_linearizes_mass_spring_to_its_characteristic_polynomial() {
    let p = |l: f64| ((l + 2.0) * l + 20.0) * l + 4.5;
    let (mut lo, mut hi) = (-1.0f64, 0.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if p(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let root = 0.5 * (lo + hi);
    let model = shipped("mass_spring", None);
    let r = with_context(&model, |cx| check_equilibrium(cx, None));
    let max_re = r.number("max_real_eigenvalue").unwrap();
    assert!(
        (max_re - root).abs() <= 1e-9,
        "largest real part {max_re}, by hand {root}"
    );
    let said = format!(
        "locally asymptotically stable, slowest decay rate {:.4} 1/s",
        -root
    );
    assert!(
        r.details.iter().any(|d| d.contains(&said)),
        "no `{said}` in {:?}",
        r.details
    );
}

/// Check 5's A3 reports the smallest rise of J above J* on its grid away from q*, relative to
/// J's range there. For J = (x − 2)² + J* the grid's points nearest q* are a few spacings
/// (box / 40,000) away, so the rise is below 1e-6 of the range whatever the constant J*: adding
/// a constant to J changes neither the rise nor the range. cargo-mutants: `J − J*` → `J / J*`
/// reported ≥ 1 for J* = 3 (and divided by zero for J* = 0).
#[test]
fn check_5_a3_measures_the_rise_of_j_above_its_minimum() {
    for j in ["(x - 2)^2", "(x - 2)^2 + 3"] {
        let model = model_with("-2*(x - 2) - 2*x_dot", j);
        let r = with_context(&model, check_assumptions);
        let rise = r.number("a3_min_relative_rise").unwrap();
        assert!(
            rise > 0.0 && rise <= 1e-6,
            "J = {j}: relative rise {rise}: {:?}",
            r.details
        );
        assert!(
            r.criterion_named("a3").unwrap().holds,
            "J = {j}: {:?}",
            r.details
        );
    }
}

/// Check 1 on mass_spring stiffened to α = 1e8: its brackets are exact (f is linear), and the
/// numerical ad²Z's difference from them is the reference's own rounding, 0.13 of the bracket's
/// size (measured) — below 1, so the reference resolves the bracket and both sub-criteria hold
/// (α = 1e9, where it reaches 1.6, is the CLI test's unresolved case). cargo-mutants:
/// `estimate / size` → `estimate % size` compared the absolute error (1.85 here) with 1 and
/// called the bracket unresolved.
#[test]
fn check_1_sets_the_reference_error_against_the_brackets_size() {
    let model = shipped("mass_spring", Some(("alpha = 20 ", "alpha = 1e8 ")));
    let r = with_context(&model, check_brackets);
    for id in ["ad1_agrees", "ad2_agrees"] {
        let c = r.criterion_named(id).unwrap();
        assert!(c.holds, "{id}: {} ({:?})", c.text, r.details);
    }
}

/// A3 on a J that depends on q in form only (J = 0·x, constant): J − J* is 0 at every point of
/// the grid, so A3 fails (every point away from q* has J ≤ J*) and the relative rise of J above
/// J* is reported as 0, not as 0/0. cargo-mutants: `j_scale > 0` → `>=` reported NaN.
/// And check 4 on it (below).
#[test]
fn checks_5_and_4_on_a_constant_j() {
    let model = model_with_k("-2*(x - 2) - 2*x_dot", "0*x", 1.0);
    let r = with_context(&model, check_assumptions);
    let a3 = r.criterion_named("a3").expect("A3 was judged");
    assert!(!a3.holds, "{}", a3.text);
    assert_eq!(r.number("a3_min_relative_rise"), Some(0.0), "{}", a3.text);
    // Its averaged system, û' ≡ 0 (∇J = 0), linearizes to x' = v, v' = −2x − 2v + û, û' = 0:
    // eigenvalues −1 ± i and exactly 0 (a zero row). Largest real part 0 is not asymptotic
    // stability. cargo-mutants: `max_re < 0` → `<=` in check 4's wording called it "locally
    // asymptotically stable".
    let e = with_context(&model, |cx| check_equilibrium(cx, None));
    assert_eq!(
        e.number("max_real_eigenvalue"),
        Some(0.0),
        "{:?}",
        e.details
    );
    let eig = detail(&e, "eigenvalues: ");
    assert!(
        eig.starts_with(
            "eigenvalues: -1.0000+1.0000i, -1.0000-1.0000i, 0.0000; NOT asymptotically stable"
        ),
        "{eig}"
    );
    assert!(!e.criterion_named("eigenvalues_stable").unwrap().holds);
    // A neutral mode predicts no decay: no rate (it was −0.0) and no ratio (it was −inf).
    let predicted = e.number("predicted_decay_rate").unwrap();
    assert!(predicted.is_nan(), "predicted decay rate {predicted}");
    let ratio = e.number("rate_ratio").unwrap();
    assert!(ratio.is_nan(), "measured/predicted {ratio}");
    let decay = e.criterion_named("decay_rate").unwrap();
    assert!(
        decay
            .text
            .starts_with("measured/predicted decay rate not predicted"),
        "{}",
        decay.text
    );
    let note = e.note.as_deref().unwrap();
    assert!(
        note.starts_with("The closed-form averaged system's equilibrium is not asymptotically stable (largest Re λ = 0"),
        "{note}"
    );
}

/// The loop depends on J only through k·J (û' = k·J(q)·ω cos ωt), so J → 10·J with k → k/10
/// is the same loop, the same box and the same grid: A3's relative rise of J above J* is a
/// ratio of two values of J − J* and must not change (to rounding), where a product of them
/// would grow 100-fold. cargo-mutants: `min_rise / j_scale` → `*`.
#[test]
fn check_5_a3s_relative_rise_does_not_change_when_j_is_scaled_against_k() {
    let rise = |j: &str, k: f64| {
        let model = model_with_k("-2*(x - 2) - 2*x_dot", j, k);
        with_context(&model, check_assumptions)
            .number("a3_min_relative_rise")
            .unwrap()
    };
    let (once, scaled) = (rise("(x - 2)^2", 0.5), rise("10*(x - 2)^2", 0.05));
    assert!(
        (scaled - once).abs() <= 1e-9 * once,
        "relative rise {once} for J, {scaled} for 10·J with k/10"
    );
}

/// Check 5's A3 on a box of negative q: J = (x + 2)² has its one critical point at q* = −2, so
/// A3 holds with no spurious critical cell (by hand). The grid points next to q* are those
/// within a grid spacing of it, (hi − lo)/(per − 1). cargo-mutants: `hi − lo` → `hi + lo` made
/// the spacing negative on this box, so no point was next to q* and the cell holding q* counted
/// as spurious.
#[test]
fn check_5_a3_holds_around_a_negative_minimizer() {
    let body = "[plant]\ncoordinates = [\"x\"]\nf = [\"-2*(x + 2) - 2*x_dot\"]\n\
                J = \"(x + 2)^2\"\nminimizer = { x = -2 }\n\
                [esc]\nc = [1]\na = [0.1]\nk = 0.5\nomega = 40\n\
                [initial]\nq = [-2]\n\
                [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n";
    let r = with_context(&written("check_probe_negative", body), check_assumptions);
    let a3 = r.criterion_named("a3").expect("A3 was judged");
    assert!(a3.holds, "{}", a3.text);
    assert_eq!(
        r.number("a3_spurious_critical_cells"),
        Some(0.0),
        "{}",
        a3.text
    );
}

/// Check 5's A3 on a J of two coordinates counts the same spurious critical cells when x and y
/// swap roles, a symmetry of the grid test. J = relu(y − x + 0.3)², relu(u) = (u + |u|)/2, is
/// flat (∇J = 0) on the half-plane x − y > 0.3, and its mirror image relu(x − y + 0.3)² on
/// y − x > 0.3. On the loop-less box (x, y ∈ [1.5, 2.5] for both, the same grid) the two must
/// count the same cells, 9870: a cell is critical where one of its corners is flat (there
/// ∇J = 0, elsewhere ∂J/∂x and ∂J/∂y have one sign each). Along the edge of the first
/// half-plane the flat corner of a cell is (x₁, y₀), of the second (x₀, y₁). cargo-mutants:
/// `c >> d & 1` → `c >> d ^ 1` left the corner (x₁, y₀) out of every cell, and so counted fewer
/// cells for the first J.
#[test]
fn check_5_a3_counts_the_same_cells_when_the_coordinates_swap() {
    let count = |j: &str| {
        let body = format!(
            "[plant]\ncoordinates = [\"x\", \"y\"]\n\
             f = [\"1e300*x_dot + 1e300\", \"1e300*y_dot + 1e300\"]\nJ = \"{j}\"\n\
             minimizer = {{ x = 2, y = 2 }}\n\
             [esc]\nc = [1, 1]\na = [0.1, 0.1]\nk = 0.5\nomega = 40\n\
             [initial]\nq = [2, 2]\n\
             [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n"
        );
        with_context(&written("check_probe_flat_half_plane", &body), |cx| {
            assert!(
                cx.base.is_err(),
                "the loop ran: the box is not the one meant"
            );
            check_assumptions(cx)
                .number("a3_spurious_critical_cells")
                .unwrap()
        })
    };
    let relu_squared = |u: &str| format!("((({u}) + abs({u}))/2)^2");
    let one = count(&relu_squared("y - x + 0.3"));
    let other = count(&relu_squared("x - y + 0.3"));
    // By hand: 200 grid points per coordinate, x_i = 1.5 + i/199, so the flattest corner of cell
    // (i, j), i, j = 0…198, has y − x = (j − i ∓ 1)/199, flat where that is < −0.3, i.e. for
    // j − i ≤ −59 (margin 0.0015 against rounding): Σ_{m=1}^{140} m = 9870 cells.
    assert_eq!((one, other), (9870.0, 9870.0));
}

/// Check 5 on the box of a loop that cannot run (f = 1e300·(ẋ + 1) blows up at once): the
/// initial state x0 = q* = 2 widened by ±0.5, so x ∈ [1.5, 2.5], with the given J.
fn a3_on_the_fallback_box(j: &str) -> verify::checks::CheckResult {
    let model = model_with("1e300*x_dot + 1e300", j);
    with_context(&model, |cx| {
        assert!(
            cx.base.is_err(),
            "the loop ran: the box is not the one meant"
        );
        check_assumptions(cx)
    })
}

/// When the loop cannot run, A3's box is the initial state widened by ±0.5 (here x ∈ [1.5, 2.5]
/// around x0 = q* = 2), and its 40,000 grid points run from end to end: spacing 1/39,999. J =
/// (x − 2)²(3c − 2 − 2x)/6 has J' = (x − 2)(c − x), by hand: a minimum at q* and a maximum at
/// c = 2.49999, inside the box's last cell [2.499975, 2.5]. A3 must find exactly that one
/// spurious cell; J > J* elsewhere on the box, so nothing else fails. cargo-mutants:
/// `k / (per − 1)` → `k / (per + 1)` in the grid points stopped the grid at 2.49995, short of c,
/// and A3 held.
#[test]
fn check_5_a3s_grid_reaches_the_top_of_its_box() {
    let r = a3_on_the_fallback_box("(x - 2)^2*(3*2.49999 - 2 - 2*x)/6");
    let a3 = r.criterion_named("a3").expect("A3 was judged");
    assert!(!a3.holds, "A3 holds: {}", a3.text);
    assert_eq!(
        r.number("a3_spurious_critical_cells"),
        Some(1.0),
        "{}",
        a3.text
    );
    assert!(a3.text.contains("x ∈ [1.5000, 2.5000]"), "{}", a3.text);
    assert!(
        a3.text.contains("0 grid points away from q* with J ≤ J*"),
        "{}",
        a3.text
    );
}

/// A3's smallest rise of J above J*, by hand, on the fallback box x ∈ [1.5, 2.5] (grid spacing
/// h = 1/39,999): q* = 2 falls halfway between two grid points, at ±h/2, which are within
/// 1.01·h of it and so near q*; the nearest points away from it are at ±1.5h. The rise there is
/// (1.5h)², J's range on the box (x − 2)² at its ends is 0.25, so the relative rise is
/// 9h² = 5.6254e-9, and the same for J + 3 (J − J* near 2 then loses ~1e-15 of 1.4e-9 to the
/// rounding of 3 + 1.4e-9, so 1e-6 there). cargo-mutants: the spacing `hi − lo` → `hi / lo`
/// (5/3 here) counted the ±1.5h points as near (25h²), and J's range `|J − J*|` → `|J + J*|`
/// made it 6.25 for J* = 3 (0.36h²).
#[test]
fn check_5_a3s_relative_rise_by_hand_on_the_fallback_box() {
    let h = 1.0 / 39_999.0;
    let want = 9.0 * h * h;
    for (j, tol) in [("(x - 2)^2", 1e-9), ("(x - 2)^2 + 3", 1e-6)] {
        let r = a3_on_the_fallback_box(j);
        let a3 = r.criterion_named("a3").expect("A3 was judged");
        assert!(a3.holds, "J = {j}: {}", a3.text);
        let rise = r.number("a3_min_relative_rise").unwrap();
        assert!(
            ((rise - want) / want).abs() < tol,
            "J = {j}: relative rise {rise:e}, by hand {want:e}"
        );
    }
}

/// The closed form is integrated with fixed-step RK4 at the model's RK4 step or, for a model
/// with an adaptive integrator, at T/64 of the dither, at most 1e-4 s. On a spring of
/// ω_n = 1000 rad/s dithered at ω = 4000 rad/s (T/64 = 2.45e-5 s), started 1e-3 m off its
/// rest, RK4's error over 0.1 s, ~t·ω_n·(h·ω_n)⁴/120 of the amplitude, is ~3e-10 m at
/// T/64 and ~8e-8 m at 1e-4 s; against DOP853 at rtol 1e-13 it must be the first.
/// cargo-mutants: `period / 64` → `period % 64` took the 1e-4 s cap above ω = 982 rad/s.
#[test]
fn the_closed_form_is_integrated_at_a_64th_of_a_fast_dither_period() {
    use verify::checks::closed_trajectory;
    use vocesc_core::average::Autonomous;
    use vocesc_core::integrate::{integrate, Options};
    use vocesc_core::RunOptions;
    let body =
        "[plant]\ncoordinates = [\"x\"]\nf = [\"-1e6*(x - 2) - 2*x_dot\"]\nJ = \"(x - 2)^2\"\n\
         minimizer = { x = 2 }\n\
         [esc]\nc = [1]\na = [0.1]\nk = 0.5\nomega = 4000\n\
         [initial]\nq = [2.001]\n\
         [simulation]\nt_end = 0.1\nsamples = 1001\nintegrator = \"dop853\"\n";
    let model = written("check_probe_stiff", body);
    let derivation = derive(&model, 8, &Limits::default()).unwrap();
    let closed = ClosedForm::new(&model, &derivation.averaged, "closed form").unwrap();
    let options = RunOptions::from_model(&model);
    let times: Vec<f64> = (0..=1000).map(|i| 1e-4 * i as f64).collect();
    let rk4 = closed_trajectory(&model, &options, &closed, &times).unwrap();
    let mut field = closed.clone();
    let (reference, _) = integrate(
        &mut Autonomous(&mut field),
        0.0,
        &model.initial_state(),
        &times,
        &Options::dop853(1e-13, 1e-15),
    )
    .unwrap();
    let error = rk4
        .iter()
        .zip(reference.iter())
        .map(|((_, a), (_, b))| (a[0] - b[0]).abs())
        .fold(0.0, f64::max);
    assert!(error <= 3e-9, "closed form's RK4 error {error} m");
}

/// Check 1 on a wrong bracket that is small: [Y, Z]'s q row is the dither amplitude c·a = 0.1
/// here, so flipping its sign makes the symbolic and numerical brackets differ by 0.2 at every
/// state, a relative error of exactly 2, far beyond the numerical reference's own error
/// (differences of a linear field: rounding only). Check 1 must fail ad¹ with both its relative
/// error and the part beyond REFERENCE_ERROR_MARGIN (4) times the reference's error at 2.
/// cargo-mutants: `4·estimate` → `4 + estimate` excused any difference below 4 as the
/// reference's error, and the wrong bracket passed (and see below).
#[test]
fn check_1_fails_a_small_wrong_bracket() {
    use vocesc_core::expr::neg;
    let model = model("-2*(x - 2) - 2*x_dot");
    let mut derivation = derive(&model, 8, &Limits::default()).unwrap();
    let e = &mut derivation.orders[0].exprs[0];
    *e = neg(e.clone());
    let closed = ClosedForm::new(&model, &derivation.averaged, "closed form").unwrap();
    let cx = Context::new(&model, &derivation, closed).unwrap();
    let r = check_brackets(&cx);
    let ad1 = r.criterion_named("ad1_agrees").unwrap();
    assert!(!ad1.holds, "{}", ad1.text);
    for name in ["ad1_max_rel_error", "ad1_beyond_reference_error"] {
        let v = r.number(name).unwrap();
        assert!((v - 2.0).abs() <= 1e-6, "{name} = {v}: {:?}", r.details);
    }
    // Its text states the error against the tolerance and does not excuse it as the
    // reference's own. cargo-mutants: the guard `b <= tol` → `true` on that excuse printed
    // "beyond it 2.0000 ≤ 1.000e-7".
    assert!(
        ad1.text
            .starts_with("ad^1 Z: max relative error 2.0000, not ≤ ")
            && !ad1.text.contains("reference's own error"),
        "{}",
        ad1.text
    );
    // ad²Z was left alone, and holds; the comparison is on check 1's 64 states (no kinks here,
    // so none skipped). cargo-mutants: `j == 1` → `!=` swapped the two criteria's names;
    // `points.len() < POINTS` → `<=` drew 65.
    let ad2 = r.criterion_named("ad2_agrees").unwrap();
    assert!(ad2.holds, "{}", ad2.text);
    detail(&r, "64 random states in the box");
}

/// Check 4's ripple on a coordinate that does not move: y is neither dithered (c = a = 0) nor
/// forced, and starts at rest, so both its predicted ripple (2|A_y|/ω = 0) and the loop's are
/// exactly 0, which agree (relative difference 0, not 0/0). x is mass_spring-like; check 3
/// passes, so the ripple is judged, holds, and says so. cargo-mutants: `scale > 0` → `>=` in
/// report_ripple divided 0 by 0 and failed the ripple; deleting the criterion text's arm for a
/// passing check 3 called the judged ripple "does not apply (check 3 does not pass)".
#[test]
fn check_4_a_coordinate_without_ripple_agrees() {
    use verify::checks::{check_equilibrium, check_trajectories};
    let body = "[plant]\ncoordinates = [\"x\", \"y\"]\n\
         f = [\"-2*(x - 2) - 2*x_dot\", \"-y - y_dot\"]\nJ = \"(x - 2)^2\"\nminimizer = { x = 2 }\n\
         [esc]\nc = [1, 0]\na = [0.1, 0]\nk = 0.5\nomega = 40\n\
         [initial]\nq = [2, 0]\n\
         [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n";
    let model = written("check_probe_still", body);
    let r = with_context(&model, |cx| {
        let t = check_trajectories(cx);
        assert!(
            t.criterion_named("order_1w_2w").unwrap().holds,
            "{:?}",
            t.details
        );
        // Two coordinates: check 3 reports each one's error, and q's is the larger of them.
        for w in ["1w", "2w", "4w"] {
            let (x, y) = (
                t.number(&format!("max_error_x_{w}")).unwrap(),
                t.number(&format!("max_error_y_{w}")).unwrap(),
            );
            assert_eq!(t.number(&format!("max_q_error_{w}")), Some(x.max(y)), "{w}");
        }
        check_equilibrium(cx, Some(t.verdict))
    });
    assert_eq!(r.number("predicted_ripple_y"), Some(0.0));
    assert_eq!(r.number("measured_ripple_y"), Some(0.0));
    let (p, m) = (
        r.number("predicted_ripple_x").unwrap(),
        r.number("measured_ripple_x").unwrap(),
    );
    // x: 2|A|/ω = 0.005, and the loop's ripple to 3e-4 of it (measured 2.7e-4).
    assert!((p - 0.005).abs() <= 1e-9, "{p}");
    let rel = r.number("ripple_rel_diff").unwrap();
    assert!(
        (rel - (p - m).abs() / p.max(m)).abs() <= 1e-12,
        "{rel}: {:?}",
        r.details
    );
    let ripple = r.criterion_named("ripple").unwrap();
    assert!(ripple.holds, "{:?}", r.details);
    assert!(
        ripple
            .text
            .starts_with("predicted vs measured ripple: relative difference ")
            && ripple.text.ends_with(" ≤ 0.1000 (check 3 passes)"),
        "{}",
        ripple.text
    );
}

/// Check 3 reports errors per coordinate only when there are several: with one, they would
/// repeat q's. cargo-mutants: `n > 1` → `n >= 1` added max_error_x_* and a "coordinate x:"
/// detail beside max_q_error_* on a one-coordinate plant.
#[test]
fn check_3_reports_a_single_coordinate_once() {
    use verify::checks::check_trajectories;
    let model = model_with("-2*(x - 2) - 2*x_dot", "(x - 2)^2");
    let r = with_context(&model, check_trajectories);
    for w in ["1w", "2w", "4w"] {
        assert!(r.number(&format!("max_q_error_{w}")).is_some(), "{w}");
        for name in ["max_error_x", "quadrature_max_error_x"] {
            assert_eq!(r.number(&format!("{name}_{w}")), None, "{name}_{w}");
        }
    }
    assert!(
        !r.details.iter().any(|d| d.starts_with("coordinate x:")),
        "{:?}",
        r.details
    );
}

/// Check 2 on terms the exact average has no closed form for: a square of a sine, and a
/// product of two cosines, of the dithered velocity. They must go to the exact average's
/// quadrature fallback, and then agree with core's quadrature average to rounding (both
/// converge exponentially on smooth terms). (Even terms: their means do not vanish at the
/// loop's rest, where an odd term's would leave only rounding to compare.) cargo-mutants: the
/// guard `k == 1 && trig.is_none()` → `true` averaged sin² as sin, and a product as its last
/// factor alone.
#[test]
fn check_2_averages_powers_and_products_of_trig_terms_by_quadrature() {
    use verify::checks::check_closed_form;
    for term in ["sin(x_dot)^2", "cos(x_dot)*cos(2*x_dot)"] {
        let model = model(&format!("-2*(x - 2) - 2*x_dot + 0.5*{term}"));
        let r = with_context(&model, check_closed_form);
        let d = r.number("max_rel_diff").unwrap();
        assert!(
            d <= 1e-9,
            "{term}: exact vs quadrature {d}: {:?}",
            r.details
        );
    }
}

/// Check 2's note is for what needs explaining. On mass_spring (smooth; the bracket series
/// vanishes, so Taylor form, exact average and quadrature agree to rounding) there is none. On
/// friction_drag the Taylor form differs from the exact average (the Coulomb kink), and the note
/// says where and that the kink is why. cargo-mutants: `verdict == Fail` → `!=` called a passing
/// check a defect; `ty.rel > TOL` → `<` explained an agreement, and → `==` left the kink
/// unexplained.
#[test]
fn check_2_explains_a_taylor_form_that_differs_and_nothing_else() {
    use verify::checks::check_closed_form;
    use verify::checks::Verdict;
    let r = with_context(&shipped("mass_spring", None), check_closed_form);
    assert_eq!(r.verdict, Verdict::Pass, "{:?}", r.details);
    assert!(
        r.number("taylor_max_rel_diff").unwrap() <= 1e-9,
        "{:?}",
        r.details
    );
    assert_eq!(r.note, None);
    let r = with_context(&shipped("friction_drag", None), check_closed_form);
    assert_eq!(r.verdict, Verdict::Pass, "{:?}", r.details);
    let note = r.note.as_deref().unwrap_or_default();
    assert!(
        note.starts_with("The paper's Taylor form differs from the first-order average")
            && note.contains("which holds only away from the kinks"),
        "{note}"
    );
}

/// Check 5 says how A2 holds: identically for a smooth f (mass_spring), almost everywhere for
/// one with abs/sign of a velocity (friction_drag). cargo-mutants: `a2 && nonsmooth` → `||`
/// called the smooth plant's A2 "almost everywhere".
#[test]
fn check_5_says_whether_a2_holds_identically_or_almost_everywhere() {
    for (stem, says) in [
        (
            "mass_spring",
            "A2 holds: every third derivative of f in q̇ is identically zero",
        ),
        (
            "friction_drag",
            "A2 holds almost everywhere: the third derivatives in q̇ vanish",
        ),
    ] {
        let r = with_context(&shipped(stem, None), check_assumptions);
        assert!(
            r.details.iter().any(|d| d.starts_with(says)),
            "{stem}: {:?}",
            r.details
        );
        // The note about the kinks is for the nonsmooth plant only. cargo-mutants: the note's
        // `a2 && nonsmooth` → `||` gave mass_spring one.
        let note = r.note.as_deref();
        if stem == "mass_spring" {
            assert_eq!(note, None);
        } else {
            assert!(
                note.is_some_and(|n| n.starts_with("f contains abs/sign of a velocity")),
                "{note:?}"
            );
        }
    }
}

/// A3 counts the grid points away from q* where J ≤ J*, and the smallest rise there. On the
/// fallback box x ∈ [1.5, 2.5] (the loop cannot run), J = (x − 2)²(1 − 5(x − 2)) has a local
/// minimum at q* = 2 but falls below J* = 0 for x > 2.2: by hand, the grid points
/// x_k = 1.5 + k/39,999 with k ≥ 28,000, i.e. 12,000 of them, and the lowest rise is J(2.5) =
/// −0.375 against J's range there, max |J − J*| = J(1.5) = 0.875: −3/7. cargo-mutants:
/// deleting the `!` of `if !close` counted only the points next to q*.
#[test]
fn check_5_a3_counts_the_points_where_j_falls_below_its_minimum() {
    let r = a3_on_the_fallback_box("(x - 2)^2*(1 - 5*(x - 2))");
    let a3 = r.criterion_named("a3").unwrap();
    assert!(!a3.holds, "{}", a3.text);
    assert!(
        a3.text
            .contains("; 12000 grid points away from q* with J ≤ J*"),
        "{}",
        a3.text
    );
    let rise = r.number("a3_min_relative_rise").unwrap();
    assert!((rise + 3.0 / 7.0).abs() <= 1e-9, "{rise}");
}

/// Check 4 on mass_spring: the loop's measured decay rate over the linearization's predicted
/// one (two numbers it reports, from a fit of the loop's period means and from the
/// eigenvalues) is its rate ratio, and the decay sub-criterion judges and says that ratio
/// (1.024 measured: inside [0.5, 2]). cargo-mutants: `m / predicted` → `m % predicted` in the
/// sub-criterion's test (0.024: outside; the other fit, within [0.67, 1.5], still passed it).
#[test]
fn check_4_judges_the_decay_rate_by_measured_over_predicted() {
    use verify::checks::check_equilibrium;
    let r = with_context(&shipped("mass_spring", None), |cx| {
        check_equilibrium(cx, None)
    });
    let (measured, predicted) = (
        r.number("measured_decay_rate").unwrap(),
        r.number("predicted_decay_rate").unwrap(),
    );
    let ratio = r.number("rate_ratio").unwrap();
    assert!((ratio - measured / predicted).abs() <= 1e-12, "{ratio}");
    assert!((0.9..=1.1).contains(&ratio), "{ratio}");
    let c = r.criterion_named("decay_rate").unwrap();
    assert!(c.holds, "{}", c.text);
    assert!(
        c.text.starts_with("measured/predicted decay rate ")
            && c.text.contains(" within [0.5, 2]")
            && !c.text.contains("not within [0.5, 2]"),
        "{}",
        c.text
    );
}

/// The checks' runs at factor·ω: 1 is the base run, 2 and 4 are simulated once and shared, any
/// other factor is simulated as asked. cargo-mutants: `factor == 2` → `!=` in the slot choice
/// kept a factor-4 run in the first slot and handed it out for ½.
#[test]
fn the_checks_runs_are_at_the_factor_asked() {
    let model = shipped("mass_spring", None);
    with_context(&model, |cx| {
        let omega = cx.options.omega;
        assert_eq!(omega, 50.0, "mass_spring's ω");
        for factor in [4.0, 0.5, 2.0, 1.0, 4.0, 3.0] {
            let run = cx.run_at(factor).unwrap();
            assert_eq!(run.options.omega, factor * omega, "factor {factor}");
        }
    });
}

/// Check 6's second-order lift x_lift = Φ_{sin ωt}(z + u₁/ω + u₂/ω²) of the whole state, on
/// mass_spring at ω, 2ω, 4ω. Check 6 reads q alone, which the dither flow Φ does not move; in
/// q̇ and û the flow (A sin ωt, kJ sin ωt) is the O(1) part of the motion, and the lift must
/// follow it there too: its whole-state error falls at the lift's order (third), not stays
/// O(1).
/// cargo-mutants: `y + sin τ·Ŷ(y)` → `y − sin τ·Ŷ(y)` in Compiled::lift flowed backward.
#[test]
fn the_second_order_lift_follows_the_whole_state() {
    use verify::higher::{Compiled, Symbolic};
    use vocesc_core::average::Autonomous;
    use vocesc_core::integrate::{integrate, Options};
    let model = shipped("mass_spring", None);
    let errors = with_context(&model, |cx| {
        let exact = cx.derivation.exact.as_ref().unwrap();
        let sym = Symbolic::derive(&cx.derivation.fields, &exact.transformed).unwrap();
        let mut c = Compiled::new(&model, &cx.derivation.fields, &sym).unwrap();
        let x0 = model.initial_state();
        [1.0, 2.0, 4.0].map(|factor| {
            let run = cx.run_at(factor).unwrap();
            let omega = run.options.omega;
            let full = &run.full.output;
            let z0 = c.initial(&x0, omega, 2);
            let mut field = c.field(omega, 2);
            let (z, _) = integrate(
                &mut Autonomous(&mut field),
                0.0,
                &z0,
                &full.t,
                &Options::dp5(1e-11, 1e-13),
            )
            .unwrap();
            (0..full.len())
                .flat_map(|k| {
                    let lifted = c.lift(full.t[k], z.row(k), omega, 2);
                    full.row(k)
                        .iter()
                        .zip(lifted)
                        .map(|(a, b)| (a - b).abs())
                        .collect::<Vec<_>>()
                })
                .fold(0.0, f64::max)
        })
    });
    // Measured: 0.341, 0.0269, 0.00346 (orders 3.67, 2.96: third order, the first doubling
    // pre-asymptotic, as check 6's orders in q, 2.94–3.41, on the smooth models).
    for i in 0..2 {
        let p = (errors[i] / errors[i + 1]).log2();
        assert!(
            (2.5..=3.8).contains(&p),
            "whole-state errors {errors:?}: order {p}, predicted 3"
        );
    }
}

/// Check 4's Newton starts for a cyclic coordinate's velocity. y is cyclic (f and J do not
/// read it) with ÿ = 1 − ẏ², undithered: its relative equilibria are ẏ = ±1 (by hand), and
/// at the start ẏ = 0 the Jacobian of 1 − ẏ² vanishes, so Newton cannot leave it. Only the
/// other starts (ẏ = ±1, ±10, ±100) reach an equilibrium, which must be found. cargo-mutants:
/// `x0[n + i]` → `x0[n − i]` wrote the starts into y instead of ẏ.
#[test]
fn check_4_starts_newton_at_several_velocities_of_a_cyclic_coordinate() {
    use verify::checks::check_equilibrium;
    let body = "[plant]\ncoordinates = [\"x\", \"y\"]\n\
         f = [\"-2*(x - 2) - 2*x_dot\", \"1 - y_dot^2\"]\nJ = \"(x - 2)^2\"\nminimizer = { x = 2 }\n\
         [esc]\nc = [1, 0]\na = [0.1, 0]\nk = 0.5\nomega = 40\n\
         [initial]\nq = [2, 0]\n\
         [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n";
    let model = written("check_probe_cyclic", body);
    let r = with_context(&model, |cx| check_equilibrium(cx, None));
    let found = r.criterion_named("equilibrium_found").unwrap();
    assert!(found.holds, "{} ({:?})", found.text, r.details);
    assert_eq!(r.number("q_offset_from_minimizer"), Some(0.0));
}

/// Check 4's starts include the negative velocities of a cyclic coordinate. ÿ = −sat(ẏ − r),
/// with sat(u) = |u + ½| − |u − ½| = clamp(2u, −1, 1), has its one relative equilibrium at
/// ẏ = r (by hand), and is flat (slope 0) outside ẏ ∈ [r − ½, r + ½], where Newton cannot
/// move: of the starts 0, ±1, ±10, ±100 only r reaches it, for r = −1, −10 and −100.
/// cargo-mutants: `-10.0` → `10.0` and `-100.0` → `100.0` in the list of starts found none;
/// in the quadrature reference's starts, `x0[n + i]` → `x0[n − i]` or `x0[n · i]` set a
/// position instead of ẏ, and keeping a start only at an equal residual (`<` → `==`) kept 0.
#[test]
fn check_4_starts_newton_at_negative_velocities_of_a_cyclic_coordinate() {
    use verify::checks::check_equilibrium;
    for (root, shown) in [(1.0, "-1.0000"), (10.0, "-10.0000"), (100.0, "-100.0000")] {
        let body = format!(
            "[plant]\ncoordinates = [\"x\", \"y\"]\n\
             f = [\"-2*(x - 2) - 2*x_dot\", \"-(abs(y_dot + {}) - abs(y_dot + {}))\"]\n\
             J = \"(x - 2)^2\"\nminimizer = {{ x = 2 }}\n\
             [esc]\nc = [1, 0]\na = [0.1, 0]\nk = 0.5\nomega = 40\n\
             [initial]\nq = [2, 0]\n\
             [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n",
            root + 0.5,
            root - 0.5
        );
        let model = written(&format!("check_probe_cyclic_at_minus_{root}"), &body);
        let r = with_context(&model, |cx| check_equilibrium(cx, None));
        let found = r.criterion_named("equilibrium_found").unwrap();
        assert!(
            found.holds,
            "ẏ* = −{root}: {} ({:?})",
            found.text, r.details
        );
        let at = detail(&r, "equilibrium found: x̄* = [");
        // x̄* = [x, y, ẋ, ẏ, û].
        assert!(at.contains(&format!(", 0.0000, {shown}, ")), "{at}");
        // The quadrature reference starts from the same velocities and finds the same point.
        let quad = detail(&r, "exact first-order average (quadrature, for reference):");
        assert!(
            quad.contains("equilibrium found at [")
                && quad.contains(&format!(", 0.0000, {shown}, ")),
            "{quad}"
        );
    }
}

/// Check 3's statement on a two-coordinate plant whose closed form fails (the flapper, as
/// declared in its model file) speaks per coordinate, from the per-coordinate errors of the
/// exact first-order average it reports: both z and phi are named, with the orders their
/// `quadrature_max_error_*` numbers give. cargo-mutants: `n > 1` → `n == 1` spoke of the whole
/// q under the name of the first coordinate.
#[test]
fn check_3_speaks_per_coordinate_on_the_flapper() {
    use verify::checks::check_trajectories;
    let r = with_context(&shipped("flapper", None), check_trajectories);
    let note = r.note.clone().unwrap_or_default();
    for c in ["z", "phi"] {
        let e: Vec<f64> = ["1w", "2w", "4w"]
            .iter()
            .map(|w| r.number(&format!("quadrature_max_error_{c}_{w}")).unwrap())
            .collect();
        let orders = [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()];
        let said = format!("{c} (orders {:.4}, {:.4})", orders[0], orders[1]);
        assert!(note.contains(&said), "no `{said}` in: {note}");
    }
}

/// Check 4's ripple on a cyclic coordinate (models/zoo/cyclic_rotor.toml): the rotor angle φ
/// is driven by a constant torque, φ'' = τ − c_r φ', so once spun up it advances τ/c_r·T =
/// 2·2π/50 = 0.2513 rad each period and has no oscillation at all (the dither and the ESC act on
/// x only, and f_φ does not depend on x): its ripple is 0 by hand. Measured as max − min over the
/// last period it was the advance, 0.2513, against a predicted 0, and check 4 failed a loop
/// that averaging describes. The ripple is now taken about the period's chord, and a ripple
/// below 1e-4 of the largest counts as none.
#[test]
fn check_4_the_ripple_of_a_cyclic_coordinate_is_not_its_advance() {
    use verify::checks::{check_equilibrium, check_trajectories};
    let model = shipped("zoo/cyclic_rotor", None);
    let r = with_context(&model, |cx| {
        let t = check_trajectories(cx);
        assert!(
            t.criterion_named("order_1w_2w").unwrap().holds,
            "{:?}",
            t.details
        );
        check_equilibrium(cx, Some(t.verdict))
    });
    let advance = 2.0 * std::f64::consts::TAU / 50.0;
    assert!((advance - 0.2513).abs() < 1e-4);
    let m = r.number("measured_ripple_phi").unwrap();
    assert!(m.abs() < 1e-6 * advance, "measured ripple of phi {m}");
    let (px, mx) = (
        r.number("predicted_ripple_x").unwrap(),
        r.number("measured_ripple_x").unwrap(),
    );
    // x: 2|A|/ω = 2·0.4/50 = 0.016 by hand, and the loop's to 1%.
    assert!(
        (px - 0.016).abs() <= 1e-4 && (mx - 0.016).abs() <= 1.6e-4,
        "{px} {mx}"
    );
    let ripple = r.criterion_named("ripple").unwrap();
    assert!(ripple.holds, "{:?}", r.details);
}

/// Check 4 on quartic_J (J = (x − 1)⁴): ∂u̇/∂x = −(k/2)·a·12(x − 1)² vanishes at x* = 1, so the
/// averaged linearization has an eigenvalue 0 exactly, by hand. Newton stops ~1e-5 from the
/// triple root, where that eigenvalue is −2e-9: to the linearization's accuracy a mode that
/// neither grows nor decays, not a stable one (before: "stable, largest Re λ = −2.27e-9").
/// STABLE_MARGIN = 0 passes eigenvalues_stable again (checked).
#[test]
fn check_4_a_zero_eigenvalue_to_rounding_is_not_stable() {
    let r = with_context(&shipped("zoo/quartic_J", None), |cx| {
        check_equilibrium(cx, None)
    });
    let re = r.number("max_real_eigenvalue").unwrap();
    assert!(re.abs() < 1e-6, "{re}");
    let stable = r.criterion_named("eigenvalues_stable").unwrap();
    assert!(!stable.holds, "{}", stable.text);
    let note = r.note.clone().unwrap_or_default();
    assert!(note.contains("neither grows nor decays"), "{note}");
}

/// Check 6 on contact (f has max(0, x − gap), a kink in x that the loop sits on): the O(1/ω²)
/// expansion needs f twice differentiable, so the second-order lift's order is reported, not
/// required, and the check does not call the derivation into doubt. On a smooth plant it stays
/// required (mass_spring: see check_6_… above). Deleting `|| !smooth` failed it (checked).
#[test]
fn check_6_reports_the_lift_order_on_a_kinked_plant() {
    let r = with_context(&shipped("zoo/contact", None), check_higher_order);
    for id in ["lift2_order_1w_2w", "lift2_order_2w_4w"] {
        let c = r.criterion_named(id).unwrap();
        assert!(
            c.holds && c.text.contains("reported, not required"),
            "{id}: {}",
            c.text
        );
    }
    // At the first doubling the kink costs the lift its order (2.12 measured, 2.5 required on
    // smooth plants).
    let o = r.number("lift2_order_1w_2w").unwrap();
    assert!(
        o < 2.5,
        "the lift order {o} no longer shows the kink's effect"
    );
}

/// A failing check 5 (the paper's A3: ∇J ≠ 0 away from q*) is a fact about the plant, not a
/// defect of the derivation: flat_J (J = max(0, |x − 1| − 0.2)², flat on [0.8, 1.2]) fails A3,
/// and the verdict says so without "verify found a defect".
#[test]
fn a_failed_assumption_is_not_called_a_defect() {
    let path = crate::model_path("zoo/flat_J");
    let v = verify::verify(&path, &verify::Settings::default()).unwrap();
    let said = verify::report::short::verdict(&v);
    assert!(!said.contains("defect"), "{said}");
    assert!(said.contains("check 5 (assumptions) fails"), "{said}");
}

/// Check 4 on two_mass_sensor: the averaged loop's slowest mode decays at 0.0199 1/s (τ = 50 s),
/// so over the model's 40 s the loop's period means cannot fall by e and the rate is not
/// measurable. That is undetermined, not a failure: the sub-criterion holds as "does not apply",
/// naming the horizon that would decide (3τ = 3/0.0199 s). Before, check 4 failed the plant.
#[test]
fn check_4_a_decay_too_slow_for_the_horizon_is_undetermined() {
    let r = with_context(&shipped("zoo/two_mass_sensor", None), |cx| {
        check_equilibrium(cx, None)
    });
    let re = r.number("max_real_eigenvalue").unwrap();
    assert!((re + 0.0199).abs() < 5e-4, "{re}");
    assert!(r.number("measured_decay_rate").unwrap().is_nan());
    let c = r.criterion_named("decay_rate").unwrap();
    assert!(c.holds && c.text.contains("undetermined"), "{}", c.text);
    let want = 3.0 / -re;
    let said: f64 = c
        .text
        .split("t_end ≥ ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no run length in {}", c.text));
    assert!((said - want).abs() <= 1e-3 * want, "{said} against {want}");
}

/// Check 4 takes check 3's verdict as an argument (it used to read it from state check 3 left
/// in the context, so running the checks in another order changed check 4 silently): its ripple
/// sub-criterion is judged when told that check 3 passes, and does not apply when told that it
/// fails or did not run. [`run_all`] hands check 4 check 3's own verdict.
#[test]
fn check_4_takes_check_3s_verdict_as_an_argument() {
    use verify::checks::{check_equilibrium, run_all, Verdict};
    let model = model("-2*(x - 2) - 2*x_dot");
    with_context(&model, |cx| {
        let ripple = |v: Option<Verdict>| {
            let r = check_equilibrium(cx, v);
            r.criterion_named("ripple").unwrap().text.clone()
        };
        let judged = ripple(Some(Verdict::Pass));
        assert!(judged.ends_with("(check 3 passes)"), "{judged}");
        for v in [Some(Verdict::Fail), None] {
            let text = ripple(v);
            assert!(
                text.starts_with("does not apply (check 3 does not pass)"),
                "{v:?}: {text}"
            );
        }
        let all = run_all(cx, |_, _| {});
        let ids: Vec<&str> = all.iter().map(|(r, _)| r.id).collect();
        assert_eq!(ids, verify::checks::CHECK_IDS);
        let (trajectories, equilibrium) = (&all[2].0, &all[3].0);
        let text = &equilibrium.criterion_named("ripple").unwrap().text;
        assert_eq!(
            text.ends_with("(check 3 passes)"),
            trajectories.verdict == Verdict::Pass,
            "check 3 {:?}; check 4's ripple: {text}",
            trajectories.verdict
        );
    });
}
