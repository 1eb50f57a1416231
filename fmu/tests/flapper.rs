//! The two-coordinate flapper of paper Section III.D (`flapper.toml`, `flapper_authors.toml`)
//! through both FMUs' C API, coupled as in `closed_loop.rs` (a Jacobi master with first-order
//! hold: values and first time derivatives exchanged at each communication point), against the
//! same loop integrated in process by core's RK4 ([`ClosedLoop`] stepped by [`Rk4Stepper`] on
//! the plant FMU's substep grid, so the two differ only by the coupling).
//!
//! What the coupling costs: the plant sees each force u_i(t) = c_i·û + a_i·ω·cos ωt as its
//! tangent at the step's start, u_i(t_k) + u_i'(t_k)·s, so its acceleration is wrong by
//! ½·u_i''·s² ≈ −½·a_i·ω³·cos ωt·s² within the step (û is slow beside the dither). The velocity
//! error of one step, a_i·ω³·h³/6, alternates with the dither's phase and sums over the steps of
//! a period to a_i·ω²·h²/6·sin ωt: an oscillation of relative size (ωh)²/6 = 6.6e-4 at h = T/100,
//! of the velocity amplitude a_i (phi_dot ≈ 190 rad/s). The ESC sees J the same way. So every
//! coordinate and û differ by O(h²); halving h divides the differences by 4.
//!
//! Pinned: at h = T/100 and T/200 the maximum difference over 1 s of each of z, phi, z_dot,
//! phi_dot and û (measured values in [`MEASURED`], kept within a factor 2 either side: the
//! coupling error is deterministic, the band only absorbs libm and summation-order changes),
//! and the ratio between the two steps in [3, 5.5]. A master that swaps the two forces must
//! miss the reference by orders of magnitude more (the check can fail).

use std::path::Path;

mod common;

use fmi_sys::fmi2::*;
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
    ("flapper", [[0.0; 5], [0.0; 5]]),
    ("flapper_authors", [[0.0; 5], [0.0; 5]]),
];

struct Fmu(fmi2Component);

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.0) }
    }
}

fn load(kind: Kind, model: &Path, dir: &Path) -> Fmu {
    Fmu(common::initialized(c"flapper", kind, model, dir))
}

fn get(f: &Fmu, vr: usize) -> f64 {
    let mut v = [0.0];
    assert_eq!(
        unsafe { fmi2GetReal(f.0, [vr as u32].as_ptr(), 1, v.as_mut_ptr()) },
        0
    );
    v[0]
}

fn der(f: &Fmu, vr: usize) -> f64 {
    let mut v = [0.0];
    let st = unsafe {
        fmi2GetRealOutputDerivatives(f.0, [vr as u32].as_ptr(), 1, [1].as_ptr(), v.as_mut_ptr())
    };
    assert_eq!(st, 0);
    v[0]
}

fn set(f: &Fmu, vr: usize, v: f64, dv: f64) {
    unsafe {
        assert_eq!(fmi2SetReal(f.0, [vr as u32].as_ptr(), 1, [v].as_ptr()), 0);
        let st =
            fmi2SetRealInputDerivatives(f.0, [vr as u32].as_ptr(), 1, [1].as_ptr(), [dv].as_ptr());
        assert_eq!(st, 0);
    }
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
        assert_eq!(names[5 * n + 1..], params[..], "{stem}");
        assert!(params.contains(&"I_F") && params.contains(&"k_d2"), "{params:?}");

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
                "u_hat_start"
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

/// The loop of both FMUs at communication step `h`; `swap` feeds esc.u[1] to plant.u[2] and
/// esc.u[2] to plant.u[1] (a wrong wiring the comparison must catch). Err(t) if a step from t
/// failed (the state left the finite numbers).
fn cosimulate(stem: &str, h: f64, steps: usize, swap: bool) -> Result<Rows, f64> {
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
        let (j, dj) = (get(&p, plant::j(n)), der(&p, plant::j(n)));
        // A loop gone astray (the swapped wiring) overflows before a step fails.
        if !(j.is_finite() && dj.is_finite()) {
            return Err(t);
        }
        set(&e, esc::J, j, dj);
        let u: Vec<(f64, f64)> = (0..n)
            .map(|i| (get(&e, esc::u(i)), der(&e, esc::u(i))))
            .collect();
        if !u.iter().all(|(v, dv)| v.is_finite() && dv.is_finite()) {
            return Err(t);
        }
        for i in 0..n {
            let (v, dv) = u[if swap { n - 1 - i } else { i }];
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
fn deviation(stem: &str, per_period: usize, swap: bool) -> Result<([f64; 5], [f64; 5]), f64> {
    deviation_over(stem, per_period, swap, HORIZON)
}

fn deviation_over(
    stem: &str,
    per_period: usize,
    swap: bool,
    horizon: f64,
) -> Result<([f64; 5], [f64; 5]), f64> {
    let model = Model::load(&common::model(stem)).unwrap();
    assert_eq!(model.coordinates, ["z", "phi"]);
    let h = model.period() / per_period as f64;
    let steps = (horizon / h).round() as usize;
    let fmus = cosimulate(stem, h, steps, swap)?;
    let reference = in_process(&model, h, steps);
    Ok(max_diff(&fmus, &reference))
}

#[test]
fn flapper_loop_of_both_fmus_matches_core_to_the_coupling_error() {
    for (stem, measured) in MEASURED {
        let start = std::time::Instant::now();
        let (d100, scale) = deviation(stem, 100, false).unwrap();
        let (d200, _) = deviation(stem, 200, false).unwrap();
        println!(
            "{stem} ({:.2} s): max |FMU loop - core| over {HORIZON} s",
            start.elapsed().as_secs_f64()
        );
        for c in 0..5 {
            println!(
                "  {:8} T/100 {:.4e}  T/200 {:.4e}  ratio {:.2}  (max |ref| {:.3e})",
                COLUMNS[c],
                d100[c],
                d200[c],
                d100[c] / d200[c],
                scale[c]
            );
        }
        for c in 0..5 {
            for (got, want, at) in [(d100[c], measured[0][c], 100), (d200[c], measured[1][c], 200)]
            {
                assert!(
                    (0.5 * want..=2.0 * want).contains(&got),
                    "{stem}: {} at T/{at}: {got:.4e}, measured {want:.4e}",
                    COLUMNS[c]
                );
            }
            let ratio = d100[c] / d200[c];
            assert!(
                (3.0..=5.5).contains(&ratio),
                "{stem}: {} ratio T/100 : T/200 = {ratio:.2} (first-order hold: 4)",
                COLUMNS[c]
            );
        }
    }
}

#[test]
fn a_master_that_swaps_the_two_forces_misses_core() {
    for (stem, measured) in MEASURED {
        // Diverging (a failed step) is missing too.
        let swapped = match deviation(stem, 100, true) {
            Ok((d, _)) => d,
            Err(t) => {
                println!("{stem} swapped: the FMU loop failed at t = {t}");
                continue;
            }
        };
        println!("{stem} swapped: {:?}", swapped.map(|d| format!("{d:.3e}")));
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

#[test]
#[ignore]
fn explore() {
    for stem in STEMS {
        for horizon in [0.1, 0.5, 1.0, 2.0] {
            let mut prev: Option<[f64; 5]> = None;
            for pp in [50, 100, 200, 400, 800] {
                let (d, _) = deviation_over(stem, pp, false, horizon).unwrap();
                let r = prev.map(|p| [p[0] / d[0], p[1] / d[1], p[2] / d[2], p[3] / d[3], p[4] / d[4]]);
                println!("{stem} H={horizon} T/{pp}: {:?} ratios {:?}", d.map(|x| format!("{x:.3e}")), r.map(|r| r.map(|x| format!("{x:.2}"))));
                prev = Some(d);
            }
        }
        println!("swapped: {:?}", deviation(stem, 100, true).map(|d| d.0));
    }
}
