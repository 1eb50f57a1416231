//! `vocesc map` through the binary: rows against single `vocesc simulate` runs of the same case
//! (bit for bit), the error's order in ω against the averaging theory (mass_spring: linear plant,
//! quadratic J, so |q − q̄| = O(1/ω)), resuming after a kill, shards merged against the whole
//! map, and bad input.

use std::path::Path;

use serde_json::Value as Json;

#[path = "../common/mod.rs"]
mod common;
use common::{col, model_path, ok, run, s, scratch, text_table};

/// (header, rows) of a map.csv, cells as text.
fn table(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    text_table(&dir.join("map.csv"))
}

fn num(cell: &str) -> f64 {
    cell.parse()
        .unwrap_or_else(|_| panic!("{cell:?} is not a number"))
}

/// The mass_spring file with ω and k written as numbers (an edit by hand, not the map's).
fn mass_spring_at(omega: &str, k: &str) -> String {
    let text = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    text.lines()
        .map(|l| {
            if l.starts_with("omega =") {
                format!("omega = {omega}")
            } else if l.starts_with("k =") {
                format!("k = {k}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A CSV of numbers as columns by name.
fn columns(path: &Path) -> Vec<(String, Vec<f64>)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let mut cols: Vec<(String, Vec<f64>)> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|h| (h.to_string(), Vec::new()))
        .collect();
    for l in lines {
        for (c, v) in cols.iter_mut().zip(l.split(',')) {
            c.1.push(num(v));
        }
    }
    cols
}

fn column<'a>(cols: &'a [(String, Vec<f64>)], name: &str) -> &'a [f64] {
    &cols.iter().find(|(h, _)| h == name).unwrap().1
}

const SMALL: [&str; 8] = [
    "--points",
    "2x2",
    "--omega-range",
    "1:4",
    "--k-range",
    "0.5:1",
    "--t-end",
    "3",
];

/// Every metric cell of a map row is the `summary.json` number of `vocesc simulate` on the
/// same case (the model file edited by hand, the map's integrator given as flags), to the bit;
/// the exact average's error columns are max and final |x − x̄| of simulate's own
/// trajectory.csv and averaged.csv.
#[test]
fn rows_equal_single_simulate_runs_bit_for_bit() {
    rows_equal_simulate_with(&[], &["--integrator", "rk4", "--steps-per-period", "128"]);
}

/// The same with the integrator flags given to the map: each is the `vocesc simulate` flag of
/// the same name, and the run is the one `summary.json` says it is.
#[test]
fn rows_equal_simulate_runs_with_the_same_integrator_flags() {
    let flags = [
        "--integrator",
        "dop853",
        "--rtol",
        "1e-9",
        "--atol",
        "1e-11",
    ];
    rows_equal_simulate_with(&flags, &flags);
}

fn rows_equal_simulate_with(map_flags: &[&str], simulate_flags: &[&str]) {
    let g = scratch("rows");
    let out = g.path().join("map");
    let model = model_path("mass_spring");
    let mut args = vec!["map", s(&model)];
    args.extend(SMALL);
    args.extend(map_flags);
    args.extend(["--out", s(&out), "--quiet"]);
    ok(&args);
    let (header, rows) = table(&out);
    assert_eq!(rows.len(), 4);
    for row in &rows {
        let (omega, k) = (&row[col(&header, "omega")], &row[col(&header, "k")]);
        assert_eq!(num(&row[col(&header, "omega_factor")]) * 50.0, num(omega));
        let dir = g.path().join(format!("case{}", row[0]));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("case.toml");
        std::fs::write(&file, mass_spring_at(omega, k)).unwrap();
        let mut sim = vec!["simulate", s(&file), "--t-end", "3"];
        sim.extend(simulate_flags);
        sim.extend(["--out", s(&dir), "--quiet"]);
        ok(&sim);
        let summary: Json =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let settings = &summary["settings"];
        assert_eq!(settings["integrator"], simulate_flags[1], "{settings}");
        if let Some(r) = simulate_flags.iter().position(|f| *f == "--rtol") {
            let rtol: f64 = simulate_flags[r + 1].parse().unwrap();
            assert_eq!(settings["rtol"].as_f64(), Some(rtol), "{settings}");
        }
        assert_eq!(
            row[col(&header, "steps_closed_loop")],
            summary["stats"]["closed_loop"]["steps"].to_string()
        );
        let m = &summary["metrics"];
        let pairs = [
            ("final_error", &m["final_error"]),
            ("settling_time", &m["settling_time"]),
            ("ripple[x]", &m["ripple"][0]),
            ("final_mean_q[x]", &m["final_mean_q"][0]),
            ("final_q_averaged[x]", &m["final_q_averaged"][0]),
            ("max_deviation", &m["max_deviation"]),
            ("control_effort", &m["control_effort"]),
        ];
        for (name, v) in pairs {
            let cell = &row[col(&header, name)];
            let same = match v {
                Json::Null => cell.is_empty(),
                // Both texts through serde_json's parser (not correctly rounded without its
                // float_roundtrip feature), so equal texts give equal numbers.
                v => {
                    v.as_f64().map(f64::to_bits)
                        == serde_json::from_str::<Json>(cell)
                            .ok()
                            .and_then(|c| c.as_f64())
                            .map(f64::to_bits)
                }
            };
            assert!(same, "case {} {name}: map {cell}, simulate {v}", row[0]);
        }
        let full = columns(&dir.join("trajectory.csv"));
        let avg = columns(&dir.join("averaged.csv"));
        let (x, xbar) = (column(&full, "x"), column(&avg, "x"));
        let d: Vec<f64> = x.iter().zip(xbar).map(|(a, b)| (a - b).abs()).collect();
        let max = d.iter().copied().fold(0.0, f64::max);
        let last = *d.last().unwrap();
        // The CSV files print the shortest text that reads back to the same bits.
        assert_eq!(
            num(&row[col(&header, "exact.max_error[x]")]),
            max,
            "case {}",
            row[0]
        );
        assert_eq!(
            num(&row[col(&header, "exact.final_error[x]")]),
            last,
            "case {}",
            row[0]
        );
        for m in ["closed_form", "exact", "lifted"] {
            assert_eq!(row[col(&header, &format!("{m}.status"))], "ok");
        }
    }
}

/// Least-squares slope of log y against log x.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let (lx, ly): (Vec<f64>, Vec<f64>) = x.iter().zip(y).map(|(a, b)| (a.ln(), b.ln())).unzip();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// Averaging theory (the paper's Theorem; linear plant, quadratic J): the loop stays within
/// O(1/ω) of the first-order average over a fixed horizon, so along the ω axis the largest
/// error falls with slope −1 in log–log. Fitted from the map's own CSV over ω ×2 … ×64, pinned
/// at −1 ± 0.15 for the exact average and the closed form (which for this plant is the same
/// field). The lifted trajectory adds the first correction: slope −2 ± 0.2, and closer than both
/// at every ω.
#[test]
fn the_error_falls_as_one_over_omega_on_mass_spring() {
    let g = scratch("order");
    let out = g.path().join("map");
    ok(&[
        "map",
        s(&model_path("mass_spring")),
        "--points",
        "6x2",
        "--omega-range",
        "2:64",
        "--k-range",
        "0.5:1",
        "--t-end",
        "10",
        "--out",
        s(&out),
        "--quiet",
    ]);
    let (header, rows) = table(&out);
    let at_k1: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[col(&header, "k_factor")] == "1.0")
        .collect();
    assert_eq!(at_k1.len(), 6);
    let w: Vec<f64> = at_k1
        .iter()
        .map(|r| num(&r[col(&header, "omega_factor")]))
        .collect();
    for m in ["exact", "closed_form"] {
        let e: Vec<f64> = at_k1
            .iter()
            .map(|r| num(&r[col(&header, &format!("{m}.max_error[x]"))]))
            .collect();
        let p = slope(&w, &e);
        assert!((p + 1.0).abs() < 0.15, "{m}: slope {p} of {e:?} over {w:?}");
    }
    // The lifted trajectory carries the first near-identity correction: O(1/ω²).
    let lifted: Vec<f64> = at_k1
        .iter()
        .map(|r| num(&r[col(&header, "lifted.max_error[x]")]))
        .collect();
    let p = slope(&w, &lifted);
    assert!(
        (p + 2.0).abs() < 0.2,
        "lifted: slope {p} of {lifted:?} over {w:?}"
    );
    for r in &at_k1 {
        let lifted = num(&r[col(&header, "lifted.max_error[x]")]);
        let exact = num(&r[col(&header, "exact.max_error[x]")]);
        assert!(
            lifted < exact,
            "ω ×{}: lifted {lifted}, exact {exact}",
            r[col(&header, "omega_factor")]
        );
    }
}

/// A map killed part-way resumes where it stopped: the rerun runs only the missing cases and
/// the finished table equals an uninterrupted map's.
#[test]
fn a_killed_map_resumes_where_it_stopped() {
    let g = scratch("kill");
    let args = |out: &Path| -> Vec<String> {
        let mut a: Vec<String> = ["map", s(&model_path("mass_spring"))]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(
            [
                "--points",
                "4x2",
                "--omega-range",
                "1:8",
                "--k-range",
                "0.5:1",
                "--t-end",
                "3",
            ]
            .iter()
            .map(|s| s.to_string()),
        );
        a.extend([
            "--jobs".into(),
            "1".into(),
            "--out".into(),
            s(out).to_string(),
        ]);
        a
    };
    let whole = g.path().join("whole");
    let mut w = args(&whole);
    w.push("--quiet".into());
    let wr: Vec<&str> = w.iter().map(String::as_str).collect();
    ok(&wr);
    let reference = std::fs::read_to_string(whole.join("map.csv")).unwrap();

    let killed = g.path().join("killed");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("vocesc"))
        .args(args(&killed))
        .arg("--quiet")
        .spawn()
        .unwrap();
    let rows = |dir: &Path| {
        std::fs::read_to_string(dir.join("map.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    while rows(&killed) < 2 && child.try_wait().unwrap().is_none() {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done = rows(&killed);
    assert!(
        done < 8,
        "the map finished before it was killed; nothing was tested"
    );
    let again = args(&killed);
    let ar: Vec<&str> = again.iter().map(String::as_str).collect();
    let stdout = ok(&ar);
    assert!(
        stdout.contains(&format!(
            "ran {} of 8 cases ({done} already in map.csv)",
            8 - done
        )),
        "{done} rows before the kill: {stdout}"
    );
    assert_eq!(
        std::fs::read_to_string(killed.join("map.csv")).unwrap(),
        reference
    );
}

/// Three shards merged are the whole map, row for row, and the figures are drawn.
#[test]
fn shards_merged_equal_the_whole_map() {
    let g = scratch("shards");
    let base = |out: &Path, shard: Option<&str>| {
        let model = model_path("mass_spring");
        let mut a = vec!["map", s(&model)];
        a.extend(SMALL);
        let out = s(out).to_string();
        let mut a: Vec<String> = a.iter().map(|s| s.to_string()).collect();
        a.extend(["--out".into(), out, "--quiet".into()]);
        if let Some(sh) = shard {
            a.extend(["--shard".into(), sh.into()]);
        }
        a
    };
    let whole = g.path().join("whole");
    let a = base(&whole, None);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let mut dirs = Vec::new();
    for i in 1..=3 {
        let d = g.path().join(format!("s{i}"));
        let a = base(&d, Some(&format!("{i}/3")));
        ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
        dirs.push(d);
    }
    let merged = g.path().join("merged");
    // One shard missing: refused, naming what is missing.
    let o = run(&[
        "map",
        "--merge",
        s(&dirs[0]),
        s(&dirs[1]),
        "--out",
        s(&merged),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
    ok(&[
        "map",
        "--merge",
        s(&dirs[0]),
        s(&dirs[1]),
        s(&dirs[2]),
        "--out",
        s(&merged),
        "--quiet",
    ]);
    assert_eq!(
        std::fs::read_to_string(merged.join("map.csv")).unwrap(),
        std::fs::read_to_string(whole.join("map.csv")).unwrap()
    );
    for f in ["map_closed_form.png", "map_exact.png", "map_lifted.png"] {
        assert!(merged.join(f).exists(), "{f}");
    }
}

/// Bad input gets a clear error naming the argument, and no panic.
#[test]
fn bad_input_gets_a_clear_error() {
    let g = scratch("bad");
    let out = g.path().join("m");
    let model = model_path("mass_spring");
    let cases: [(&[&str], &str); 7] = [
        (
            &["--omega-range", "0:4"],
            "--omega-range \"0:4\": multipliers must be positive",
        ),
        (
            &["--k-range", "4:1"],
            "--k-range \"4:1\": LO must be less than HI",
        ),
        (&["--omega-range", "1-4"], "expected LO:HI"),
        (&["--points", "1x5"], "--points \"1x5\": at least 2 points"),
        (&["--points", "4by4"], "expected NxM"),
        (&["--tolerance", "0"], "--tolerance 0: must be positive"),
        (
            &["--integrator", "rk4", "--rtol", "1e-6"],
            "--rtol/--atol apply to --integrator dp5",
        ),
    ];
    for (extra, expected) in cases {
        let mut a = vec!["map", s(&model), "--out", s(&out)];
        a.extend(extra);
        let o = run(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(expected), "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{extra:?}: {err}");
    }
    let o = run(&["map", "no/such/model.toml", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no/such/model.toml"));
    // Another map into the same folder is refused, saying what differs.
    let mut a = vec!["map", s(&model)];
    a.extend(SMALL);
    a.extend(["--out", s(&out), "--quiet"]);
    ok(&a);
    let o = run(&[
        "map",
        s(&model),
        "--points",
        "2x2",
        "--omega-range",
        "1:4",
        "--k-range",
        "0.5:1",
        "--t-end",
        "4",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("holds a different"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The ω values (as multipliers of the model's own) and the k values of a map's definition.
fn axes(dir: &Path) -> (Vec<f64>, Vec<f64>) {
    let def: Json =
        serde_json::from_str(&std::fs::read_to_string(dir.join("map.json")).unwrap()).unwrap();
    let axis = |i: usize| -> Vec<f64> {
        let v = &def["vary"][i];
        let own = num(v["model_value"].as_str().unwrap());
        v["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| num(x.as_str().unwrap()) / own)
            .collect()
    };
    (axis(0), axis(1))
}

/// A model file's `[map]` section is the map's default, and each flag overrides its entry:
/// ω ×1 … ×4 over 2 points is {1, 4}, over 3 points {1, 2, 4} (log-spaced); without a `[map]`
/// section the tool's own ×1/4 … ×256 (16 points) and ×1/4 … ×4 apply.
#[test]
fn a_model_files_map_section_is_the_default_and_flags_override_it() {
    let g = scratch("section");
    let text = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    let base = text.split("\n[map]").next().unwrap().to_string();
    let file = g.path().join("m.toml");
    std::fs::write(
        &file,
        format!("{base}\n[map]\nomega_range = [1, 4]\nk_range = [0.5, 1]\npoints = [2, 2]\n"),
    )
    .unwrap();
    let out = g.path().join("a");
    ok(&["map", s(&file), "--t-end", "1", "--out", s(&out), "--quiet"]);
    assert_eq!(axes(&out), (vec![1.0, 4.0], vec![0.5, 1.0]));
    let out = g.path().join("b");
    ok(&[
        "map",
        s(&file),
        "--t-end",
        "1",
        "--points",
        "3x2",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(axes(&out), (vec![1.0, 2.0, 4.0], vec![0.5, 1.0]));
    let out = g.path().join("c");
    ok(&[
        "map",
        s(&file),
        "--t-end",
        "1",
        "--omega-range",
        "2:4",
        "--k-range",
        "1:2",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(axes(&out), (vec![2.0, 4.0], vec![1.0, 2.0]));
    // Without the section: the tool's defaults, read from map.json (one shard of 256 runs
    // only case 0, ω ×1/4 and k ×1/4, to 0.2 s).
    let file = g.path().join("plain.toml");
    std::fs::write(&file, &base).unwrap();
    let out = g.path().join("d");
    ok(&[
        "map",
        s(&file),
        "--t-end",
        "0.2",
        "--shard",
        "1/256",
        "--out",
        s(&out),
        "--quiet",
    ]);
    let (w, k) = axes(&out);
    assert_eq!((w.len(), k.len()), (16, 16));
    assert_eq!((w[0], w[15], k[0], k[15]), (0.25, 256.0, 0.25, 4.0));
}

/// The report's flapper map against the issue's own measurements (issue 11, made with a
/// separate RK4 run at 100 steps per period over 5 s): the largest |z − z̄| 3.3 / 3.7 / 2.6 /
/// 0.58 m and |φ − φ̄| 206 / 2.7 / 0.9 / 0.3 rad at ω ×1 / 4 / 16 / 64, and at ×64 z(5 s) =
/// −1.63 for the loop against −2.21 for the average, each within 5% (the issue rounds to two
/// digits; ×16's φ within 0.05 rad). REPORT.md's section says what follows from them.
#[test]
fn the_flapper_map_reproduces_the_issues_measurements() {
    let g = scratch("flapper");
    let v = vocesc::reproduce::validity::run(&model_path("flapper"), g.path(), "flapper")
        .expect("the report's flapper map runs");
    let exact = v
        .onsets
        .iter()
        .find(|o| o.model == vocesc::map::Averaged::Exact)
        .unwrap();
    assert_eq!(exact.k_factor, 1.0);
    let at = |w: f64| {
        exact
            .row
            .iter()
            .find(|p| p.omega_factor == w)
            .unwrap_or_else(|| panic!("no ω ×{w} in {:?}", exact.row))
    };
    let close = |x: f64, want: f64, tol: f64| (x - want).abs() <= tol;
    for (w, z, phi, phi_tol) in [
        (1.0, 3.3, 206.0, 0.05 * 206.0),
        (4.0, 3.7, 2.7, 0.05 * 2.7),
        (16.0, 2.6, 0.9, 0.05),
        (64.0, 0.58, 0.3, 0.05 * 0.3),
    ] {
        let p = at(w);
        assert!(
            close(p.max_error[0], z, 0.05 * z),
            "ω ×{w}: max |z − z̄| {}",
            p.max_error[0]
        );
        assert!(
            close(p.max_error[1], phi, phi_tol),
            "ω ×{w}: max |φ − φ̄| {}",
            p.max_error[1]
        );
    }
    let p = at(64.0);
    assert!(
        close(p.final_mean_q[0], -1.63, 0.05 * 1.63),
        "{}",
        p.final_mean_q[0]
    );
    assert!(
        close(p.final_q_averaged[0], -2.21, 0.05 * 2.21),
        "{}",
        p.final_q_averaged[0]
    );
    let md = vocesc::reproduce::validity::markdown(&v);
    assert!(
        md.contains("rests on effects beyond first-order averaging"),
        "{md}"
    );
    assert!(md.contains("flapper/map/map_exact.png"), "{md}");
}
