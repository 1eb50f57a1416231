"""scipy oracle for the loop's periodic orbit (issue 30): vocesc's shooting against scipy's.

For mass_spring and the flapper the loop of paper eq. (3),

    q̈ = f(q, q̇) + C·û + A·ω·cos ωt,   dû/dt = k·J(q)·ω·cos ωt,

is written out here by hand from the model file's formulas (the file's formula text is checked to
be the one transcribed). scipy's solve_ivp (DOP853, rtol 1e-12, atol 1e-14; the flapper at rtol
1e-13, atol 1e-15) integrates one dither period: that is the period map P. At rtol 1e-12 scipy's
P on the flapper is off by 2e-10 in φ̇ (against rtol 1e-13 and 3e-14, which agree to 5e-13):
the kinks of |φ̇| cost DOP853 accuracy, and the slow pair (|1 − μ| = 0.0056) amplifies it into a
1.2e-9 shift of z, which the û ripple (∝ (z − 1)², d ripple/dz ≈ 550) turns into 6.5e-7. scipy.optimize.root (MINPACK's hybrd) solves P(x) − x = 0 from
a guess this file makes itself (100 periods from the model's initial state, as vocesc's warm-up
does, but integrated by scipy). The flapper's wing angle φ is cyclic (neither f nor J depends on
it): φ(0) = 0 is fixed, the other four components are solved for, and P(x)_φ is the drift per
period. On the orbit: the mean of each component is the integral of the state over the period
(appended to the ODE), divided by T; the ripple is max − min of the dense output on 2¹⁴ phases,
each extremum refined by a bounded scalar minimisation; the multipliers are the eigenvalues of
DP by central differences of P (step 1e-5·(1 + |x_j|), so rounding and the integrator's error
enter DP at ≈ 1e-12/1e-5 = 1e-7).

vocesc's side is `core/examples/orbit_json` (path in VOCESC_ORBIT, scripts/test passes it), at
its default settings (DOP853 rtol 1e-11, Newton to 1e-9), for the flapper at Newton tolerance
1e-10 (its slow pair has |1 − μ| = 0.0056, which amplifies the residual; see core/tests/orbit.rs).
"""

import json
import math
import os
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar, root

ROOT = Path(__file__).resolve().parents[2]
ORBIT = Path(os.environ.get("VOCESC_ORBIT", ROOT / "target" / "release" / "examples" / "orbit_json"))
TOLERANCES = {"mass_spring": (1e-12, 1e-14), "flapper": (1e-13, 1e-15)}
PHASES = 1 << 14


def mass_spring(p):
    def f(q, qd):
        return [-(p["alpha"] / p["m"]) * q[0] - (p["beta"] / p["m"]) * qd[0]]

    def j(q):
        return (q[0] - p["x_desired"]) ** 2

    return f, j, [3.0], [0.3], 5.0, 50.0


def flapper(p):
    def f(q, qd):
        zd, phid = qd
        return [-p["k_d1"] * abs(phid) * zd + p["g"] - p["k_L"] * phid ** 2,
                -p["k_d3"] * zd * phid - p["k_d2"] * abs(phid) * phid]

    def j(q):
        return (q[0] - p["z_desired"]) ** 2

    a = [p["a1"] / p["I_F"], p["a2"] / p["I_F"]]
    return f, j, [0.15, 1.0], a, 7.12e3, 2 * math.pi * p["f_flap"]


# The model file's text each transcription stands for (f, J, and the [esc] table as written).
PLANTS = {
    "mass_spring": (mass_spring, ["-(alpha/m)*x - (beta/m)*x_dot"], "(x - x_desired)^2",
                    {"c": [3], "a": [0.3], "k": 5, "omega": 50}, [False]),
    "flapper": (flapper, ["-k_d1*abs(phi_dot)*z_dot + g - k_L*phi_dot^2",
                          "-k_d3*z_dot*phi_dot - k_d2*abs(phi_dot)*phi_dot"], "(z - z_desired)^2",
                {"c": [0.15, 1], "a": ["a1/I_F", "a2/I_F"], "k": 7.12e3,
                 "omega": "2*pi*f_flap"}, [False, True]),
}


class Loop:
    def __init__(self, stem):
        with open(ROOT / "models" / f"{stem}.toml", "rb") as fh:
            raw = tomllib.load(fh)
        self.stem = stem
        make, f_text, j_text, esc, cyclic = PLANTS[stem]
        assert raw["plant"]["f"] == f_text and raw["plant"]["J"] == j_text, (
            f"models/{stem}.toml changed its formulas; transcribe them again into {__file__}")
        assert raw["esc"] == esc, f"models/{stem}.toml changed its [esc] table"
        p = {k: float(v) for k, v in raw["parameters"].items()}
        self.f, self.j, self.c, self.a, self.k, self.w = make(p)
        self.n = len(raw["plant"]["coordinates"])
        self.cyclic = cyclic
        init = raw["initial"]
        self.y0 = [float(v) for v in init["q"]] + [float(v) for v in init.get("q_dot", [0] * self.n)] \
            + [float(init.get("u_hat", 0))]
        self.T = 2 * math.pi / self.w
        self.d = 2 * self.n + 1
        self.free = [i for i in range(self.d) if not (i < self.n and cyclic[i])]

    def rhs(self, t, y):
        n, d = self.n, self.d
        q, qd, u = y[:n], y[n:2 * n], y[2 * n]
        dither = self.w * math.cos(self.w * t)
        acc = self.f(q, qd)
        out = [*qd, *(acc[i] + self.c[i] * u + self.a[i] * dither for i in range(n)),
               self.k * self.j(q) * dither]
        return out + list(y[:d]) if len(y) > d else out

    def run(self, x0, t_end, integrals=False, dense=False):
        y0 = list(x0) + ([0.0] * self.d if integrals else [])
        rtol, atol = TOLERANCES[self.stem]
        sol = solve_ivp(self.rhs, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=atol,
                        dense_output=dense)
        assert sol.success, sol.message
        return sol

    def period_map(self, x0):
        return self.run(x0, self.T).y[:, -1]

    def orbit(self):
        guess = self.run(self.y0, 100 * self.T).y[:, -1]
        for i in range(self.n):
            if self.cyclic[i]:
                guess[i] = 0.0
        x = np.array(guess, dtype=float)

        def residual(v):
            x[self.free] = v
            return self.period_map(x)[self.free] - v

        sol = root(residual, guess[self.free], method="hybr", options={"xtol": 1e-13})
        x[self.free] = sol.x
        res = float(np.max(np.abs(residual(sol.x.copy())) / (1 + np.abs(sol.x))))
        # hybrd may report "not making good progress" once it sits at the integrator's noise
        # floor (~1e-12 here); the residual is what counts.
        assert sol.success or res <= 1e-11, (sol.message, res)
        return x.copy(), res

    def summary(self, x):
        sol = self.run(x, self.T, integrals=True, dense=True)
        end = sol.y[:, -1]
        mean = end[self.d:] / self.T
        ts = np.linspace(0.0, self.T, PHASES + 1)
        ys = sol.sol(ts)[:self.d]
        lo, hi = [], []
        for i in range(self.d):
            extremes = []
            for sign in (1.0, -1.0):
                k = int(np.argmin(sign * ys[i]))
                a, b = ts[max(k - 1, 0)], ts[min(k + 1, PHASES)]
                best = sign * ys[i][k]
                if b > a:
                    r = minimize_scalar(lambda t: sign * sol.sol(t)[i], bounds=(a, b),
                                        method="bounded", options={"xatol": 1e-14})
                    best = min(best, r.fun)
                extremes.append(sign * best)
            lo.append(extremes[0])
            hi.append(extremes[1])
        drift = [float(end[i] - x[i]) if self.cyclic[i] else None for i in range(self.n)]
        m = len(self.free)
        dp = np.zeros((m, m))
        for c, jj in enumerate(self.free):
            h = 1e-5 * (1 + abs(x[jj]))
            xp, xm = x.copy(), x.copy()
            xp[jj] += h
            xm[jj] -= h
            dp[:, c] = (self.period_map(xp)[self.free] - self.period_map(xm)[self.free]) / (2 * h)
        mu = sorted(np.linalg.eigvals(dp), key=lambda z: -abs(z))
        return {"mean": mean, "min": np.array(lo), "max": np.array(hi), "drift": drift,
                "multipliers": mu}


def vocesc(stem, *args):
    out = subprocess.run([str(ORBIT), str(ROOT / "models" / f"{stem}.toml"), *args], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


# Tolerances, per component, times (1 + the component's largest |value| over the period):
# start and mean 1e-8 (both sides solve to residual ≤ 1e-10 or better, which the slowest
# multiplier amplifies by 1/|1 − μ| ≤ 35 (mass_spring) and 180 (flapper)); ripple 1e-8 (both
# sides refine the extrema, scipy's to 1e-14 in t); max|μ| 1e-6 (scipy's DP by differences carries
# ≈ 1e-7); drift 1e-9 rad.
CASES = {"mass_spring": [], "flapper": ["--tolerance", "1e-10", "--samples", "4096"]}


@pytest.mark.parametrize("stem", sorted(CASES))
def test_orbit_matches_scipy(stem):
    loop = Loop(stem)
    x, res = loop.orbit()
    ref = loop.summary(x)
    got = vocesc(stem, *CASES[stem])
    assert got["settings"]["rtol"] == 1e-11
    scale = 1 + np.maximum(np.abs(ref["min"]), np.abs(ref["max"]))
    start = np.array(got["start"])
    ripple = ref["max"] - ref["min"]
    report = {
        "start": np.max(np.abs(start - x)[loop.free] / scale[loop.free]),
        "mean": np.max(np.abs(np.array(got["mean"]) - ref["mean"]) / scale),
        "ripple": np.max(np.abs(np.array(got["ripple"]) - ripple) / scale),
        "max_multiplier": abs(got["max_multiplier"] - abs(ref["multipliers"][0])),
    }
    print(f"{stem}: scipy residual {res:.1e}; max scaled |vocesc − scipy|: "
          + ", ".join(f"{k} {v:.2e}" for k, v in report.items()))
    print(f"{stem}: scipy max|μ| {abs(ref['multipliers'][0]):.10f}, vocesc "
          f"{got['max_multiplier']:.10f}; mean {ref['mean']}; ripple {ripple}")
    assert report["start"] <= 1e-8, report
    assert report["mean"] <= 1e-8, report
    assert report["ripple"] <= 1e-8, report
    assert report["max_multiplier"] <= 1e-6, report
    mu_ref = ref["multipliers"]
    mu = [complex(*m) for m in got["multipliers"]]
    assert len(mu) == len(mu_ref)
    for a, b in zip(sorted(mu, key=lambda z: (round(abs(z), 4), z.imag)),
                    sorted(mu_ref, key=lambda z: (round(abs(z), 4), z.imag))):
        assert abs(a - b) <= 1e-6, (mu, mu_ref)
    for i in range(loop.n):
        if loop.cyclic[i]:
            print(f"{stem}: drift scipy {ref['drift'][i]:.12f}, vocesc {got['drift'][i]:.12f}")
            assert abs(got["drift"][i] - ref["drift"][i]) <= 1e-9
        else:
            assert got["drift"][i] is None
