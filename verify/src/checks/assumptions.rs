//! Check 5: assumptions A2 (f is quadratic in q̇: every third derivative in q̇ is identically
//! zero, decided by the normal form) and A3 (∇J vanishes only at q*, checked on a grid over a
//! box around the trajectory).

use vocesc_core::expr::Expr;

use super::{g, ranges, CheckResult, Context};
use crate::fields::nonsmooth_in;
use crate::normal::Poly;

/// Total grid points of the A3 check (split evenly over the coordinates J depends on).
pub const GRID_POINTS: usize = 40_000;

/// Run check 5.
pub fn check_assumptions(cx: &Context) -> CheckResult {
    let mut r = CheckResult::new(5, "assumptions", "assumptions A2 and A3");
    let model = cx.model;
    let n = model.n();
    let vel: Vec<String> = (0..n).map(|i| model.velocity(i)).collect();

    // A2: ∂³f_i/∂q̇_a∂q̇_b∂q̇_c ≡ 0 for all i and a ≤ b ≤ c.
    let mut nonzero = Vec::new();
    let mut undecided = 0usize;
    let mut undecided_why = Vec::new();
    let mut nonsmooth = false;
    for (i, f) in model.f.iter().enumerate() {
        nonsmooth |= vel.iter().any(|v| nonsmooth_in(f, v));
        for a in 0..n {
            let da = f.diff(&vel[a]);
            for b in a..n {
                let dab = da.diff(&vel[b]);
                for c in b..n {
                    let d: Expr = dab.diff(&vel[c]);
                    match Poly::from_expr(&d) {
                        Ok(p) if p.is_zero() => {}
                        Ok(_) => nonzero.push(format!(
                            "∂³f_{}/∂{}∂{}∂{} = {}",
                            i + 1,
                            vel[a],
                            vel[b],
                            vel[c],
                            d.simplify()
                        )),
                        Err(why) => {
                            undecided += 1;
                            undecided_why.push(format!(
                                "∂³f_{}/∂{}∂{}∂{} undecided ({why})",
                                i + 1,
                                vel[a],
                                vel[b],
                                vel[c]
                            ));
                        }
                    }
                }
            }
        }
    }
    let a2 = nonzero.is_empty() && undecided == 0;
    r.num(
        "a2_nonzero_third_derivatives",
        (nonzero.len() + undecided) as f64,
    );
    r.details.push(if a2 && nonsmooth {
        "A2 holds almost everywhere: the third derivatives in q̇ vanish only because \
         d|u|/du = sign(u) and d sign(u)/du = 0 were used away from the kinks of abs/sign"
            .to_string()
    } else if a2 {
        "A2 holds: every third derivative of f in q̇ is identically zero".to_string()
    } else {
        format!(
            "A2 fails: {}",
            nonzero
                .iter()
                .chain(&undecided_why)
                .cloned()
                .collect::<Vec<_>>()
                .join("; ")
        )
    });

    r.criterion(
        "a2",
        a2,
        if a2 {
            "A2: every third derivative of f in q̇ is identically zero".to_string()
        } else {
            format!(
                "A2: {} third derivatives of f in q̇ not identically zero ({undecided} undecided)",
                nonzero.len() + undecided
            )
        },
    );

    // A3 on a grid over the coordinates J depends on.
    let dep: Vec<usize> = (0..n)
        .filter(|&i| model.j.depends_on(&model.coordinates[i]))
        .collect();
    let (a3, a3_detail, spurious, gap) = check_a3(cx, &dep);
    r.num("a3_spurious_critical_cells", spurious as f64);
    r.num("a3_min_relative_rise", gap);
    r.criterion("a3", a3, a3_detail.clone());
    r.details.push(a3_detail);

    r.criterion =
        "A2: all third q̇-derivatives of f ≡ 0 (a.e. allowed); A3: ∇J ≠ 0 on the grid away from q*, \
         J > J* there"
            .into();
    if a2 && nonsmooth {
        r.note = Some(
            "f contains abs/sign of a velocity. The brackets and A2 were computed almost \
             everywhere (d|x| = sign x, d sign = 0), which ignores the kinks; whether the paper's \
             Taylor form holds is decided by check 2 (against the exact average, kinks split \
             exactly) and check 3 (against the loop), not by this one."
                .into(),
        );
    }
    r
}

/// (holds, detail, spurious cells, min relative rise of J above J* away from q*).
fn check_a3(cx: &Context, dep: &[usize]) -> (bool, String, usize, f64) {
    let model = cx.model;
    let n = model.n();
    if dep.is_empty() {
        return (false, "A3 fails: J does not depend on q".into(), 0, 0.0);
    }
    // Box: the full loop's q-range widened by 50% on each side, containing q*.
    let base_ranges = match &cx.base {
        Ok(run) => ranges(&run.full.output),
        Err(_) => model.initial_state().iter().map(|&v| (v, v)).collect(),
    };
    let mut q_star: Vec<f64> = model.initial.q.clone();
    let mut boxes = Vec::new();
    for &i in dep {
        let (mut lo, mut hi) = base_ranges[i];
        if let Some(q) = model.minimizer[i] {
            q_star[i] = q;
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let w = 0.5 * (hi - lo) + 0.5;
        boxes.push((lo - w, hi + w));
    }
    let per = ((GRID_POINTS as f64).powf(1.0 / dep.len() as f64).floor() as usize).max(3);
    let total = per.pow(dep.len() as u32);
    let mut plant = cx.plant.clone();
    let point = |idx: usize| -> Vec<f64> {
        let mut q = q_star.clone();
        let mut rest = idx;
        for (d, &i) in dep.iter().enumerate() {
            let k = rest % per;
            rest /= per;
            let (lo, hi) = boxes[d];
            q[i] = lo + (hi - lo) * k as f64 / (per - 1) as f64;
        }
        q
    };
    let spacing: Vec<f64> = boxes
        .iter()
        .map(|(lo, hi)| (hi - lo) / (per - 1) as f64)
        .collect();
    let j_star = plant.j(&q_star[..n]);
    let mut gv = vec![0.0; n];
    let mut signs: Vec<Vec<f64>> = Vec::with_capacity(total);
    let mut min_rise = f64::INFINITY;
    let mut below = 0usize;
    let mut j_scale = 0.0f64;
    let mut near = vec![false; total];
    for (idx, near_k) in near.iter_mut().enumerate() {
        let q = point(idx);
        plant.grad_j(&q, &mut gv);
        let jq = plant.j(&q);
        signs.push(dep.iter().map(|&i| gv[i]).collect());
        j_scale = j_scale.max((jq - j_star).abs());
        let close = dep
            .iter()
            .enumerate()
            .all(|(d, &i)| (q[i] - q_star[i]).abs() <= 1.01 * spacing[d]);
        *near_k = close;
        if !close {
            let rise = jq - j_star;
            if rise <= 0.0 {
                below += 1;
            }
            min_rise = min_rise.min(rise);
        }
    }
    // A cell is a candidate critical cell when every gradient component changes sign (or is
    // zero) across its corners; candidates away from q* are spurious critical points.
    let corners = 1usize << dep.len();
    let mut spurious = 0usize;
    let mut first_spurious = None;
    let cells_per = per - 1;
    for cell in 0..cells_per.pow(dep.len() as u32) {
        let mut base = 0usize;
        let mut rest = cell;
        let mut stride = 1usize;
        let mut strides = Vec::with_capacity(dep.len());
        for _ in dep {
            base += (rest % cells_per) * stride;
            rest /= cells_per;
            strides.push(stride);
            stride *= per;
        }
        let ids: Vec<usize> = (0..corners)
            .map(|c| {
                base + (0..dep.len())
                    .filter(|d| c >> d & 1 == 1)
                    .map(|d| strides[d])
                    .sum::<usize>()
            })
            .collect();
        let critical = (0..dep.len()).all(|d| {
            let lo = ids
                .iter()
                .map(|&k| signs[k][d])
                .fold(f64::INFINITY, f64::min);
            let hi = ids
                .iter()
                .map(|&k| signs[k][d])
                .fold(f64::NEG_INFINITY, f64::max);
            lo <= 0.0 && hi >= 0.0
        });
        if critical && !ids.iter().any(|&k| near[k]) {
            spurious += 1;
            first_spurious.get_or_insert(point(base));
        }
    }
    let rel_rise = if j_scale > 0.0 {
        min_rise / j_scale
    } else {
        0.0
    };
    let holds = spurious == 0 && below == 0;
    let coords: Vec<&str> = dep.iter().map(|&i| model.coordinates[i].as_str()).collect();
    let box_text = boxes
        .iter()
        .zip(&coords)
        .map(|((lo, hi), c)| format!("{c} ∈ [{}, {}]", g(*lo), g(*hi)))
        .collect::<Vec<_>>()
        .join(", ");
    let detail = if holds {
        format!(
            "A3 holds on a {per}^{} grid over {box_text}: ∇J changes sign only in the cells at \
             q*, and J − J* ≥ {} of its range elsewhere",
            dep.len(),
            g(rel_rise)
        )
    } else {
        format!(
            "A3 fails on a {per}^{} grid over {box_text}: {spurious} cells away from q* where \
             every ∇J component changes sign{}; {below} grid points away from q* with J ≤ J*",
            dep.len(),
            first_spurious
                .map(|q| format!(
                    " (first near q = [{}])",
                    q.iter().map(|v| g(*v)).collect::<Vec<_>>().join(", ")
                ))
                .unwrap_or_default()
        )
    };
    (holds, detail, spurious, rel_rise)
}
