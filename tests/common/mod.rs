//! What the root package's CLI tests share: the shipped model files, the `vocesc` binary, scratch
//! folders and the CSV tables its subcommands write. Each test binary includes this file with
//! `#[path = "../common/mod.rs"] mod common;`.

// Each test binary uses its own subset of these helpers.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Output;

use assert_cmd::Command;

/// Path of a shipped model file, `models/<name>.toml`.
pub fn model_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(format!("{name}.toml"))
}

/// The `vocesc` binary, ready for arguments.
pub fn vocesc() -> Command {
    Command::cargo_bin("vocesc").expect("the vocesc binary is built for its tests")
}

/// A fresh scratch folder named after the test binary and `name`, removed when the guard drops.
pub fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("vocesc-{}-{name}-", env!("CARGO_CRATE_NAME")))
        .tempdir()
        .expect("a scratch folder")
}

/// `vocesc ARGS`, whatever its exit status.
pub fn run(args: &[&str]) -> Output {
    vocesc().args(args).output().expect("vocesc runs")
}

/// `vocesc ARGS`, which must succeed: its stdout.
pub fn ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(
        o.status.success(),
        "vocesc {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A path as an argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// (header, rows) of a CSV file, cells as text.
pub fn text_table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let split = |l: &str| l.split(',').map(String::from).collect::<Vec<_>>();
    let header = split(lines.next().unwrap());
    (header, lines.map(split).collect())
}

/// The index of column `name` in `header`.
pub fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}
