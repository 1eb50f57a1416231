//! Comparison runs (paper Section III.C): the proposed ESC against the model's baseline, each on
//! its own dither period, with the same plant, objective and horizon.

use crate::baseline::{BaselineLoop, BaselineSpec};
use crate::error::{Error, Result};
use crate::esc::{ClosedLoop, Controlled};
use crate::integrate::{IntegrateError, Trajectory};
use crate::metrics::{controller_metrics, ControllerMetrics};
use crate::model::Model;
use crate::simulate::{metric_times, output_times, run_sampled, simulate, with_omega, RunOptions};

/// One controller's run in a comparison.
#[derive(Clone, Debug)]
pub struct ControllerRun {
    /// "proposed ESC" or the baseline's name.
    pub label: String,
    /// Short label for files and tables.
    pub short: String,
    /// State component names.
    pub names: Vec<String>,
    /// At the output samples.
    pub output: Trajectory,
    /// The output samples with the force on each coordinate appended (`u_<q>` columns), for CSV.
    pub table: (Vec<String>, Trajectory),
    /// On the controller's own metric grid (T/128).
    pub fine: Trajectory,
    /// Its dither period.
    pub period: f64,
    /// Metrics.
    pub metrics: ControllerMetrics,
    /// Wall time of the integration (s).
    pub seconds: f64,
    /// Why the run stopped early (divergence and its time), if it did; the trajectories and
    /// metrics then cover what was computed.
    pub failure: Option<ControllerFailure>,
}

/// A controller's run that stopped early; prints as `<short> diverged: <error>`.
#[derive(Clone, Debug, thiserror::Error)]
#[error("{controller} diverged: {error}")]
pub struct ControllerFailure {
    /// The controller's short label ([`ControllerRun::short`]).
    pub controller: String,
    /// Why and when the integrator stopped (it also holds the samples computed before).
    pub error: IntegrateError,
}

/// A completed comparison.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// The model.
    pub model: Model,
    /// Settings of the proposed ESC's run (the baseline uses its own ω).
    pub options: RunOptions,
    /// The proposed ESC.
    pub proposed: ControllerRun,
    /// The baseline.
    pub baseline: ControllerRun,
    /// Which baseline.
    pub spec: BaselineSpec,
}

/// Run the proposed ESC and the model's `[baseline]`.
pub fn compare(model: &Model, options: &RunOptions) -> Result<Comparison> {
    let spec = model.baseline.clone().ok_or_else(|| Error::NoBaseline {
        file: model.file.clone(),
    })?;
    // The controller metrics below read the whole stored metric grid of both runs.
    options.validate_stored_grid()?;
    let run = simulate(model, options).map_err(|f| f.into_error())?;
    let n = model.n();
    let mut sys = ClosedLoop::new(&run.model)?;
    let metrics = controller_metrics(
        &run.full.fine,
        n,
        &model.initial.q,
        &model.minimizer,
        &mut |t, x, u| sys.force(t, x, u),
    );
    let table = with_forces(model, model.state_names(), &run.full.output, &mut sys);
    let proposed = ControllerRun {
        label: "proposed ESC (Elgohary & Eisa 2025)".into(),
        short: "proposed".into(),
        names: model.state_names(),
        table,
        output: run.full.output,
        fine: run.full.fine,
        period: options.period(),
        metrics,
        seconds: run.full.seconds,
        failure: None,
    };

    // The baseline on its own dither period, with the same integrator rule (steps per period).
    let b_opts = RunOptions {
        omega: spec.omega(),
        ..options.clone()
    };
    let b_model = with_omega(model, spec.omega());
    let mut sys = BaselineLoop::new(&spec, &b_model)?;
    let x0 = spec.initial_state();
    let out_t = output_times(options.t_end, options.samples);
    let fine_t = metric_times(options.t_end, b_opts.period());
    // A baseline that blows up is a result, not an error: keep what it computed.
    let (sampled, stopped) =
        run_sampled(&mut sys, &x0, &out_t, &fine_t, &b_opts.integrator_options()).into_parts();
    let failure = stopped.map(|error| ControllerFailure {
        controller: spec.short().into(),
        error,
    });
    let q0 = &x0[..n];
    let metrics = controller_metrics(&sampled.fine, n, q0, &model.minimizer, &mut |t, x, u| {
        sys.force(t, x, u)
    });
    let table = with_forces(model, spec.state_names(model), &sampled.output, &mut sys);
    let baseline = ControllerRun {
        label: format!("{} [{} variant]", spec.name(), spec.variant().name()),
        short: spec.short().into(),
        names: spec.state_names(model),
        table,
        output: sampled.output,
        fine: sampled.fine,
        period: b_opts.period(),
        metrics,
        seconds: sampled.seconds,
        failure,
    };
    Ok(Comparison {
        model: model.clone(),
        options: options.clone(),
        proposed,
        baseline,
        spec,
    })
}

/// Append the force u on each coordinate to every output sample.
fn with_forces(
    model: &Model,
    mut names: Vec<String>,
    output: &Trajectory,
    sys: &mut dyn Controlled,
) -> (Vec<String>, Trajectory) {
    let n = model.n();
    names.extend(model.coordinates.iter().map(|q| format!("u_{q}")));
    let mut table = Trajectory {
        dim: output.dim + n,
        t: output.t.clone(),
        x: Vec::with_capacity(output.t.len() * (output.dim + n)),
    };
    let mut u = vec![0.0; n];
    for k in 0..output.len() {
        let x = output.row(k);
        sys.force(output.t[k], x, &mut u);
        table.x.extend_from_slice(x);
        table.x.extend_from_slice(&u);
    }
    (names, table)
}
