//! Check 2: the closed-form averaged field against core's exact first-order average (quadrature
//! over the dither phase of the pulled-back field) at states along the simulated trajectory.

use vocesc_core::average::{AveragedField, QuadratureAverage};

use super::{g, CheckResult, Context, Verdict};

/// States sampled along the trajectory.
pub const POINTS: usize = 200;
/// Agreement required when the closed form is exact.
pub const TOL: f64 = 1e-9;

/// Run check 2.
pub fn check_closed_form(cx: &Context) -> CheckResult {
    let mut r = CheckResult::new(
        2,
        "closed_form",
        "closed-form average vs numerical (quadrature) average",
    );
    let model = cx.model;
    let run = match &cx.base {
        Ok(run) => run,
        Err(e) => return r.failed(format!("no trajectory to sample: {e}")),
    };
    let traj = &run.full.output;
    let dim = traj.dim;
    let names = model.state_names();
    let mut quad = match QuadratureAverage::new(model, cx.options.average_nodes) {
        Ok(q) => q,
        Err(e) => return r.failed(format!("no quadrature average: {e}")),
    };
    let mut closed = cx.closed.clone();
    let step = (traj.len() / POINTS).max(1);
    let rows: Vec<usize> = (0..traj.len()).step_by(step).collect();
    let mut a = vec![0.0; dim];
    let mut b = vec![0.0; dim];
    let mut fields = Vec::with_capacity(rows.len());
    for &k in &rows {
        let x = traj.row(k);
        closed.field(x, &mut a);
        quad.field(x, &mut b);
        fields.push((a.clone(), b.clone()));
    }
    let scale = fields
        .iter()
        .flat_map(|(_, b)| b.iter().map(|v| v.abs()))
        .fold(0.0, f64::max);
    // Worst point: relative to the quadrature field's size there (floored at 1e-9 of its
    // largest size along the trajectory, for points near an equilibrium).
    let mut worst = (0.0f64, 0usize, 0usize);
    let mut worst_abs = 0.0f64;
    for (p, (a, b)) in fields.iter().enumerate() {
        let norm = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let denom = norm.max(1e-9 * scale).max(f64::MIN_POSITIVE);
        for i in 0..dim {
            let d = (a[i] - b[i]).abs();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            worst_abs = worst_abs.max(d);
            if d / denom > worst.0 {
                worst = (d / denom, p, i);
            }
        }
    }
    let (err, p, i) = worst;
    r.num("max_rel_diff", err);
    r.num("max_abs_diff", worst_abs);
    let k = rows[p];
    r.details.push(format!(
        "{} states of the full loop (every {step}th output sample); quadrature M = {}",
        rows.len(),
        cx.options.average_nodes
    ));
    r.details.push(format!(
        "largest difference at t = {} s, component {}: closed form {}, quadrature {} \
         (relative {}); state [{}]",
        g(traj.t[k]),
        names[i],
        g(fields[p].0[i]),
        g(fields[p].1[i]),
        g(err),
        traj.row(k)
            .iter()
            .map(|v| g(*v))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    r.criterion = format!("relative difference ≤ {}", g(TOL));
    r.verdict = if err <= TOL {
        Verdict::Pass
    } else {
        Verdict::Fail
    };
    if r.verdict == Verdict::Fail {
        r.note = Some(if cx.derivation.almost_everywhere {
            "The closed form was derived with d|u| = sign(u)·u' and d sign = 0, which holds only \
             away from the kinks; the dither moves the state across a kink, so the Taylor series \
             behind the closed form does not converge to the phase average there. The quadrature \
             average is the exact first-order average; trust it (and check 3), not the closed form."
                .into()
        } else if cx.derivation.truncated() {
            "The bracket series did not vanish within the maximum order, so the closed form is a \
             truncation of the phase average."
                .into()
        } else {
            "The closed form and the exact first-order average disagree although the series \
             vanished; this points to a defect."
                .into()
        });
    }
    r
}
