//! `vocesc reproduce`: every scenario runs, the report lists every claim with a computed
//! verdict, and the figures it links exist.

use std::process::Command;

use crate::common::{model_path, scratch};

#[test]
fn reproduce_writes_a_report_with_computed_verdicts_and_figures() {
    let guard = scratch("repro");
    let out = guard.path().to_path_buf();
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/models");
    let result = Command::new(env!("CARGO_BIN_EXE_vocesc"))
        .args(["reproduce", "--quiet", "--models", models, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    // The claims table: the rows after its header ("| # | …") and separator, up to the first
    // line that is not a table row (other tables, such as the map's, are not claims).
    let mut lines = report.lines().skip_while(|l| !l.starts_with("| #"));
    assert!(lines.next().is_some(), "no claims table: {report}");
    assert!(
        lines
            .next()
            .is_some_and(|l| l.starts_with("|--") || l.starts_with("| --")),
        "the claims table has no separator row: {report}"
    );
    let rows: Vec<&str> = lines.take_while(|l| l.starts_with("| ")).collect();
    assert_eq!(rows.len(), 14, "{report}");
    // Every verdict, and the verdict at the 2% / 5% / 10% bands where the claim has a band, pinned
    // as computed from the shipped models: a claim that flips fails here. A settling claim holds
    // only when the period mean stays in the band for the settling rule's time (src/settle.rs:
    // the longest of 10 dither periods, 20% of the run and 3 time constants of the averaged
    // loop's slowest mode). So 3 and 5 (the inverted pendulums enter the 5% band at 23.4 s and
    // 22.9 s of 25 s, against 14.5 s and 8.7 s asked) and 13 (flapper_authors: the averaged
    // equilibrium is unstable, doubling time 17.7 s) are undetermined; 1 at 2% enters too late
    // for the 13.06 s (3τ, τ = 4.35 s) it asks. 11 and 12 (the paper-text flapper: z period-mean
    // 0.948 at 25 s, 5.2% off; mean force c1·û 9% of g) do not hold.
    let expected = [
        ("no / holds / holds", "**holds**"),
        ("—", "**holds**"),
        ("no / no / no", "**undetermined**"),
        ("—", "**holds**"),
        ("no / no / no", "**undetermined**"),
        ("holds / holds / holds", "**holds**"),
        ("—", "**holds**"),
        ("—", "**holds**"),
        ("—", "**holds**"),
        ("—", "**holds**"),
        ("no / no / no", "**does not hold**"),
        ("no / no / holds", "**does not hold**"),
        ("no / no / no", "**undetermined**"),
        ("holds / holds / holds", "**holds**"),
    ];
    for (row, (bands, verdict)) in rows.iter().zip(expected) {
        let cells: Vec<&str> = row.trim_end_matches(" |").rsplitn(3, " | ").collect();
        assert_eq!((cells[1], cells[0]), (bands, verdict), "{row}");
    }
    assert!(report.contains("s wall time"));
    // Every linked figure exists and is a PNG.
    for link in report.split("](").skip(1) {
        let path = link.split(')').next().unwrap();
        let bytes = std::fs::read(out.join(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{path}");
    }
    // The paper-text Suttner variant blows up; the report must say so rather than hide it.
    assert!(
        report.contains("paper variant") && report.contains("diverged"),
        "{report}"
    );
}

/// Claims find their scenario by the model's `name`, not by the file it is in: a renamed file
/// still counts, and a model that is absent is named in the verdict's reason.
#[test]
fn claims_look_scenarios_up_by_model_name() {
    let guard = scratch("repro-names");
    let base = guard.path().to_path_buf();
    let (models, out) = (base.join("models"), base.join("out"));
    std::fs::create_dir_all(&models).unwrap();
    std::fs::copy(model_path("mass_spring"), models.join("renamed_file.toml")).unwrap();
    let report = vocesc::reproduce::reproduce(&models, &out, &|_, _, _| {}).unwrap();
    // The output folder still follows the file.
    assert!(out.join("renamed_file").join("figure.png").exists());
    let by_text = |t: &str| report.claims.iter().find(|c| c.text == t).unwrap();
    let settles = by_text("mass-spring: x → 1");
    assert_eq!(settles.holds, Some(true), "{}", settles.measured);
    assert!(
        settles.measured.starts_with("mass_spring: "),
        "{}",
        settles.measured
    );
    let absent = by_text("inverted pendulum: θ → 2");
    assert_eq!(absent.holds, None);
    assert!(
        absent.measured.contains("`inverted_pendulum`"),
        "{}",
        absent.measured
    );
}

/// The numbers behind claims 1–4 against the averaged system's equilibrium, an independent
/// reference: at q* with q̇ = 0 the average needs C·û* = −f(q*, 0), so û* = α·x_d/c1 = 20/3 for
/// the mass-spring and −(g/L)·sin 2/c1 = −8.9202 for the pendulum; the loop's period means must
/// sit there within the ripple-limited accuracy measured (0.32% and 0.56%) — pinned at 1%.
/// Settling: the mass-spring's period mean enters the 5% band at 10.22 s, the pendulum's at
/// 23.38 s (of 25 s); pinned to ±0.5 s so that a change in the settling rule shows.
#[test]
fn claim_numbers_sit_at_the_averaged_equilibrium() {
    let guard = scratch("repro-numbers");
    let (models, out) = (guard.path().join("models"), guard.path().join("out"));
    std::fs::create_dir_all(&models).unwrap();
    for stem in ["mass_spring", "inverted_pendulum"] {
        std::fs::copy(model_path(stem), models.join(format!("{stem}.toml"))).unwrap();
    }
    let report = vocesc::reproduce::reproduce(&models, &out, &|_, _, _| {}).unwrap();
    let run = |stem: &str| {
        report
            .scenarios
            .iter()
            .find(|s| s.stem == stem)
            .and_then(|s| s.run.as_ref().ok())
            .unwrap_or_else(|| panic!("no run of {stem}"))
    };
    let cases = [
        ("mass_spring", 20.0 / 3.0, 10.22),
        ("inverted_pendulum", -9.81 * 2f64.sin(), 23.38),
    ];
    for (stem, u_star, settle) in cases {
        let m = &run(stem).metrics;
        let rel = (m.final_mean_u_hat - u_star).abs() / u_star.abs();
        assert!(
            rel <= 0.01,
            "{stem}: û = {} vs û* = {u_star} ({rel})",
            m.final_mean_u_hat
        );
        let t = m.settling_time.unwrap_or(f64::INFINITY);
        assert!(
            (t - settle).abs() <= 0.5,
            "{stem}: settling {t} s, measured {settle} s"
        );
        let q = m.final_mean_q[0];
        let target = m.target[0].unwrap();
        assert!((q - target).abs() <= 0.05 * target, "{stem}: q = {q}");
    }
}
