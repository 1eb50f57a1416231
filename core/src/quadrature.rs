//! Error-controlled quadrature over the dither phase, and the breaks it is split at.
//!
//! The one idea: the phase mean ⟨g(sin θ)⟩ = (1/π)∫_{−π/2}^{π/2} g(sin φ) dφ is split at the
//! zeros of every kink argument (hard: abs/sign/sat; soft: the argument of a steep smooth
//! function such as tanh(50·v)), found by sampling each argument finely enough to see its sign
//! changes ([`KinkFinder`]), and each arc is integrated by adaptive Gauss–Kronrod G7/K15 with
//! bisection of the arc with the largest error until the summed error estimate meets the
//! tolerance or a budget of subintervals runs out ([`gauss_kronrod`]). The estimate travels with
//! the value ([`Estimate`]), so a caller can say whether its number is resolved.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::{FRAC_PI_2, PI};

/// Relative tolerance of the adaptive rule (of the largest component of the integral).
pub const REL_TOL: f64 = 1e-12;

/// Subintervals the adaptive rule may use, beyond the arcs it starts from.
pub const MAX_INTERVALS: usize = 4000;

/// Phases at which each kink argument is sampled first (the grid of the fixed kink-split rule).
pub const KINK_SAMPLES: usize = 64;

/// Kink-argument evaluations a [`KinkFinder`] may spend per phase mean refining the grid where an
/// argument is not monotone (e.g. sin(1000·v) crosses zero hundreds of times a half period).
pub const KINK_BUDGET: usize = 1 << 16;

/// The same budget for a phase mean inside an integration of the averaged system (one per
/// right-hand side, up to millions per run), with at most [`FIELD_ARCS`] arcs.
pub const FIELD_KINK_BUDGET: usize = 1024;

/// Arcs a phase mean inside an integration may split the phase into.
pub const FIELD_ARCS: usize = 64;

/// The error estimate of a phase mean (or of an integral).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Estimated absolute error, the largest over the components; ∞ when the kinks could not all
    /// be located within the budget (a pair of sign changes may have been missed).
    pub error: f64,
    /// The tolerance the rule aimed at (absolute, same units as the integral).
    pub tolerance: f64,
    /// Whether the rule met its tolerance within its budgets.
    pub resolved: bool,
    /// Integrand evaluations spent.
    pub evaluations: usize,
}

impl Estimate {
    /// An exact result up to rounding (`error` is a rounding bound).
    pub fn rounding(error: f64) -> Estimate {
        Estimate {
            error,
            tolerance: error,
            resolved: true,
            evaluations: 0,
        }
    }

    /// The larger of two estimates (for a sum or for the worst over several means).
    pub fn max(self, other: Estimate) -> Estimate {
        Estimate {
            error: self.error.max(other.error),
            tolerance: self.tolerance.max(other.tolerance),
            resolved: self.resolved && other.resolved,
            evaluations: self.evaluations + other.evaluations,
        }
    }
}

/// Kronrod nodes on [0, 1) (QUADPACK qk15): odd indices are the Gauss G7 nodes, the last is 0.
const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
/// Kronrod K15 weights.
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
/// Gauss G7 weights of the nodes XGK[1], XGK[3], XGK[5] and 0.
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// One subinterval: its ends, the K15 value of each component, and its error (largest over the
/// components).
#[derive(Clone, Debug)]
struct Piece {
    lo: f64,
    hi: f64,
    error: f64,
    value: Vec<f64>,
}

impl PartialEq for Piece {
    fn eq(&self, other: &Self) -> bool {
        self.error.total_cmp(&other.error) == Ordering::Equal
    }
}
impl Eq for Piece {}
impl PartialOrd for Piece {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Piece {
    fn cmp(&self, other: &Self) -> Ordering {
        self.error.total_cmp(&other.error)
    }
}

/// G7/K15 on [lo, hi] for a `dim`-valued g: the K15 value per component, the QUADPACK error
/// estimate (largest over the components) and the K15 integral of |g| (largest component).
fn kronrod(
    lo: f64,
    hi: f64,
    dim: usize,
    g: &mut dyn FnMut(f64, &mut [f64]),
    buf: &mut [Vec<f64>; 15],
) -> (Vec<f64>, f64, f64) {
    let (c, h) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    g(c, &mut buf[14]);
    for j in 0..7 {
        let (left, right) = buf.split_at_mut(2 * j + 1);
        g(c - h * XGK[j], &mut left[2 * j]);
        g(c + h * XGK[j], &mut right[0]);
    }
    let mut value = vec![0.0; dim];
    let (mut error, mut size) = (0.0f64, 0.0f64);
    for i in 0..dim {
        let fc = buf[14][i];
        let (mut k, mut gauss, mut abs) = (WGK[7] * fc, WG[3] * fc, WGK[7] * fc.abs());
        for j in 0..7 {
            let (f1, f2) = (buf[2 * j][i], buf[2 * j + 1][i]);
            k += WGK[j] * (f1 + f2);
            abs += WGK[j] * (f1.abs() + f2.abs());
            if j % 2 == 1 {
                gauss += WG[j / 2] * (f1 + f2);
            }
        }
        let mean = 0.5 * k;
        let mut asc = WGK[7] * (fc - mean).abs();
        for j in 0..7 {
            asc += WGK[j] * ((buf[2 * j][i] - mean).abs() + (buf[2 * j + 1][i] - mean).abs());
        }
        let (k, abs, asc) = (k * h, abs * h.abs(), asc * h.abs());
        let mut err = ((k - gauss * h).abs()).max(0.0);
        if asc != 0.0 && err != 0.0 {
            err = asc * (200.0 * err / asc).powf(1.5).min(1.0);
        }
        err = err.max(50.0 * f64::EPSILON * abs);
        if !err.is_finite() || !k.is_finite() {
            err = f64::INFINITY;
        }
        value[i] = k;
        error = error.max(err);
        size = size.max(abs);
    }
    (value, error, size)
}

/// ∫ g over \[breaks\[0\], breaks.last()\] of a `dim`-valued g, split at every break, written into
/// `out`: adaptive G7/K15, bisecting the subinterval with the largest error until the summed
/// error is at most max([`REL_TOL`]·‖∫g‖∞, REL_TOL·0.1·‖∫|g|‖∞) or [`MAX_INTERVALS`] are used.
/// The returned error is the summed estimate (largest component per subinterval).
pub fn gauss_kronrod(
    breaks: &[f64],
    dim: usize,
    mut g: impl FnMut(f64, &mut [f64]),
    out: &mut [f64],
) -> Estimate {
    let mut buf: [Vec<f64>; 15] = std::array::from_fn(|_| vec![0.0; dim]);
    let mut heap = BinaryHeap::new();
    let mut done = Vec::new();
    let mut evaluations = 0;
    let mut size = 0.0f64;
    let mut pieces = 0;
    for w in breaks.windows(2) {
        if w[1] > w[0] {
            let (value, error, abs) = kronrod(w[0], w[1], dim, &mut g, &mut buf);
            evaluations += 15;
            size += abs;
            pieces += 1;
            heap.push(Piece {
                lo: w[0],
                hi: w[1],
                error,
                value,
            });
        }
    }
    let total = |heap: &BinaryHeap<Piece>, done: &[Piece]| {
        let mut v = vec![0.0; dim];
        let mut e = 0.0;
        for p in heap.iter().chain(done) {
            for (a, b) in v.iter_mut().zip(&p.value) {
                *a += b;
            }
            e += p.error;
        }
        (v, e)
    };
    let tolerance = |v: &[f64]| {
        let norm = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
        (REL_TOL * norm)
            .max(0.1 * REL_TOL * size)
            .max(f64::MIN_POSITIVE)
    };
    let (mut value, mut error) = total(&heap, &done);
    let mut since = 0;
    while error > tolerance(&value) && pieces < MAX_INTERVALS + breaks.len() {
        let Some(p) = heap.pop() else { break };
        let mid = 0.5 * (p.lo + p.hi);
        if !(mid > p.lo && mid < p.hi) || !p.error.is_finite() && p.hi - p.lo < 1e-12 {
            // Too narrow to split further: its error stays.
            done.push(p);
            if heap.is_empty() {
                break;
            }
            continue;
        }
        let (v1, e1, _) = kronrod(p.lo, mid, dim, &mut g, &mut buf);
        let (v2, e2, _) = kronrod(mid, p.hi, dim, &mut g, &mut buf);
        evaluations += 30;
        pieces += 1;
        for i in 0..dim {
            value[i] += v1[i] + v2[i] - p.value[i];
        }
        error += e1 + e2 - p.error;
        heap.push(Piece {
            lo: p.lo,
            hi: mid,
            error: e1,
            value: v1,
        });
        heap.push(Piece {
            lo: mid,
            hi: p.hi,
            error: e2,
            value: v2,
        });
        // The running sums drift; recompute them now and then.
        since += 1;
        if since == 64 {
            (value, error) = total(&heap, &done);
            since = 0;
        }
    }
    (value, error) = total(&heap, &done);
    out.copy_from_slice(&value);
    let tol = tolerance(&value);
    Estimate {
        error,
        tolerance: tol,
        resolved: error <= tol,
        evaluations,
    }
}

/// ⟨g(sin θ)⟩ over θ uniform on [0, 2π) by [`gauss_kronrod`] over the folded phase, split at
/// the given phases (in (−π/2, π/2)).
pub fn adaptive_phase_mean(mut g: impl FnMut(f64) -> f64, splits: &[f64]) -> (f64, Estimate) {
    let mut breaks = vec![-FRAC_PI_2];
    breaks.extend(splits.iter().copied().filter(|p| p.abs() < FRAC_PI_2));
    breaks.push(FRAC_PI_2);
    breaks.sort_by(f64::total_cmp);
    let mut out = [0.0];
    let mut est = gauss_kronrod(&breaks, 1, |phi, o| o[0] = g(phi.sin()), &mut out);
    est.error /= PI;
    est.tolerance /= PI;
    (out[0] / PI, est)
}

/// Finds the phases φ ∈ (−π/2, π/2) where kink arguments change sign along the dither path.
///
/// An argument known to be monotone in φ (affine in the dithered velocities: v + A·sin φ is
/// monotone on the fold) is sampled at [`KINK_SAMPLES`] + 1 phases and every sign change refined
/// by regula falsi, as the fixed kink-split rule always did. Any other argument (sin(1000·v),
/// v³ − c) is also sampled there, and each sample interval [φ₀, φ₁] is bisected until
/// L·(φ₁ − φ₀) ≤ 2(|g₀| + |g₁|), with L the largest |dg/dφ| at its ends and middle: then g has
/// no room to turn back and cross twice. Bisection stops at a budget of evaluations (e.g.
/// [`KINK_BUDGET`]); the finder then reports the kinks as not resolved.
#[derive(Clone, Debug, Default)]
pub struct KinkFinder {
    samples: Vec<f64>,
    out: Vec<f64>,
    slope: Vec<f64>,
    stack: Vec<[f64; 6]>,
}

impl KinkFinder {
    /// Append to `breaks` every sign change of the `monotone.len()` arguments that `eval`
    /// writes at φ (and whose φ-derivatives `slope` writes, for the non-monotone ones). Returns
    /// whether every interval was resolved within `budget` evaluations.
    pub fn find(
        &mut self,
        budget: usize,
        monotone: &[bool],
        eval: &mut dyn FnMut(f64, &mut [f64]),
        slope: &mut dyn FnMut(f64, &mut [f64]),
        breaks: &mut Vec<f64>,
    ) -> bool {
        let kinks = monotone.len();
        if kinks == 0 {
            return true;
        }
        let phase = |i: usize| -FRAC_PI_2 + PI * i as f64 / KINK_SAMPLES as f64;
        self.samples.resize((KINK_SAMPLES + 1) * kinks, 0.0);
        self.out.resize(kinks, 0.0);
        self.slope.resize(kinks, 0.0);
        for i in 0..=KINK_SAMPLES {
            eval(phase(i), &mut self.samples[i * kinks..(i + 1) * kinks]);
        }
        let mut resolved = true;
        let mut spent = 0usize;
        for k in 0..kinks {
            for i in 0..KINK_SAMPLES {
                let (g0, g1) = (
                    self.samples[i * kinks + k],
                    self.samples[(i + 1) * kinks + k],
                );
                if monotone[k] {
                    if g0 == 0.0 && i > 0 {
                        breaks.push(phase(i));
                    } else if g0 * g1 < 0.0 {
                        let out = &mut self.out;
                        let (root, _) = illinois((phase(i), g0), (phase(i + 1), g1), |phi| {
                            eval(phi, out);
                            out[k]
                        });
                        breaks.push(root);
                    }
                    continue;
                }
                let d = |phi: f64, slope: &mut dyn FnMut(f64, &mut [f64]), buf: &mut [f64]| {
                    slope(phi, buf);
                    buf[k]
                };
                let d0 = d(phase(i), slope, &mut self.slope);
                let d1 = d(phase(i + 1), slope, &mut self.slope);
                spent += 2;
                self.stack.clear();
                self.stack.push([phase(i), g0, d0, phase(i + 1), g1, d1]);
                while let Some([p0, g0, d0, p1, g1, d1]) = self.stack.pop() {
                    let pm = 0.5 * (p0 + p1);
                    eval(pm, &mut self.out);
                    let gm = self.out[k];
                    let dm = d(pm, slope, &mut self.slope);
                    spent += 2;
                    let lipschitz = d0.abs().max(d1.abs()).max(dm.abs());
                    let narrow = !(pm > p0 && pm < p1) || p1 - p0 < 1e-13;
                    let certain = lipschitz * (p1 - p0) <= 2.0 * (g0.abs() + g1.abs());
                    if !(certain || narrow) && spent < budget {
                        self.stack.push([pm, gm, dm, p1, g1, d1]);
                        self.stack.push([p0, g0, d0, pm, gm, dm]);
                        continue;
                    }
                    if !(certain || narrow) {
                        resolved = false;
                    }
                    for ((a, ga), (b, gb)) in [((p0, g0), (pm, gm)), ((pm, gm), (p1, g1))] {
                        if ga == 0.0 && a > -FRAC_PI_2 {
                            breaks.push(a);
                        } else if ga * gb < 0.0 {
                            let out = &mut self.out;
                            let (root, n) = illinois((a, ga), (b, gb), |phi| {
                                eval(phi, out);
                                out[k]
                            });
                            spent += n;
                            breaks.push(root);
                        }
                    }
                }
            }
        }
        resolved
    }
}

/// The root of g in (lo, hi), where g(lo) and g(hi) have opposite signs, by regula falsi with the
/// Illinois modification (the end kept twice in a row has its g halved), falling back to the
/// midpoint when an iterate leaves the bracket. Stops at g = 0, at a bracket narrower than
/// 1e-15 (or 4 ulp), or after 60 evaluations. Returns the root and the number of evaluations.
pub(crate) fn illinois(
    (mut lo, mut glo): (f64, f64),
    (mut hi, mut ghi): (f64, f64),
    mut g: impl FnMut(f64) -> f64,
) -> (f64, usize) {
    let mut side = 0i8;
    let mut root = 0.5 * (lo + hi);
    let mut evaluations = 0;
    for _ in 0..60 {
        root = (lo * ghi - hi * glo) / (ghi - glo);
        if !(root > lo && root < hi) {
            root = 0.5 * (lo + hi);
        }
        let gr = g(root);
        evaluations += 1;
        if gr == 0.0 || hi - lo < 1e-15 {
            break;
        }
        if (gr < 0.0) == (glo < 0.0) {
            lo = root;
            glo = gr;
            if side == -1 {
                ghi *= 0.5;
            }
            side = -1;
        } else {
            hi = root;
            ghi = gr;
            if side == 1 {
                glo *= 0.5;
            }
            side = 1;
        }
        if (hi - lo).abs() < 4.0 * f64::EPSILON {
            break;
        }
    }
    (root, evaluations)
}
