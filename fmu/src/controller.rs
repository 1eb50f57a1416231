//! The ESC controller of paper eq. (3) as a co-simulation slave: dû/dt = k·J·ω·cos ωt,
//! u_i = c_i·û + a_i·ω·cos ωt, integrated in closed form between communication points.

/// The input J over a step: J(s) = j0 + j1·(s − t0) on [t0, t0 + h].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearInput {
    /// Value at the step start.
    pub j0: f64,
    /// Slope (from fmi2SetRealInputDerivatives; 0 when the host gives none).
    pub j1: f64,
}

/// Gains of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EscGains {
    /// Learning rate k.
    pub k: f64,
    /// Dither frequency ω (> 0).
    pub omega: f64,
}

/// sin ωt and cos ωt at one time, cached because a step's end is the next step's start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase {
    /// The time.
    pub t: f64,
    /// sin ωt.
    pub sin: f64,
    /// cos ωt.
    pub cos: f64,
}

impl Phase {
    /// The phase at t.
    #[inline]
    pub fn at(omega: f64, t: f64) -> Phase {
        let (sin, cos) = (omega * t).sin_cos();
        Phase { t, sin, cos }
    }
}

/// û(t0 + h) − û(t0) for J linear over the step, exactly:
/// k·∫ (j0 + j1·(s − t0))·ω·cos ωs ds
///   = k·[ j0·(sin ωt1 − sin ωt0) + j1·(h·sin ωt1 + (cos ωt1 − cos ωt0)/ω) ]
/// (the second term by parts).
#[inline]
pub fn increment(g: EscGains, input: LinearInput, p0: Phase, p1: Phase) -> f64 {
    let h = p1.t - p0.t;
    let mut d = input.j0 * (p1.sin - p0.sin);
    if input.j1 != 0.0 {
        d += input.j1 * (h * p1.sin + (p1.cos - p0.cos) / g.omega);
    }
    g.k * d
}

/// dû/dt at a time with phase p and input value j.
#[inline]
pub fn u_hat_rate(g: EscGains, j: f64, p: Phase) -> f64 {
    g.k * j * g.omega * p.cos
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Midpoint-rule quadrature of k·J(s)·ω·cos ωs: an independent reference.
    fn quadrature(g: EscGains, input: LinearInput, t0: f64, t1: f64) -> f64 {
        let m = 200_000;
        let h = (t1 - t0) / m as f64;
        (0..m)
            .map(|i| {
                let s = t0 + (i as f64 + 0.5) * h;
                g.k * (input.j0 + input.j1 * (s - t0)) * g.omega * (g.omega * s).cos() * h
            })
            .sum()
    }

    #[test]
    fn constant_and_linear_inputs_match_quadrature() {
        let g = EscGains {
            k: 5.0,
            omega: 50.0,
        };
        for (j0, j1, t0, t1) in [
            (4.0, 0.0, 0.3, 0.41),
            (1.5, -2.0, 1.0, 1.2),
            (0.0, 3.0, 2.0, 2.013),
        ] {
            let input = LinearInput { j0, j1 };
            let exact = increment(g, input, Phase::at(g.omega, t0), Phase::at(g.omega, t1));
            let q = quadrature(g, input, t0, t1);
            assert!((exact - q).abs() < 1e-9, "{exact} vs {q}");
        }
    }

    #[test]
    fn rate_is_the_derivative_of_the_increment() {
        let g = EscGains {
            k: 2.0,
            omega: 50.0,
        };
        let input = LinearInput { j0: 0.7, j1: 0.0 };
        let (t, e) = (0.37, 1e-6);
        let d = increment(
            g,
            input,
            Phase::at(g.omega, t - e),
            Phase::at(g.omega, t + e),
        ) / (2.0 * e);
        let r = u_hat_rate(g, 0.7, Phase::at(g.omega, t));
        assert!((d - r).abs() < 1e-6 * r.abs().max(1.0));
    }
}
