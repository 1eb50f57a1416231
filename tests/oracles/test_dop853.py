"""scipy oracle for vocesc's DOP853 (issue 11, "Speed"): the same problems, the same tolerances.

`core/examples/ode_problems.rs` integrates four problems with vocesc's DOP853 and prints 201
samples (most from the seventh-order dense output); scipy's `solve_ivp(method="DOP853",
dense_output=True)` solves the same problems, restated here in Python, and is evaluated at the
same times. Both are compared with a reference: the exact solution (y' = −0.7y; the damped,
driven oscillator; Kepler at eccentricity 0.5) or, for van der Pol (μ = 2), scipy at rtol = atol
= 1e-13.

Two things are checked, at rtol = atol ∈ {1e-6, 1e-8, 1e-10, 1e-12}:
  * the error against the reference is scipy's own error within a factor 2 either way (measured
    0.83 … 1.56: the two codes clamp step growth differently, 6 against 10, so on problems where
    that binds, decay and the oscillator, they take slightly different steps);
  * on Kepler and van der Pol, where the clamp never binds, the two are the same algorithm: the
    same number of steps, and samples equal to ≤ 3e-11 (measured ≤ 6.1e-12), so the error
    estimate, the controller and the dense output are all those of Hairer's DOP853.
"""

import json
import math
import os
import subprocess
from pathlib import Path

import pytest

try:
    import numpy as np
    from scipy.integrate import solve_ivp
except ImportError as e:  # pragma: no cover
    raise ImportError(f"{e}; create the venv with `bash scripts/python-env` at the workspace root") from e

ROOT = Path(__file__).resolve().parents[2]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
EXE = Path(os.environ.get("VOCESC_ODE_PROBLEMS", TARGET / "release" / "examples" / "ode_problems"))
SAMPLES = 201
TOLS = [1e-6, 1e-8, 1e-10, 1e-12]
ECC = 0.5


def kepler_exact(t):
    m = t
    ea = m + ECC * math.sin(m)
    for _ in range(100):
        d = (ea - ECC * math.sin(ea) - m) / (1 - ECC * math.cos(ea))
        ea -= d
        if abs(d) < 1e-16:
            break
    s, c = math.sin(ea), math.cos(ea)
    w = math.sqrt(1 - ECC * ECC)
    den = 1 - ECC * c
    return [c - ECC, w * s, -s / den, w * c / den]


def oscillator_exact(t):
    # x'' = −x − 0.1x' + cos 3t from (1, 0): steady a·cos 3t + b·sin 3t plus the decaying part.
    a = -1.0 / (8.0 + 0.09 / 8.0)
    b = -0.3 * a / 8.0
    wd = math.sqrt(1 - 0.0025)
    c1 = 1.0 - a
    c2 = (0.05 * c1 - 3 * b) / wd
    e, cw, sw = math.exp(-0.05 * t), math.cos(wd * t), math.sin(wd * t)
    c3, s3 = math.cos(3 * t), math.sin(3 * t)
    return [e * (c1 * cw + c2 * sw) + a * c3 + b * s3,
            e * ((-0.05 * c1 + wd * c2) * cw + (-0.05 * c2 - wd * c1) * sw) - 3 * a * s3 + 3 * b * c3]


def kepler_rhs(t, y):
    r3 = (y[0] ** 2 + y[1] ** 2) ** 1.5
    return [y[2], y[3], -y[0] / r3, -y[1] / r3]


# name: (rhs, y0, t_end, exact or None)
PROBLEMS = {
    "decay": (lambda t, y: [-0.7 * y[0]], [1.0], 10.0, lambda t: [math.exp(-0.7 * t)]),
    "oscillator": (lambda t, y: [y[1], -y[0] - 0.1 * y[1] + math.cos(3 * t)], [1.0, 0.0], 20.0,
                   oscillator_exact),
    "kepler": (kepler_rhs, [1 - ECC, 0.0, 0.0, math.sqrt((1 + ECC) / (1 - ECC))], 2 * math.pi,
               kepler_exact),
    "vdp": (lambda t, y: [y[1], 2 * (1 - y[0] ** 2) * y[1] - y[0]], [2.0, 0.0], 20.0, None),
}
SAME_STEPS = {"kepler", "vdp"}


@pytest.fixture(scope="module")
def exe():
    if "VOCESC_ODE_PROBLEMS" not in os.environ:
        subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "vocesc-core",
                        "--example", "ode_problems"], cwd=ROOT, check=True)
    assert EXE.exists(), f"{EXE} was not built"
    return EXE


def vocesc(exe, name, tol):
    out = subprocess.run([str(exe), name, "dop853", repr(tol), repr(tol), str(SAMPLES)],
                         check=True, capture_output=True, text=True).stdout
    r = json.loads(out)
    return np.array(r["t"]), np.array(r["x"]), r


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_dop853_matches_scipy_dop853(exe, name):
    f, y0, t_end, exact = PROBLEMS[name]
    for tol in TOLS:
        t, ours, stats = vocesc(exe, name, tol)
        assert len(t) == SAMPLES and t[0] == 0.0 and t[-1] == t_end
        sp = solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=tol, atol=tol, dense_output=True)
        assert sp.success, sp.message
        theirs = sp.sol(t).T
        if exact is not None:
            ref = np.array([exact(s) for s in t])
        else:
            fine = solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=1e-13, atol=1e-13,
                             dense_output=True)
            ref = fine.sol(t).T
        err_ours = np.max(np.abs(ours - ref))
        err_scipy = np.max(np.abs(theirs - ref))
        diff = np.max(np.abs(ours - theirs))
        steps_scipy = len(sp.t) - 1
        print(f"{name} tol {tol:.0e}: vocesc error {err_ours:.3e} ({stats['steps']} steps, "
              f"{stats['rhs_evals']} RHS), scipy {err_scipy:.3e} ({steps_scipy} steps, "
              f"{sp.nfev} RHS), ratio {err_ours / err_scipy:.3f}, |vocesc - scipy| {diff:.2e}")
        assert 0.5 <= err_ours / err_scipy <= 2.0, (name, tol, err_ours, err_scipy)
        if name in SAME_STEPS:
            assert stats["steps"] == steps_scipy, (name, tol, stats["steps"], steps_scipy)
            assert diff <= 3e-11, (name, tol, diff)
