//! Higher-order averaging of the pulled-back loop: the O(1/ω) term of the averaged field
//! vanishes under one sine dither, and the first correction that does not, O(1/ω²).
//!
//! In the fast time τ = ωt the loop is dy/dτ = ε·F(τ, y), ε = 1/ω; the near-identity
//! transformation y = z + ε·u₁ + ε²·u₂ (Sanders, Verhulst & Murdock, ch. 2–3) gives
//! dz/dτ = ε·g₁ + ε²·g₂ + ε³·g₃ + …, with g₁ = ⟨F⟩, g₂ = ⟨DF·u₁⟩,
//! g₃ = ⟨DF·u₂ + ½·D²F(u₁, u₁)⟩ and u₁, u₂ zero-mean antiderivatives. The one idea: τ ↦ π − τ
//! keeps sin τ and turns u₁ around, so g₂ = 0 and the slow field is z' = g₁ + g₃/ω². Two routes
//! compute the same terms: [`Symbolic`] (exact harmonics, when F is polynomial in sin τ) and
//! [`Spectral`] (N phases, any f).

use std::collections::BTreeMap;
use std::f64::consts::TAU;

use vocesc_core::average::AveragedField;
use vocesc_core::expr::{add, mul, Expr, Tape};
use vocesc_core::{Model, Plant};

use crate::exact::{mono_expr, PHASE};
use crate::fields::Fields;
use crate::normal::{Atom, Poly};

/// One harmonic of a trigonometric polynomial in τ: cos kτ (k = 0: the constant) or sin kτ.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Wave {
    Cos(u32),
    Sin(u32),
}

impl Wave {
    fn at(self, tau: f64) -> f64 {
        match self {
            Wave::Cos(k) => (k as f64 * tau).cos(),
            Wave::Sin(k) => (k as f64 * tau).sin(),
        }
    }
}

/// Σ coefficient(z)·wave(τ).
#[derive(Clone, Debug, Default)]
struct Trig(BTreeMap<Wave, Expr>);

fn is_zero(e: &Expr) -> bool {
    matches!(e, Expr::Num(v) if *v == 0.0)
}

impl Trig {
    fn constant(e: Expr) -> Trig {
        let mut t = Trig::default();
        t.push(Wave::Cos(0), e);
        t
    }

    fn push(&mut self, w: Wave, e: Expr) {
        if is_zero(&e) || matches!(w, Wave::Sin(0)) {
            return;
        }
        let slot = self.0.entry(w).or_insert(Expr::Num(0.0));
        *slot = add(slot.clone(), e);
        if is_zero(slot) {
            self.0.remove(&w);
        }
    }

    fn add(&self, o: &Trig) -> Trig {
        let mut t = self.clone();
        for (w, e) in &o.0 {
            t.push(*w, e.clone());
        }
        t
    }

    fn sub(&self, o: &Trig) -> Trig {
        let mut t = self.clone();
        for (w, e) in &o.0 {
            t.push(*w, vocesc_core::expr::neg(e.clone()));
        }
        t
    }

    fn scale(&self, c: &Expr) -> Trig {
        let mut t = Trig::default();
        for (w, e) in &self.0 {
            t.push(*w, mul(c.clone(), e.clone()));
        }
        t
    }

    fn mul(&self, o: &Trig) -> Trig {
        let half = |e: Expr| mul(Expr::Num(0.5), e);
        let mut t = Trig::default();
        for (wa, a) in &self.0 {
            for (wb, b) in &o.0 {
                let p = mul(a.clone(), b.clone());
                let (plus, minus) = match (wa, wb) {
                    (Wave::Cos(k), Wave::Cos(l)) => (
                        (Wave::Cos(k + l), half(p.clone())),
                        (Wave::Cos(k.abs_diff(*l)), half(p)),
                    ),
                    (Wave::Sin(k), Wave::Sin(l)) => (
                        (Wave::Cos(k + l), half(vocesc_core::expr::neg(p.clone()))),
                        (Wave::Cos(k.abs_diff(*l)), half(p)),
                    ),
                    (Wave::Sin(k), Wave::Cos(l)) | (Wave::Cos(l), Wave::Sin(k)) => {
                        // sin kτ·cos lτ = ½ sin (k+l)τ + ½ sin (k−l)τ
                        let diff = if k >= l {
                            (Wave::Sin(k - l), half(p.clone()))
                        } else {
                            (Wave::Sin(l - k), half(vocesc_core::expr::neg(p.clone())))
                        };
                        ((Wave::Sin(k + l), half(p)), diff)
                    }
                };
                t.push(plus.0, plus.1);
                t.push(minus.0, minus.1);
            }
        }
        t.simplified()
    }

    fn simplified(self) -> Trig {
        let mut t = Trig::default();
        for (w, e) in self.0 {
            t.push(w, e.simplify());
        }
        t
    }

    fn mean(&self) -> Expr {
        self.0.get(&Wave::Cos(0)).cloned().unwrap_or(Expr::Num(0.0))
    }

    /// The zero-mean antiderivative in τ of the non-constant part.
    fn antiderivative(&self) -> Trig {
        let mut t = Trig::default();
        for (w, e) in &self.0 {
            match *w {
                Wave::Cos(0) | Wave::Sin(0) => {}
                Wave::Cos(k) => t.push(Wave::Sin(k), mul(Expr::Num(1.0 / k as f64), e.clone())),
                Wave::Sin(k) => t.push(Wave::Cos(k), mul(Expr::Num(-1.0 / k as f64), e.clone())),
            }
        }
        t
    }

    fn diff(&self, var: &str) -> Trig {
        let mut t = Trig::default();
        for (w, e) in &self.0 {
            t.push(*w, e.diff(var));
        }
        t
    }
}

/// F_i as Σ_n c_n(z)·s^n, when it is a polynomial in s.
fn polynomial_in_phase(e: &Expr) -> Option<Vec<Expr>> {
    let p = Poly::from_expr(e).ok()?;
    let mut coef: Vec<Expr> = Vec::new();
    for (m, c) in p.terms() {
        let mut n = 0usize;
        for (a, k) in m.factors() {
            match a {
                Atom::Sym(s) if s == PHASE && k > 0 => n = k as usize,
                a if a.to_expr().depends_on(PHASE) => return None,
                _ => {}
            }
        }
        if coef.len() <= n {
            coef.resize(n + 1, Expr::Num(0.0));
        }
        let rest = mono_expr(m, c, |a| !matches!(a, Atom::Sym(s) if s == PHASE));
        coef[n] = add(coef[n].clone(), rest);
    }
    Some(coef)
}

/// The higher-order terms in closed form (every F_i polynomial in s).
#[derive(Clone, Debug)]
pub struct Symbolic {
    /// g₁ = ⟨F⟩ per component.
    pub g1: Vec<Expr>,
    /// g₂ = ⟨DF·u₁⟩ per component (identically zero by the module doc's symmetry).
    pub g2: Vec<Expr>,
    /// Whether the normal form finds every component of g₂ identically zero.
    pub g2_vanishes: bool,
    /// g₃ per component, in the factored normal form where it could be formed.
    pub g3: Vec<Expr>,
    u1: Vec<Trig>,
    u2: Vec<Trig>,
}

impl Symbolic {
    /// The terms for `fields` from the pulled-back field `transformed` (see
    /// [`crate::exact::ExactAverage::transformed`]); `None` when some F_i is not a polynomial in
    /// s (a kink or another function of a dithered velocity).
    pub fn derive(fields: &Fields, transformed: &[Expr]) -> Option<Symbolic> {
        let state = &fields.state;
        let d = state.len();
        let s = Trig(BTreeMap::from([(Wave::Sin(1), Expr::Num(1.0))]));
        let mut f = Vec::with_capacity(d);
        for e in transformed {
            let coef = polynomial_in_phase(e)?;
            let mut t = Trig::default();
            let mut power = Trig::constant(Expr::Num(1.0));
            for c in coef {
                t = t.add(&power.scale(&c));
                power = power.mul(&s);
            }
            f.push(t.simplified());
        }
        let g1: Vec<Expr> = f.iter().map(Trig::mean).collect();
        let ft: Vec<Trig> = f
            .iter()
            .zip(&g1)
            .map(|(t, g)| t.sub(&Trig::constant(g.clone())))
            .collect();
        let u1: Vec<Trig> = ft.iter().map(Trig::antiderivative).collect();
        // DF_im and Du1_im.
        let df: Vec<Vec<Trig>> = f
            .iter()
            .map(|t| state.iter().map(|v| t.diff(v)).collect())
            .collect();
        let du1: Vec<Vec<Trig>> = u1
            .iter()
            .map(|t| state.iter().map(|v| t.diff(v)).collect())
            .collect();
        let df_u1: Vec<Trig> = (0..d)
            .map(|i| (0..d).fold(Trig::default(), |acc, m| acc.add(&df[i][m].mul(&u1[m]))))
            .collect();
        let g2: Vec<Expr> = df_u1.iter().map(Trig::mean).collect();
        let g2_vanishes = g2
            .iter()
            .all(|e| crate::normal::is_zero(e).unwrap_or(false));
        let u2: Vec<Trig> = (0..d)
            .map(|i| {
                let mut r = df_u1[i].sub(&Trig::constant(g2[i].clone()));
                for (m, g) in g1.iter().enumerate() {
                    r = r.sub(&du1[i][m].scale(g));
                }
                r.antiderivative()
            })
            .collect();
        let g3: Vec<Expr> = (0..d)
            .map(|i| {
                let mut acc = Trig::default();
                for m in 0..d {
                    acc = acc.add(&df[i][m].mul(&u2[m]));
                    for l in 0..d {
                        let h = df[i][m].diff(&state[l]);
                        if h.0.is_empty() {
                            continue;
                        }
                        acc = acc.add(&h.mul(&u1[m].mul(&u1[l])).scale(&Expr::Num(0.5)));
                    }
                }
                let e = acc.mean();
                match Poly::from_expr(&e) {
                    Ok(p) => p.to_factored_expr(),
                    Err(_) => e,
                }
            })
            .collect();
        Some(Symbolic {
            g1,
            g2,
            g2_vanishes,
            g3,
            u1,
            u2,
        })
    }
}

/// The compiled symbolic terms: the corrected field and the lift.
#[derive(Clone, Debug)]
pub struct Compiled {
    dim: usize,
    /// g₁ then g₃ over the state.
    g: Tape,
    /// Ŷ over the state.
    y: Tape,
    /// Coefficients of u₁ and u₂ over the state, and which component/order/harmonic each is.
    coef: Tape,
    waves: Vec<(usize, usize, Wave)>,
    out: Vec<f64>,
    coef_out: Vec<f64>,
}

impl Compiled {
    /// Compile `sym` for `model` (parameters folded in).
    pub fn new(
        model: &Model,
        fields: &Fields,
        sym: &Symbolic,
    ) -> Result<Self, Box<vocesc_core::Error>> {
        let names = model.state_names();
        let inputs: Vec<&str> = names.iter().map(String::as_str).collect();
        let plant = Plant::new(model)?;
        let mut gs = sym.g1.clone();
        gs.extend(sym.g3.iter().cloned());
        let mut exprs = Vec::new();
        let mut waves = Vec::new();
        for (order, us) in [(1usize, &sym.u1), (2, &sym.u2)] {
            for (i, t) in us.iter().enumerate() {
                for (w, e) in &t.0 {
                    waves.push((order, i, *w));
                    exprs.push(e.clone());
                }
            }
        }
        let dim = names.len();
        Ok(Compiled {
            dim,
            g: plant.compile(&gs, &inputs, "the higher-order averaged field")?,
            y: plant.compile(&fields.y, &inputs, "the dither field")?,
            coef: plant.compile(&exprs, &inputs, "the near-identity transformation")?,
            coef_out: vec![0.0; exprs.len()],
            waves,
            out: vec![0.0; 2 * dim],
        })
    }

    /// (g₁(z), g₃(z)).
    pub fn terms(&mut self, z: &[f64]) -> (Vec<f64>, Vec<f64>) {
        self.g.eval(z, &mut self.out);
        (self.out[..self.dim].to_vec(), self.out[self.dim..].to_vec())
    }

    /// u₁(τ, z) (order 1) or u₂(τ, z) (order 2).
    pub fn u(&mut self, order: usize, tau: f64, z: &[f64]) -> Vec<f64> {
        self.coef.eval(z, &mut self.coef_out);
        let mut u = vec![0.0; self.dim];
        for ((o, i, w), c) in self.waves.iter().zip(&self.coef_out) {
            if *o == order {
                u[*i] += c * w.at(tau);
            }
        }
        u
    }

    /// The state y0 maps to under the near-identity transformation at τ = 0 (the averaged
    /// system's initial value): z with y0 = z + u₁(0, z)/ω [+ u₂(0, z)/ω²], by `order` + 1
    /// fixed-point steps from y0 (each gains one power of 1/ω, so this is exact to the order
    /// the lift needs; iterating on would diverge where 1/ω is not small).
    pub fn initial(&mut self, y0: &[f64], omega: f64, order: usize) -> Vec<f64> {
        let mut z = y0.to_vec();
        for _ in 0..=order {
            let u1 = self.u(1, 0.0, &z);
            let u2 = if order >= 2 {
                self.u(2, 0.0, &z)
            } else {
                vec![0.0; self.dim]
            };
            z = (0..self.dim)
                .map(|i| y0[i] - u1[i] / omega - u2[i] / (omega * omega))
                .collect();
        }
        z
    }

    /// The lifted state Φ_{sin ωt}(z + u₁/ω [+ u₂/ω²]) at time t.
    pub fn lift(&mut self, t: f64, z: &[f64], omega: f64, order: usize) -> Vec<f64> {
        let tau = (omega * t) % TAU;
        let u1 = self.u(1, tau, z);
        let u2 = if order >= 2 {
            self.u(2, tau, z)
        } else {
            vec![0.0; self.dim]
        };
        let y: Vec<f64> = (0..self.dim)
            .map(|i| z[i] + u1[i] / omega + u2[i] / (omega * omega))
            .collect();
        let mut yhat = vec![0.0; self.dim];
        self.y.eval(&y, &mut yhat);
        let s = tau.sin();
        y.iter().zip(&yhat).map(|(a, b)| a + s * b).collect()
    }

    /// The averaged field z' = g₁ + g₃/ω² (order 2) or g₁ (order 1) at frequency ω.
    pub fn field(&self, omega: f64, order: usize) -> CorrectedField {
        CorrectedField {
            compiled: self.clone(),
            inv_omega2: if order >= 2 {
                1.0 / (omega * omega)
            } else {
                0.0
            },
        }
    }
}

/// z' = g₁(z) + g₃(z)/ω², as a core averaged field.
#[derive(Clone, Debug)]
pub struct CorrectedField {
    compiled: Compiled,
    inv_omega2: f64,
}

impl AveragedField for CorrectedField {
    fn describe(&self) -> String {
        if self.inv_omega2 == 0.0 {
            "first-order average g1".into()
        } else {
            "average corrected to O(1/ω²): g1 + g3/ω²".into()
        }
    }
    fn dim(&self) -> usize {
        self.compiled.dim
    }
    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        let c = &mut self.compiled;
        c.g.eval(x, &mut c.out);
        let (g1, g3) = c.out.split_at(c.dim);
        for ((d, a), b) in dx.iter_mut().zip(g1).zip(g3) {
            *d = a + self.inv_omega2 * b;
        }
    }
}

/// The same terms numerically, at N phases (any f).
#[derive(Clone, Debug)]
pub struct Spectral {
    dim: usize,
    nodes: usize,
    /// F, DF (row-major), D²F (i, m, l) over (state, s).
    f: Tape,
    df: Tape,
    d2f: Tape,
    inputs: Vec<f64>,
    /// cos and sin of 2π·k·j/N, row k − 1 for harmonics k = 1..N/2 − 1, column j.
    cos: Vec<Vec<f64>>,
    sin: Vec<Vec<f64>>,
}

/// sin(2πj/N) for j < N (N divisible by 4) with the symmetries sin(π − τ) = sin τ and
/// sin(τ + π) = −sin τ exact in floating point, so that a kink at a node is sampled symmetrically
/// (sin π evaluates to 1.2e-16, not 0, and would break the cancellation that makes g₂ = 0).
fn symmetric_sines(n: usize) -> Vec<f64> {
    let q = n / 4;
    let mut s = vec![0.0; n];
    for j in 0..=q {
        let v = (TAU * j as f64 / n as f64).sin();
        s[j] = v;
        s[2 * q - j] = v;
        s[(2 * q + j) % n] = -v;
        s[(n - j) % n] = -v;
    }
    s
}

/// g₁, g₂, g₃ at one state.
#[derive(Clone, Debug, PartialEq)]
pub struct Terms {
    /// ⟨F⟩.
    pub g1: Vec<f64>,
    /// ⟨DF·u₁⟩.
    pub g2: Vec<f64>,
    /// max_j |(DF·u₁)(τ_j)| per component: the size of the terms whose mean g₂ is (so that
    /// |g₂| at rounding level against it means g₂ = 0).
    pub g2_scale: Vec<f64>,
    /// ⟨DF·u₂ + ½D²F(u₁, u₁)⟩.
    pub g3: Vec<f64>,
    /// max_j ‖u₁(τ_j)‖∞, the size of the first correction (times 1/ω).
    pub u1_size: f64,
}

impl Spectral {
    /// Compile F and its structural derivatives for `model` with `nodes` phases (even, ≥ 8).
    pub fn new(
        model: &Model,
        transformed: &[Expr],
        nodes: usize,
    ) -> Result<Self, Box<vocesc_core::Error>> {
        let names = model.state_names();
        let mut inputs: Vec<&str> = names.iter().map(String::as_str).collect();
        inputs.push(PHASE);
        let plant = Plant::new(model)?;
        let dim = names.len();
        let mut df = Vec::with_capacity(dim * dim);
        let mut d2f = Vec::with_capacity(dim * dim * dim);
        for fi in transformed {
            for m in &names {
                let dm = fi.diff(m);
                for l in &names {
                    d2f.push(dm.diff(l));
                }
                df.push(dm);
            }
        }
        let nodes = nodes.max(8).next_multiple_of(4);
        let table = |f: fn(f64) -> f64| -> Vec<Vec<f64>> {
            (1..nodes / 2)
                .map(|k| {
                    (0..nodes)
                        .map(|j| f(TAU * (k * j) as f64 / nodes as f64))
                        .collect()
                })
                .collect()
        };
        Ok(Spectral {
            cos: table(f64::cos),
            sin: table(f64::sin),
            dim,
            nodes,
            f: plant.compile(transformed, &inputs, "the pulled-back field")?,
            df: plant.compile(&df, &inputs, "its Jacobian")?,
            d2f: plant.compile(&d2f, &inputs, "its second derivatives")?,
            inputs: vec![0.0; dim + 1],
        })
    }

    /// Zero-mean antiderivative of samples at τ_j = 2πj/N (Nyquist harmonic dropped).
    fn antiderivative(&self, v: &[f64]) -> Vec<f64> {
        let n = self.nodes;
        let mut out = vec![0.0; n];
        for (k, (cos, sin)) in (1..).zip(self.cos.iter().zip(&self.sin)) {
            let dot = |w: &[f64]| v.iter().zip(w).map(|(x, c)| x * c).sum::<f64>();
            let a = dot(cos) * 2.0 / n as f64;
            let b = dot(sin) * 2.0 / n as f64;
            for ((o, c), s) in out.iter_mut().zip(cos).zip(sin) {
                *o += (a * s - b * c) / k as f64;
            }
        }
        out
    }

    /// g₁, g₂, g₃ at z.
    pub fn terms(&mut self, z: &[f64]) -> Terms {
        let (d, n) = (self.dim, self.nodes);
        let mut f = vec![vec![0.0; d]; n];
        let mut df = vec![vec![0.0; d * d]; n];
        let mut d2f = vec![vec![0.0; d * d * d]; n];
        self.inputs[..d].copy_from_slice(z);
        for (j, s) in symmetric_sines(n).into_iter().enumerate() {
            self.inputs[d] = s;
            self.f.eval(&self.inputs, &mut f[j]);
            self.df.eval(&self.inputs, &mut df[j]);
            self.d2f.eval(&self.inputs, &mut d2f[j]);
        }
        let mean = |rows: &[Vec<f64>], c: usize| rows.iter().map(|r| r[c]).sum::<f64>() / n as f64;
        let column = |rows: &[Vec<f64>], c: usize| rows.iter().map(|r| r[c]).collect::<Vec<_>>();
        let g1: Vec<f64> = (0..d).map(|i| mean(&f, i)).collect();
        // u1 by component; Du1 by entry.
        let u1: Vec<Vec<f64>> = (0..d)
            .map(|i| self.antiderivative(&column(&f, i)))
            .collect();
        let du1: Vec<Vec<f64>> = (0..d * d)
            .map(|e| self.antiderivative(&column(&df, e)))
            .collect();
        let mut dfu1 = vec![vec![0.0; d]; n];
        for j in 0..n {
            for i in 0..d {
                dfu1[j][i] = (0..d).map(|m| df[j][i * d + m] * u1[m][j]).sum();
            }
        }
        let g2: Vec<f64> = (0..d).map(|i| mean(&dfu1, i)).collect();
        let g2_scale: Vec<f64> = (0..d)
            .map(|i| dfu1.iter().map(|r| r[i].abs()).fold(0.0, f64::max))
            .collect();
        let u2: Vec<Vec<f64>> = (0..d)
            .map(|i| {
                let r: Vec<f64> = (0..n)
                    .map(|j| {
                        dfu1[j][i] - g2[i] - (0..d).map(|m| du1[i * d + m][j] * g1[m]).sum::<f64>()
                    })
                    .collect();
                self.antiderivative(&r)
            })
            .collect();
        let g3: Vec<f64> = (0..d)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let mut acc = 0.0;
                        for m in 0..d {
                            acc += df[j][i * d + m] * u2[m][j];
                            for l in 0..d {
                                acc += 0.5 * d2f[j][(i * d + m) * d + l] * u1[m][j] * u1[l][j];
                            }
                        }
                        acc
                    })
                    .sum::<f64>()
                    / n as f64
            })
            .collect();
        let u1_size = u1
            .iter()
            .flat_map(|c| c.iter().map(|v| v.abs()))
            .fold(0.0, f64::max);
        Terms {
            g1,
            g2,
            g2_scale,
            g3,
            u1_size,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(src: &str) -> Model {
        Model::parse(src, "t.toml", "t").unwrap()
    }

    const SPRING: &str = "[parameters]\nkappa = 4\nbeta = 0.5\n[plant]\ncoordinates = [\"x\"]\n\
        f = [\"-kappa*x - beta*x_dot - 0.2*x_dot^3\"]\nJ = \"(x - 1)^2\"\n[esc]\nc = [2]\n\
        a = [0.4]\nk = 3\nomega = 30\n[initial]\nq = [0.5]\n[simulation]\nt_end = 1\n";

    /// SPRING: its model, fields, pulled-back field F and F's symbolic terms.
    fn spring() -> (Model, Fields, Vec<Expr>, Symbolic) {
        let m = model(SPRING);
        let fields = Fields::of(&m).unwrap();
        let f = crate::exact::transformed_field(&fields).unwrap();
        let sym = Symbolic::derive(&fields, &f).expect("polynomial in s");
        (m, fields, f, sym)
    }

    /// The zero-mean antiderivative of samples at τ_j = 2πj/N, by hand: of 3 + cos τ − 2 sin 3τ
    /// it is sin τ + (2/3)·cos 3τ (the mean 3 dropped).
    #[test]
    fn the_spectral_antiderivative_is_the_zero_mean_integral() {
        let m = model(SPRING);
        let f = crate::exact::transformed_field(&Fields::of(&m).unwrap()).unwrap();
        let spec = Spectral::new(&m, &f, 64).unwrap();
        let tau = |j: usize| TAU * j as f64 / 64.0;
        let v: Vec<f64> = (0..64)
            .map(|j| 3.0 + tau(j).cos() - 2.0 * (3.0 * tau(j)).sin())
            .collect();
        let w = spec.antiderivative(&v);
        assert_eq!(w.len(), 64);
        for (j, got) in w.iter().enumerate() {
            let want = tau(j).sin() + 2.0 / 3.0 * (3.0 * tau(j)).cos();
            assert!((got - want).abs() < 1e-13, "τ_{j}: {got} vs {want}");
        }
    }

    /// The field of order 1 is g₁ and says so; that of order 2 is g₁ + g₃/ω² (ω = 30) and says
    /// so (the name is how an integration failure of check 6 tells the two apart).
    #[test]
    fn the_corrected_field_is_of_the_order_it_names() {
        let (m, fields, _, sym) = spring();
        let mut c = Compiled::new(&m, &fields, &sym).unwrap();
        let z = [0.5, 0.1, -0.3];
        let (g1, g3) = c.terms(&z);
        for (order, name, w) in [
            (1, "first-order average g1", 0.0),
            (2, "average corrected to O(1/ω²): g1 + g3/ω²", 1.0 / 900.0),
        ] {
            let mut field = c.field(30.0, order);
            assert_eq!(field.describe(), name);
            let mut dz = [0.0; 3];
            field.field(&z, &mut dz);
            for i in 0..3 {
                let want = g1[i] + w * g3[i];
                assert!(
                    (dz[i] - want).abs() < 1e-14 * (1.0 + want.abs()),
                    "order {order}, {i}"
                );
            }
        }
        assert!(g3.iter().any(|v| v.abs() > 1e-3), "{g3:?}");
    }

    /// g₂ vanishes symbolically, and the symbolic g₁, g₂, g₃ agree with the spectral ones.
    #[test]
    fn symbolic_and_spectral_terms_agree_and_g2_vanishes() {
        let (m, fields, f, sym) = spring();
        assert!(sym.g2_vanishes, "{:?}", sym.g2);
        let mut c = Compiled::new(&m, &fields, &sym).unwrap();
        let mut spec = Spectral::new(&m, &f, 64).unwrap();
        for z in [[0.5, 0.1, -0.3], [1.2, -0.7, 2.0], [-0.4, 0.0, 0.9]] {
            let (g1, g3) = c.terms(&z);
            let t = spec.terms(&z);
            for i in 0..3 {
                assert!((g1[i] - t.g1[i]).abs() < 1e-12, "g1[{i}] at {z:?}");
                assert!(
                    t.g2[i].abs() < 1e-12,
                    "spectral g2[{i}] = {} at {z:?}",
                    t.g2[i]
                );
                assert!(
                    (g3[i] - t.g3[i]).abs() < 1e-10 * (1.0 + g3[i].abs()),
                    "g3[{i}] at {z:?}: {} vs {}",
                    g3[i],
                    t.g3[i]
                );
            }
        }
    }
}
