//! Dormand–Prince 8(5,3) (DOP853): tableau, FSAL step, the combined fifth- and third-order error
//! estimate, the seventh-order continuous extension, and the stepper behind the adaptive loop.
//!
//! The coefficients are those of Hairer, Nørsett & Wanner, *Solving Ordinary Differential
//! Equations I* (2nd ed.), §II.10, as published with their DOP853 code (the same 30-digit values
//! scipy ships). Twelve stages give the eighth-order step; stage 13 is f at the new point (row
//! 13 of A is b, so it is the next step's first stage: FSAL). The error estimate combines the
//! fifth-order difference `err5 = h Σ (b − b̂₅)ᵢ kᵢ` and the third-order one `err3 = h Σ
//! (b − b̂₃)ᵢ kᵢ` as `‖err5‖² / √(‖err5‖² + 0.01 ‖err3‖²)` (II.10, eq. 10.17), which behaves
//! like an eighth-order estimate, so the controller uses the exponent 1/8. Three more stages
//! (14–16) give the continuous extension of order 7, evaluated only for steps that hold a sample.

// The coefficients are kept with all the digits they were published with, so they can be
// compared with the source digit by digit; f64 rounds them to the nearest double.
#![allow(clippy::excessive_precision)]

use super::adaptive::{self, Control, Embedded};
use super::dp5::{scaled, tolerances};
use super::{check_step_args, is_positive_finite, IntegrateError, OdeSystem, StateBuf};

/// Stages of the step (12), with f at the step end (13), with the dense-output stages (16).
const STAGES: usize = 12;
const FSAL: usize = 12;
const EXTENDED: usize = 16;
/// Dense-output coefficients kept per component (see [`Dop853Stepper::dense`]).
const COEFFICIENTS: usize = 7;

/// Nodes c₁..c₁₆ (c₁₂ = c₁₃ = 1).
pub(crate) const C: [f64; EXTENDED] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
];

/// The coefficient matrix, rows 1..16 (row 13 = b, rows 14..16 the dense-output stages).
#[rustfmt::skip]
pub(crate) const A: [[f64; EXTENDED]; EXTENDED] = {
    let mut a = [[0.0; EXTENDED]; EXTENDED];
    a[1][0] = 5.26001519587677318785587544488e-2;

    a[2][0] = 1.97250569845378994544595329183e-2;
    a[2][1] = 5.91751709536136983633785987549e-2;

    a[3][0] = 2.95875854768068491816892993775e-2;
    a[3][2] = 8.87627564304205475450678981324e-2;

    a[4][0] = 2.41365134159266685502369798665e-1;
    a[4][2] = -8.84549479328286085344864962717e-1;
    a[4][3] = 9.24834003261792003115737966543e-1;

    a[5][0] = 3.7037037037037037037037037037e-2;
    a[5][3] = 1.70828608729473871279604482173e-1;
    a[5][4] = 1.25467687566822425016691814123e-1;

    a[6][0] = 3.7109375e-2;
    a[6][3] = 1.70252211019544039314978060272e-1;
    a[6][4] = 6.02165389804559606850219397283e-2;
    a[6][5] = -1.7578125e-2;

    a[7][0] = 3.70920001185047927108779319836e-2;
    a[7][3] = 1.70383925712239993810214054705e-1;
    a[7][4] = 1.07262030446373284651809199168e-1;
    a[7][5] = -1.53194377486244017527936158236e-2;
    a[7][6] = 8.27378916381402288758473766002e-3;

    a[8][0] = 6.24110958716075717114429577812e-1;
    a[8][3] = -3.36089262944694129406857109825;
    a[8][4] = -8.68219346841726006818189891453e-1;
    a[8][5] = 2.75920996994467083049415600797e1;
    a[8][6] = 2.01540675504778934086186788979e1;
    a[8][7] = -4.34898841810699588477366255144e1;

    a[9][0] = 4.77662536438264365890433908527e-1;
    a[9][3] = -2.48811461997166764192642586468;
    a[9][4] = -5.90290826836842996371446475743e-1;
    a[9][5] = 2.12300514481811942347288949897e1;
    a[9][6] = 1.52792336328824235832596922938e1;
    a[9][7] = -3.32882109689848629194453265587e1;
    a[9][8] = -2.03312017085086261358222928593e-2;

    a[10][0] = -9.3714243008598732571704021658e-1;
    a[10][3] = 5.18637242884406370830023853209;
    a[10][4] = 1.09143734899672957818500254654;
    a[10][5] = -8.14978701074692612513997267357;
    a[10][6] = -1.85200656599969598641566180701e1;
    a[10][7] = 2.27394870993505042818970056734e1;
    a[10][8] = 2.49360555267965238987089396762;
    a[10][9] = -3.0467644718982195003823669022;

    a[11][0] = 2.27331014751653820792359768449;
    a[11][3] = -1.05344954667372501984066689879e1;
    a[11][4] = -2.00087205822486249909675718444;
    a[11][5] = -1.79589318631187989172765950534e1;
    a[11][6] = 2.79488845294199600508499808837e1;
    a[11][7] = -2.85899827713502369474065508674;
    a[11][8] = -8.87285693353062954433549289258;
    a[11][9] = 1.23605671757943030647266201528e1;
    a[11][10] = 6.43392746015763530355970484046e-1;

    a[12][0] = 5.42937341165687622380535766363e-2;
    a[12][5] = 4.45031289275240888144113950566;
    a[12][6] = 1.89151789931450038304281599044;
    a[12][7] = -5.8012039600105847814672114227;
    a[12][8] = 3.1116436695781989440891606237e-1;
    a[12][9] = -1.52160949662516078556178806805e-1;
    a[12][10] = 2.01365400804030348374776537501e-1;
    a[12][11] = 4.47106157277725905176885569043e-2;

    a[13][0] = 5.61675022830479523392909219681e-2;
    a[13][6] = 2.53500210216624811088794765333e-1;
    a[13][7] = -2.46239037470802489917441475441e-1;
    a[13][8] = -1.24191423263816360469010140626e-1;
    a[13][9] = 1.5329179827876569731206322685e-1;
    a[13][10] = 8.20105229563468988491666602057e-3;
    a[13][11] = 7.56789766054569976138603589584e-3;
    a[13][12] = -8.298e-3;

    a[14][0] = 3.18346481635021405060768473261e-2;
    a[14][5] = 2.83009096723667755288322961402e-2;
    a[14][6] = 5.35419883074385676223797384372e-2;
    a[14][7] = -5.49237485713909884646569340306e-2;
    a[14][10] = -1.08347328697249322858509316994e-4;
    a[14][11] = 3.82571090835658412954920192323e-4;
    a[14][12] = -3.40465008687404560802977114492e-4;
    a[14][13] = 1.41312443674632500278074618366e-1;

    a[15][0] = -4.28896301583791923408573538692e-1;
    a[15][5] = -4.69762141536116384314449447206;
    a[15][6] = 7.68342119606259904184240953878;
    a[15][7] = 4.06898981839711007970213554331;
    a[15][8] = 3.56727187455281109270669543021e-1;
    a[15][12] = -1.39902416515901462129418009734e-3;
    a[15][13] = 2.9475147891527723389556272149;
    a[15][14] = -9.15095847217987001081870187138;
    a
};

/// Eighth-order weights b₁..b₁₂ (row 13 of A).
pub(crate) const B: [f64; STAGES] = {
    let mut b = [0.0; STAGES];
    let mut i = 0;
    while i < STAGES {
        b[i] = A[FSAL][i];
        i += 1;
    }
    b
};

/// The third-order weights b̂₃ (nonzero at stages 1, 9 and 12 only).
pub(crate) const BHAT3: [(usize, f64); 3] = [
    (0, 0.244094488188976377952755905512),
    (8, 0.733846688281611857341361741547),
    (11, 0.220588235294117647058823529412e-1),
];

/// b − b̂₃, so `err3 = h Σ E3ᵢ kᵢ`.
pub(crate) const E3: [f64; STAGES] = {
    let mut e = B;
    let mut i = 0;
    while i < BHAT3.len() {
        e[BHAT3[i].0] -= BHAT3[i].1;
        i += 1;
    }
    e
};

/// b − b̂₅, so `err5 = h Σ E5ᵢ kᵢ`.
pub(crate) const E5: [f64; STAGES] = [
    0.1312004499419488073250102996e-1,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e+1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e+1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
];

/// The four polynomial rows d of the continuous extension (over stages 1..16), see
/// [`Dop853Stepper::dense`] for the form.
#[rustfmt::skip]
pub(crate) const D: [[f64; EXTENDED]; 4] = {
    let mut d = [[0.0; EXTENDED]; 4];
    d[0][0] = -0.84289382761090128651353491142e+1;
    d[0][5] = 0.56671495351937776962531783590;
    d[0][6] = -0.30689499459498916912797304727e+1;
    d[0][7] = 0.23846676565120698287728149680e+1;
    d[0][8] = 0.21170345824450282767155149946e+1;
    d[0][9] = -0.87139158377797299206789907490;
    d[0][10] = 0.22404374302607882758541771650e+1;
    d[0][11] = 0.63157877876946881815570249290;
    d[0][12] = -0.88990336451333310820698117400e-1;
    d[0][13] = 0.18148505520854727256656404962e+2;
    d[0][14] = -0.91946323924783554000451984436e+1;
    d[0][15] = -0.44360363875948939664310572000e+1;

    d[1][0] = 0.10427508642579134603413151009e+2;
    d[1][5] = 0.24228349177525818288430175319e+3;
    d[1][6] = 0.16520045171727028198505394887e+3;
    d[1][7] = -0.37454675472269020279518312152e+3;
    d[1][8] = -0.22113666853125306036270938578e+2;
    d[1][9] = 0.77334326684722638389603898808e+1;
    d[1][10] = -0.30674084731089398182061213626e+2;
    d[1][11] = -0.93321305264302278729567221706e+1;
    d[1][12] = 0.15697238121770843886131091075e+2;
    d[1][13] = -0.31139403219565177677282850411e+2;
    d[1][14] = -0.93529243588444783865713862664e+1;
    d[1][15] = 0.35816841486394083752465898540e+2;

    d[2][0] = 0.19985053242002433820987653617e+2;
    d[2][5] = -0.38703730874935176555105901742e+3;
    d[2][6] = -0.18917813819516756882830838328e+3;
    d[2][7] = 0.52780815920542364900561016686e+3;
    d[2][8] = -0.11573902539959630126141871134e+2;
    d[2][9] = 0.68812326946963000169666922661e+1;
    d[2][10] = -0.10006050966910838403183860980e+1;
    d[2][11] = 0.77771377980534432092869265740;
    d[2][12] = -0.27782057523535084065932004339e+1;
    d[2][13] = -0.60196695231264120758267380846e+2;
    d[2][14] = 0.84320405506677161018159903784e+2;
    d[2][15] = 0.11992291136182789328035130030e+2;

    d[3][0] = -0.25693933462703749003312586129e+2;
    d[3][5] = -0.15418974869023643374053993627e+3;
    d[3][6] = -0.23152937917604549567536039109e+3;
    d[3][7] = 0.35763911791061412378285349910e+3;
    d[3][8] = 0.93405324183624310003907691704e+2;
    d[3][9] = -0.37458323136451633156875139351e+2;
    d[3][10] = 0.10409964950896230045147246184e+3;
    d[3][11] = 0.29840293426660503123344363579e+2;
    d[3][12] = -0.43533456590011143754432175058e+2;
    d[3][13] = 0.96324553959188282948394950600e+2;
    d[3][14] = -0.39177261675615439165231486172e+2;
    d[3][15] = -0.14972683625798562581422125276e+3;
    d
};

// Step-size controller: Hairer's DOP853 defaults (no PI term, growth in [1/3, 6]).
const CONTROL: Control = Control {
    safety: 0.9,
    min_factor: 0.333,
    max_factor: 6.0,
    alpha: 1.0 / 8.0,
    beta: 0.0,
    reject_exponent: 1.0 / 8.0,
    err_floor: 1e-4,
};

/// Which buffers currently hold meaningful data (each phase includes the ones before it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Phase {
    /// Nothing loaded.
    Empty,
    /// `x0` and `k[0] = f(t, x0)` are valid.
    Loaded,
    /// Additionally stages 1..12, `x1`, `h` and `t_next` of the last attempt are valid.
    Attempted,
    /// Additionally `k[12] = f(t_next, x1)` (the next step's first stage).
    Finished,
    /// Additionally stages 14..16 and the dense-output coefficients.
    Dense,
}

/// One DOP853 step with preallocated stages, error estimate and dense output of the last step.
///
/// [`Dop853Stepper::step`] reuses f at the end of the previous step (FSAL) when it is called
/// from there, and the first stage when it is retried from the same start after a rejection;
/// this assumes the same system is passed each time (call [`Dop853Stepper::reset`] when
/// switching).
///
/// `B` holds each state-sized vector: `Vec<f64>` (the public stepper, any dimension) or an
/// array, which the adaptive driver uses for small dimensions ([`StateBuf`]).
#[derive(Clone, Debug)]
pub struct Dop853Stepper<B = Vec<f64>> {
    dim: usize,
    rtol: f64,
    atol: B,
    /// Stages k₁..k₁₆, one buffer each.
    k: [B; EXTENDED],
    /// The step's dense-output coefficients `[Δ, h k₁ − Δ, c, r₁, r₂, r₃, r₄]` of
    /// [`Dop853Stepper::dense`] (`r_m = h Σ d_mj k_j`), one buffer per coefficient, set once per
    /// step by `prepare`, so each sample costs only the polynomial.
    coef: [B; COEFFICIENTS],
    stage: B,
    x0: B,
    x1: B,
    t: f64,
    h: f64,
    t_next: f64,
    phase: Phase,
    nonfinite: bool,
    evals: u64,
}

impl Dop853Stepper {
    /// Stepper for dimension `dim` with error weights from `rtol` and `atol` (length 1,
    /// broadcast, or `dim`); the same checks and errors as [`super::Dp5Stepper::new`].
    pub fn new(dim: usize, rtol: f64, atol: &[f64]) -> Result<Self, IntegrateError> {
        Self::with_buffers(dim, rtol, atol)
    }
}

impl<B: StateBuf> Dop853Stepper<B> {
    /// [`Dop853Stepper::new`] with buffers of type `B` (an array's length must be `dim`).
    pub(crate) fn with_buffers(
        dim: usize,
        rtol: f64,
        atol: &[f64],
    ) -> Result<Self, IntegrateError> {
        let atol = B::from_slice(&tolerances(dim, rtol, atol)?);
        Ok(Self {
            dim,
            rtol,
            atol,
            k: std::array::from_fn(|_| B::zeroed(dim)),
            // Made on the first step with samples inside it (a run that samples only step ends, such
            // as a plant FMU's step, never needs them).
            coef: std::array::from_fn(|_| B::unallocated()),
            stage: B::zeroed(dim),
            x0: B::zeroed(dim),
            x1: B::zeroed(dim),
            t: 0.0,
            h: 0.0,
            t_next: 0.0,
            phase: Phase::Empty,
            nonfinite: false,
            evals: 0,
        })
    }

    /// State dimension this stepper was built for.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Right-hand side evaluations made by this stepper so far.
    pub fn rhs_evals(&self) -> u64 {
        self.evals
    }

    /// Start time and size `(t, h)` of the last attempted step, if any.
    pub fn last_step(&self) -> Option<(f64, f64)> {
        (self.phase >= Phase::Attempted).then_some((self.t, self.h))
    }

    /// Forgets cached stages, so the next step evaluates its first stage afresh.
    pub fn reset(&mut self) {
        self.phase = Phase::Empty;
    }

    /// Attempts one step of size `h` from `x` at time `t`, writing the eighth-order result into
    /// `out` and returning the error norm (accept when `<= 1`; `+inf` when the result or the
    /// estimate is not finite). Also evaluates f at the result, so a following step from there
    /// costs 11 evaluations.
    ///
    /// Returns [`IntegrateError::StepDimensions`] on length mismatches or
    /// [`IntegrateError::NonFiniteStep`] for non-finite `t`, `h`.
    pub fn step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        x: &[f64],
        out: &mut [f64],
    ) -> Result<f64, IntegrateError> {
        check_step_args(self.dim, sys.dim(), t, h, x.len(), out.len())?;
        // Reuse a stage only when it was computed for exactly this (t, x).
        let retry =
            self.phase != Phase::Empty && adaptive::same_point(t, x, self.t, self.x0.as_ref());
        if !retry {
            let continued = self.phase >= Phase::Finished
                && adaptive::same_point(t, x, self.t_next, self.x1.as_ref());
            if continued {
                self.accept();
            } else {
                self.load(sys, t, x);
            }
        }
        let err = self.attempt(sys, h, t + h);
        self.finish(sys);
        out.copy_from_slice(self.x1.as_ref());
        Ok(err)
    }

    /// Interpolates the last step at `t + θ·h` (θ ∈ [0, 1]; also evaluated outside, as an
    /// extrapolation) into `out`, with the seventh-order continuous extension
    ///
    /// `y(θ) = y₀ + θ(Δ + (1−θ)(h k₁ − Δ + θ(Δ − h k₁₃ − (h k₁ − Δ) + (1−θ) p(θ))))`,
    /// `Δ = y₁ − y₀`, `p(θ) = r₁ + θ(r₂ + (1−θ)(r₃ + θ r₄))`, `r_m = h Σⱼ d_mj kⱼ`.
    ///
    /// The first call after a step evaluates stages 14..16 (three evaluations), so `sys` must
    /// be the system of the step. Returns [`IntegrateError::DenseBeforeStep`] before any step,
    /// [`IntegrateError::DenseBufferLength`] on a length mismatch, or
    /// [`IntegrateError::NonFinite`] for non-finite θ.
    pub fn dense<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        theta: f64,
        out: &mut [f64],
    ) -> Result<(), IntegrateError> {
        if self.phase < Phase::Finished {
            return Err(IntegrateError::DenseBeforeStep);
        }
        if out.len() != self.dim {
            return Err(IntegrateError::DenseBufferLength {
                len: out.len(),
                dim: self.dim,
            });
        }
        if !theta.is_finite() {
            return Err(IntegrateError::NonFinite {
                what: "theta",
                value: theta,
            });
        }
        self.prepare(sys);
        self.interpolate(theta, out);
        Ok(())
    }

    /// The dimension, a constant when `B` is an array.
    #[inline(always)]
    fn n(&self) -> usize {
        self.x0.as_ref().len()
    }

    fn load_start<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, t: f64, x: &[f64]) {
        let n = self.n();
        self.x0.as_mut().copy_from_slice(&x[..n]);
        self.t = t;
        sys.rhs(t, self.x0.as_ref(), self.k[0].as_mut());
        self.evals += 1;
        self.phase = Phase::Loaded;
    }

    /// `stage = x0 + h Σ_{j<s} a_sj k_j` (zero coefficients skipped).
    #[inline]
    fn fill_stage(&mut self, s: usize, h: f64) {
        match s {
            1 => self.fill::<1>(h),
            2 => self.fill::<2>(h),
            3 => self.fill::<3>(h),
            4 => self.fill::<4>(h),
            5 => self.fill::<5>(h),
            6 => self.fill::<6>(h),
            7 => self.fill::<7>(h),
            8 => self.fill::<8>(h),
            9 => self.fill::<9>(h),
            10 => self.fill::<10>(h),
            11 => self.fill::<11>(h),
            13 => self.fill::<13>(h),
            14 => self.fill::<14>(h),
            15 => self.fill::<15>(h),
            // Stage 0 is f at the start and stage 12 f at the end: neither is filled.
            _ => unreachable!("stage {s} is not filled"),
        }
    }

    /// [`Dop853Stepper::fill_stage`] for stage `S`, with the row of `A` known when compiled
    /// (its zeros dropped, the sum unrolled). Per component the sum runs over j in order from
    /// 0.0, as it always has.
    #[inline]
    fn fill<const S: usize>(&mut self, h: f64) {
        let n = self.n();
        let k: [&[f64]; S] = std::array::from_fn(|j| &self.k[j].as_ref()[..n]);
        let x0 = &self.x0.as_ref()[..n];
        for (i, o) in self.stage.as_mut()[..n].iter_mut().enumerate() {
            let mut sum = 0.0;
            for (j, kj) in k.iter().enumerate() {
                let a = A[S][j];
                if a != 0.0 {
                    sum += a * kj[i];
                }
            }
            *o = x0[i] + h * sum;
        }
    }

    fn attempt_step<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h: f64, t_next: f64) -> f64 {
        debug_assert_ne!(self.phase, Phase::Empty);
        let n = self.n();
        let t = self.t;
        // Stages 1..11, the last on the step end, then f at the end if the step is accepted.
        let mut times = [t_next; STAGES];
        for (ts, &c) in times.iter_mut().zip(&C[1..STAGES - 1]) {
            *ts = t + c * h;
        }
        sys.upcoming(&times);
        for (s, &c) in C.iter().enumerate().take(STAGES).skip(1) {
            self.fill_stage(s, h);
            // c₁₂ = 1: the last stage sits exactly on the (possibly clipped) step end.
            let ts = if s == STAGES - 1 { t_next } else { t + c * h };
            sys.rhs(ts, self.stage.as_ref(), self.k[s].as_mut());
        }
        self.evals += (STAGES - 1) as u64;

        let x0 = &self.x0.as_ref()[..n];
        let x1 = &mut self.x1.as_mut()[..n];
        let atol = &self.atol.as_ref()[..n];
        let k: [&[f64]; STAGES] = std::array::from_fn(|j| &self.k[j].as_ref()[..n]);
        let (mut err5, mut err3) = (0.0, 0.0);
        let mut finite = true;
        for i in 0..n {
            let (mut sb, mut s5, mut s3) = (0.0, 0.0, 0.0);
            for j in 0..STAGES {
                let kj = k[j][i];
                sb += B[j] * kj;
                s5 += E5[j] * kj;
                s3 += E3[j] * kj;
            }
            let xn = x0[i] + h * sb;
            x1[i] = xn;
            finite &= xn.is_finite();
            let sc = atol[i] + self.rtol * x0[i].abs().max(xn.abs());
            err5 += scaled(s5, sc).powi(2);
            err3 += scaled(s3, sc).powi(2);
        }
        // II.10 (10.17): the third-order estimate damps the fifth-order one where both are
        // large, making the combination behave like an eighth-order estimate.
        let mut deno = err5 + 0.01 * err3;
        if deno <= 0.0 {
            deno = 1.0;
        }
        let norm = h.abs() * err5 / (n as f64 * deno).sqrt();

        self.h = h;
        self.t_next = t_next;
        self.phase = Phase::Attempted;
        self.nonfinite = !finite || norm.is_nan();
        if self.nonfinite {
            f64::INFINITY
        } else {
            norm
        }
    }

    /// f at the end of the last attempt, once.
    fn finish_step<S: OdeSystem + ?Sized>(&mut self, sys: &mut S) {
        debug_assert!(self.phase >= Phase::Attempted);
        if self.phase == Phase::Attempted {
            sys.rhs(self.t_next, self.x1.as_ref(), self.k[FSAL].as_mut());
            self.evals += 1;
            self.phase = Phase::Finished;
        }
    }

    /// Stages 14..16 and the coefficients r₁..r₄, once per step.
    fn prepare<S: OdeSystem + ?Sized>(&mut self, sys: &mut S) {
        debug_assert!(self.phase >= Phase::Finished);
        if self.phase == Phase::Dense {
            return;
        }
        let (t, h, n) = (self.t, self.h, self.n());
        if self.coef[0].as_ref().len() != n {
            self.coef = std::array::from_fn(|_| B::zeroed(n));
        }
        let mut times = [0.0; EXTENDED - FSAL - 1];
        for (ts, &c) in times.iter_mut().zip(&C[FSAL + 1..]) {
            *ts = t + c * h;
        }
        sys.upcoming(&times);
        for (s, &c) in C.iter().enumerate().skip(FSAL + 1) {
            self.fill_stage(s, h);
            sys.rhs(t + c * h, self.stage.as_ref(), self.k[s].as_mut());
        }
        self.evals += (EXTENDED - FSAL - 1) as u64;
        let (x0, x1) = (&self.x0.as_ref()[..n], &self.x1.as_ref()[..n]);
        let (k1, k13) = (&self.k[0].as_ref()[..n], &self.k[FSAL].as_ref()[..n]);
        let k: [&[f64]; EXTENDED] = std::array::from_fn(|j| &self.k[j].as_ref()[..n]);
        let [c0, c1, c2, r1, r2, r3, r4] = &mut self.coef;
        let mut r = [r1, r2, r3, r4].map(|b| &mut b.as_mut()[..n]);
        let (c0, c1, c2) = (
            &mut c0.as_mut()[..n],
            &mut c1.as_mut()[..n],
            &mut c2.as_mut()[..n],
        );
        for i in 0..n {
            let dy = x1[i] - x0[i];
            let b = h * k1[i] - dy;
            c0[i] = dy;
            c1[i] = b;
            c2[i] = dy - h * k13[i] - b;
            // r_m = h Σ_j d_mj k_j, summed over j in order from 0 (zero coefficients skipped).
            for (row, rm) in D.iter().zip(&mut r) {
                let mut sum = 0.0;
                for (&d, kj) in row.iter().zip(&k) {
                    if d != 0.0 {
                        sum += d * kj[i];
                    }
                }
                rm[i] = sum * h;
            }
        }
        self.phase = Phase::Dense;
    }

    /// The continuous extension at θ; prepared and buffers validated.
    #[inline]
    fn interpolate(&self, theta: f64, out: &mut [f64]) {
        debug_assert_eq!(self.phase, Phase::Dense);
        let n = self.n();
        let s = 1.0 - theta;
        let x0 = &self.x0.as_ref()[..n];
        let c: [&[f64]; COEFFICIENTS] = std::array::from_fn(|m| &self.coef[m].as_ref()[..n]);
        for (i, o) in out[..n].iter_mut().enumerate() {
            let p = c[3][i] + theta * (c[4][i] + s * (c[5][i] + theta * c[6][i]));
            *o = x0[i] + theta * (c[0][i] + s * (c[1][i] + theta * (c[2][i] + s * p)));
        }
    }

    /// Starting step (Hairer, Nørsett & Wanner, II.4) for an eighth-order method; the same
    /// heuristic as DP5's with the exponent 1/8. Requires a loaded start; one evaluation.
    fn first_step<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h_max: f64, span: f64) -> f64 {
        let n = self.n();
        let nf = n as f64;
        let (mut d0, mut d1) = (0.0, 0.0);
        {
            let (x0, atol, k1) = (self.x0.as_ref(), self.atol.as_ref(), self.k[0].as_ref());
            for i in 0..n {
                let sc = atol[i] + self.rtol * x0[i].abs();
                d0 += scaled(x0[i], sc).powi(2);
                d1 += scaled(k1[i], sc).powi(2);
            }
        }
        let (d0, d1) = ((d0 / nf).sqrt(), (d1 / nf).sqrt());
        let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        if !is_positive_finite(h0) {
            h0 = 1e-6;
        }
        h0 = h0.min(h_max).min(span);
        {
            let (x0, k1) = (self.x0.as_ref(), self.k[0].as_ref());
            for (i, o) in self.stage.as_mut()[..n].iter_mut().enumerate() {
                *o = x0[i] + h0 * k1[i];
            }
        }
        sys.rhs(self.t + h0, self.stage.as_ref(), self.k[1].as_mut());
        self.evals += 1;
        let mut d2 = 0.0;
        {
            let (x0, atol) = (self.x0.as_ref(), self.atol.as_ref());
            let (k1, k2) = (self.k[0].as_ref(), self.k[1].as_ref());
            for i in 0..n {
                let sc = atol[i] + self.rtol * x0[i].abs();
                d2 += scaled(k2[i] - k1[i], sc).powi(2);
            }
        }
        let d2 = (d2 / nf).sqrt() / h0;
        let dm = d1.max(d2);
        let h1 = if dm <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dm).powf(1.0 / 8.0)
        };
        let h = (100.0 * h0).min(h1).min(h_max).min(span);
        if is_positive_finite(h) {
            h
        } else {
            h0
        }
    }
}

impl<B: StateBuf> Embedded for Dop853Stepper<B> {
    const CONTROL: Control = CONTROL;
    fn load<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, t: f64, x: &[f64]) {
        self.load_start(sys, t, x)
    }
    fn initial_step<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h_max: f64, span: f64) -> f64 {
        self.first_step(sys, h_max, span)
    }
    fn attempt<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h: f64, t_next: f64) -> f64 {
        self.attempt_step(sys, h, t_next)
    }
    fn finish<S: OdeSystem + ?Sized>(&mut self, sys: &mut S) {
        self.finish_step(sys)
    }
    fn prepare_dense<S: OdeSystem + ?Sized>(&mut self, sys: &mut S) {
        self.prepare(sys)
    }
    fn dense_into(&self, theta: f64, out: &mut [f64]) {
        self.interpolate(theta, out)
    }
    /// The end of the step becomes the start; f there (stage 13) becomes stage 1 (FSAL).
    fn accept(&mut self) {
        debug_assert!(self.phase >= Phase::Finished);
        std::mem::swap(&mut self.x0, &mut self.x1);
        self.k.swap(0, FSAL);
        self.t = self.t_next;
        self.phase = Phase::Loaded;
    }
    fn end_state(&self) -> &[f64] {
        self.x1.as_ref()
    }
    fn last_nonfinite(&self) -> bool {
        self.nonfinite
    }
    fn rhs_evals(&self) -> u64 {
        self.evals
    }
}

/// DOP853 for the adaptive driver ([`adaptive::drive_pair`]).
pub(crate) struct Dop853;

impl adaptive::Pair for Dop853 {
    type Stepper<B: StateBuf> = Dop853Stepper<B>;
    fn build<B: StateBuf>(
        dim: usize,
        rtol: f64,
        atol: &[f64],
    ) -> Result<Dop853Stepper<B>, IntegrateError> {
        Dop853Stepper::with_buffers(dim, rtol, atol)
    }
}

#[cfg(test)]
mod tableau_tests {
    //! The coefficients against the Runge–Kutta order conditions, tree by tree (Butcher): for
    //! every rooted tree t, Σᵢ bᵢ Φᵢ(t) = 1/γ(t). All 200 trees up to order 8 are generated
    //! here, so a mistyped digit in any coefficient fails one of these checks.

    use super::*;

    /// Residual allowed for a satisfied condition, relative to the size of its terms: the
    /// measured worst is 3.8e-15 (b̂₅ at order 5).
    const TOL: f64 = 1e-14;

    /// Rooted trees up to `max` order: `(order, children)` with children as indices into the
    /// list (non-increasing, so each multiset of subtrees appears once).
    fn trees(max: usize) -> Vec<(usize, Vec<usize>)> {
        fn pick(
            all: &[(usize, Vec<usize>)],
            remaining: usize,
            below: usize,
            cur: &mut Vec<usize>,
            out: &mut Vec<Vec<usize>>,
        ) {
            if remaining == 0 {
                out.push(cur.clone());
                return;
            }
            for idx in (0..below).rev() {
                if all[idx].0 <= remaining {
                    cur.push(idx);
                    pick(all, remaining - all[idx].0, idx + 1, cur, out);
                    cur.pop();
                }
            }
        }
        let mut all = vec![(1, vec![])];
        for order in 2..=max {
            let mut found = Vec::new();
            pick(&all, order - 1, all.len(), &mut Vec::new(), &mut found);
            all.extend(found.into_iter().map(|c| (order, c)));
        }
        all
    }

    /// Φ(t) per stage (over all 16 stages) and γ(t) for each tree.
    fn elementary(trees: &[(usize, Vec<usize>)]) -> Vec<([f64; EXTENDED], f64)> {
        let mut out: Vec<([f64; EXTENDED], f64)> = Vec::with_capacity(trees.len());
        for (order, children) in trees {
            let mut phi = [1.0; EXTENDED];
            let mut gamma = *order as f64;
            for &u in children {
                let (phi_u, gamma_u) = out[u];
                for (s, p) in phi.iter_mut().enumerate() {
                    *p *= (0..EXTENDED).map(|j| A[s][j] * phi_u[j]).sum::<f64>();
                }
                gamma *= gamma_u;
            }
            out.push((phi, gamma));
        }
        out
    }

    /// Largest |Σ wᵢ Φᵢ(t) − θ^ρ/γ(t)| over the trees of exactly order `rho`, relative to
    /// 1 + Σ |wᵢ Φᵢ(t)| (the size of the terms, so rounding of large coefficients is allowed for).
    fn residual(w: &[f64], rho: usize, theta: f64) -> f64 {
        let ts = trees(rho);
        let el = elementary(&ts);
        ts.iter()
            .zip(&el)
            .filter(|((order, _), _)| *order == rho)
            .map(|(_, (phi, gamma))| {
                let lhs: f64 = w.iter().zip(phi).map(|(a, b)| a * b).sum();
                let size: f64 = w.iter().zip(phi).map(|(a, b)| (a * b).abs()).sum();
                (lhs - theta.powi(rho as i32) / gamma).abs() / (1.0 + size)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn tree_counts_are_the_known_ones() {
        // OEIS A000081: 1, 1, 2, 4, 9, 20, 48, 115, 286 rooted trees of order 1..9.
        let ts = trees(9);
        let counts: Vec<usize> = (1..=9)
            .map(|n| ts.iter().filter(|(o, _)| *o == n).count())
            .collect();
        assert_eq!(counts, [1, 1, 2, 4, 9, 20, 48, 115, 286]);
    }

    #[test]
    fn rows_sum_to_nodes() {
        for (s, row) in A.iter().enumerate() {
            let sum: f64 = row.iter().sum();
            let size: f64 = row.iter().map(|a| a.abs()).sum();
            assert!(
                (sum - C[s]).abs() <= 4.0 * f64::EPSILON * size.max(1.0),
                "row {s}: {sum} vs {}",
                C[s]
            );
            // Explicit: nothing on or above the diagonal.
            assert!(row[s..].iter().all(|&a| a == 0.0), "row {s}");
        }
    }

    #[test]
    fn weights_have_order_eight_and_not_nine() {
        for rho in 1..=8 {
            let r = residual(&B, rho, 1.0);
            eprintln!("dop853 b, order {rho}: worst residual {r:.2e}");
            // Measured ≤ 1.6e-15 (the f64 rounding of the 30-digit coefficients, some of size
            // 40); a coefficient wrong in its 12th digit gives ≥ 1e-12.
            assert!(r <= TOL, "order {rho}: residual {r:e}");
        }
        // The order-9 conditions fail: the method is of order exactly 8 (measured 2.6e-5).
        let r9 = residual(&B, 9, 1.0);
        eprintln!("dop853 b, order 9: worst residual {r9:.2e}");
        assert!((1e-5..=1e-4).contains(&r9), "order 9 residual {r9:e}");
    }

    #[test]
    fn embedded_weights_have_orders_five_and_three() {
        let bhat5: Vec<f64> = B.iter().zip(&E5).map(|(b, e)| b - e).collect();
        let bhat3: Vec<f64> = B.iter().zip(&E3).map(|(b, e)| b - e).collect();
        for rho in 1..=5 {
            let r = residual(&bhat5, rho, 1.0);
            eprintln!("dop853 b̂5 order {rho}: {r:.2e}");
            assert!(r <= TOL, "b̂5 order {rho}: {r:e}");
        }
        for rho in 1..=3 {
            let r = residual(&bhat3, rho, 1.0);
            eprintln!("dop853 b̂3 order {rho}: {r:.2e}");
            assert!(r <= TOL, "b̂3 order {rho}: {r:e}");
        }
        // One order more fails for each, or the estimates would measure nothing.
        let (r6, r4) = (residual(&bhat5, 6, 1.0), residual(&bhat3, 4, 1.0));
        eprintln!("dop853 b̂5 order 6 residual {r6:.2e}, b̂3 order 4 residual {r4:.2e}");
        assert!(r6 >= 1e-4, "b̂5 order 6 residual {r6:e}");
        assert!(r4 >= 1e-3, "b̂3 order 4 residual {r4:e}");
        // The third-order formula uses stages 1, 9, 12 only.
        let used: Vec<usize> = (0..STAGES).filter(|&i| bhat3[i].abs() > 1e-15).collect();
        assert_eq!(used, [0, 8, 11]);
    }

    /// Weights wᵢ(θ) of the continuous extension over the 16 stages, read off `interpolate`.
    fn dense_weights(theta: f64) -> [f64; EXTENDED] {
        let s = 1.0 - theta;
        std::array::from_fn(|i| {
            let b = if i < STAGES { B[i] } else { 0.0 };
            let d1 = if i == 0 { 1.0 } else { 0.0 };
            let d13 = if i == FSAL { 1.0 } else { 0.0 };
            let p = D[0][i] + theta * (D[1][i] + s * (D[2][i] + theta * D[3][i]));
            theta * b
                + theta * s * (d1 - b)
                + theta * theta * s * (2.0 * b - d1 - d13)
                + theta * theta * s * s * p
        })
    }

    #[test]
    fn continuous_extension_has_order_seven_for_every_theta() {
        for &theta in &[0.1, 0.3, 0.5, 0.77, 0.95] {
            let w = dense_weights(theta);
            for rho in 1..=7 {
                let r = residual(&w, rho, theta);
                eprintln!("dop853 dense θ {theta} order {rho}: {r:.2e}");
                // Measured ≤ 2.3e-15 relative to the size of the terms.
                assert!(r <= TOL, "θ {theta}, order {rho}: residual {r:e}");
            }
            // Not of order 8 at interior θ (measured 7.5e-6 … 1.0e-4 at these θ).
            let r8 = residual(&w, 8, theta);
            eprintln!("dop853 dense θ {theta}: order 8 residual {r8:.2e}");
            assert!(r8 >= 1e-7, "θ {theta}: order 8 residual {r8:e}");
        }
        // At θ = 1 the extension is the step itself; at θ = 0 it is the start.
        let w1 = dense_weights(1.0);
        assert!(w1[..STAGES]
            .iter()
            .zip(&B)
            .all(|(p, q)| (p - q).abs() < 1e-15));
        assert!(w1[STAGES..].iter().all(|p| p.abs() < 1e-15));
        assert!(dense_weights(0.0).iter().all(|&p| p == 0.0));
    }
}
