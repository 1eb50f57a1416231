//! fmi2GetDirectionalDerivative of both FMUs against central finite differences of the FMUs' own
//! values, read through fmi2SetReal/fmi2GetReal, and against hand-derived partials.
//!
//! The knowns are the inputs and the states. An input is perturbed with fmi2SetReal at a
//! communication point; a state cannot be set, so it is perturbed through its start parameter
//! before initialization (the plant at t = 0), or, for the ESC's û, through û(start) followed by
//! steps with J = 0, which keep û constant (dû/dt = k·J·d), so the perturbation reaches t > 0.
//!
//! Step-size study: central differences err by f'''·h²/6, so halving h divides the error by 4
//! where f''' ≠ 0 (the pendulum's sin θ: measured ÷4.00) and leaves only rounding where f is
//! at most quadratic in the perturbed value (mass_spring, the flapper's f and J, the ESC law:
//! measured ≤ 1e-9 relative at every h). Both are asserted.

use std::ffi::{CStr, CString};
use std::path::Path;

mod common;

use common::{get, Fmu};

use fmi_sys::fmi2::*;
use fmu::ffi::*;
use fmu::variables::{esc, plant, Kind};
use vocesc_core::Model;

/// An initialized instance with Real parameters set before initialization.
fn with_reals(kind: Kind, stem: &str, dir: &Path, reals: &[(usize, f64)]) -> Fmu {
    let r = common::unpack(kind, &common::model(stem), dir);
    let (g, u) = (CString::new(r.guid).unwrap(), CString::new(r.uri).unwrap());
    let name: &CStr = c"dd";
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            g.as_ptr(),
            u.as_ptr(),
            common::silent_callbacks(),
            0,
            0,
        );
        assert!(!c.is_null());
        for &(vr, v) in reals {
            assert_eq!(fmi2SetReal(c, [vr as u32].as_ptr(), 1, [v].as_ptr()), 0);
        }
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        Fmu(c)
    }
}

/// The full Jacobian ∂unknowns/∂knowns by one call per known (seed = unit vector), and
/// checks that one call with a combined seed is the same linear combination.
fn jacobian(f: &Fmu, unknowns: &[usize], knowns: &[usize]) -> Vec<Vec<f64>> {
    let u: Vec<u32> = unknowns.iter().map(|&v| v as u32).collect();
    let k: Vec<u32> = knowns.iter().map(|&v| v as u32).collect();
    let call = |seed: &[f64]| {
        let mut out = vec![f64::NAN; u.len()];
        let st = unsafe {
            fmi2GetDirectionalDerivative(
                f.0,
                u.as_ptr(),
                u.len(),
                k.as_ptr(),
                k.len(),
                seed.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        assert_eq!(st, 0);
        out
    };
    let mut cols = Vec::new();
    for j in 0..k.len() {
        let mut seed = vec![0.0; k.len()];
        seed[j] = 1.0;
        cols.push(call(&seed));
    }
    let seed: Vec<f64> = (0..k.len()).map(|j| 0.5 + j as f64).collect();
    let combined = call(&seed);
    for (i, c) in combined.iter().enumerate() {
        let sum: f64 = (0..k.len()).map(|j| cols[j][i] * seed[j]).sum();
        assert!(
            (c - sum).abs() <= 1e-12 * sum.abs().max(1.0),
            "{c} vs {sum}"
        );
    }
    // rows: unknowns
    (0..u.len())
        .map(|i| (0..k.len()).map(|j| cols[j][i]).collect())
        .collect()
}

/// The model structure declares exactly the partials that are nonzero at the test point
/// (`<Outputs>` / `<Derivatives>` dependencies, from the same table the description is
/// written from; value references of Reals are their positions).
fn declared_dependencies_match(
    kind: Kind,
    stem: &str,
    unknowns: &[usize],
    knowns: &[usize],
    jac: &[Vec<f64>],
) {
    let model = Model::load(common::model(stem)).unwrap();
    let table = fmu::variables::Table::new(kind, &model).unwrap();
    for (r, &u) in unknowns.iter().enumerate() {
        let nonzero: Vec<usize> = knowns
            .iter()
            .enumerate()
            .filter(|(c, _)| jac[r][*c] != 0.0)
            .map(|(_, &k)| k)
            .collect();
        let mut declared = table.vars[u].deps.clone();
        declared.sort_unstable();
        let mut nonzero = nonzero;
        nonzero.sort_unstable();
        assert_eq!(
            nonzero, declared,
            "{stem} {kind:?}: dependencies of `{}`",
            table.vars[u].name
        );
    }
}

/// Central difference (g(x + h) − g(x − h)) / 2h of every unknown, g read from fresh values.
fn central(g: &dyn Fn(f64) -> Vec<f64>, x: f64, h: f64) -> Vec<f64> {
    let (p, m) = (g(x + h), g(x - h));
    p.iter().zip(&m).map(|(a, b)| (a - b) / (2.0 * h)).collect()
}

/// Compare one Jacobian column with central differences at h and h/2 (h relative to the
/// value's size): each error is either at the rounding floor (relative 1e-9 of the partial's
/// scale) or, where truncation shows, falls by 4 ± 0.5 when h halves. Returns the largest
/// (error(h), error(h/2)) pair seen above the floor, if any.
fn check_column(
    what: &str,
    dd: &[f64],
    g: &dyn Fn(f64) -> Vec<f64>,
    x: f64,
    h: f64,
) -> Option<(f64, f64)> {
    let (a, b) = (central(g, x, h), central(g, x, h / 2.0));
    let mut shown = None;
    for i in 0..dd.len() {
        let scale = dd[i].abs().max(1.0);
        let (ea, eb) = ((a[i] - dd[i]).abs(), (b[i] - dd[i]).abs());
        let floor = 1e-9 * scale;
        if ea <= floor && eb <= floor {
            continue;
        }
        let ratio = ea / eb;
        assert!(
            (3.5..4.5).contains(&ratio) && ea < 1e-3 * scale,
            "{what}, unknown {i}: directional {} vs central {} (h) and {} (h/2): errors {ea:e}, \
             {eb:e}, ratio {ratio}",
            dd[i],
            a[i],
            b[i]
        );
        shown = Some((ea, eb));
    }
    shown
}

/// Plant unknowns: q, q̇, J, der(q̇); knowns: u, q, q̇.
fn plant_refs(n: usize, np: usize) -> (Vec<usize>, Vec<usize>) {
    let mut unknowns: Vec<usize> = (0..n).map(|i| plant::q(n, i)).collect();
    unknowns.extend((0..n).map(|i| plant::q_dot(n, i)));
    unknowns.push(plant::j(n));
    unknowns.extend((0..n).map(|i| plant::der_q_dot(n, np, i)));
    let mut knowns: Vec<usize> = (0..n).map(plant::u).collect();
    knowns.extend((0..n).map(|i| plant::q(n, i)));
    knowns.extend((0..n).map(|i| plant::q_dot(n, i)));
    (unknowns, knowns)
}

/// (known, central-difference error at h, at h/2) of a column where truncation shows.
type Truncation = (usize, f64, f64);

/// The plant's Jacobian at t = 0 at state `x0` with input `u0`, every column against central
/// differences; returns the Jacobian (rows: unknowns of [`plant_refs`]) and, per column where
/// truncation shows, (known, error at h, error at h/2).
fn plant_against_differences(
    stem: &str,
    x0: &[f64],
    u0: &[f64],
) -> (Vec<Vec<f64>>, Vec<Truncation>) {
    let model = Model::load(common::model(stem)).unwrap();
    let (n, np) = (model.n(), model.parameters.len());
    let (unknowns, knowns) = plant_refs(n, np);
    let dir = common::scratch("dd plant");
    // Start values for the state, then the inputs set at t = 0.
    let starts = |x: &[f64]| -> Vec<(usize, f64)> {
        (0..n)
            .flat_map(|i| {
                [
                    (plant::q_start(n, i), x[i]),
                    (plant::q_dot_start(n, i), x[n + i]),
                ]
            })
            .collect()
    };
    let read = |x: &[f64], u: &[f64]| -> Vec<f64> {
        let f = with_reals(Kind::Plant, stem, dir.path(), &starts(x));
        for (i, ui) in u.iter().enumerate() {
            unsafe {
                assert_eq!(
                    fmi2SetReal(f.0, [plant::u(i) as u32].as_ptr(), 1, [*ui].as_ptr()),
                    0
                );
            }
        }
        unknowns.iter().map(|&vr| get(&f, vr)).collect()
    };
    let f = with_reals(Kind::Plant, stem, dir.path(), &starts(x0));
    for (i, ui) in u0.iter().enumerate() {
        unsafe {
            assert_eq!(
                fmi2SetReal(f.0, [plant::u(i) as u32].as_ptr(), 1, [*ui].as_ptr()),
                0
            );
        }
    }
    let jac = jacobian(&f, &unknowns, &knowns);
    declared_dependencies_match(Kind::Plant, stem, &unknowns, &knowns, &jac);
    let mut shown = Vec::new();
    for (c, &known) in knowns.iter().enumerate() {
        let col: Vec<f64> = jac.iter().map(|row| row[c]).collect();
        let (value, g): (f64, Box<dyn Fn(f64) -> Vec<f64>>) = if known < n {
            let j = known;
            (
                u0[j],
                Box::new(move |s| {
                    let mut u = u0.to_vec();
                    u[j] = s;
                    read(x0, &u)
                }),
            )
        } else {
            let j = known - n; // x = (q, q̇) follows the value references q.., q̇..
            (
                x0[j],
                Box::new(move |s| {
                    let mut x = x0.to_vec();
                    x[j] = s;
                    read(&x, u0)
                }),
            )
        };
        let h = 1e-3 * value.abs().max(1.0);
        if let Some((ea, eb)) = check_column(&format!("{stem}, known {known}"), &col, &*g, value, h)
        {
            eprintln!("{stem}: known {known}: central-difference errors {ea:.3e} -> {eb:.3e}");
            shown.push((known, ea, eb));
        }
    }
    (jac, shown)
}

#[test]
fn mass_spring_plant_matches_differences_and_the_hand_derived_partials() {
    // f = −(α/m)·x − (β/m)·ẋ with α = 20, β = 2, m = 1; J = (x − 1)².
    let (x, v) = (3.0, -0.7);
    let (jac, order) = plant_against_differences("mass_spring", &[x, v], &[0.4]);
    assert!(
        order.is_empty(),
        "mass_spring is at most quadratic: differences are exact to rounding"
    );
    // rows: x, x_dot, J, der(x_dot); columns: u, x, x_dot
    let expect = [
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 2.0 * (x - 1.0), 0.0],
        [1.0, -20.0, -2.0],
    ];
    for (r, row) in expect.iter().enumerate() {
        for (c, e) in row.iter().enumerate() {
            assert!(
                (jac[r][c] - e).abs() <= 1e-12,
                "[{r}][{c}] {} vs {e}",
                jac[r][c]
            );
        }
    }
}

#[test]
fn flapper_plant_matches_differences_and_the_hand_derived_partials() {
    // f1 = −k_d1·|φ̇|·ż + g − k_L·φ̇², f2 = −k_d3·ż·φ̇ − k_d2·|φ̇|·φ̇ (flapper.toml).
    let (k_d1, k_l, k_d2, k_d3) = (0.0353739, 0.000621676, 0.33915, 16.5766);
    let x0 = [0.2, 0.3, 0.5, -40.0]; // z, phi, z_dot, phi_dot (φ̇ < 0, away from |φ̇|'s kink)
    let (zd, pd) = (x0[2], x0[3]);
    let (jac, order) = plant_against_differences("flapper", &x0, &[1.5, -2.0]);
    assert!(
        order.is_empty(),
        "the flapper's f is quadratic: differences are exact to rounding"
    );
    // rows: z, phi, z_dot, phi_dot, J, der(z_dot), der(phi_dot);
    // columns: u1, u2, z, phi, z_dot, phi_dot
    let expect: [[f64; 6]; 7] = [
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 2.0 * (x0[0] - 1.0), 0.0, 0.0, 0.0],
        [
            1.0,
            0.0,
            0.0,
            0.0,
            -k_d1 * pd.abs(),
            -k_d1 * pd.signum() * zd - 2.0 * k_l * pd,
        ],
        [
            0.0,
            1.0,
            0.0,
            0.0,
            -k_d3 * pd,
            -k_d3 * zd - 2.0 * k_d2 * pd.abs(),
        ],
    ];
    for (r, row) in expect.iter().enumerate() {
        for (c, e) in row.iter().enumerate() {
            let tol = 1e-12 * e.abs().max(1.0);
            assert!(
                (jac[r][c] - e).abs() <= tol,
                "[{r}][{c}] {} vs {e}",
                jac[r][c]
            );
        }
    }
}

#[test]
fn pendulum_plant_shows_the_second_order_of_central_differences() {
    // f = (g/L)·sin θ − β/(m·L)·θ̇: ∂f/∂θ = (g/L)·cos θ, whose central difference errs by
    // (g/L)·cos θ·h²/6, so the study must see ÷4.
    let theta = 0.6;
    let (jac, order) = plant_against_differences("inverted_pendulum", &[theta, 0.3], &[0.0]);
    // Only the θ column (value reference 1) has truncation error; at h = 1e-3 it is
    // (g/L)·cos θ·h²/6 = 1.349e-6 (measured 1.349e-6, then 3.374e-7 at h/2: ÷3.998).
    assert_eq!(order.len(), 1, "{order:?}");
    let (known, ea, eb) = order[0];
    let predicted = 9.81 * theta.cos() * 1e-6 / 6.0;
    assert_eq!(known, plant::q(1, 0));
    assert!(
        (ea / predicted - 1.0).abs() < 0.01,
        "{ea:e} vs {predicted:e}"
    );
    assert!((eb / (predicted / 4.0) - 1.0).abs() < 0.01, "{eb:e}");
    let e = 9.81 * theta.cos();
    assert!((jac[3][1] - e).abs() <= 1e-12 * e, "{} vs {e}", jac[3][1]);
    assert!((jac[3][2] + 10.0).abs() <= 1e-12, "{}", jac[3][2]);
}

/// The ESC's Jacobian at t after `steps` steps of h with J = `j` held, against central
/// differences: J through fmi2SetReal, û through û(start) with J = 0 (û stays û(start)).
fn esc_against_differences(stem: &str) {
    let model = Model::load(common::model(stem)).unwrap();
    let law = vocesc_core::EscLaw::from_model(&model).unwrap();
    let n = model.n();
    let (h, steps) = (law.period() / 7.0, 5);
    let t = h * steps as f64;
    let dir = common::scratch("dd esc");
    let mut unknowns: Vec<usize> = (0..n).map(esc::u).collect();
    unknowns.push(esc::u_hat(n));
    unknowns.push(esc::der_u_hat(n));
    let knowns = [esc::J, esc::u_hat(n)];
    // An instance at t with û = u_hat_start (J = 0 over the steps), then J = j set at t.
    let at = |u_hat: f64, j: f64| -> Fmu {
        let f = with_reals(Kind::Esc, stem, dir.path(), &[(esc::u_hat_start(n), u_hat)]);
        for s in 0..steps {
            assert_eq!(unsafe { fmi2DoStep(f.0, s as f64 * h, h, 1) }, 0);
        }
        unsafe {
            assert_eq!(
                fmi2SetReal(f.0, [esc::J as u32].as_ptr(), 1, [j].as_ptr()),
                0
            );
        }
        f
    };
    let read = |u_hat: f64, j: f64| -> Vec<f64> {
        let f = at(u_hat, j);
        unknowns.iter().map(|&vr| get(&f, vr)).collect()
    };
    let (u_hat0, j0) = (0.8, 2.5);
    let f = at(u_hat0, j0);
    assert_eq!(get(&f, esc::u_hat(n)), u_hat0, "J = 0 keeps û");
    let jac = jacobian(&f, &unknowns, &knowns);
    declared_dependencies_match(Kind::Esc, stem, &unknowns, &knowns, &jac);
    for (c, x) in [j0, u_hat0].into_iter().enumerate() {
        let col: Vec<f64> = jac.iter().map(|row| row[c]).collect();
        let g: Box<dyn Fn(f64) -> Vec<f64>> = if c == 0 {
            Box::new(|s| read(u_hat0, s))
        } else {
            Box::new(|s| read(s, j0))
        };
        let shown = check_column(&format!("{stem} ESC, known {c}"), &col, &*g, x, 1e-3);
        assert!(shown.is_none(), "the ESC law is affine in J and û");
    }
    // Hand-derived from eq. (3): ∂u_i/∂û = c_i, ∂û/∂û = 1, ∂(dû/dt)/∂J = k·ω·cos ωt.
    let d = law.omega() * (law.omega() * t).cos();
    for (i, row) in jac[..n].iter().enumerate() {
        assert_eq!(row[..], [0.0, law.c()[i]], "{stem}: u[{}]", i + 1);
    }
    assert_eq!(jac[n], [0.0, 1.0]);
    let e = law.k() * d;
    assert!(
        (jac[n + 1][0] - e).abs() <= 1e-12 * e.abs() && jac[n + 1][1] == 0.0,
        "{stem}: {:?} vs {e}",
        jac[n + 1]
    );
    assert!(
        e.abs() > 1.0,
        "{stem}: the dither is not at a zero at t ({e})"
    );
}

#[test]
fn mass_spring_esc_matches_differences_and_eq_3() {
    esc_against_differences("mass_spring");
}

#[test]
fn flapper_esc_matches_differences_and_eq_3() {
    esc_against_differences("flapper");
}
