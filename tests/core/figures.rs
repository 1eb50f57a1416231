//! Figures: the files exist, are valid PNGs of the expected size, every panel shows its curves,
//! and the plotted data match the CSV the same run wrote.

use std::path::Path;
use std::process::Command;

use crate::common::{model_path, scratch};
use vocesc::plot::Style;

/// Decode a PNG: (width, height, RGB rows).
fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut decoder = png::Decoder::new(file);
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let rgb: Vec<u8> = buf[..info.buffer_size()]
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, rgb)
}

/// Pixels of exactly `color` in rows [top, bottom).
fn count(rgb: &[u8], width: u32, top: u32, bottom: u32, color: [u8; 3]) -> usize {
    (top..bottom)
        .flat_map(|y| (0..width).map(move |x| ((y * width + x) * 3) as usize))
        .filter(|&i| rgb.get(i..i + 3) == Some(&color[..]))
        .count()
}

fn column_range(csv: &str, col: usize) -> (f64, f64) {
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

fn range(y: &[f64]) -> (f64, f64) {
    y.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        })
}

/// `--no-figure` writes the same data files and no figure, and removes one an earlier run left.
#[test]
fn simulate_without_the_figure_writes_the_same_data() {
    let guard = scratch("nofig");
    let (with, without) = (guard.path().join("with"), guard.path().join("without"));
    let simulate = |out: &Path, extra: &[&str]| {
        let status = Command::new(env!("CARGO_BIN_EXE_vocesc"))
            .args(["simulate", model_path("mass_spring").to_str().unwrap()])
            .args(["--t-end", "2", "--quiet", "--out"])
            .arg(out)
            .args(extra)
            .status()
            .unwrap();
        assert!(status.success());
    };
    simulate(&with, &[]);
    std::fs::create_dir_all(&without).unwrap();
    std::fs::write(without.join("figure.png"), b"an earlier run's figure").unwrap();
    simulate(&without, &["--no-figure"]);
    assert!(with.join("figure.png").is_file());
    assert!(
        !without.join("figure.png").exists(),
        "the stale figure is removed"
    );
    for data in ["trajectory.csv", "averaged.csv"] {
        assert_eq!(
            std::fs::read(with.join(data)).unwrap(),
            std::fs::read(without.join(data)).unwrap(),
            "{data}"
        );
    }
    // The summary differs only in the wall-clock seconds.
    let summary = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
    };
    assert_eq!(summary(&with)["settles"], summary(&without)["settles"]);
    assert_eq!(summary(&with)["metrics"], summary(&without)["metrics"]);
}

#[test]
fn simulate_figure_has_every_panel_and_matches_the_csv() {
    let guard = scratch("fig");
    let out = guard.path().to_path_buf();
    let status = Command::new(env!("CARGO_BIN_EXE_vocesc"))
        .args([
            "simulate",
            model_path("mass_spring").to_str().unwrap(),
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    // Panels: x, x_dot, u_hat, Lyapunov rate; layout 44 px title + 4×260 + 62 px x axis.
    let (w, h, rgb) = decode(&out.join("figure.png"));
    assert_eq!((w, h), (1200, 44 + 4 * 260 + 62));
    for panel in 0..4 {
        let (top, bottom) = (44 + panel * 260, 44 + (panel + 1) * 260);
        let color = if panel == 3 {
            Style::Tertiary
        } else {
            Style::Primary
        };
        let n = count(&rgb, w, top, bottom, color.rgb());
        assert!(n > 200, "panel {panel}: {n} pixels of its curve");
        if panel < 3 {
            let n = count(&rgb, w, top, bottom, Style::Secondary.rgb());
            assert!(n > 200, "panel {panel}: {n} pixels of the averaged curve");
        }
    }

    // The plotted series span the same values as the CSV columns of the same run (the figure
    // uses the finer metric grid, so its extremes may exceed the CSV's by a sliver).
    let m = vocesc_core::Model::load(model_path("mass_spring")).unwrap();
    let run = vocesc_core::simulate(&m, &vocesc_core::RunOptions::from_model(&m)).unwrap();
    let fig = vocesc::figures::run_plot(&run);
    let trajectory = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let averaged = std::fs::read_to_string(out.join("averaged.csv")).unwrap();
    for (panel, col) in [(0, 1), (1, 2), (2, 3)] {
        for (series, csv) in [(0, &trajectory), (1, &averaged)] {
            let (plo, phi) = range(&fig.panels[panel].series[series].y);
            let (clo, chi) = column_range(csv, col);
            let span = chi - clo;
            assert!(span > 0.0);
            assert!(
                plo <= clo + 1e-9 && phi >= chi - 1e-9,
                "panel {panel} series {series}: plotted [{plo}, {phi}] must cover CSV [{clo}, {chi}]"
            );
            assert!(
                clo - plo <= 0.05 * span && phi - chi <= 0.05 * span,
                "panel {panel} series {series}: plotted [{plo}, {phi}] vs CSV [{clo}, {chi}]"
            );
        }
    }
}

#[test]
fn comparison_figure_shows_both_controllers() {
    let guard = scratch("cmpfig");
    let out = guard.path().to_path_buf();
    let status = Command::new(env!("CARGO_BIN_EXE_vocesc"))
        .args(["compare", model_path("compare_pendulum").to_str().unwrap()])
        .args(["--variant", "authors", "--t-end", "20", "--quiet", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let (w, h, rgb) = decode(&out.join("comparison.png"));
    assert_eq!((w, h), (1200, 44 + 2 * 260 + 62));
    for (panel, styles) in [
        (0, [Style::Primary, Style::Tertiary]),
        (1, [Style::Secondary, Style::Quaternary]),
    ] {
        for s in styles {
            let n = count(&rgb, w, 44 + panel * 260, 44 + (panel + 1) * 260, s.rgb());
            assert!(n > 100, "panel {panel} {s:?}: {n} pixels");
        }
    }
    for csv in ["proposed.csv", "baseline.csv"] {
        let text = std::fs::read_to_string(out.join(csv)).unwrap();
        let header = text.lines().next().unwrap();
        assert!(
            header.starts_with("t,theta,theta_dot") && header.ends_with("u_theta"),
            "{header}"
        );
    }
}
