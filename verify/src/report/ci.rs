//! verify's results in the formats CI systems read: JUnit XML (one testcase per check per
//! model) and GitHub Actions workflow commands. Every failure names the model file and the line
//! of its `[verify.expect.<check>]` table when there is one (line 1 otherwise: nothing is
//! declared for that check).

use std::fmt::Write as _;

use crate::expect::Outcome;
use crate::Verification;

/// How one model of a run ended.
pub enum ModelResult {
    /// Verified (whatever the verdicts).
    Done {
        /// The model file as given.
        file: String,
        /// The verification.
        verification: Box<Verification>,
        /// Wall time (s).
        seconds: f64,
    },
    /// Bad input: the model file, its `[verify]` table or the derivation was refused.
    Bad {
        /// The model file as given.
        file: String,
        /// The error, as verify prints it (it starts with `file:line:column:` when located).
        message: String,
        /// Wall time (s).
        seconds: f64,
    },
}

impl ModelResult {
    /// The model file as given.
    pub fn file(&self) -> &str {
        match self {
            ModelResult::Done { file, .. } | ModelResult::Bad { file, .. } => file,
        }
    }

    /// Whether verify would exit 0 for this model alone.
    pub fn ok(&self) -> bool {
        match self {
            ModelResult::Done { verification, .. } => verification.ok(),
            ModelResult::Bad { .. } => false,
        }
    }
}

/// A failure to report: where, which check, and what.
pub struct Failure {
    /// Model file.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// The check's id, "model" for bad input, "derivation" for a mismatch in the derivation.
    pub check: String,
    /// What failed, in one line.
    pub message: String,
}

/// The line of the `[verify.expect.<check>]` table of `check` in `v`'s model file, else 1.
fn expect_line(v: &Verification, check: &str) -> usize {
    v.expectations
        .list
        .iter()
        .find(|e| e.check == check)
        .map_or(1, |e| e.location.line)
}

/// The line and column a located error message starts with (`file:line:column: …`), if any.
fn located(message: &str, file: &str) -> (usize, usize) {
    let rest = message.strip_prefix(file).and_then(|r| r.strip_prefix(':'));
    let mut parts = rest.unwrap_or("").splitn(3, ':');
    let line = parts.next().and_then(|l| l.trim().parse().ok());
    let column = parts.next().and_then(|c| c.trim().parse().ok());
    (line.unwrap_or(1), column.unwrap_or(1))
}

/// Why check result `o` is not ok, in one line.
fn why(r: &crate::checks::CheckResult, o: &Outcome) -> String {
    match o.description() {
        Some(d) => format!("{}: {d}", o.label()),
        None => format!(
            "{}: {}",
            o.label(),
            r.criteria
                .iter()
                .filter(|c| !c.holds)
                .map(|c| format!("{} ({})", c.id, c.text))
                .collect::<Vec<_>>()
                .join("; ")
        ),
    }
}

/// Every failure of a run, in model order.
pub fn failures(results: &[ModelResult]) -> Vec<Failure> {
    let mut out = Vec::new();
    for m in results {
        match m {
            ModelResult::Bad { file, message, .. } => out.push(Failure {
                file: file.clone(),
                line: located(message, file).0,
                check: "model".into(),
                message: message.clone(),
            }),
            ModelResult::Done {
                file, verification, ..
            } => {
                let v = verification;
                for (r, o) in v.results.iter().filter(|(_, o)| !o.ok()) {
                    out.push(Failure {
                        file: file.clone(),
                        line: expect_line(v, r.id),
                        check: r.id.to_string(),
                        message: format!("check {} ({}) {}", r.number, r.id, why(r, o)),
                    });
                }
                for p in v.pins.iter().filter(|p| !p.ok()) {
                    out.push(Failure {
                        file: file.clone(),
                        line: p.location.line,
                        check: format!("pin {}.{}", p.what, p.state),
                        message: p.failure().unwrap_or_default(),
                    });
                }
                if let Some(d) = derivation_mismatch(v) {
                    out.push(Failure {
                        file: file.clone(),
                        line: 1,
                        check: "derivation".into(),
                        message: d,
                    });
                }
            }
        }
    }
    out
}

/// A mismatch inside the derivation (a bracket or the averaged system against its own
/// reference), if any.
fn derivation_mismatch(v: &Verification) -> Option<String> {
    let orders: Vec<String> = v
        .derivation
        .orders
        .iter()
        .filter(|o| !o.mismatched.is_empty())
        .map(|o| format!("ad^{} Z: components {:?}", o.j, o.mismatched))
        .collect();
    let mut parts = orders;
    if !v.derivation.averaged_mismatched.is_empty() {
        parts.push(format!(
            "averaged system: components {:?}",
            v.derivation.averaged_mismatched
        ));
    }
    (!parts.is_empty())
        .then(|| format!("the derivation disagrees with itself: {}", parts.join("; ")))
}

/// Text for XML attribute values and element content.
fn xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            c if (c as u32) < 0x20 && c != '\t' => {}
            c => out.push(c),
        }
    }
    out
}

/// The file's stem, for testcase class names.
fn stem(file: &str) -> String {
    std::path::Path::new(file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(file)
        .to_string()
}

/// The run as JUnit XML: a testsuite per model, a testcase per check (a check that fails as
/// declared passes, with the declaration in its system-out), a `derivation` testcase, and for a
/// model refused as bad input one `model file` testcase with an error.
pub fn junit(results: &[ModelResult]) -> String {
    let mut suites = String::new();
    let (mut tests, mut failed, mut errors, mut time) = (0usize, 0usize, 0usize, 0.0f64);
    for m in results {
        let mut cases = String::new();
        let (mut t, mut f, mut e) = (0usize, 0usize, 0usize);
        let seconds = match m {
            ModelResult::Bad {
                file,
                message,
                seconds,
            } => {
                t += 1;
                e += 1;
                let _ = writeln!(
                    cases,
                    "    <testcase name=\"model file\" classname=\"verify.{}\" file=\"{}\" line=\"{}\" time=\"{seconds:.3}\">\n      <error message=\"{}\" type=\"bad input\">{}</error>\n    </testcase>",
                    xml(&stem(file)),
                    xml(file),
                    located(message, file).0,
                    xml(message),
                    xml(message)
                );
                *seconds
            }
            ModelResult::Done {
                file,
                verification: v,
                seconds,
            } => {
                for (r, o) in &v.results {
                    t += 1;
                    let time = v
                        .timings
                        .checks
                        .iter()
                        .find(|(id, _)| *id == r.id)
                        .map_or(0.0, |(_, s)| *s);
                    let line = expect_line(v, r.id);
                    let head = format!(
                        "    <testcase name=\"{} {}\" classname=\"verify.{}\" file=\"{}\" line=\"{line}\" time=\"{time:.3}\"",
                        r.number,
                        r.id,
                        xml(&stem(file)),
                        xml(file)
                    );
                    if o.ok() {
                        if matches!(o, Outcome::ExpectedFail) {
                            let _ = writeln!(
                                cases,
                                "{head}>\n      <system-out>fails as declared in {}:{line}</system-out>\n    </testcase>",
                                xml(file)
                            );
                        } else {
                            let _ = writeln!(cases, "{head}/>");
                        }
                    } else {
                        f += 1;
                        let msg =
                            format!("{file}:{line}: check {} ({}) {}", r.number, r.id, why(r, o));
                        let _ = writeln!(
                            cases,
                            "{head}>\n      <failure message=\"{}\" type=\"{}\">{}</failure>\n    </testcase>",
                            xml(&msg),
                            xml(o.label()),
                            xml(&r.details.join("\n"))
                        );
                    }
                }
                for p in &v.pins {
                    t += 1;
                    let head = format!(
                        "    <testcase name=\"pin {}.{}\" classname=\"verify.{}\" file=\"{}\" line=\"{}\" time=\"0.000\"",
                        xml(&p.what),
                        xml(&p.state),
                        xml(&stem(file)),
                        xml(file),
                        p.location.line
                    );
                    match p.failure() {
                        None => {
                            let _ = writeln!(cases, "{head}/>");
                        }
                        Some(msg) => {
                            f += 1;
                            let _ = writeln!(
                                cases,
                                "{head}>\n      <failure message=\"{}\" type=\"pinned equation\"/>\n    </testcase>",
                                xml(&msg)
                            );
                        }
                    }
                }
                t += 1;
                let head = format!(
                    "    <testcase name=\"derivation\" classname=\"verify.{}\" file=\"{}\" line=\"1\" time=\"{:.3}\"",
                    xml(&stem(file)),
                    xml(file),
                    v.timings.derive
                );
                match derivation_mismatch(v) {
                    None => {
                        let _ = writeln!(cases, "{head}/>");
                    }
                    Some(d) => {
                        f += 1;
                        let _ = writeln!(
                            cases,
                            "{head}>\n      <failure message=\"{}\" type=\"derivation\"/>\n    </testcase>",
                            xml(&format!("{file}:1: {d}"))
                        );
                    }
                }
                *seconds
            }
        };
        let _ = write!(
            suites,
            "  <testsuite name=\"{}\" tests=\"{t}\" failures=\"{f}\" errors=\"{e}\" skipped=\"0\" time=\"{seconds:.3}\">\n{cases}  </testsuite>\n",
            xml(m.file())
        );
        tests += t;
        failed += f;
        errors += e;
        time += seconds;
    }
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"verify\" tests=\"{tests}\" failures=\"{failed}\" errors=\"{errors}\" time=\"{time:.3}\">\n{suites}</testsuites>\n"
    )
}

/// A workflow-command property value (GitHub's escaping: % \r \n : ,).
fn property(s: &str) -> String {
    s.replace('%', "%25")
        .replace('\r', "%0D")
        .replace('\n', "%0A")
        .replace(':', "%3A")
        .replace(',', "%2C")
}

/// A workflow-command message (GitHub's escaping: % \r \n).
fn message(s: &str) -> String {
    s.replace('%', "%25")
        .replace('\r', "%0D")
        .replace('\n', "%0A")
}

/// One `::error file=…,line=…,title=…::…` line per failure, for GitHub Actions.
pub fn github_annotations(results: &[ModelResult]) -> Vec<String> {
    failures(results)
        .iter()
        .map(|f| {
            format!(
                "::error file={},line={},title={}::{}",
                property(&f.file),
                f.line,
                property(&format!("verify {}", f.check)),
                message(&f.message)
            )
        })
        .collect()
}

/// The summary table of a run of several models: model, each check's outcome, result, time.
pub fn table(results: &[ModelResult]) -> String {
    let ids = crate::checks::CHECK_IDS;
    let width = results
        .iter()
        .map(|m| m.file().chars().count())
        .max()
        .unwrap_or(5)
        .max(5);
    let mut out = format!("{:<width$}", "model");
    for (i, _) in ids.iter().enumerate() {
        let _ = write!(out, "  {:<5}", format!("{}", i + 1));
    }
    let _ = writeln!(out, "  {:<7}  time", "result");
    for m in results {
        let _ = write!(out, "{:<width$}", m.file());
        match m {
            ModelResult::Bad {
                message, seconds, ..
            } => {
                let first = message.lines().next().unwrap_or("");
                let _ = writeln!(out, "  bad input ({seconds:.1} s): {first}");
            }
            ModelResult::Done {
                verification: v,
                seconds,
                ..
            } => {
                for id in &ids {
                    let cell = match v.results.iter().find(|(r, _)| r.id == *id) {
                        None => "—",
                        Some((_, Outcome::Pass)) => "pass",
                        Some((_, Outcome::ExpectedFail)) => "xfail",
                        Some((_, _)) => "FAIL",
                    };
                    let _ = write!(out, "  {cell:<5}");
                }
                let _ = writeln!(
                    out,
                    "  {:<7}  {seconds:.1} s",
                    if v.ok() { "ok" } else { "FAILED" }
                );
            }
        }
    }
    let (ok, bad, failed) = results.iter().fold((0, 0, 0), |(a, b, c), m| match m {
        ModelResult::Bad { .. } => (a, b + 1, c),
        m if m.ok() => (a + 1, b, c),
        _ => (a, b, c + 1),
    });
    let _ = writeln!(
        out,
        "{} models: {ok} as declared, {failed} not, {bad} bad input (xfail: fails as declared)",
        results.len()
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_escapes_markup_and_quotes() {
        assert_eq!(
            xml("a<b & \"c\" 'd'>\n"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;&#10;"
        );
        assert_eq!(xml("\u{1}x"), "x");
    }

    #[test]
    fn workflow_commands_escape_as_github_documents() {
        assert_eq!(property("a:b,c%\n"), "a%3Ab%2Cc%25%0A");
        assert_eq!(message("50% of a\nb: c"), "50%25 of a%0Ab: c");
    }

    #[test]
    fn a_located_message_gives_its_line_and_column() {
        assert_eq!(
            located("m/x.toml:12:7: expected a number", "m/x.toml"),
            (12, 7)
        );
        assert_eq!(located("cannot read m/x.toml", "m/x.toml"), (1, 1));
    }
}
