//! `verify --latex FILE` writes a document that compiles: for every shipped model, the document
//! is compiled with pdflatex (Debian package texlive-latex-base, installed by `scripts/test`);
//! any error, and any overfull box in pdflatex's log, fails the test. Without pdflatex the test
//! fails and says which package to install (it does not pass silently).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::canon::shipped_models;
use crate::model_path;

fn pdflatex_available() -> bool {
    Command::new("pdflatex")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Write the model's document into `dir` and return its text.
fn write_document(stem: &str, dir: &Path) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let tex = dir.join(format!("{stem}.tex"));
    let o = Command::new(env!("CARGO_BIN_EXE_verify"))
        .args(["--derive-only", "--latex"])
        .arg(&tex)
        .arg(model_path(stem))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(&tex).unwrap()
}

/// pdflatex's log of the model's document (panics on a compile error, with the log).
fn compile(stem: &str) -> String {
    assert!(
        pdflatex_available(),
        "pdflatex not found: install the Debian package texlive-latex-base \
         (apt-get install texlive-latex-base; scripts/test does)"
    );
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("latex-{stem}"));
    write_document(stem, &dir);
    let o = Command::new("pdflatex")
        .args(["-interaction=nonstopmode", "-halt-on-error"])
        .arg(format!("{stem}.tex"))
        .current_dir(&dir)
        .output()
        .unwrap();
    let log = std::fs::read_to_string(dir.join(format!("{stem}.log"))).unwrap_or_default();
    assert!(
        o.status.success() && dir.join(format!("{stem}.pdf")).exists(),
        "{stem}: pdflatex failed:\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    log
}

#[test]
fn every_models_document_compiles_without_errors_or_overfull_boxes() {
    let mut failures = Vec::new();
    for stem in shipped_models() {
        let log = compile(&stem);
        for (i, line) in log.lines().enumerate() {
            if line.starts_with("Overfull \\hbox") || line.starts_with("! ") {
                failures.push(format!("{stem}.log:{}: {line}", i + 1));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_document_is_in_the_papers_notation() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("latex-notation");
    let t = write_document("flapper", &dir);
    for want in [
        "\\documentclass",
        "\\usepackage{amsmath",
        "\\mathcal{Z}_{\\dot{z}} &= -k_{d1}",
        "\\hat{\\mathcal{Y}}_{\\dot{\\phi}} &= \\frac{a_{2}}{I_{F}}",
        "\\operatorname{ad}^{2}_{\\hat{\\mathcal{Y}}}\\mathcal{Z}",
        "\\frac{1}{4}",
        "\\dot{\\hat{\\bar{u}}} &= \\frac{a_{1} k}{I_{F}} \\left(z_{\\mathrm{desired}} - \\bar{z}\\right)",
        "\\ddot{\\bar{\\phi}} &= ",
        "c_{1} \\hat{\\bar{u}}",
    ] {
        assert!(t.contains(want), "`{want}` not in\n{t}");
    }
    // No multi-letter name set upright where the paper subscripts (c1, a2, k_d1), and no state
    // name as the left-hand side of a component.
    for bad in [
        "\\mathrm{c1}",
        "\\mathrm{a",
        "\\mathrm{k",
        "  z &=",
        "\\dot{z} &= \\dot{z}",
    ] {
        assert!(!t.contains(bad), "`{bad}` in\n{t}");
    }
}
