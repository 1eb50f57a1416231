//! The two-coordinate flapper of paper Section III.D (`flapper.toml`, `flapper_authors.toml`:
//! coordinates z, phi) through both FMUs' C API, coupled as in `closed_loop.rs` (a Jacobi
//! master with first-order hold: J, then u[1], u[2] with their first time derivatives, at each
//! communication point), against the same loop integrated in process by core's RK4
//! ([`ClosedLoop`] stepped by [`Rk4Stepper`] on the plant FMU's substep grid, h/10), compared
//! in z, phi, z_dot, phi_dot and û at every communication point. The plant FMU (method = 1,
//! fixed RK4; the default is DP5 with error control) uses the same
//! RK4 on the same grid, so the two differ by the coupling only.
//!
//! What the coupling costs: the plant sees each force u_i(t) = c_i·û + a_i·ω·cos ωt as its
//! tangent at the step's start, u_i(t_k) + u_i'(t_k)·s, wrong by ½·u_i''·s² within the step;
//! the velocity error of one step, u_i''·h³/6, alternates with the dither and sums to
//! (h²/6)·(u_i'(t) − u_i'(0)): O(h²), relative size (ωh)²/6 = 6.6e-4 of the dither's velocity
//! a_i at h = T/100 (a_2 ≈ 190 rad/s for phi). The ESC sees J the same way. Without the
//! derivatives (zero-order hold) the same sum is (h/2)·(u_i(t) − u_i(0)): O(h), 3/(ωh) ≈ 48×
//! larger at T/100 (measured 18–109×). Over one dither period both laws hold cleanly (halving
//! h: ÷4.0 with first-order hold, measured 3.94–4.04; ÷2.0 without, 1.95–2.02; every column,
//! both models).
//!
//! Over 1 s (26 periods) the differences grow with the loop (phi_dot reaches 556 and
//! 1551 rad/s, û 1.1e4 and 3.5e4) and T/100 is not yet asymptotic (halving: ÷2.5–3.3);
//! from T/400 to T/800 it is ÷3.72–3.84. Pinned: the maxima at T/100 and T/200 ([`MEASURED`],
//! within −20 %/+25 %: the coupling error is deterministic, the band absorbs libm and
//! summation-order changes, while a change of the coupling shows as a factor — reading u's
//! derivatives before J is set, so du/dt uses the extrapolated J, made the T/100 maxima 1.7–3.8×
//! larger), and the T/400 : T/800 ratio in [3.4, 4.4]. A master that swaps the two forces drives
//! the loop out of the finite numbers within 0.1 s (the check can fail).

use std::path::Path;

mod common;

use common::{der, get, set, Fmu};

use fmu::ffi::*;
use fmu::variables::{esc, plant, Kind};
use vocesc_core::integrate::{OdeSystem, Rk4Stepper};
use vocesc_core::{ClosedLoop, Model};

/// The two variants; both have coordinates z, phi.
const STEMS: [&str; 2] = ["flapper", "flapper_authors"];

/// Horizon of the loop (s): 26 dither periods, quick in a debug build.
const HORIZON: f64 = 1.0;

/// The plant FMU's default RK4 substeps per communication step; the reference uses the same grid.
const SUBSTEPS: usize = plant::DEFAULT_SUBSTEPS as usize;

/// Columns compared at every communication point.
const COLUMNS: [&str; 5] = ["z", "phi", "z_dot", "phi_dot", "u_hat"];

/// Max |FMU loop − in-process| per column at h = T/100 and T/200, measured with this file.
const MEASURED: [(&str, [[f64; 5]; 2]); 2] = [
    (
        "flapper",
        [
            [4.2800e-3, 1.7935e-1, 8.9465e-2, 4.1042e0, 5.1421e1],
            [1.5552e-3, 5.5223e-2, 3.3016e-2, 1.6192e0, 1.9422e1],
        ],
    ),
    (
        "flapper_authors",
        [
            [5.6482e-3, 5.4797e-1, 2.0161e-1, 1.9879e1, 1.3296e2],
            [1.9632e-3, 1.8845e-1, 6.9901e-2, 6.8026e0, 4.4997e1],
        ],
    ),
];

/// An initialized instance; the plant with method = RK4 (fixed substeps), the grid the
/// reference uses, so that the two differ by the coupling only.
fn load(kind: Kind, model: &Path, dir: &Path) -> Fmu {
    let ints: &[(usize, i32)] = match kind {
        Kind::Plant => &[(plant::METHOD, plant::METHOD_RK4)],
        Kind::Esc => &[],
    };
    Fmu(common::initialized_with(c"flapper", kind, model, dir, ints))
}

/// (name, value reference, causality) of each Real of the `kind` FMU's modelDescription.xml.
fn described(kind: Kind, path: &Path) -> Vec<(String, usize, String)> {
    use quick_xml::events::Event;
    let text = std::fs::read_to_string(path).unwrap();
    let stem = fmu::package::stem(path);
    let model = Model::parse(&text, &path.display().to_string(), &stem).unwrap();
    let xml = fmu::package::fmu_files(kind, &model, &text, &stem)
        .unwrap()
        .description;
    let mut reader = quick_xml::Reader::from_str(&xml);
    let mut out = Vec::new();
    let mut pending = None;
    loop {
        match reader.read_event().unwrap() {
            Event::Start(e) if e.name().as_ref() == b"ScalarVariable" => {
                let attr = |k: &str| {
                    e.try_get_attribute(k)
                        .unwrap()
                        .unwrap_or_else(|| panic!("ScalarVariable without {k}"))
                        .unescape_value()
                        .unwrap()
                        .into_owned()
                };
                pending = Some((
                    attr("name"),
                    attr("valueReference").parse().unwrap(),
                    attr("causality"),
                ));
            }
            Event::Empty(e) if e.name().as_ref() == b"Real" => {
                out.extend(pending.take());
            }
            Event::Empty(e) if e.name().as_ref() == b"Integer" => pending = None,
            Event::Eof => break,
            _ => {}
        }
    }
    out
}

#[test]
fn flapper_fmus_declare_both_coordinates_by_name() {
    for stem in STEMS {
        let path = common::model(stem);
        let n = 2;
        let find = |vars: &[(String, usize, String)], name: &str| {
            vars.iter()
                .find(|v| v.0 == name)
                .map(|v| (v.1, v.2.as_str().to_owned()))
                .unwrap_or_else(|| panic!("{stem}: no variable {name}"))
        };

        let p = described(Kind::Plant, &path);
        let expect_plant = [
            ("u[1]", plant::u(0), "input"),
            ("u[2]", plant::u(1), "input"),
            ("z", plant::q(n, 0), "output"),
            ("phi", plant::q(n, 1), "output"),
            ("z_dot", plant::q_dot(n, 0), "output"),
            ("phi_dot", plant::q_dot(n, 1), "output"),
            ("J", plant::j(n), "output"),
            ("z_start", plant::q_start(n, 0), "parameter"),
            ("phi_start", plant::q_start(n, 1), "parameter"),
            ("z_dot_start", plant::q_dot_start(n, 0), "parameter"),
            ("phi_dot_start", plant::q_dot_start(n, 1), "parameter"),
        ];
        for (name, vr, causality) in expect_plant {
            assert_eq!(find(&p, name), (vr, causality.to_owned()), "{stem}: {name}");
        }
        // The fixed block, then the model's parameters in file order.
        let names: Vec<&str> = p.iter().map(|v| v.0.as_str()).collect();
        let model = Model::load(&path).unwrap();
        let params: Vec<&str> = model.parameters.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names[..5 * n + 1], expect_plant.map(|e| e.0)[..]);
        let tolerances = ["rtol", "atol", "der(z_dot)", "der(phi_dot)"];
        assert_eq!(
            names[5 * n + 1..5 * n + 1 + params.len()],
            params[..],
            "{stem}"
        );
        assert_eq!(names[5 * n + 1 + params.len()..], tolerances, "{stem}");
        assert!(
            params.contains(&"I_F") && params.contains(&"k_d2"),
            "{params:?}"
        );

        let e = described(Kind::Esc, &path);
        let names: Vec<&str> = e.iter().map(|v| v.0.as_str()).collect();
        assert_eq!(
            names,
            [
                "J",
                "u[1]",
                "u[2]",
                "u_hat",
                "k",
                "omega",
                "c[1]",
                "c[2]",
                "a[1]",
                "a[2]",
                "u_hat_start",
                "der(u_hat)"
            ],
            "{stem}"
        );
        for (name, vr, causality) in [
            ("J", esc::J, "input"),
            ("u[1]", esc::u(0), "output"),
            ("u[2]", esc::u(1), "output"),
            ("u_hat", esc::u_hat(n), "output"),
            ("a[2]", esc::a(n, 1), "parameter"),
        ] {
            assert_eq!(find(&e, name), (vr, causality.to_owned()), "{stem}: {name}");
        }
    }
}

/// Rows (z, phi, z_dot, phi_dot, û) at t = k·h, k = 0..=steps.
type Rows = Vec<[f64; 5]>;

/// How the master passes values between the FMUs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Coupling {
    /// Values and first derivatives, as closed_loop.rs and the README's fmpy master.
    FirstOrderHold,
    /// Values only (derivatives set to 0): inputs held over each step, O(h).
    ZeroOrderHold,
    /// First-order hold with esc.u[1] wired to plant.u[2] and esc.u[2] to plant.u[1].
    Swapped,
}

/// The loop of both FMUs at communication step `h`. Err(t) if the step from t failed or a
/// value overflowed (a loop gone astray).
fn cosimulate(stem: &str, h: f64, steps: usize, coupling: Coupling) -> Result<Rows, f64> {
    let path = common::model(stem);
    let scratch = common::scratch(&format!("vocesc-fmu-flapper-{stem}-"));
    let dir = scratch.path();
    let e = load(Kind::Esc, &path, &dir.join("esc"));
    let p = load(Kind::Plant, &path, &dir.join("plant"));
    let n = 2;
    let row = |p: &Fmu, e: &Fmu| {
        [
            get(p, plant::q(n, 0)),
            get(p, plant::q(n, 1)),
            get(p, plant::q_dot(n, 0)),
            get(p, plant::q_dot(n, 1)),
            get(e, esc::u_hat(n)),
        ]
    };
    let mut rows = vec![row(&p, &e)];
    for k in 0..steps {
        let t = k as f64 * h;
        // J first: the ESC's du/dt at t uses the J just measured (as closed_loop.rs).
        let hold = coupling != Coupling::ZeroOrderHold;
        let (j, dj) = (get(&p, plant::j(n)), der(&p, plant::j(n)) * f64::from(hold));
        // A loop gone astray (the swapped wiring) overflows before a step fails.
        if !(j.is_finite() && dj.is_finite()) {
            return Err(t);
        }
        set(&e, esc::J, j, dj);
        let u: Vec<(f64, f64)> = (0..n)
            .map(|i| (get(&e, esc::u(i)), der(&e, esc::u(i)) * f64::from(hold)))
            .collect();
        if !u.iter().all(|(v, dv)| v.is_finite() && dv.is_finite()) {
            return Err(t);
        }
        for i in 0..n {
            let (v, dv) = u[if coupling == Coupling::Swapped {
                n - 1 - i
            } else {
                i
            }];
            set(&p, plant::u(i), v, dv);
        }
        if unsafe { fmi2DoStep(e.0, t, h, 1) != 0 || fmi2DoStep(p.0, t, h, 1) != 0 } {
            return Err(t);
        }
        rows.push(row(&p, &e));
    }
    Ok(rows)
}

/// Core's closed loop of eq. (3) by RK4 on the plant FMU's grid: SUBSTEPS steps of h/SUBSTEPS
/// from each t_k = k·h, sampled at the t_k.
fn in_process(model: &Model, h: f64, steps: usize) -> Rows {
    let mut sys = ClosedLoop::new(model).unwrap();
    let mut rk4 = Rk4Stepper::new(sys.dim());
    let mut x = model.initial_state();
    let mut next = x.clone();
    let hs = h / SUBSTEPS as f64;
    let row = |x: &[f64]| [x[0], x[1], x[2], x[3], x[4]];
    let mut rows = vec![row(&x)];
    for k in 0..steps {
        let t = k as f64 * h;
        for i in 0..SUBSTEPS {
            rk4.step(&mut sys, t + i as f64 * hs, hs, &x, &mut next)
                .unwrap();
            x.copy_from_slice(&next);
        }
        rows.push(row(&x));
    }
    rows
}

/// Per column: max over the communication points of |a − b|, and of |b|.
fn max_diff(a: &Rows, b: &Rows) -> ([f64; 5], [f64; 5]) {
    assert_eq!(a.len(), b.len());
    let (mut d, mut s) = ([0.0f64; 5], [0.0f64; 5]);
    for (ra, rb) in a.iter().zip(b) {
        for c in 0..5 {
            d[c] = d[c].max((ra[c] - rb[c]).abs());
            s[c] = s[c].max(rb[c].abs());
        }
    }
    (d, s)
}

/// (max differences, reference scales) of the `stem` loop at h = T/`per_period`; Err(t) if the
/// FMU loop failed in the step from t.
fn deviation(
    stem: &str,
    per_period: usize,
    coupling: Coupling,
) -> Result<([f64; 5], [f64; 5]), f64> {
    deviation_over(stem, per_period, coupling, HORIZON)
}

fn deviation_over(
    stem: &str,
    per_period: usize,
    coupling: Coupling,
    horizon: f64,
) -> Result<([f64; 5], [f64; 5]), f64> {
    let model = Model::load(common::model(stem)).unwrap();
    assert_eq!(model.coordinates, ["z", "phi"]);
    let h = model.period() / per_period as f64;
    let steps = (horizon / h).round() as usize;
    let fmus = cosimulate(stem, h, steps, coupling)?;
    let reference = in_process(&model, h, steps);
    Ok(max_diff(&fmus, &reference))
}

/// d[c] / e[c] per column.
fn ratios(d: [f64; 5], e: [f64; 5]) -> [f64; 5] {
    std::array::from_fn(|c| d[c] / e[c])
}

fn show(v: [f64; 5]) -> String {
    let cells: Vec<String> = (0..5)
        .map(|c| format!("{} {:.4e}", COLUMNS[c], v[c]))
        .collect();
    cells.join(", ")
}

#[test]
fn over_one_period_the_coupling_error_is_second_order_and_first_order_without_derivatives() {
    for stem in STEMS {
        let period = Model::load(common::model(stem)).unwrap().period();
        let run = |pp, c| deviation_over(stem, pp, c, period).unwrap().0;
        let (f100, f200) = (
            run(100, Coupling::FirstOrderHold),
            run(200, Coupling::FirstOrderHold),
        );
        let (z100, z200) = (
            run(100, Coupling::ZeroOrderHold),
            run(200, Coupling::ZeroOrderHold),
        );
        println!("{stem}, one period, first-order hold T/100: {}", show(f100));
        println!("{stem}, one period, zero-order hold T/100: {}", show(z100));
        let (rf, rz) = (ratios(f100, f200), ratios(z100, z200));
        for c in 0..5 {
            let col = COLUMNS[c];
            assert!(
                (3.8..=4.2).contains(&rf[c]),
                "{stem}: {col} first-order hold T/100 : T/200 = {:.3} (h²: 4)",
                rf[c]
            );
            assert!(
                (1.9..=2.1).contains(&rz[c]),
                "{stem}: {col} zero-order hold T/100 : T/200 = {:.3} (h: 2)",
                rz[c]
            );
            assert!(
                z100[c] > 10.0 * f100[c],
                "{stem}: {col} zero-order hold {:.3e} vs first-order {:.3e}",
                z100[c],
                f100[c]
            );
        }
    }
}

#[test]
fn flapper_loop_of_both_fmus_matches_core_to_the_coupling_error() {
    for (stem, measured) in MEASURED {
        let start = std::time::Instant::now();
        let run = |pp| deviation(stem, pp, Coupling::FirstOrderHold).unwrap();
        let (d100, scale) = run(100);
        let [d200, d400, d800] = [200, 400, 800].map(|pp| run(pp).0);
        println!(
            "{stem} ({:.2} s for 4 runs): max |FMU loop - core| over {HORIZON} s",
            start.elapsed().as_secs_f64()
        );
        for c in 0..5 {
            println!(
                "  {:8} T/100 {:.4e}  T/200 {:.4e}  T/400 {:.4e}  T/800 {:.4e}  (max |core| {:.3e})",
                COLUMNS[c], d100[c], d200[c], d400[c], d800[c], scale[c]
            );
        }
        let late = ratios(d400, d800);
        for c in 0..5 {
            let col = COLUMNS[c];
            for (got, want, at) in [
                (d100[c], measured[0][c], 100),
                (d200[c], measured[1][c], 200),
            ] {
                assert!(
                    (0.8 * want..=1.25 * want).contains(&got),
                    "{stem}: {col} at T/{at}: {got:.4e}, measured {want:.4e}"
                );
            }
            assert!(
                (3.4..=4.4).contains(&late[c]),
                "{stem}: {col} T/400 : T/800 = {:.3} (first-order hold: 4)",
                late[c]
            );
        }
    }
}

#[test]
fn a_master_that_swaps_the_two_forces_misses_core() {
    for (stem, measured) in MEASURED {
        // Diverging (a failed step) is missing too.
        let swapped = match deviation(stem, 100, Coupling::Swapped) {
            Ok((d, _)) => d,
            Err(t) => {
                println!("{stem} swapped: the FMU loop failed at t = {t}");
                continue;
            }
        };
        println!("{stem} swapped: {}", show(swapped));
        for c in 0..5 {
            assert!(
                swapped[c] > 100.0 * measured[0][c],
                "{stem}: {} {:.3e} with the forces swapped",
                COLUMNS[c],
                swapped[c]
            );
        }
    }
}
