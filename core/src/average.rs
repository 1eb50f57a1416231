//! Averaged systems of the closed loop, behind one interface ([`AveragedField`]).
//!
//! The one idea: the exact first-order VOC average is the mean of f(q, q̇ + A·sin θ) over the
//! dither phase θ, taken by Gauss–Chebyshev quadrature in s = sin θ (split exactly at kinks, and
//! adaptive where f is steep). docs/numerics.md gives the derivation and the error of each rule.

use crate::error::Result;
use crate::esc::EscLaw;
use crate::integrate::OdeSystem;
use crate::model::Model;
use crate::plant::Plant;
pub use crate::quadrature::Estimate;
use crate::quadrature::{gauss_kronrod, KinkFinder};

/// After a phase mean over the budget inside an integration, this many further calls take
/// Gauss–Chebyshev without searching (the search would cost the budget again), then one retries.
pub const RETRY_AFTER: u64 = 1024;

/// Default number of Gauss–Chebyshev nodes M.
pub const DEFAULT_NODES: usize = crate::model::DEFAULT_AVERAGE_NODES;

/// Phases at which each kink argument is sampled to find its sign changes.
pub const KINK_SAMPLES: usize = crate::quadrature::KINK_SAMPLES;

/// The nodes x_j and weights w_j of n-point Gauss–Legendre quadrature on [−1, 1] (exact for
/// polynomials of degree ≤ 2n − 1), by Newton's method on the Legendre polynomial P_n.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let n = n.max(1);
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        // Tricomi's initial guess for the i-th largest root.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        x[i] = -z;
        x[n - 1 - i] = z;
        w[i] = wi;
        w[n - 1 - i] = wi;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    (x, w)
}

/// The nodes s_j = sin θ of M-node Gauss–Chebyshev quadrature (all weights 1/M); for odd M the
/// middle node is exactly 0 (its cosine of π/2 rounds to 6e-17).
pub fn chebyshev_nodes(m: usize) -> Vec<f64> {
    (1..=m)
        .map(|j| {
            if 2 * j - 1 == m {
                0.0
            } else {
                ((2 * j - 1) as f64 * std::f64::consts::PI / (2 * m) as f64).cos()
            }
        })
        .collect()
}

/// ⟨g(sin θ)⟩ over θ uniform on [0, 2π), by M-node Gauss–Chebyshev quadrature.
pub fn phase_mean(m: usize, mut g: impl FnMut(f64) -> f64) -> f64 {
    let nodes = chebyshev_nodes(m.max(1));
    nodes.iter().map(|&s| g(s)).sum::<f64>() / nodes.len() as f64
}

/// A time-invariant averaged vector field x̄' = F̄(x̄) on the loop's state (q̄, q̄̇, ū).
///
/// Core implements the exact first-order average; the verify tool plugs in the paper's closed
/// form through the same trait.
pub trait AveragedField {
    /// A short description for reports ("Gauss–Chebyshev quadrature, M = 32").
    fn describe(&self) -> String;
    /// State dimension 2n + 1.
    fn dim(&self) -> usize;
    /// Evaluate F̄(x) into dx.
    fn field(&mut self, x: &[f64], dx: &mut [f64]);
    /// Whether the field is only piecewise smooth (a jump or a kink in the state, e.g. a closed
    /// form with sign(q̇), or an exact average with asin/√ at |q̇| = A): the simulator then
    /// integrates it with fixed steps, which cannot stall where an adaptive method would.
    fn piecewise_smooth(&self) -> bool {
        false
    }
    /// After an integration: what the field could not resolve within its budget, if anything
    /// (the simulator appends it to the run's description of the averaged system).
    fn resolution_note(&self) -> Option<String> {
        None
    }
}

/// Adapter: an averaged field as an (autonomous) ODE for the integrators.
pub struct Autonomous<'a, F: AveragedField + ?Sized>(pub &'a mut F);

impl<F: AveragedField + ?Sized> OdeSystem for Autonomous<'_, F> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) {
        self.0.field(x, dx)
    }
}

/// Most Gauss–Chebyshev nodes evaluated one at a time rather than in one batched tape pass.
const SERIAL_NODES: usize = 2;

/// Most Gauss–Chebyshev nodes for which the whole averaged field is one tape
/// ([`QuadratureAverage::fused`]).
const FUSED_NODES: usize = 4;

/// Name of û among the fused field's inputs: not an identifier, so no model name can clash.
const U_HAT_INPUT: &str = "#u_hat";

/// The exact first-order average of the closed loop, by quadrature over one dither phase.
#[derive(Clone, Debug)]
pub struct QuadratureAverage {
    n: usize,
    plant: Plant,
    law: EscLaw,
    nodes: Vec<f64>,
    inputs: Vec<f64>,
    f_out: Vec<f64>,
    g_out: Vec<f64>,
    /// Batched tape input (2n rows of one value per node) and output (n rows) of `mean_f`.
    batch_in: Vec<f64>,
    batch_out: Vec<f64>,
    /// Gauss–Legendre rule per arc, when f has kinks on the dither path.
    arcs: Option<ArcRule>,
    /// Adaptive Gauss–Kronrod over the arcs, when f is not a polynomial in the velocities away
    /// from its kinks (a steep smooth term such as tanh(50·v)).
    adaptive: bool,
    finder: KinkFinder,
    breaks: Vec<f64>,
    slopes: Vec<f64>,
    /// Whether the last break search was resolved within its budget.
    kinks_resolved: bool,
    /// Phase means taken inside an integration ([`QuadratureAverage::mean_f`]) and those of them
    /// over the budget ([`crate::quadrature::FIELD_KINK_BUDGET`], [`crate::quadrature::FIELD_ARCS`]),
    /// which fell back to Gauss–Chebyshev.
    calls: u64,
    over_budget: u64,
    /// After a mean over the budget, the next [`RETRY_AFTER`] calls go straight to
    /// Gauss–Chebyshev (the search itself costs the budget): until this call number.
    skip_until: u64,
    /// Whether some kink argument is not monotone along the dither path (its average can have
    /// kinks in the state as dense as its sign changes).
    dense: bool,
    /// The whole field (q̇, ⟨f⟩ + C·û, −(k/2)·∇J·A) as one tape over (q, q̇, û), where the mean
    /// is plain Gauss–Chebyshev on at most [`FUSED_NODES`] nodes: the same operations in the
    /// same order as the node loop and [`QuadratureAverage::assemble`], so the same bits, in one
    /// call ([`fused_field`]).
    fused: Option<crate::expr::Tape>,
}

/// Quadrature split at the kinks: Gauss–Legendre on each arc between sign changes.
#[derive(Clone, Debug)]
struct ArcRule {
    x: Vec<f64>,
    w: Vec<f64>,
}

impl QuadratureAverage {
    /// The average for `model` with `m` quadrature nodes.
    pub fn new(model: &Model, m: usize) -> Result<Self> {
        Ok(QuadratureAverage::from_parts(
            Plant::new(model)?,
            EscLaw::from_model(model)?,
            m,
        ))
    }

    /// The average of a plant under a law, with `m` quadrature nodes.
    /// With kinks of f on the dither path ([`Plant::kink_count`] > 0) the phase is split at them
    /// (module doc); otherwise `m`-node Gauss–Chebyshev, or fewer nodes when f is a polynomial
    /// of degree d < 2m in the velocities: ⌊d/2⌋ + 1, the fewest that are exact for it.
    pub fn from_parts(plant: Plant, law: EscLaw, m: usize) -> Self {
        let n = plant.n();
        let kinks = plant.kink_count();
        let plant_breaks = kinks + plant.soft_kink_count();
        let dense = plant.break_monotone()[..kinks].iter().any(|m| !m);
        let dithered = law.a().iter().any(|&a| a != 0.0);
        let asked = m.max(1);
        let degree = plant.velocity_degree();
        let polynomial = degree.is_some_and(|d| (d as usize) < 2 * asked);
        // M-node Gauss–Chebyshev is exact for polynomials in sin θ of degree ≤ 2M − 1, so f of
        // degree d in the velocities needs only ⌊d/2⌋ + 1 of the M nodes (one for a linear f):
        // the same mean to rounding, at a fraction of the evaluations.
        let used = match degree {
            Some(d) if polynomial && kinks == 0 => (d as usize / 2 + 1).min(asked),
            _ => asked,
        };
        let nodes = chebyshev_nodes(used);
        let adaptive = dithered && (plant.soft_kink_count() > 0 || (kinks == 0 && !polynomial));
        let arcs = (kinks > 0 && dithered && !adaptive).then(|| {
            let (x, w) = gauss_legendre((m / 2).max(8));
            ArcRule { x, w }
        });
        let fused = (!adaptive && arcs.is_none() && nodes.len() <= FUSED_NODES)
            .then(|| fused_field(&plant, &law, &nodes))
            .flatten();
        QuadratureAverage {
            fused,
            n,
            plant,
            law,
            batch_in: vec![0.0; 2 * n * nodes.len()],
            batch_out: vec![0.0; n * nodes.len()],
            nodes,
            inputs: vec![0.0; 2 * n],
            f_out: vec![0.0; n],
            g_out: vec![0.0; n],
            arcs,
            adaptive,
            finder: KinkFinder::default(),
            breaks: Vec::new(),
            slopes: vec![0.0; n * (plant_breaks)],
            kinks_resolved: true,
            calls: 0,
            over_budget: 0,
            skip_until: 0,
            dense: dense && dithered,
        }
    }

    /// Whether the phase is split at kinks of f (module doc) rather than Gauss–Chebyshev.
    pub fn splits_at_kinks(&self) -> bool {
        self.arcs.is_some()
    }

    /// Whether the mean is taken by the adaptive, error-controlled rule (module doc): f is not a
    /// polynomial in the velocities away from its kinks.
    pub fn is_adaptive(&self) -> bool {
        self.adaptive
    }

    /// Set the dithered velocities q̇ + A·s in `inputs`.
    fn dither_inputs(inputs: &mut [f64], n: usize, q_dot: &[f64], a: &[f64], s: f64) {
        for ((v, qd), a) in inputs[n..].iter_mut().zip(q_dot).zip(a) {
            *v = qd + a * s;
        }
    }

    /// ⟨f(q, q̇ + A sin θ)⟩_θ at (q, q̇), written into `out` (len n).
    ///
    /// This is the mean an integration of the averaged system takes at every right-hand side:
    /// where the kinks are too dense for [`crate::quadrature::FIELD_KINK_BUDGET`] evaluations or
    /// [`crate::quadrature::FIELD_ARCS`] arcs, it falls back to Gauss–Chebyshev and counts the
    /// call ([`QuadratureAverage::over_budget`]), and so do the next [`RETRY_AFTER`] calls without
    /// searching; [`QuadratureAverage::mean_f_with_error`] has no such limit.
    pub fn mean_f(&mut self, q: &[f64], q_dot: &[f64], out: &mut [f64]) {
        use crate::quadrature::{FIELD_ARCS, FIELD_KINK_BUDGET};
        self.calls += 1;
        if self.adaptive || self.arcs.is_some() {
            let n = self.n;
            if self.calls <= self.skip_until {
                self.over_budget += 1;
                self.mean_f_chebyshev(q, q_dot, out);
                return;
            }
            self.inputs[..n].copy_from_slice(q);
            self.find_breaks(q_dot, FIELD_KINK_BUDGET);
            if !self.kinks_resolved || self.breaks.len() > FIELD_ARCS + 1 {
                self.over_budget += 1;
                self.skip_until = self.calls + RETRY_AFTER;
                self.mean_f_chebyshev(q, q_dot, out);
            } else if self.adaptive {
                self.kronrod_on_breaks(q_dot, out);
            } else {
                self.split_on_breaks(q_dot, out);
            }
            return;
        }
        self.mean_f_chebyshev(q, q_dot, out);
    }

    /// Phase means taken by [`QuadratureAverage::mean_f`] over its budget (they fell back to
    /// Gauss–Chebyshev), and all of them.
    pub fn over_budget(&self) -> (u64, u64) {
        (self.over_budget, self.calls)
    }

    /// ⟨f(q, q̇ + A sin θ)⟩_θ at (q, q̇) into `out`, with its error estimate: the same value as
    /// [`QuadratureAverage::mean_f`]. The estimate is a rounding bound for the Gauss–Chebyshev
    /// rule (exact for f polynomial of degree ≤ 2M − 1 in the velocities), the adaptive rule's own
    /// for the adaptive rule, and, for the fixed kink-split rule, its difference from the
    /// adaptive rule on the same arcs plus that rule's estimate; ∞ when the kinks could not all
    /// be located within the budget.
    pub fn mean_f_with_error(&mut self, q: &[f64], q_dot: &[f64], out: &mut [f64]) -> Estimate {
        if self.adaptive {
            return self.mean_f_adaptive(q, q_dot, out);
        }
        if self.arcs.is_some() {
            self.inputs[..self.n].copy_from_slice(q);
            self.find_breaks(q_dot, crate::quadrature::KINK_BUDGET);
            self.split_on_breaks(q_dot, out);
            let mut check = vec![0.0; self.n];
            let mut est = self.kronrod_on_breaks(q_dot, &mut check);
            let diff = out
                .iter()
                .zip(&check)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            est.error += diff;
            est.resolved = est.error <= est.tolerance;
            if !self.kinks_resolved {
                est.error = f64::INFINITY;
                est.resolved = false;
            }
            return est;
        }
        self.mean_f_chebyshev(q, q_dot, out);
        let m = self.nodes.len();
        let worst = self
            .batch_out
            .chunks_exact(m)
            .map(|row| row.iter().map(|v| v.abs()).sum::<f64>() / m as f64)
            .fold(0.0, f64::max);
        Estimate::rounding(2.0 * m as f64 * f64::EPSILON * worst)
    }

    /// [`QuadratureAverage::field`] with the error estimate of its ⟨f⟩ ([`Self::mean_f_with_error`]).
    pub fn field_with_error(&mut self, x: &[f64], dx: &mut [f64]) -> Estimate {
        let n = self.n;
        let mut mean = std::mem::take(&mut self.g_out);
        let est = self.mean_f_with_error(&x[..n], &x[n..2 * n], &mut mean);
        self.assemble(x, mean, dx);
        est
    }

    /// Find the breaks (kinks and soft kinks of f on the dither path) at (q, q̇) into
    /// `self.breaks`, with −π/2 and π/2, sorted. `self.inputs[..n]` must hold q.
    fn find_breaks(&mut self, q_dot: &[f64], budget: usize) {
        use std::f64::consts::FRAC_PI_2;
        let n = self.n;
        let a = self.law.a();
        let count = self.plant.kink_count() + self.plant.soft_kink_count();
        let inputs = std::cell::RefCell::new(&mut self.inputs);
        let plant = std::cell::RefCell::new(&mut self.plant);
        let slopes = &mut self.slopes;
        self.breaks.clear();
        self.breaks.push(-FRAC_PI_2);
        let monotone = plant.borrow().break_monotone().to_vec();
        self.kinks_resolved = self.finder.find(
            budget,
            &monotone,
            &mut |phi, out| {
                let mut x = inputs.borrow_mut();
                Self::dither_inputs(&mut x[..], n, q_dot, a, phi.sin());
                plant.borrow_mut().breaks(&x[..], out);
            },
            &mut |phi, out| {
                let mut x = inputs.borrow_mut();
                Self::dither_inputs(&mut x[..], n, q_dot, a, phi.sin());
                plant.borrow_mut().break_slopes(&x[..], slopes);
                let c = phi.cos();
                for k in 0..count {
                    out[k] = c * (0..n).map(|i| a[i] * slopes[k * n + i]).sum::<f64>();
                }
            },
            &mut self.breaks,
        );
        self.breaks.push(FRAC_PI_2);
        self.breaks.sort_by(f64::total_cmp);
    }

    /// Adaptive Gauss–Kronrod over the arcs of `self.breaks` (module doc), into `out`.
    fn kronrod_on_breaks(&mut self, q_dot: &[f64], out: &mut [f64]) -> Estimate {
        use std::f64::consts::PI;
        let n = self.n;
        let a = self.law.a();
        let (inputs, plant) = (&mut self.inputs, &mut self.plant);
        let mut est = gauss_kronrod(
            &self.breaks,
            n,
            |phi, o| {
                Self::dither_inputs(inputs, n, q_dot, a, phi.sin());
                plant.f(inputs, o);
            },
            out,
        );
        out.iter_mut().for_each(|o| *o /= PI);
        est.error /= PI;
        est.tolerance /= PI;
        est
    }

    /// The adaptive, error-controlled mean (module doc).
    fn mean_f_adaptive(&mut self, q: &[f64], q_dot: &[f64], out: &mut [f64]) -> Estimate {
        let n = self.n;
        self.inputs[..n].copy_from_slice(q);
        self.find_breaks(q_dot, crate::quadrature::KINK_BUDGET);
        let mut est = self.kronrod_on_breaks(q_dot, out);
        if !self.kinks_resolved {
            est.error = f64::INFINITY;
            est.resolved = false;
        }
        est
    }

    /// The Gauss–Chebyshev mean (module doc).
    fn mean_f_chebyshev(&mut self, q: &[f64], q_dot: &[f64], out: &mut [f64]) {
        // All nodes in one batched pass of f's tape: row i of `batch_in` is state entry i at
        // every node (q_i, then q̇_i + a_i·s_j), row i of `batch_out` is f_i at every node.
        // Per node the arithmetic is that of one `Plant::f` call, and the sum runs over the
        // nodes in order from 0.0, so the mean is the same bits as a loop over the nodes.
        let (n, m) = (self.n, self.nodes.len());
        if m <= SERIAL_NODES {
            // Node by node with the plain tape: for this few the batch costs more than it saves.
            // The same arithmetic per node and the same sums, so the same bits.
            self.inputs[..n].copy_from_slice(q);
            out.iter_mut().for_each(|o| *o = 0.0);
            for j in 0..m {
                Self::dither_inputs(&mut self.inputs, n, q_dot, self.law.a(), self.nodes[j]);
                self.plant.f(&self.inputs, &mut self.f_out);
                // Each node's f kept as the batch keeps it, for the rounding estimate.
                for (i, (o, &v)) in out.iter_mut().zip(&self.f_out).enumerate() {
                    *o += v;
                    self.batch_out[i * m + j] = v;
                }
            }
            let w = 1.0 / m as f64;
            out.iter_mut().for_each(|o| *o *= w);
            return;
        }
        let (rows_q, rows_v) = self.batch_in.split_at_mut(n * m);
        for (row, &qi) in rows_q.chunks_exact_mut(m).zip(q) {
            row.fill(qi);
        }
        for ((row, &qd), &a) in rows_v.chunks_exact_mut(m).zip(q_dot).zip(self.law.a()) {
            for (v, &s) in row.iter_mut().zip(&self.nodes) {
                *v = qd + a * s;
            }
        }
        self.plant.f_batch(m, &self.batch_in, &mut self.batch_out);
        let w = 1.0 / m as f64;
        for (o, row) in out.iter_mut().zip(self.batch_out.chunks_exact(m)) {
            let mut sum = 0.0;
            for &v in row {
                sum += v;
            }
            *o = sum * w;
        }
    }

    /// The kink-split mean (module doc) on the arcs of `self.breaks`.
    fn split_on_breaks(&mut self, q_dot: &[f64], out: &mut [f64]) {
        use std::f64::consts::PI;
        let n = self.n;
        let Some(rule) = self.arcs.as_ref() else {
            return;
        };
        let a = self.law.a();
        out.iter_mut().for_each(|o| *o = 0.0);
        for arc in self.breaks.windows(2) {
            let (mid, half) = (0.5 * (arc[0] + arc[1]), 0.5 * (arc[1] - arc[0]));
            if half <= 0.0 {
                continue;
            }
            for (x, w) in rule.x.iter().zip(&rule.w) {
                Self::dither_inputs(&mut self.inputs, n, q_dot, a, (mid + half * x).sin());
                self.plant.f(&self.inputs, &mut self.f_out);
                for (o, v) in out.iter_mut().zip(&self.f_out) {
                    *o += half * w * v;
                }
            }
        }
        out.iter_mut().for_each(|o| *o /= PI);
    }
}

impl AveragedField for QuadratureAverage {
    fn describe(&self) -> String {
        if self.adaptive {
            return format!(
                "exact first-order average, adaptive Gauss–Kronrod (G7/K15) quadrature over the \
                 dither phase split at the kinks and steep terms of f (tolerance {:e})",
                crate::quadrature::REL_TOL
            );
        }
        match &self.arcs {
            Some(rule) => format!(
                "exact first-order average, Gauss–Legendre quadrature over the dither phase split \
                 at the kinks of f ({} nodes per arc)",
                rule.x.len()
            ),
            None => format!(
                "exact first-order average, Gauss–Chebyshev quadrature over the dither phase \
                 (M = {})",
                self.nodes.len()
            ),
        }
    }

    fn dim(&self) -> usize {
        2 * self.n + 1
    }

    fn piecewise_smooth(&self) -> bool {
        // Kink arguments that are not monotone along the dither path (sin(1000·v)) put kinks in
        // the average as dense as their sign changes.
        self.dense
    }

    fn resolution_note(&self) -> Option<String> {
        (self.over_budget > 0).then(|| {
            format!(
                "its phase mean was not resolved within the budget at {} of {} states ({} \
                 kink-argument evaluations, {} arcs: the kinks of f change sign more often along \
                 the dither path), where Gauss–Chebyshev with M = {} was used instead (after a \
                 state over the budget, for the next {RETRY_AFTER} states without a search)",
                self.over_budget,
                self.calls,
                crate::quadrature::FIELD_KINK_BUDGET,
                crate::quadrature::FIELD_ARCS,
                self.nodes.len()
            )
        })
    }

    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        if let Some(tape) = &mut self.fused {
            self.calls += 1;
            tape.eval(x, dx);
            return;
        }
        self.field_by_parts(x, dx);
    }
}

impl QuadratureAverage {
    /// [`AveragedField::field`] without the fused tape: the mean over the nodes, then
    /// [`QuadratureAverage::assemble`].
    fn field_by_parts(&mut self, x: &[f64], dx: &mut [f64]) {
        let n = self.n;
        let mut mean = std::mem::take(&mut self.g_out);
        self.mean_f(&x[..n], &x[n..2 * n], &mut mean);
        self.assemble(x, mean, dx);
    }

    /// The averaged field from ⟨f⟩ (`mean`, which becomes the scratch buffer again).
    fn assemble(&mut self, x: &[f64], mut mean: Vec<f64>, dx: &mut [f64]) {
        let n = self.n;
        let u = x[2 * n];
        dx[..n].copy_from_slice(&x[n..2 * n]);
        for i in 0..n {
            dx[n + i] = mean[i] + self.law.c()[i] * u;
        }
        self.plant.grad_j(&x[..n], &mut mean);
        let g_dot_a: f64 = mean.iter().zip(self.law.a()).map(|(g, a)| g * a).sum();
        dx[2 * n] = -0.5 * self.law.k() * g_dot_a;
        self.g_out = mean;
    }
}

/// The averaged field as one tape over (q, q̇, û), written as the node loop of
/// [`QuadratureAverage::mean_f_chebyshev`] and [`QuadratureAverage::assemble`] compute it:
/// f at q̇ + (a·s_j) (the product a·s_j a number, as there), summed from 0.0 in node order and
/// times 1/M, plus c·û; and −0.5·k folded, times Σ ∂J/∂q_i·a_i summed in order (an iterator
/// sum starts from −0.0, which adds exactly). None if it does not compile (it compiles wherever
/// the plant's own tapes do).
fn fused_field(plant: &Plant, law: &EscLaw, nodes: &[f64]) -> Option<crate::expr::Tape> {
    use crate::expr::{BinOp, Expr};
    let n = plant.n();
    let bin = |op, a: Expr, b: Expr| Expr::Bin(op, Box::new(a), Box::new(b));
    let velocities = &plant.inputs()[n..2 * n];
    let w = 1.0 / nodes.len() as f64;
    let u = Expr::sym(U_HAT_INPUT);
    let mut out: Vec<Expr> = velocities.iter().map(|v| Expr::sym(v)).collect();
    for (i, f) in plant.f_exprs().iter().enumerate() {
        let mut sum = Expr::num(0.0);
        for &s in nodes {
            let dithered = f.substitute(&|name| {
                velocities
                    .iter()
                    .position(|v| v == name)
                    .map(|k| bin(BinOp::Add, Expr::sym(name), Expr::num(law.a()[k] * s)))
            });
            sum = bin(BinOp::Add, sum, dithered);
        }
        let mean = bin(BinOp::Mul, sum, Expr::num(w));
        out.push(bin(
            BinOp::Add,
            mean,
            bin(BinOp::Mul, Expr::num(law.c()[i]), u.clone()),
        ));
    }
    let mut g_dot_a: Option<Expr> = None;
    for (g, &a) in plant.grad_j_exprs().iter().zip(law.a()) {
        let term = bin(BinOp::Mul, g.clone(), Expr::num(a));
        g_dot_a = Some(match g_dot_a {
            None => term,
            Some(sum) => bin(BinOp::Add, sum, term),
        });
    }
    out.push(bin(
        BinOp::Mul,
        Expr::num(-0.5 * law.k()),
        g_dot_a.unwrap_or(Expr::num(-0.0)),
    ));
    let mut inputs: Vec<&str> = plant.inputs().iter().map(String::as_str).collect();
    inputs.push(U_HAT_INPUT);
    plant.compile(&out, &inputs, "the averaged field").ok()
}

#[cfg(test)]
mod tests {
    /// The fused field is the same bits as the field by parts (the node loop and `assemble`)
    /// on every shipped and zoo model whose mean is Gauss–Chebyshev on at most FUSED_NODES
    /// nodes, at 40 random states; the others keep the parts. And on mass_spring it is the paper's
    /// averaged system written out (eq. mass: f linear in ẋ, so ⟨f⟩ = f): (ẋ, −20x − 2ẋ + 3û,
    /// −(5/2)·2(x − 1)·0.3).
    #[test]
    fn the_fused_field_is_the_field_by_parts_bit_for_bit() {
        use super::*;
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../models");
        let mut files: Vec<std::path::PathBuf> = ["", "/zoo"]
            .iter()
            .flat_map(|d| std::fs::read_dir(format!("{root}{d}")).unwrap())
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        let mut models: Vec<Model> = files.iter().map(|f| Model::load(f).unwrap()).collect();
        // Degree 5 and 7 in the velocity: 3 and 4 nodes, where 1/M is not a power of two.
        models.push(single("-x - 0.1*x_dot^5 + 0.3*x*x_dot^2", 0.7));
        models.push(single("-x - 0.05*x_dot^7 + sin(x)*x_dot^3", 0.9));
        let mut rng = crate::test_rng::Rng::new(0xF05E);
        let mut fused = Vec::new();
        let mut nodes = Vec::new();
        for (k, model) in models.iter().enumerate() {
            let file = files.get(k).cloned().unwrap_or_else(|| "single".into());
            let mut avg = QuadratureAverage::new(model, DEFAULT_NODES).unwrap();
            let plain_chebyshev = !avg.is_adaptive() && !avg.splits_at_kinks();
            assert_eq!(
                avg.fused.is_some(),
                plain_chebyshev && avg.nodes.len() <= FUSED_NODES,
                "{}",
                file.display()
            );
            if avg.fused.is_none() {
                continue;
            }
            fused.push(model.name.clone());
            nodes.push(avg.nodes.len());
            let dim = avg.dim();
            let (mut a, mut b) = (vec![0.0; dim], vec![0.0; dim]);
            for _ in 0..40 {
                let x: Vec<f64> = (0..dim).map(|_| rng.range(-3.0, 3.0)).collect();
                avg.field(&x, &mut a);
                avg.field_by_parts(&x, &mut b);
                for (i, (p, q)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan()),
                        "{} component {i} at {x:?}: fused {p:e}, by parts {q:e}",
                        model.name
                    );
                }
            }
        }
        for name in [
            "mass_spring",
            "pendulum",
            "two_mass_chain",
            "duffing_hardening",
        ] {
            assert!(
                fused.contains(&name.to_string()),
                "{name} is not fused: {fused:?}"
            );
        }
        for m in 1..=FUSED_NODES {
            assert!(
                nodes.contains(&m),
                "no fused field has {m} nodes: {nodes:?}"
            );
        }
        let model = Model::load(format!("{root}/mass_spring.toml")).unwrap();
        let mut avg = QuadratureAverage::new(&model, DEFAULT_NODES).unwrap();
        let mut dx = [0.0; 3];
        let (x, v, u) = (0.4, -1.2, 2.5);
        avg.field(&[x, v, u], &mut dx);
        let want = [
            v,
            -20.0 * x - 2.0 * v + 3.0 * u,
            -2.5 * 2.0 * (x - 1.0) * 0.3,
        ];
        for (g, w) in dx.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-14 * w.abs().max(1.0),
                "{dx:?} against {want:?}"
            );
        }
    }

    /// The kink finder against asin: the root of sin φ − s on a bracket of one kink-sample
    /// spacing (π/64, as the kink finder gives it) and on the whole half-period, to a few ulp,
    /// in few evaluations: Illinois converges superlinearly, where plain regula falsi keeps one
    /// end on a convex g (and bisection halves the bracket) and needs tens of evaluations.
    #[test]
    fn the_kink_finder_converges_superlinearly_to_the_root() {
        use std::f64::consts::{FRAC_PI_2, PI};
        for (s, lo, hi, most) in [
            (0.3, 0.3f64.asin() - 0.02, 0.3f64.asin() + 0.029, 6),
            (
                -0.71,
                (-0.71f64).asin() - 0.04,
                (-0.71f64).asin() + 0.009,
                6,
            ),
            (0.9, -FRAC_PI_2, FRAC_PI_2 - PI / 64.0, 12),
        ] {
            let g = |phi: f64| phi.sin() - s;
            let (root, evaluations) = crate::quadrature::illinois((lo, g(lo)), (hi, g(hi)), g);
            let want = f64::asin(s);
            assert!(
                (root - want).abs() <= 4.0 * f64::EPSILON,
                "s = {s}: root {root} against asin {want}"
            );
            assert!(
                (3..=most).contains(&evaluations),
                "s = {s}: {evaluations} evaluations (expected 3..={most})"
            );
        }
    }

    /// An end where g is almost 0 while the root is far from it: the regula falsi iterate
    /// rounds onto that end (1e-300/0.3 is below half an ulp of 0.5), so the finder must halve
    /// the bracket there instead. Kept on the end, it would evaluate the same point again and
    /// again, and Illinois' halving of the far end's g would need ~940 evaluations to move it.
    #[test]
    fn the_kink_finder_bisects_when_the_iterate_lands_on_an_end() {
        let g = |phi: f64| if phi < 1.2 { -1e-300 } else { phi - 1.2 };
        let (root, evaluations) = crate::quadrature::illinois((0.5, g(0.5)), (1.5, g(1.5)), g);
        assert!(
            (root - 1.2).abs() <= 1e-12,
            "root {root} (expected 1.2), {evaluations} evaluations"
        );
        assert!(evaluations <= 60, "{evaluations} evaluations");
    }
    use super::*;

    /// ⟨sin^j θ⟩ = (j−1)!!/j!! for even j, 0 for odd j.
    fn sin_moment(j: u32) -> f64 {
        if j % 2 == 1 {
            return 0.0;
        }
        (1..=j / 2)
            .map(|i| (2 * i - 1) as f64 / (2 * i) as f64)
            .product()
    }

    #[test]
    fn exact_for_polynomials_up_to_degree_2m_minus_1() {
        let m = 8;
        for j in 0..=15 {
            let got = phase_mean(m, |s| s.powi(j as i32));
            assert!(
                (got - sin_moment(j)).abs() < 1e-14,
                "degree {j}: {got} vs {}",
                sin_moment(j)
            );
        }
        // Degree 2M is where exactness ends.
        let got = phase_mean(m, |s| s.powi(16));
        assert!((got - sin_moment(16)).abs() > 1e-6);
    }

    /// Gauss–Legendre: weights sum to 2, exact up to degree 2n − 1, not at 2n.
    #[test]
    fn gauss_legendre_exactness() {
        for n in [1usize, 2, 5, 8, 16, 33] {
            let (x, w) = gauss_legendre(n);
            assert!((w.iter().sum::<f64>() - 2.0).abs() < 1e-14, "n = {n}");
            for d in 0..2 * n as i32 {
                let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(d)).sum();
                let exact = if d % 2 == 1 {
                    0.0
                } else {
                    2.0 / (d + 1) as f64
                };
                assert!((got - exact).abs() < 1e-13, "n = {n}, degree {d}: {got}");
            }
            if n <= 2 {
                // The error at degree 2n is 1/3 (n = 1) and 7.4e-3 (n = 2).
                let d = 2 * n as i32;
                let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(d)).sum();
                assert!(
                    (got - 2.0 / (d + 1) as f64).abs() > 1e-3,
                    "n = {n}, degree {d}"
                );
            }
        }
    }

    /// Odd n: the middle node is exactly 0 and the rule exactly symmetric (Newton leaves the
    /// middle root at rounding level, so it is set).
    #[test]
    fn gauss_legendre_is_exactly_symmetric() {
        for n in [1usize, 3, 7, 9, 33] {
            let (x, w) = gauss_legendre(n);
            assert_eq!(x[n / 2].to_bits(), 0.0f64.to_bits(), "n = {n}");
            for i in 0..n {
                assert_eq!(x[i], -x[n - 1 - i], "n = {n}");
                assert_eq!(w[i], w[n - 1 - i], "n = {n}");
            }
        }
    }

    /// The phase is split only where f has a kink on the dither path: a kink in f and a
    /// non-zero dither amplitude.
    #[test]
    fn splits_only_where_a_kink_meets_the_dither() {
        let smooth = kinked("-x - x_dot", "-y");
        assert!(!QuadratureAverage::new(&smooth, DEFAULT_NODES)
            .unwrap()
            .splits_at_kinks());
        let kinked_f = kinked("-mu*sign(x_dot)", "-y");
        assert!(QuadratureAverage::new(&kinked_f, DEFAULT_NODES)
            .unwrap()
            .splits_at_kinks());
        let undithered = kinked_with("-mu*sign(x_dot)", "-y", "[0, 0]");
        assert!(!QuadratureAverage::new(&undithered, DEFAULT_NODES)
            .unwrap()
            .splits_at_kinks());
    }

    /// A kink whose argument is far from linear in the phase, sign((q̇ + A sin θ)³ − c³):
    /// the break must still be found to rounding, ⟨sign(v + A s − c)⟩ = (2/π)·asin((v − c)/A).
    #[test]
    fn a_nonlinear_kink_argument_is_located_to_rounding() {
        let model = kinked("-sign(x_dot^3 - 0.001)", "0");
        let mut avg = QuadratureAverage::new(&model, DEFAULT_NODES).unwrap();
        for v in [0.2, -0.3, 0.55, 0.1000001] {
            let mut got = [0.0; 2];
            avg.mean_f(&[0.0, 0.0], &[v, 0.0], &mut got);
            let want = -2.0 / std::f64::consts::PI * ((v - 0.1) / 0.5f64).clamp(-1.0, 1.0).asin();
            assert!(
                (got[0] - want).abs() < 1e-13,
                "v = {v}: {} vs {want}",
                got[0]
            );
        }
    }

    /// Each arc gets ⌈m/2⌉ (at least 8) Gauss–Legendre nodes: an integrand of high degree within
    /// the arcs, ⟨(2(v + A sin θ))²⁰⟩ by the binomial moments of sin θ beside Coulomb friction's
    /// (2/π)·asin(v/A), is exact to 1e-12 only with that many (8 nodes per arc: off by more than
    /// 1e-6). (A smooth non-polynomial term such as cos(20·v) goes to the adaptive rule instead.)
    #[test]
    fn each_arc_gets_half_the_nodes() {
        let model = kinked("-mu*sign(x_dot) + (2*x_dot)^20", "0");
        let (v, a): (f64, f64) = (0.2, 0.5);
        let binomial =
            |n: u64, k: u64| -> f64 { (1..=k).map(|i| (n + 1 - i) as f64 / i as f64).product() };
        let poly: f64 = (0..=20u64)
            .map(|k| {
                binomial(20, k)
                    * (2.0 * v).powi(20 - k as i32)
                    * (2.0 * a).powi(k as i32)
                    * sin_moment(k as u32)
            })
            .sum();
        let want = -0.5 * 2.0 / std::f64::consts::PI * (v / a).asin() + poly;
        let mut got = [0.0; 2];
        let mut avg = QuadratureAverage::new(&model, 64).unwrap();
        assert!(avg.splits_at_kinks() && !avg.is_adaptive());
        avg.mean_f(&[0.0, 0.0], &[v, 0.0], &mut got);
        assert!(
            (got[0] - want).abs() < 1e-12 * want.abs().max(1.0),
            "m = 64: {} vs {want}",
            got[0]
        );
        QuadratureAverage::new(&model, 16)
            .unwrap()
            .mean_f(&[0.0, 0.0], &[v, 0.0], &mut got);
        let err = (got[0] - want).abs();
        assert!(
            err > 1e-6 && err < 1e-1 * want.abs(),
            "m = 16 (8 nodes per arc): error {err:e}"
        );
    }

    /// A one-coordinate model with dither amplitude `a` and acceleration `f`.
    fn single(f: &str, a: f64) -> Model {
        let src = format!(
            "[plant]\ncoordinates = [\"x\"]\nf = [\"{f}\"]\nJ = \"(x - 1)^2\"\n[esc]\nc = [2]\n\
             a = [{a}]\nk = 1\nomega = 40\n[initial]\nq = [0]\n[simulation]\nt_end = 1\n"
        );
        Model::parse(&src, "t.toml", "t").unwrap()
    }

    /// The adaptive mean of a one-coordinate f at (x, v), with its estimate.
    fn adaptive_mean(f: &str, a: f64, x: f64, v: f64) -> (f64, Estimate) {
        let mut avg = QuadratureAverage::new(&single(f, a), DEFAULT_NODES).unwrap();
        assert!(avg.is_adaptive(), "{f}");
        let mut out = [0.0];
        let est = avg.mean_f_with_error(&[x], &[v], &mut out);
        let mut again = [0.0];
        avg.mean_f(&[x], &[v], &mut again);
        assert_eq!(
            out[0].to_bits(),
            again[0].to_bits(),
            "{f}: mean_f and with_error"
        );
        (out[0], est)
    }

    /// The estimate bounds the true error and is small: `est ≥ |got − want|`, `est ≤ bound`.
    fn assert_bounded(what: &str, got: f64, want: f64, est: Estimate, bound: f64) {
        let err = (got - want).abs();
        assert!(
            est.resolved && est.error >= err && est.error <= bound && err <= bound,
            "{what}: {got} vs {want} (error {err:e}), estimate {est:?}"
        );
    }

    /// The modified Bessel function I₀(c) by its power series Σ (c/2)^{2k}/(k!)².
    fn bessel_i0(c: f64) -> f64 {
        let (mut term, mut sum) = (1.0f64, 1.0f64);
        for k in 1..200 {
            term *= (c / 2.0) * (c / 2.0) / (k * k) as f64;
            sum += term;
        }
        sum
    }

    /// Steep smooth terms against analytic means: ⟨tanh(κ(v + A sin θ))⟩ = 0 at v = 0 (odd in
    /// sin θ), ⟨e^{c(v + A s)}⟩ = e^{cv}·I₀(cA), ⟨1/(1 + κ²(A s)²)⟩ = 1/√(1 + κ²A²) and
    /// ⟨atan(κ(v + A s))⟩ = 0 at v = 0; each to 1e-12 relative, with an estimate that bounds the
    /// true error. The 32-node Gauss–Chebyshev rule misses the Lorentzian by > 1e-4 and the tanh
    /// (slightly off v = 0) by > 1e-6.
    #[test]
    fn the_adaptive_rule_meets_analytic_means_of_steep_terms() {
        let (got, est) = adaptive_mean("tanh(50*x_dot)", 0.5, 0.0, 0.0);
        assert_bounded("tanh at v = 0", got, 0.0, est, 1e-13);
        let (got, est) = adaptive_mean("-0.3*atan(100*x_dot)", 0.5, 0.0, 0.0);
        assert_bounded("atan at v = 0", got, 0.0, est, 1e-13);
        for (c, a, v) in [
            (3.0f64, 1.0f64, 0.0f64),
            (30.0, 0.5, 0.1),
            (-8.0, 0.4, -0.3),
        ] {
            let f = format!("exp({c}*x_dot)");
            let want = (c * v).exp() * bessel_i0(c * a);
            let (got, est) = adaptive_mean(&f, a, 0.0, v);
            assert_bounded(&f, got, want, est, 1e-12 * want.abs());
        }
        let want = 1.0 / (1.0f64 + 2500.0).sqrt();
        let (got, est) = adaptive_mean("1/(1 + (100*x_dot)^2)", 0.5, 0.0, 0.0);
        assert_bounded("Lorentzian", got, want, est, 1e-12 * want);
        let cheb = phase_mean(32, |s| 1.0 / (1.0 + (50.0 * s) * (50.0 * s)));
        assert!(
            (cheb - want).abs() > 1e-4,
            "Gauss–Chebyshev {cheb} vs {want}"
        );
        let cheb = phase_mean(32, |s| (50.0 * 0.5 * s + 1e-3).tanh());
        let (got, _) = adaptive_mean("tanh(50*x_dot)", 0.5, 0.0, 2e-5);
        assert!((cheb - got).abs() > 1e-6, "Gauss–Chebyshev {cheb} vs {got}");
    }

    /// ⟨sin^n θ⟩ = (n−1)!!/n!! and ⟨|sin θ|⟩ = 2/π by the adaptive rule on its own, with the
    /// estimate bounding the error.
    #[test]
    fn the_adaptive_rule_integrates_moments_and_a_kink() {
        for n in 0..=12 {
            let (got, est) = crate::quadrature::adaptive_phase_mean(|s| s.powi(n as i32), &[]);
            assert_bounded(&format!("sin^{n}"), got, sin_moment(n), est, 1e-13);
        }
        let (got, est) = crate::quadrature::adaptive_phase_mean(f64::abs, &[0.0]);
        assert_bounded("|sin|", got, 2.0 / std::f64::consts::PI, est, 1e-13);
        // Without the split at 0 the kink costs subdivisions, but the estimate stays honest.
        let (got, est) = crate::quadrature::adaptive_phase_mean(f64::abs, &[0.1]);
        assert_bounded(
            "|sin|, split off the kink",
            got,
            2.0 / std::f64::consts::PI,
            est,
            1e-11,
        );
    }

    /// The Stribeck plant of issue 28 at states where the tanh and the Stribeck bump are crossed
    /// and not reached, against the midpoint rule in θ with 40 000 points (spectrally accurate for
    /// this analytic integrand: its nearest singularity is π/100 off the real axis in v).
    #[test]
    fn the_adaptive_rule_resolves_stribeck_friction() {
        let f = "(-4*x - 0.5*x^3 - 0.2*x_dot - (0.3 + 0.2*exp(-(x_dot/0.1)^2))*tanh(50*x_dot))/1";
        let g = |x: f64, u: f64| {
            -4.0 * x
                - 0.5 * x * x * x
                - 0.2 * u
                - (0.3 + 0.2 * (-(u / 0.1) * (u / 0.1)).exp()) * (50.0 * u).tanh()
        };
        for (x, v) in [(0.0, 0.0), (0.3, 0.12), (-1.0, -0.49), (2.0, 0.8)] {
            let (got, est) = adaptive_mean(f, 0.5, x, v);
            let big = 40_000;
            let want = (0..big)
                .map(|j| {
                    g(
                        x,
                        v + 0.5 * (std::f64::consts::TAU * (j as f64 + 0.5) / big as f64).sin(),
                    )
                })
                .sum::<f64>()
                / big as f64;
            assert_bounded(
                &format!("({x}, {v})"),
                got,
                want,
                est,
                1e-12 * want.abs().max(1.0),
            );
        }
    }

    /// ⟨sign(sin(κ(v + A sin θ)))⟩ with κ = 1000, A = 0.4: ~255 sign changes per half period.
    /// By hand: the zeros are at u = jπ/κ, φ_j = asin((jπ/κ − v)/A), and the mean is the signed
    /// sum of the arcs between them over π. The kinks are found at the argument's own rate.
    #[test]
    fn a_kink_argument_with_hundreds_of_sign_changes_is_resolved() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let (kappa, a) = (1000.0f64, 0.4f64);
        let mut avg = QuadratureAverage::new(&single("sign(sin(1000*x_dot))", a), 32).unwrap();
        for v in [0.0, 0.0123, -0.2] {
            let lo = ((v - a) * kappa / PI).ceil() as i64;
            let hi = ((v + a) * kappa / PI).floor() as i64;
            let mut edges = vec![-FRAC_PI_2];
            edges.extend((lo..=hi).map(|j| ((j as f64 * PI / kappa - v) / a).asin()));
            edges.push(FRAC_PI_2);
            let want: f64 = edges
                .windows(2)
                .map(|w| {
                    let mid = v + a * (0.5 * (w[0] + w[1])).sin();
                    (kappa * mid).sin().signum() * (w[1] - w[0])
                })
                .sum::<f64>()
                / PI;
            let mut got = [0.0];
            let est = avg.mean_f_with_error(&[0.0], &[v], &mut got);
            assert!(
                (got[0] - want).abs() < 1e-11 && est.resolved && est.error < 1e-11,
                "v = {v}: {} vs {want}, {est:?}",
                got[0]
            );
        }
    }

    /// The fewest Gauss–Chebyshev nodes exact for f's degree in the velocities give the exact
    /// mean: ⟨(v + A s)^d⟩ by the binomial moments of sin θ, for d = 1..9 (⌊d/2⌋ + 1 nodes, not
    /// the 32 asked for), within rounding.
    #[test]
    fn the_fewest_exact_nodes_give_the_binomial_moments() {
        let (v, a): (f64, f64) = (0.3, 0.8);
        for d in 1..=9u64 {
            let binomial = |n: u64, k: u64| -> f64 {
                (1..=k).map(|i| (n + 1 - i) as f64 / i as f64).product()
            };
            let want: f64 = (0..=d)
                .map(|k| {
                    binomial(d, k)
                        * v.powi((d - k) as i32)
                        * a.powi(k as i32)
                        * sin_moment(k as u32)
                })
                .sum();
            let mut avg = QuadratureAverage::new(&single(&format!("x_dot^{d}"), a), 32).unwrap();
            assert!(!avg.is_adaptive() && !avg.splits_at_kinks());
            assert!(avg.describe().ends_with(&format!("(M = {})", d / 2 + 1)));
            let mut out = [0.0];
            avg.mean_f_with_error(&[0.0], &[v], &mut out);
            assert!(
                (out[0] - want).abs() <= 1e-14 * want.abs(),
                "degree {d}: {} vs {want}",
                out[0]
            );
        }
    }

    /// A polynomial in the velocities of degree ≥ 2M is beyond Gauss–Chebyshev's exactness and
    /// takes the adaptive rule: ⟨(v + A s)⁷⁰⟩ by the binomial moments of sin θ; degree 3 keeps
    /// Gauss–Chebyshev, whose estimate is its rounding bound 2M·ε·⟨|f|⟩ (by hand for f = −1 + 0·v³,
    /// M = 2 nodes: 4ε). cargo-mutants: `velocity_degree` → Some(0) sent degree 70 to Gauss–Chebyshev, and
    /// `2M·ε` → `2/M·ε` shrank the bound 1024-fold; no test looked.
    #[test]
    fn a_high_degree_polynomial_takes_the_adaptive_rule() {
        let (v, a): (f64, f64) = (0.3, 0.8);
        let binomial =
            |n: u64, k: u64| -> f64 { (1..=k).map(|i| (n + 1 - i) as f64 / i as f64).product() };
        let want: f64 = (0..=70u64)
            .map(|k| {
                binomial(70, k) * v.powi(70 - k as i32) * a.powi(k as i32) * sin_moment(k as u32)
            })
            .sum();
        let (got, est) = adaptive_mean("x_dot^70", a, 0.0, v);
        assert_bounded("v^70", got, want, est, 1e-12 * want);
        let mut cheb = QuadratureAverage::new(&single("-1 + 0*x_dot^3", a), 32).unwrap();
        assert!(!cheb.is_adaptive() && !cheb.splits_at_kinks());
        let mut out = [0.0];
        let est = cheb.mean_f_with_error(&[0.0], &[v], &mut out);
        assert_eq!(out[0], -1.0);
        // Degree 3 takes M = 2 nodes (exact to degree 3): 2M·ε = 4ε.
        assert_eq!(est.error, 4.0 * f64::EPSILON, "{est:?}");
        assert!(est.resolved);
    }

    /// Inside an integration the kink search has a budget: sign(sin(1000·v)) exceeds it, so
    /// `mean_f` falls back to Gauss–Chebyshev, counts every such call (searching again only after
    /// RETRY_AFTER of them) and says so; a plant within the budget counts none. The fixed
    /// kink-split rule's estimate (Coulomb friction, against (2/π)·asin(v/A)) is resolved and
    /// bounds its error. cargo-mutants: `over_budget += 1` → `*= 1` and `resolved = error ≤ tol`
    /// → `>` survived.
    #[test]
    fn phase_means_over_the_budget_are_counted_and_said() {
        let mut dense = QuadratureAverage::new(&single("sign(sin(1000*x_dot))", 0.4), 32).unwrap();
        assert!(dense.piecewise_smooth());
        let mut out = [0.0];
        for i in 0..3000 {
            dense.mean_f(&[0.0], &[1e-4 * i as f64], &mut out);
        }
        assert_eq!(dense.over_budget(), (3000, 3000));
        let note = dense.resolution_note().unwrap();
        assert!(note.contains("at 3000 of 3000 states"), "{note}");
        let mut friction = QuadratureAverage::new(&single("-sign(x_dot) - x", 0.5), 32).unwrap();
        assert!(friction.splits_at_kinks() && !friction.piecewise_smooth());
        for v in [0.0f64, 0.2, -0.45] {
            let est = friction.mean_f_with_error(&[0.0], &[v], &mut out);
            let want = -2.0 / std::f64::consts::PI * (v / 0.5).asin();
            assert_bounded(&format!("friction at {v}"), out[0], want, est, 1e-13);
            friction.mean_f(&[0.0], &[v], &mut out);
        }
        assert_eq!(friction.over_budget(), (0, 3));
        assert!(friction.resolution_note().is_none());
    }

    /// No shipped model takes the adaptive rule: their f is a polynomial in the velocities away
    /// from abs/sign/sat, so their numbers come from the fixed rules they always did.
    #[test]
    fn shipped_models_keep_their_fixed_rules() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
        let mut seen = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let src = std::fs::read_to_string(&p).unwrap();
                let m = Model::parse(&src, "m.toml", "m").unwrap();
                let avg = QuadratureAverage::new(&m, DEFAULT_NODES).unwrap();
                assert!(!avg.is_adaptive(), "{}", p.display());
                seen += 1;
            }
        }
        assert!(seen >= 9);
    }

    /// A two-coordinate model with dither amplitudes 0.5 and 0.7 and the given f.
    fn kinked(f0: &str, f1: &str) -> Model {
        kinked_with(f0, f1, "[0.5, 0.7]")
    }

    /// The same with dither amplitudes `a`.
    fn kinked_with(f0: &str, f1: &str, a: &str) -> Model {
        let src = format!(
            r#"
name = "kinked"
[parameters]
mu = 0.5
[plant]
coordinates = ["x", "y"]
f = ["{f0}", "{f1}"]
J = "(x - 2)^2 + y^2"
[esc]
c = [2, 1]
a = {a}
k = 1
omega = 40
[initial]
q = [0, 0]
q_dot = [0, 0]
u_hat = 0
[simulation]
t_end = 1
"#
        );
        Model::parse(&src, "kinked.toml", "kinked").unwrap()
    }

    /// The kink-split mean of a continuous f with kinks (|·|, sat) against the midpoint rule in θ
    /// with 2·10⁶ points (error O(N⁻²) at a kink, ≈ 1e-12 here), at states where the kinks are
    /// crossed, touched and not reached.
    /// The description names the rule that is used and its size: Gauss–Chebyshev with M nodes
    /// when f has no kink, Gauss–Legendre with M/2 nodes per arc when it has.
    #[test]
    fn the_description_names_the_rule_and_its_nodes() {
        // Linear in the velocities: one node is exact; degree 5 needs three; degree 70 is past
        // what 32 nodes can do exactly and takes the adaptive rule.
        let smooth = QuadratureAverage::new(&kinked("-x", "-y_dot"), 32).unwrap();
        assert!(!smooth.splits_at_kinks());
        let d = smooth.describe();
        assert!(
            d.contains("Gauss–Chebyshev") && d.ends_with("(M = 1)"),
            "{d}"
        );
        let quintic = QuadratureAverage::new(&kinked("-x - x_dot^5", "-y_dot^2"), 32).unwrap();
        let d = quintic.describe();
        assert!(d.ends_with("(M = 3)"), "{d}");
        let high = QuadratureAverage::new(&kinked("-x - x_dot^70", "-y_dot"), 32).unwrap();
        assert!(high.is_adaptive(), "{}", high.describe());
        let split = QuadratureAverage::new(&kinked("-x*abs(x_dot)", "-sat(2*y_dot)"), 32).unwrap();
        assert!(split.splits_at_kinks());
        let d = split.describe();
        assert!(
            d.contains("Gauss–Legendre")
                && d.contains("split at the kinks")
                && d.contains("(16 nodes per arc)"),
            "{d}"
        );
    }

    #[test]
    fn kink_split_mean_matches_fine_midpoint_rule() {
        let model = kinked(
            "-0.3*x_dot*abs(x_dot) - x",
            "-sat(2*y_dot) + abs(x_dot)*y_dot^2",
        );
        let mut avg = QuadratureAverage::new(&model, DEFAULT_NODES).unwrap();
        assert!(avg.splits_at_kinks());
        let mut plant = Plant::new(&model).unwrap();
        let a = [0.5, 0.7];
        for (q, v) in [
            ([0.1, -0.2], [0.2, -0.1]),
            ([0.0, 0.0], [0.0, 0.0]),
            ([1.0, 2.0], [-0.45, 0.3]),
            ([1.0, 2.0], [0.5, 0.7]),
            ([-1.0, 0.5], [0.9, -2.0]),
        ] {
            let mut got = [0.0; 2];
            avg.mean_f(&q, &v, &mut got);
            let big = 2_000_000;
            let mut want = [0.0; 2];
            let mut x = [q[0], q[1], 0.0, 0.0];
            let mut f = [0.0; 2];
            for i in 0..big {
                let s = (std::f64::consts::TAU * (i as f64 + 0.5) / big as f64).sin();
                x[2] = v[0] + a[0] * s;
                x[3] = v[1] + a[1] * s;
                plant.f(&x, &mut f);
                want[0] += f[0] / big as f64;
                want[1] += f[1] / big as f64;
            }
            for i in 0..2 {
                assert!(
                    (got[i] - want[i]).abs() < 1e-10,
                    "q = {q:?}, v = {v:?}, f_{i}: {} vs {}",
                    got[i],
                    want[i]
                );
            }
        }
    }

    /// A jump (Coulomb friction): the midpoint rule would only be O(1/N) there, so the reference
    /// is the closed form of each arc, ⟨sign(v + A sin θ)⟩ = (2/π)·asin(v/A) and
    /// ⟨(v + A s)|v + A s|⟩ = (2/π)[(v² + A²/2)·asin(v/A) + (3v/2)·√(A² − v²)].
    #[test]
    fn kink_split_mean_of_coulomb_friction_and_drag_is_exact() {
        let model = kinked("-0.3*x_dot*abs(x_dot) - mu*sign(x_dot)", "0");
        let mut avg = QuadratureAverage::new(&model, DEFAULT_NODES).unwrap();
        let mut got = [0.0; 2];
        avg.mean_f(&[0.0, 0.0], &[0.2, 0.0], &mut got);
        let v: f64 = 0.2;
        let sign_mean = 2.0 / std::f64::consts::PI * (v / 0.5).asin();
        // ⟨(v + A s)|v + A s|⟩ by its arcs: (2/π)[(v² + A²/2)·asin(v/A) + (3v/2)·√(A² − v²)].
        let a0: f64 = 0.5;
        let drag = 2.0 / std::f64::consts::PI
            * ((v * v + a0 * a0 / 2.0) * (v / a0).asin() + 1.5 * v * (a0 * a0 - v * v).sqrt());
        let want = -0.3 * drag - 0.5 * sign_mean;
        assert!((got[0] - want).abs() < 1e-14, "{} vs {want}", got[0]);
    }

    /// ⟨|r + sin θ|⟩ = (2/π)(√(1−r²) + r·asin r) for |r| ≤ 1: the kink converges as O(M⁻²).
    #[test]
    fn kink_converges_second_order() {
        let r: f64 = 0.3;
        let exact = 2.0 / std::f64::consts::PI * ((1.0 - r * r).sqrt() + r * r.asin());
        let err = |m| (phase_mean(m, |s| (r + s).abs()) - exact).abs();
        let mut orders = Vec::new();
        // Average the order over a few doublings: the error oscillates with the kink's position
        // relative to the nodes.
        for m in [40usize, 80, 160, 320] {
            orders.push((err(m) / err(2 * m)).log2());
        }
        let mean_order = orders.iter().sum::<f64>() / orders.len() as f64;
        assert!(
            (1.6..=2.6).contains(&mean_order),
            "orders {orders:?}, errors {} {}",
            err(40),
            err(640)
        );
        assert!(err(640) < 1e-5);
    }
}
