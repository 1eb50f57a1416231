//! `vocesc sweep` through the binary: rows against single `vocesc simulate` runs of the same
//! case, resuming, shards and merging, and bad input.

use std::path::{Path, PathBuf};

use serde_json::Value as Json;

#[path = "../common/mod.rs"]
mod common;
use common::{col, model_path, ok, run, s, scratch, text_table};

/// (header, rows) of a sweep.csv, cells as text.
fn table(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    text_table(&dir.join("sweep.csv"))
}

/// The metrics of a summary.json flattened as the test reads them: `name`, `name[coordinate]`,
/// `outer.inner`.
fn flat(prefix: &str, v: &Json, coords: &[String], out: &mut Vec<(String, Json)>) {
    match v {
        Json::Object(m) => {
            for (k, v) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flat(&p, v, coords, out);
            }
        }
        Json::Array(a) => {
            assert_eq!(a.len(), coords.len(), "{prefix}");
            for (c, v) in coords.iter().zip(a) {
                flat(&format!("{prefix}[{c}]"), v, coords, out);
            }
        }
        v => out.push((prefix.to_string(), v.clone())),
    }
}

/// A cell equals a summary.json value bit for bit: both texts are read by the same parser
/// (and both are the shortest text of their number), null is an empty cell.
fn same(cell: &str, v: &Json) -> bool {
    match v {
        Json::Null => cell.is_empty(),
        Json::Number(_) => {
            !cell.is_empty()
                && serde_json::from_str::<f64>(cell).ok().map(f64::to_bits)
                    == v.as_f64().map(f64::to_bits)
        }
        _ => false,
    }
}

/// mass_spring with k, alpha and x(0) set by editing the file's text (the sweep edits the TOML
/// table: two independent ways to the same case).
fn edited_mass_spring(k: &str, alpha: &str, q0: &str) -> String {
    let text = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    let out = text
        .replace("k = 5\n", &format!("k = {k}\n"))
        .replace("alpha = 20 ", &format!("alpha = {alpha} "))
        .replace("q = [3]", &format!("q = [{q0}]"));
    assert_ne!(out, text);
    out
}

#[test]
fn rows_equal_single_simulate_runs_bit_for_bit() {
    rows_equal_simulate_with(&[]);
}

/// The same with the integrator flags, given to both commands: each case is the `vocesc
/// simulate` run of those flags, and the run is the one `summary.json` says it is.
#[test]
fn rows_equal_simulate_runs_with_the_same_integrator_flags() {
    rows_equal_simulate_with(&[
        "--integrator",
        "dop853",
        "--rtol",
        "1e-9",
        "--atol",
        "1e-11",
    ]);
}

fn rows_equal_simulate_with(flags: &[&str]) {
    let g = scratch("bits");
    let out = g.path().join("sweep");
    let model = model_path("mass_spring");
    let mut args = vec![
        "sweep",
        s(&model),
        "--vary",
        "k=2,12.5,400",
        "--vary",
        "alpha=15:25:lin:2",
        "--vary",
        "initial.q[1]=3,-1.5",
        "--t-end",
        "2",
        "--out",
        s(&out),
        "--quiet",
    ];
    args.extend(flags);
    ok(&args);
    let (header, rows) = table(&out);
    assert_eq!(rows.len(), 12);
    let (status, stop) = (col(&header, "status"), col(&header, "stop_time"));
    let mut failed = 0;
    for row in &rows {
        let (k, alpha, q0) = (&row[1], &row[2], &row[3]);
        let file = g.path().join(format!("case{}.toml", row[0]));
        std::fs::write(&file, edited_mass_spring(k, alpha, q0)).unwrap();
        let dir = g.path().join(format!("case{}", row[0]));
        let mut sim = vec![
            "simulate",
            s(&file),
            "--t-end",
            "2",
            "--out",
            s(&dir),
            "--quiet",
        ];
        sim.extend(flags);
        let o = run(&sim);
        let summary: Json =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        if let Some(i) = flags.iter().position(|f| *f == "--integrator") {
            assert_eq!(summary["settings"]["integrator"], flags[i + 1]);
        }
        if let Some(i) = flags.iter().position(|f| *f == "--rtol") {
            let rtol: f64 = flags[i + 1].parse().unwrap();
            assert_eq!(summary["settings"]["rtol"].as_f64(), Some(rtol));
        }
        if !o.status.success() {
            // The same failure, at the same time.
            failed += 1;
            assert_eq!(summary["status"], "failed");
            assert_eq!(row[status], "diverged", "{row:?}");
            let error = summary["error"].as_str().unwrap();
            let t = error
                .split("diverged at t = ")
                .nth(1)
                .and_then(|r| r.split(':').next())
                .unwrap_or_else(|| panic!("{error}"));
            assert_eq!(row[stop].parse::<f64>().unwrap(), t.parse::<f64>().unwrap());
            assert_eq!(row[col(&header, "failed_system")], summary["failed_system"]);
            assert_eq!(
                row[col(&header, "final_error")],
                "",
                "no metrics for a failed case"
            );
            continue;
        }
        assert_eq!(row[status], "ok", "{row:?}");
        assert_eq!(row[stop], "");
        let mut metrics = Vec::new();
        flat("", &summary["metrics"], &["x".to_string()], &mut metrics);
        assert!(metrics.len() >= 15, "{metrics:?}");
        for (name, v) in &metrics {
            let c = &row[col(&header, name)];
            assert!(
                same(c, v),
                "case {} {name}: sweep {c}, simulate {v}",
                row[0]
            );
        }
        let steps = &summary["stats"]["closed_loop"]["steps"];
        assert_eq!(row[col(&header, "steps_closed_loop")], steps.to_string());
    }
    // k = 400 diverges: both kinds of row were checked.
    assert!(failed > 0 && failed < rows.len(), "{failed} failed");
}

/// A coordinate-indexed gain of a two-coordinate model lands where `vocesc simulate` of the
/// edited file puts it.
#[test]
fn an_indexed_gain_of_the_flapper_is_its_own_simulate_run() {
    let g = scratch("flapper");
    let out = g.path().join("sweep");
    let model = model_path("flapper");
    ok(&[
        "sweep",
        s(&model),
        "--vary",
        "c[2]=0.5",
        "--t-end",
        "0.05",
        "--out",
        s(&out),
        "--quiet",
    ]);
    let (header, rows) = table(&out);
    assert_eq!(rows.len(), 1);
    let text = std::fs::read_to_string(&model).unwrap();
    let doc: toml::Table = toml::from_str(&text).unwrap();
    let c = doc["esc"]["c"].as_array().unwrap();
    assert_eq!(c.len(), 2);
    // Write c = [c1, 0.5] into the text by hand.
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("c ="))
        .unwrap();
    let c1 = match &c[0] {
        toml::Value::String(e) => format!("{e:?}"),
        v => v.to_string(),
    };
    let edited = text.replace(line, &format!("c = [{c1}, 0.5]"));
    let file = g.path().join("flapper_c2.toml");
    std::fs::write(&file, edited).unwrap();
    let dir = g.path().join("single");
    ok(&[
        "simulate",
        s(&file),
        "--t-end",
        "0.05",
        "--out",
        s(&dir),
        "--quiet",
    ]);
    let summary: Json =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let coords: Vec<String> = summary["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap().to_string())
        .collect();
    let mut metrics = Vec::new();
    flat("", &summary["metrics"], &coords, &mut metrics);
    for (name, v) in &metrics {
        let cell = &rows[0][col(&header, name)];
        assert!(same(cell, v), "{name}: sweep {cell}, simulate {v}");
    }
}

#[test]
fn a_resumed_sweep_runs_no_finished_case() {
    let g = scratch("resume");
    let model = model_path("mass_spring");
    let whole = g.path().join("whole");
    let args = |out: &Path| -> Vec<String> {
        [
            "sweep",
            s(&model),
            "--vary",
            "k=2:8:lin:4",
            "--t-end",
            "1",
            "--jobs",
            "1",
            "--out",
            s(out),
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let argv = |out: &Path| args(out);
    let stdout = ok(&argv(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(stdout.contains("ran 4 of 4 cases (0 already"), "{stdout}");
    let reference = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = reference.lines().collect();
    let (header, _) = table(&whole);
    let effort = col(&header, "control_effort");
    // Seed a folder with cases 0 and 2 done (a marker in one cell, which a rerun would
    // overwrite) and case 3 cut off mid-line, as a kill leaves it.
    let seeded = g.path().join("seeded");
    std::fs::create_dir_all(&seeded).unwrap();
    std::fs::copy(whole.join("sweep.json"), seeded.join("sweep.json")).unwrap();
    let mark = |line: &str| {
        let mut c: Vec<&str> = line.split(',').collect();
        c[effort] = "12345";
        c.join(",")
    };
    let partial = format!(
        "{}\n{}\n{}\n{}",
        lines[0],
        mark(lines[1]),
        mark(lines[3]),
        &lines[4][..lines[4].len() / 2]
    );
    std::fs::write(seeded.join("sweep.csv"), partial).unwrap();
    let stdout = ok(&argv(&seeded).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(stdout.contains("ran 2 of 4 cases (2 already"), "{stdout}");
    let resumed = std::fs::read_to_string(seeded.join("sweep.csv")).unwrap();
    let expected = format!(
        "{}\n{}\n{}\n{}\n{}\n",
        lines[0],
        mark(lines[1]),
        lines[2],
        mark(lines[3]),
        lines[4]
    );
    assert_eq!(resumed, expected);
    // A finished sweep rerun runs nothing.
    let stdout = ok(&argv(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(stdout.contains("ran 0 of 4 cases (4 already"), "{stdout}");
    assert_eq!(
        std::fs::read_to_string(whole.join("sweep.csv")).unwrap(),
        reference
    );
}

/// Kill a sweep after a few rows; the rerun runs exactly the cases not in the table, and the
/// table ends as an uninterrupted sweep's.
#[test]
fn a_killed_sweep_resumes_where_it_stopped() {
    let g = scratch("kill");
    let model = model_path("mass_spring");
    let args = |out: &Path| -> Vec<String> {
        [
            "sweep",
            s(&model),
            "--vary",
            "k=2:8:lin:6",
            "--vary",
            "omega=40:60:lin:4",
            "--jobs",
            "1",
            "--quiet",
            "--out",
            s(out),
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let whole = g.path().join("whole");
    let argv = args(&whole);
    ok(&argv.iter().map(String::as_str).collect::<Vec<_>>());
    let reference = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    let total = reference.lines().count() - 1;
    assert_eq!(total, 24);

    let killed = g.path().join("killed");
    let bin = assert_cmd::cargo::cargo_bin("vocesc");
    let mut child = std::process::Command::new(bin)
        .args(args(&killed))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let rows = |dir: &Path| {
        std::fs::read_to_string(dir.join("sweep.csv"))
            .map(|t| t.matches('\n').count().saturating_sub(1))
            .unwrap_or(0)
    };
    // Until two rows are in (whatever the machine's speed), or the sweep ends.
    while rows(&killed) < 2 && child.try_wait().unwrap().is_none() {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done = rows(&killed);
    assert!(
        done < total,
        "the sweep finished before it was killed; nothing was tested"
    );
    let stdout = ok(&args(&killed)
        .iter()
        .map(String::as_str)
        .filter(|a| *a != "--quiet")
        .collect::<Vec<_>>());
    assert!(
        stdout.contains(&format!(
            "ran {} of {total} cases ({done} already",
            total - done
        )),
        "{done} rows before the kill: {stdout}"
    );
    assert_eq!(
        std::fs::read_to_string(killed.join("sweep.csv")).unwrap(),
        reference
    );
}

/// Ctrl-C (SIGINT to a real `vocesc sweep`): exit 130 with the number of cases done and the
/// command that resumes; that command, run by a shell as printed, runs only the missing cases
/// (the finished rows, marked in one cell, stay as they were) and the table ends as an
/// uninterrupted sweep's.
#[test]
fn an_interrupted_sweep_says_how_to_resume_and_reruns_no_finished_case() {
    let g = scratch("sigint");
    let model = model_path("mass_spring");
    let args = |out: &Path| -> Vec<String> {
        [
            "sweep",
            s(&model),
            "--vary",
            "k=2:8:lin:6",
            "--vary",
            "omega=40:60:lin:4",
            "--jobs",
            "1",
            "--quiet",
            "--out",
            s(out),
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let whole = g.path().join("whole");
    ok(&args(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    let reference = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    let total = reference.lines().count() - 1;
    let (header, _) = table(&whole);
    let effort = col(&header, "control_effort");

    let stopped = g.path().join("stopped");
    let bin = assert_cmd::cargo::cargo_bin("vocesc");
    let child = std::process::Command::new(&bin)
        .args(args(&stopped))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let rows = |dir: &Path| {
        std::fs::read_to_string(dir.join("sweep.csv"))
            .map(|t| t.matches('\n').count().saturating_sub(1))
            .unwrap_or(0)
    };
    let start = std::time::Instant::now();
    while rows(&stopped) < 2 && start.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    let table_text = std::fs::read_to_string(stopped.join("sweep.csv")).unwrap();
    assert!(table_text.ends_with('\n'), "a cut-off row: {table_text}");
    let done = table_text.lines().count() - 1;
    assert!(done >= 2 && done < total, "{done} of {total} done");
    assert!(
        stderr.contains(&format!("interrupted: {done} of {total} cases done")),
        "{stderr}"
    );
    let command = stderr
        .split("resume with:\n")
        .nth(1)
        .map(|r| r.trim().to_string())
        .unwrap_or_else(|| panic!("no resume command in {stderr}"));
    assert!(command.starts_with(bin.to_str().unwrap()), "{command}");
    // Mark every finished row in one cell: a case run again would overwrite its mark.
    let marked: Vec<String> = table_text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut c: Vec<&str> = l.split(',').collect();
            if i > 0 {
                c[effort] = "12345";
            }
            c.join(",")
        })
        .collect();
    std::fs::write(stopped.join("sweep.csv"), marked.join("\n") + "\n").unwrap();
    let resumed = std::process::Command::new("sh")
        .args(["-c", &command.replace(" --quiet", "")])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&resumed.stdout);
    assert!(resumed.status.success(), "{command}: {resumed:?}");
    assert!(
        stdout.contains(&format!(
            "ran {} of {total} cases ({done} already",
            total - done
        )),
        "{stdout}"
    );
    let finished: Vec<usize> = marked[1..]
        .iter()
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let text = std::fs::read_to_string(stopped.join("sweep.csv")).unwrap();
    let reference_rows: Vec<&str> = reference.lines().collect();
    assert_eq!(text.lines().next(), Some(reference_rows[0]));
    for line in text.lines().skip(1) {
        let case: usize = line.split(',').next().unwrap().parse().unwrap();
        let cells: Vec<&str> = line.split(',').collect();
        if finished.contains(&case) {
            assert_eq!(cells[effort], "12345", "case {case} ran again");
        } else {
            assert_eq!(line, reference_rows[case + 1], "case {case}");
        }
    }
    assert_eq!(text.lines().count(), total + 1);
}

#[test]
fn shards_merged_equal_the_whole_sweep() {
    let g = scratch("shards");
    let model = model_path("mass_spring");
    let sweep = |out: &Path, extra: &[&str]| {
        let mut a = vec![
            "sweep",
            s(&model),
            "--vary",
            "k=1:20:log:3",
            "--vary",
            "beta=1,2",
            "--t-end",
            "1",
            "--quiet",
            "--out",
            s(out),
        ];
        a.extend_from_slice(extra);
        ok(&a);
    };
    let whole = g.path().join("whole");
    sweep(&whole, &[]);
    let shards: Vec<PathBuf> = (1..=3).map(|i| g.path().join(format!("s{i}"))).collect();
    for (i, dir) in shards.iter().enumerate() {
        sweep(dir, &["--shard", &format!("{}/3", i + 1)]);
        assert_eq!(table(dir).1.len(), 2, "shard {}", i + 1);
    }
    let merged = g.path().join("merged");
    let mut args = vec!["sweep", "--merge"];
    args.extend(shards.iter().map(|p| s(p)));
    args.extend(["--out", s(&merged)]);
    let stdout = ok(&args);
    assert!(stdout.contains("6 cases (6 ok)"), "{stdout}");
    for f in ["sweep.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read_to_string(merged.join(f)).unwrap(),
            std::fs::read_to_string(whole.join(f)).unwrap(),
            "{f}"
        );
    }
    assert!(merged.join("sweep.png").is_file());

    let fails = |dirs: &[&Path], needle: &str| {
        let out = g.path().join("bad");
        let mut a = vec!["sweep", "--merge"];
        a.extend(dirs.iter().map(|p| s(p)));
        a.extend(["--out", s(&out)]);
        let o = run(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{needle:?} not in: {err}");
    };
    fails(
        &[&shards[0], &shards[1]],
        "2 of 6 cases are missing (the first: case 2, k = ",
    );
    fails(
        &[&shards[0], &shards[1], &shards[2], &shards[0]],
        "is in both",
    );
    let other = g.path().join("other");
    ok(&[
        "sweep",
        s(&model),
        "--vary",
        "k=1:20:log:3",
        "--vary",
        "beta=1,3",
        "--t-end",
        "1",
        "--quiet",
        "--shard",
        "3/3",
        "--out",
        s(&other),
    ]);
    fails(
        &[&shards[0], &shards[1], &other],
        "not a shard of the sweep",
    );
    // A shard cut off mid-row is refused until it is resumed.
    let text = std::fs::read_to_string(shards[2].join("sweep.csv")).unwrap();
    std::fs::write(shards[2].join("sweep.csv"), &text[..text.len() - 3]).unwrap();
    fails(&[&shards[0], &shards[1], &shards[2]], "cut off");
}

#[test]
fn bad_input_gets_a_clear_error() {
    let g = scratch("bad");
    let model = model_path("mass_spring");
    let out = g.path().join("out");
    let fails = |extra: &[&str], needle: &str| {
        let mut a = vec!["sweep", s(&model), "--t-end", "0.5", "--out", s(&out)];
        a.extend_from_slice(extra);
        let o = run(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains(needle), "{a:?}: {needle:?} not in: {err}");
    };
    fails(
        &["--vary", "gamma=1:2:lin:3"],
        "has no gain, parameter or initial value of that name; valid names: k, omega, c[1], a[1], m, alpha, beta, x_desired, initial.q[1], initial.q_dot[1], initial.u_hat",
    );
    fails(&["--vary", "c[2]=1,2"], "valid names");
    fails(&["--vary", "k=1:100:log:0"], "n = 0: the range is empty");
    fails(
        &["--vary", "k=0:100:log:4"],
        "a log range cannot reach or cross 0",
    );
    fails(
        &["--vary", "k=-1:100:log:4"],
        "a log range cannot reach or cross 0",
    );
    fails(&["--vary", "k=2:2:lin:3"], "the range is empty");
    fails(&["--vary", "k"], "expected NAME=RANGE");
    fails(
        &["--vary", "k=1,2", "--vary", "esc.k=3"],
        "--vary k is given twice",
    );
    fails(
        &["--vary", "k=1,2", "--shard", "0/2"],
        "expected I/N with 1 <= I <= N",
    );
    fails(&["--vary", "k=1,2", "--shard", "3/2"], "expected I/N");
    fails(&["--vary", "k=1,2", "--jobs", "0"], "--jobs 0");
    // mass_spring's file names rk4, which has no tolerances.
    fails(
        &["--vary", "k=1,2", "--rtol", "1e-9"],
        "--rtol/--atol apply to --integrator dp5 or dop853",
    );
    fails(
        &[
            "--vary",
            "k=1,2",
            "--integrator",
            "dp5",
            "--steps-per-period",
            "64",
        ],
        "--steps-per-period applies to --integrator rk4",
    );
    fails(&[], "give at least one --vary");
    // Another sweep into the folder of this one is refused, saying what differs.
    ok(&[
        "sweep",
        s(&model),
        "--vary",
        "k=1,2",
        "--t-end",
        "0.5",
        "--quiet",
        "--out",
        s(&out),
    ]);
    fails(
        &["--vary", "k=1,3"],
        "holds a different sweep (it varies `--vary k=1,2`, not `--vary k=1,3`)",
    );
    let o = run(&[
        "sweep",
        s(&model),
        "--vary",
        "k=1,2",
        "--t-end",
        "0.7",
        "--out",
        s(&out),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("it ran with --t-end 0.5, not --t-end 0.7"));
    let o = run(&[
        "sweep",
        s(&model),
        "--vary",
        "k=1,2",
        "--t-end",
        "0.5",
        "--integrator",
        "dop853",
        "--out",
        s(&out),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains(
            "it ran with the model file's integrator, not --integrator dop853 --rtol 1e-8 --atol 1e-10"
        ),
        "{stderr}"
    );
    let o = run(&["sweep", "--merge", s(&out)]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--merge needs --out"));
}

/// A case whose values the model file's own checks refuse is a row with that reason; the
/// other cases run.
#[test]
fn a_refused_case_is_a_row_not_a_lost_sweep() {
    let g = scratch("refused");
    let out = g.path().join("out");
    ok(&[
        "sweep",
        s(&model_path("mass_spring")),
        "--vary",
        "omega=50,-1",
        "--t-end",
        "1",
        "--quiet",
        "--out",
        s(&out),
    ]);
    let (header, rows) = table(&out);
    let status = col(&header, "status");
    assert_eq!(rows[0][status], "ok");
    assert_eq!(rows[1][status], "rejected", "{:?}", rows[1]);
    assert!(!rows[1][col(&header, "message")].is_empty());
}

fn decode(path: &Path) -> Vec<[u8; 3]> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut decoder = png::Decoder::new(file);
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    buf[..info.buffer_size()]
        .chunks(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// The heatmaps show the cells (both ends of the colour scale, since every panel has a
/// smallest and a largest cell) and the failed cases in dark grey; one name gives line panels
/// with the model file's value marked.
#[test]
fn the_figure_shows_cells_failures_and_the_model_point() {
    let g = scratch("figure");
    let model = model_path("mass_spring");
    let two = g.path().join("two");
    ok(&[
        "sweep",
        s(&model),
        "--vary",
        "k=1:100:log:4",
        "--vary",
        "omega=25:400:log:4",
        "--t-end",
        "5",
        "--quiet",
        "--out",
        s(&two),
    ]);
    let (header, rows) = table(&two);
    let failed = rows
        .iter()
        .filter(|r| r[col(&header, "status")] != "ok")
        .count();
    assert!(failed > 0, "no failed case to show");
    let px = decode(&two.join("sweep.png"));
    let n = |c: [u8; 3]| px.iter().filter(|&&p| p == c).count();
    assert!(n([68, 1, 84]) > 1000, "no lowest cells");
    assert!(n([253, 231, 37]) > 1000, "no highest cells");
    assert!(n([90, 90, 90]) > 1000 * failed, "failed cells not drawn");

    let one = g.path().join("one");
    ok(&[
        "sweep",
        s(&model),
        "--vary",
        "beta=1:4:lin:4",
        "--t-end",
        "2",
        "--quiet",
        "--out",
        s(&one),
    ]);
    let px = decode(&one.join("sweep.png"));
    let n = |c: [u8; 3]| px.iter().filter(|&&p| p == c).count();
    assert!(n([0, 114, 178]) > 500, "no metric lines");
    assert!(
        n([204, 121, 167]) > 100,
        "the model file's value is not marked"
    );
}
