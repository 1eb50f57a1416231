//! `vocesc reproduce`: every scenario runs, the report lists every claim with a computed
//! verdict, and the figures it links exist.

use std::process::Command;

#[test]
fn reproduce_writes_a_report_with_computed_verdicts_and_figures() {
    let guard = tempfile::Builder::new()
        .prefix("vocesc-repro-")
        .tempdir()
        .expect("a scratch folder");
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
    let rows: Vec<&str> = report
        .lines()
        .filter(|l| l.starts_with("| ") && l.matches('|').count() >= 7 && !l.starts_with("| #"))
        .collect();
    assert_eq!(rows.len(), 14, "{report}");
    for row in &rows {
        assert!(
            row.ends_with("| **holds** |")
                || row.ends_with("| **does not hold** |")
                || row.ends_with("| not evaluated |"),
            "{row}"
        );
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
    let guard = tempfile::Builder::new()
        .prefix("vocesc-repro-names-")
        .tempdir()
        .expect("a scratch folder");
    let base = guard.path().to_path_buf();
    let (models, out) = (base.join("models"), base.join("out"));
    std::fs::create_dir_all(&models).unwrap();
    std::fs::copy(
        super::model_path("mass_spring"),
        models.join("renamed_file.toml"),
    )
    .unwrap();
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
