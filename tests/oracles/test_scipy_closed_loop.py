"""scipy oracle for the closed loop of paper eq. (3) (issue 10): `vocesc simulate` against DOP853.

For mass_spring and inverted_pendulum, the loop

    q̈ = f(q, q̇) + C·û + A·ω·cos ωt,   dû/dt = k·J(q)·ω·cos ωt

is written out here by hand from the model file's formulas (the physics below is Python, not
vocesc's expression compiler; the file's formula text is checked to be the one transcribed, so a
changed model fails here instead of silently comparing two different systems). The parameter
values, gains and initial state are read from the TOML. scipy's `solve_ivp(method="DOP853",
rtol=1e-12, atol=1e-12, dense_output=True)` integrates it over 5 s, and every sample of
vocesc's `trajectory.csv` is compared with the dense output, per state component, in absolute
terms, ≤ 1e-8 everywhere. The vocesc runs per model: DP5 at rtol = atol = 1e-12; RK4 at the
model's own step (h just under 1e-4 s), whose error, RK4's own, is also pinned two-sided against
a tighter DOP853 reference, with its h⁴ order; and vocesc's own DOP853 (selected in a copy of the
model file, `integrator = "dop853"`), at rtol = atol = 1e-12 against the bound and at rtol 1e-10
(the accuracy of issue 11's speed target) with its error pinned two-sided.
"""

import csv
import json
import math
import os
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("VOCESC_BIN", ROOT / "target" / "release" / "vocesc"))
T_END = 5.0
SAMPLES = 501


# f(q, q̇) and J(q) by hand, with the model file's formula text they transcribe (verbatim).
def mass_spring_f(p, q, qd):
    return [-(p["alpha"] / p["m"]) * q[0] - (p["beta"] / p["m"]) * qd[0]]


def mass_spring_j(p, q):
    return (q[0] - p["x_desired"]) ** 2


def pendulum_f(p, q, qd):
    return [(p["g"] / p["L"]) * math.sin(q[0]) - p["beta"] / (p["m"] * p["L"]) * qd[0]]


def pendulum_j(p, q):
    return (q[0] - p["theta_desired"]) ** 2


PLANTS = {
    "mass_spring": (mass_spring_f, mass_spring_j,
                    ["-(alpha/m)*x - (beta/m)*x_dot"], "(x - x_desired)^2"),
    "inverted_pendulum": (pendulum_f, pendulum_j,
                          ["(g/L)*sin(theta) - beta/(m*L)*theta_dot"], "(theta - theta_desired)^2"),
}

# RK4 at the model's step (h = 2π/ω/1257, vocesc's default: the smallest count of steps per
# dither period with h ≤ 1e-4 s): max |vocesc − DOP853| over all
# samples and components, measured against a DOP853 reference at rtol 3e-14, atol 1e-14 (at
# rtol 1e-12 the reference's own error, ≈ 6e-11 in û, is as large as RK4's and would be what is
# pinned). Measured 2.1e-11 (mass_spring) and 2.6e-11 (inverted_pendulum), both in û; pinned
# two-sided within a factor 3, so a better RK4 (or a changed step) is noticed as much as a worse
# one. At half the steps (629 a period) the error is 3.4e-10 and 4.3e-10: ×16.3 and ×16.5, RK4's
# h⁴, checked below to lie in [12, 20].
RK4_ERROR = {
    "mass_spring": 2.1e-11,
    "inverted_pendulum": 2.6e-11,
}
RK4_STEPS = 1257
BOUND = 1e-8  # the bound, for every run against the rtol 1e-12 reference


def load(stem):
    with open(ROOT / "models" / f"{stem}.toml", "rb") as fh:
        return tomllib.load(fh)


def reference(stem, raw, rtol=1e-12, atol=1e-12):
    f, j, f_text, j_text = PLANTS[stem]
    plant = raw["plant"]
    assert plant["f"] == f_text and plant["J"] == j_text, (
        f"models/{stem}.toml changed its formulas; transcribe them again into {__file__}")
    p = {k: float(v) for k, v in raw["parameters"].items()}
    esc = raw["esc"]
    c = [float(v) for v in esc["c"]]
    a = [float(v) for v in esc["a"]]
    k, w = float(esc["k"]), float(esc["omega"])
    n = len(plant["coordinates"])
    init = raw["initial"]
    y0 = [float(v) for v in init["q"]] + [float(v) for v in init.get("q_dot", [0] * n)] \
        + [float(init.get("u_hat", 0))]

    def rhs(t, y):
        q, qd, u = y[:n], y[n:2 * n], y[2 * n]
        d = w * math.cos(w * t)
        acc = f(p, q, qd)
        return [*qd, *(acc[i] + c[i] * u + a[i] * d for i in range(n)), k * j(p, q) * d]

    sol = solve_ivp(rhs, (0.0, T_END), y0, method="DOP853", rtol=rtol, atol=atol,
                    dense_output=True)
    assert sol.success, sol.message
    names = plant["coordinates"] + [c + "_dot" for c in plant["coordinates"]] + ["u_hat"]
    return sol, names


def simulate(tmp_path, stem, *args, model=None):
    out = tmp_path / "run"
    model = model or ROOT / "models" / f"{stem}.toml"
    subprocess.run([str(BIN), "simulate", str(model),
                    "--t-end", str(T_END), "--samples", str(SAMPLES), "--out", str(out),
                    "--quiet", *args], check=True, capture_output=True)
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    return rows


def dop853_model(tmp_path, stem, rtol, atol):
    """A copy of the model file whose [simulation] selects vocesc's DOP853."""
    text = (ROOT / "models" / f"{stem}.toml").read_text()
    line = 'integrator = "rk4"'
    assert text.count(line) == 1, f"models/{stem}.toml: expected one `{line}` to replace"
    path = tmp_path / f"{stem}_dop853.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace(line, f'integrator = "dop853"\nrtol = {rtol!r}\natol = {atol!r}'))
    return path


def max_error(tmp_path, stem, *args, tight=False, model=None):
    raw = load(stem)
    sol, names = reference(stem, raw, *((3e-14, 1e-14) if tight else ()))
    rows = simulate(tmp_path, stem, *args, model=model)
    assert len(rows) == SAMPLES
    assert float(rows[-1]["t"]) == pytest.approx(T_END, abs=1e-12)
    worst = {}
    for row in rows:
        want = sol.sol(float(row["t"]))
        for i, name in enumerate(names):
            e = abs(float(row[name]) - want[i])
            worst[name] = max(worst.get(name, 0.0), e)
    ref = "rtol 3e-14" if tight else "rtol 1e-12"
    print(f"{stem} {' '.join(args)}: max |vocesc - DOP853 ({ref})| per component "
          + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    return worst


@pytest.mark.parametrize("stem", sorted(PLANTS))
def test_dp5_matches_dop853(tmp_path, stem):
    worst = max_error(tmp_path, stem, "--integrator", "dp5", "--rtol", "1e-12", "--atol", "1e-12")
    for name, e in worst.items():
        assert e <= BOUND, (stem, name, e)


@pytest.mark.parametrize("stem", sorted(PLANTS))
def test_rk4_at_the_model_step_matches_dop853(tmp_path, stem):
    # The bound of the issue, against the rtol 1e-12 reference.
    worst = max_error(tmp_path / "bound", stem, "--integrator", "rk4")
    for name, e in worst.items():
        assert e <= BOUND, (stem, name, e)
    # RK4's own error, pinned, and its order.
    steps = str(RK4_STEPS)
    fine = max(max_error(tmp_path / "h", stem, "--integrator", "rk4", "--steps-per-period",
                         steps, tight=True).values())
    pinned = RK4_ERROR[stem]
    assert pinned / 3 <= fine <= pinned * 3, (stem, fine, pinned)
    coarse = max(max_error(tmp_path / "2h", stem, "--integrator", "rk4", "--steps-per-period",
                           str(RK4_STEPS // 2 + 1), tight=True).values())
    assert 12 <= coarse / fine <= 20, (stem, coarse, fine, coarse / fine)


# vocesc's DOP853 at rtol 1e-10, atol 1e-12 (the accuracy of issue 11's speed target), max over
# samples and components against the rtol 3e-14 reference: measured 2.3e-9 (mass_spring) and
# 1.9e-9 (inverted_pendulum), both in û during the transient (the final state at 25 s, which
# scripts/bench compares, is within 4.3e-11); pinned within a factor 3 both ways.
DOP853_ERROR = {
    "mass_spring": 2.3e-9,
    "inverted_pendulum": 1.9e-9,
}


@pytest.mark.parametrize("stem", sorted(PLANTS))
def test_vocesc_dop853_matches_dop853(tmp_path, stem):
    model = dop853_model(tmp_path / "m12", stem, 1e-12, 1e-12)
    worst = max_error(tmp_path / "12", stem, model=model)
    for name, e in worst.items():
        assert e <= BOUND, (stem, name, e)
    # The run used DOP853 (not DP5 under another name), and took far fewer steps than DP5.
    summary = json.loads((tmp_path / "12" / "run" / "summary.json").read_text())
    assert summary["settings"]["integrator"] == "dop853", summary["settings"]
    assert summary["settings"]["rtol"] == 1e-12
    max_error(tmp_path / "dp5", stem, "--integrator", "dp5", "--rtol", "1e-12", "--atol", "1e-12")
    dp5 = json.loads((tmp_path / "dp5" / "run" / "summary.json").read_text())
    steps = (summary["stats"]["closed_loop"]["steps"], dp5["stats"]["closed_loop"]["steps"])
    print(f"{stem}: closed-loop steps at rtol 1e-12, DOP853 {steps[0]}, DP5 {steps[1]}")
    assert 5 * steps[0] < steps[1], steps
    # At rtol 1e-10: the error pinned two-sided against the tight reference.
    model = dop853_model(tmp_path / "m10", stem, 1e-10, 1e-12)
    worst = max(max_error(tmp_path / "10", stem, model=model, tight=True).values())
    pinned = DOP853_ERROR[stem]
    assert pinned / 3 <= worst <= pinned * 3, (stem, worst, pinned)
