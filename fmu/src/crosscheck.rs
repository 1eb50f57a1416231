//! The FMI cross-check entries of both FMUs of a model file (`MODEL.fmu`, `_in.csv`, `_ref.csv`,
//! `_ref.opt`, `ReadMe.md` under `fmus/2.0/cs/linux64/vocesc/VERSION/MODEL/`), from one
//! in-process run of the closed loop, so each FMU run alone with its inputs reproduces its part.
//! The layout, grid and CSV rules: docs/fmu.md.

use std::path::{Path, PathBuf};

use vocesc_core::{ClosedLoop, Model, RunOptions};

use crate::error::Error;
use crate::package::{fmu_files, io_err, model_identifier, stem, write_fmu};
use crate::variables::{plant, Kind};

/// Largest CSV a cross-check entry may hold (the rules: "must not be larger than 1 Megabyte").
pub const MAX_CSV_BYTES: usize = 1_000_000;

/// What [`write_cross_check`] wrote: one folder per FMU.
#[derive(Debug)]
pub struct CrossCheck {
    /// The ESC FMU's folder.
    pub esc: PathBuf,
    /// The plant FMU's folder.
    pub plant: PathBuf,
}

/// One FMU's signals on the run's grid: column names and rows (time first).
struct Signals {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Signals {
    /// The CSV of every `stride`-th row (and the last), per Appendix B of the rules.
    fn csv(&self, stride: usize) -> String {
        let mut s = String::from("\"time\"");
        for n in &self.names {
            s.push_str(&format!(",\"{n}\""));
        }
        s.push('\n');
        let last = self.rows.len() - 1;
        for (k, row) in self.rows.iter().enumerate() {
            if k % stride != 0 && k != last {
                continue;
            }
            // Time exactly (StopTime must match it), values to ten digits.
            s.push_str(&format!("{:?}", row[0]));
            for v in &row[1..] {
                s.push_str(&format!(",{v:.9e}"));
            }
            s.push('\n');
        }
        s
    }
}

/// The folder of one FMU in the cross-check layout.
pub fn entry_dir(dir: &Path, model_identifier: &str) -> PathBuf {
    dir.join("fmus")
        .join("2.0")
        .join("cs")
        .join("linux64")
        .join("vocesc")
        .join(env!("CARGO_PKG_VERSION"))
        .join(model_identifier)
}

/// Write both FMUs of `model_path` (packaged with `library`) and their reference files into
/// the cross-check layout under `dir`, over the model's t_end or over `t_end` seconds (a plant
/// that is stable only under the controller, like the flapper's height, drifts when replayed
/// alone from sampled inputs, so its entry is best kept short).
pub fn write_cross_check(
    model_path: &Path,
    library: &Path,
    dir: &Path,
    t_end: Option<f64>,
) -> Result<CrossCheck, Error> {
    let text = std::fs::read_to_string(model_path).map_err(io_err(model_path))?;
    let stem = stem(model_path);
    let model = Model::parse(&text, &model_path.display().to_string(), &stem)?;
    let lib = std::fs::read(library).map_err(io_err(library))?;
    let reference_failed = |message: String| Error::Reference {
        model: model.file.clone(),
        message,
    };

    // The run: the model's settings with t_end on the metric grid, so that the grid starts at 0.
    let mut options = RunOptions::from_model(&model);
    if let Some(t) = t_end {
        if !(t.is_finite() && t > 0.0) {
            return Err(reference_failed(format!(
                "the cross-check's end time must be positive and finite, not {t}"
            )));
        }
        options.t_end = t;
    }
    let h = options.period() / vocesc_core::metrics::METRIC_SAMPLES_PER_PERIOD as f64;
    // floor, not round: StopTime never beyond the model's t_end (a t_end on the grid stays).
    let steps = (options.t_end / h * (1.0 + 1e-12)).floor().max(1.0);
    options.t_end = steps * h;
    let run =
        vocesc_core::simulate(&model, &options).map_err(|f| reference_failed(f.to_string()))?;
    let fine = &run.full.fine;
    let n = model.n();
    if fine.dim != 2 * n + 1 || fine.t.len() != steps as usize + 1 {
        return Err(reference_failed(format!(
            "the metric grid holds {} samples of dimension {}, expected {} of dimension {}",
            fine.t.len(),
            fine.dim,
            steps as usize + 1,
            2 * n + 1
        )));
    }
    let mut cl = ClosedLoop::new(&model)?;
    let mut esc_in = Signals {
        names: vec!["J".into()],
        rows: Vec::new(),
    };
    let u_names: Vec<String> = (1..=n).map(|i| format!("u[{i}]")).collect();
    let mut esc_out = Signals {
        names: u_names.iter().cloned().chain(["u_hat".into()]).collect(),
        rows: Vec::new(),
    };
    let mut plant_in = Signals {
        names: u_names,
        rows: Vec::new(),
    };
    let mut plant_out = Signals {
        names: model
            .coordinates
            .iter()
            .cloned()
            .chain((0..n).map(|i| model.velocity(i)))
            .chain(["J".into()])
            .collect(),
        rows: Vec::new(),
    };
    let mut u = vec![0.0; n];
    for k in 0..fine.t.len() {
        let t = k as f64 * h;
        let x = &fine.x[k * fine.dim..(k + 1) * fine.dim];
        if x.iter().any(|v| !v.is_finite()) {
            return Err(reference_failed(format!(
                "the run is not finite at t = {t}"
            )));
        }
        cl.control(t, x, &mut u);
        let j = cl.plant_mut().j(&x[..n]);
        esc_in.rows.push(vec![t, j]);
        esc_out.rows.push(
            [t].into_iter()
                .chain(u.iter().copied())
                .chain([x[2 * n]])
                .collect(),
        );
        plant_in
            .rows
            .push([t].into_iter().chain(u.iter().copied()).collect());
        plant_out.rows.push(
            [t].into_iter()
                .chain(x[..2 * n].iter().copied())
                .chain([j])
                .collect(),
        );
    }

    let mut written = Vec::new();
    for (kind, input, output) in [
        (Kind::Esc, &esc_in, &esc_out),
        (Kind::Plant, &plant_in, &plant_out),
    ] {
        let id = model_identifier(&stem, kind);
        let folder = entry_dir(dir, &id);
        std::fs::create_dir_all(&folder).map_err(io_err(&folder))?;
        let files = fmu_files(kind, &model, &text, &stem)?;
        write_fmu(&files, &lib, &folder.join(format!("{id}.fmu")))?;
        // Thin both files alike until the larger one fits, with 5 % to spare.
        // Start from the stride the full-grid sizes call for (one pass each), so a long run is
        // not re-formatted once per stride tried.
        let limit = MAX_CSV_BYTES * 95 / 100;
        let full = input.csv(1).len().max(output.csv(1).len());
        let mut stride = full.div_ceil(limit).max(1);
        let (in_csv, ref_csv) = loop {
            let (a, b) = (input.csv(stride), output.csv(stride));
            if a.len().max(b.len()) <= limit {
                break (a, b);
            }
            stride += 1;
        };
        let write = |name: String, body: &str| {
            let p = folder.join(name);
            std::fs::write(&p, body).map_err(io_err(&p))
        };
        write(format!("{id}_in.csv"), &in_csv)?;
        write(format!("{id}_ref.csv"), &ref_csv)?;
        let spacing = h * stride as f64;
        write(
            format!("{id}_ref.opt"),
            &format!(
                "StartTime, 0.0\nStopTime, {:?}\nStepSize, {h:?}\nRelTol, {:?}\nOutputIntervalLength, {spacing:?}\n",
                options.t_end,
                plant::DEFAULT_RTOL
            ),
        )?;
        write(
            "ReadMe.md".into(),
            &readme(
                &model,
                &id,
                kind,
                h,
                stride,
                options.t_end,
                options.integrator_name(),
            ),
        )?;
        written.push(folder);
    }
    Ok(CrossCheck {
        esc: written[0].clone(),
        plant: written[1].clone(),
    })
}

/// The entry's ReadMe: what the FMU is and where its reference came from.
fn readme(
    model: &Model,
    id: &str,
    kind: Kind,
    h: f64,
    stride: usize,
    t_end: f64,
    integrator: &str,
) -> String {
    let (what, inputs, outputs) = match kind {
        Kind::Esc => (
            "the extremum-seeking controller u = c*u_hat + a*omega*cos(omega*t), du_hat/dt = k*J*omega*cos(omega*t) (Elgohary & Eisa 2025, eq. 3)",
            "J",
            "u[i], u_hat",
        ),
        Kind::Plant => (
            "the plant q'' = f(q, q') + u of the model file with the objective J(q)",
            "u[i]",
            "the coordinates, their velocities and J",
        ),
    };
    format!(
        "# {id}\n\n\
         Exported by vocesc {version} (FMI 2.0 co-simulation, linux64; the binary needs glibc 2.28 or newer).\n\n\
         `{id}.fmu` is {what}, for the model `{name}` ({description}).\n\n\
         ## Reference\n\n\
         `{id}_in.csv` ({inputs}) and `{id}_ref.csv` ({outputs}) come from one in-process run of \
         the closed loop of both FMUs' equations (vocesc's simulator, {integrator}, the model file's \
         settings), from 0 to {t_end:?} s, sampled every {spacing:?} s ({stride} x T/128, T the \
         dither period; thinned so that each CSV stays under 1 MB). Run alone with the inputs of \
         `{id}_in.csv`, linearly interpolated, the FMU reproduces its part of that loop; \
         `{id}_ref.opt` gives the communication step T/128 = {h:?} s.\n\n\
         ## Contact\n\n\
         Issues of the vocesc repository.\n",
        version = env!("CARGO_PKG_VERSION"),
        name = model.name,
        description = model.description,
        spacing = h * stride as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_follows_the_rules_appendix() {
        let s = Signals {
            names: vec!["u[1]".into()],
            rows: (0..5).map(|k| vec![k as f64 * 0.5, -1.5e-3]).collect(),
        };
        let csv = s.csv(2);
        // Quoted names, time first; rows 0, 2, 4 (every second, and the last).
        assert_eq!(
            csv,
            "\"time\",\"u[1]\"\n0.0,-1.500000000e-3\n1.0,-1.500000000e-3\n2.0,-1.500000000e-3\n"
        );
        // The last row is kept even off the stride.
        assert!(s.csv(3).ends_with("2.0,-1.500000000e-3\n"));
        assert_eq!(s.csv(3).lines().count(), 1 + 3);
    }

    #[test]
    fn layout_is_the_rules_directory_structure() {
        let d = entry_dir(Path::new("/x"), "m_esc");
        let want = format!(
            "/x/fmus/2.0/cs/linux64/vocesc/{}/m_esc",
            env!("CARGO_PKG_VERSION")
        );
        assert_eq!(d, PathBuf::from(want));
    }
}
