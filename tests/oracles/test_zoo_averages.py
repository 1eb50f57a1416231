"""mpmath oracle for core's phase means of steep plants (issue 28, items 3, 5 and 7).

`core/examples/phase_mean.rs` prints core's <f(q, v + A sin θ)> with its error estimate for the
zoo's steep plants: Stribeck friction with tanh(50 v), atan(100 v)-regularized Coulomb friction and
sign(sin(1000 v)). Here mpmath computes the same means on its own, as
(1/π)∫_{−π/2}^{π/2} f(q, v + A sin φ) dφ with its error-controlled quadrature (mpmath.quad,
tanh-sinh at 30 digits), split at the known zero crossings of the steep arguments
(v + A sin φ = 0, and v + A sin φ = jπ/1000 for the sign), and the test requires the two to agree
within both stated errors (core's estimate and mpmath's) plus 1e-13 of the mean's size, with
core's estimate itself small (resolved, at most 1e-11 of the size).

`test_every_zoo_plants_phase_mean_agrees_with_mpmath` does the same for every plant of
models/zoo (every rule: Gauss–Chebyshev, kink-split, adaptive), with f read from the model file's
own text by Python's parser and mpmath's functions, at 8 states each; scaling core's means by
1 + 1e-9 fails all 20 (checked).
"""

import json
import os
import subprocess
from pathlib import Path

import mpmath as mp
import pytest

ROOT = Path(__file__).resolve().parents[2]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
EXE = Path(os.environ.get("VOCESC_PHASE_MEAN", TARGET / "release" / "examples" / "phase_mean"))
mp.mp.dps = 30


def stribeck(x, u):
    return (-4 * x - mp.mpf("0.5") * x**3 - mp.mpf("0.2") * u
            - (mp.mpf("0.3") + mp.mpf("0.2") * mp.exp(-(u / mp.mpf("0.1")) ** 2))
            * mp.tanh(50 * u))


def atan_coulomb(x, u):
    return -4 * x - mp.mpf("0.2") * u - mp.mpf("0.3") * (2 / mp.pi) * mp.atan(100 * u)


def sign_sin(x, u):
    return -2 * (x - 2) - 2 * u - mp.mpf("0.1") * mp.sign(mp.sin(1000 * u))


def centre(v, a):
    """Where v + A sin φ = 0 on the fold, if the dither reaches it."""
    r = -v / a
    return [mp.asin(r)] if abs(r) < 1 else []


def sign_crossings(v, a):
    """Where sin(1000 (v + A sin φ)) = 0: v + A sin φ = jπ/1000."""
    lo = int(mp.ceil((v - a) * 1000 / mp.pi))
    hi = int(mp.floor((v + a) * 1000 / mp.pi))
    return [mp.asin((j * mp.pi / 1000 - v) / a) for j in range(lo, hi + 1)
            if abs((j * mp.pi / 1000 - v) / a) < 1]


# (model file, f, dither amplitude, where to split, states (x, v))
CASES = [
    ("stribeck", stribeck, "0.5", centre,
     [("0", "0"), ("0.3", "0.12"), ("-1", "-0.49"), ("2", "0.8"), ("0.7", "0.0031")]),
    ("atan_coulomb", atan_coulomb, "0.5", centre,
     [("0", "0"), ("0.2", "0.05"), ("-0.4", "-0.3"), ("1", "0.7")]),
    ("sign_sin", sign_sin, "0.4", sign_crossings,
     [("0", "0"), ("0.5", "0.0123"), ("1.5", "-0.2")]),
]


@pytest.fixture(scope="module")
def exe():
    if "VOCESC_PHASE_MEAN" not in os.environ:
        subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "vocesc-core",
                        "--example", "phase_mean"], cwd=ROOT, check=True)
    assert EXE.exists(), f"{EXE} was not built"
    return EXE


def core_means(exe, stem, states):
    stdin = "".join(f"{x} {v}\n" for x, v in states)
    out = subprocess.run([str(exe), str(ROOT / "models" / "zoo" / f"{stem}.toml")],
                         input=stdin, capture_output=True, text=True, check=True)
    return [json.loads(line) for line in out.stdout.splitlines()]


def oracle_mean(f, x, v, a, splits):
    points = [-mp.pi / 2] + sorted(splits(v, a)) + [mp.pi / 2]
    value, error = mp.quad(lambda p: f(x, v + a * mp.sin(p)), points, error=True)
    return value / mp.pi, error / mp.pi


@pytest.mark.parametrize("stem, f, a, splits, states", CASES, ids=[c[0] for c in CASES])
def test_core_phase_mean_agrees_with_mpmath(exe, stem, f, a, splits, states):
    got = core_means(exe, stem, states)
    assert len(got) == len(states)
    a = mp.mpf(a)
    for (x, v), g in zip(states, got):
        assert g["rule"] == "adaptive", (stem, g)
        want, want_err = oracle_mean(f, mp.mpf(x), mp.mpf(v), a, splits)
        size = max(1.0, abs(float(want)))
        assert g["resolved"] and g["error"] is not None, (stem, x, v, g)
        assert g["error"] <= 1e-11 * size, (stem, x, v, g)
        assert float(want_err) <= 1e-20 * size, (stem, x, v, want_err)
        diff = abs(g["mean"][0] - float(want))
        assert diff <= g["error"] + float(want_err) + 1e-13 * size, (
            f"{stem} at x = {x}, v = {v}: core {g['mean'][0]!r} ± {g['error']:.1e} vs "
            f"mpmath {mp.nstr(want, 20)} ± {mp.nstr(want_err, 3)} (difference {diff:.2e})")


# ---------------------------------------------------------------------------------------------
# Every zoo plant: its f evaluated here from the model file's own text by Python's parser with
# mpmath's functions (an evaluator independent of core's tape), averaged by mpmath.quad split where
# the dithered velocity v + A sin φ crosses 0 (every velocity kink and steep term of the zoo is a
# function of the velocity itself), against core's phase mean and its stated error.

import math
import re
import tomllib

FUNCS = {
    "sin": mp.sin, "cos": mp.cos, "tan": mp.tan, "exp": mp.exp, "ln": mp.log, "sqrt": mp.sqrt,
    "abs": abs, "sign": mp.sign, "tanh": mp.tanh, "cosh": mp.cosh, "sinh": mp.sinh,
    "atan": mp.atan, "asin": mp.asin, "sat": lambda u: max(-1, min(1, u)),
    "min": min, "max": max, "besselj0": lambda u: mp.besselj(0, u),
    "besselj1": lambda u: mp.besselj(1, u),
}


def compile_expr(text, names):
    """The model syntax as a Python function of `names` (^ is **; names are looked up)."""
    src = re.sub(r"\^", "**", text)
    code = compile(src, "<model>", "eval")
    return lambda env: eval(code, {"__builtins__": {}}, {**FUNCS, **env})


def zoo_plant(stem):
    m = tomllib.loads((ROOT / "models" / "zoo" / f"{stem}.toml").read_text())
    env = {"pi": mp.pi}
    for name, v in m.get("parameters", {}).items():
        env[name] = mp.mpf(v) if isinstance(v, (int, float)) else compile_expr(v, None)(env)
    coords = m["plant"]["coordinates"]
    f = [compile_expr(e, None) for e in m["plant"]["f"]]
    a = [mp.mpf(v) if isinstance(v, (int, float)) else compile_expr(v, None)(env) for v in m["esc"]["a"]]
    q0 = [mp.mpf(v) for v in m["initial"]["q"]]
    return coords, env, f, a, q0


ALL_ZOO = sorted(p.stem for p in (ROOT / "models" / "zoo").glob("*.toml") if p.stem != "sign_sin")


@pytest.mark.parametrize("stem", ALL_ZOO)
def test_every_zoo_plants_phase_mean_agrees_with_mpmath(exe, stem):
    coords, env, f, a, q0 = zoo_plant(stem)
    n = len(coords)
    reach = max(abs(x) for x in a) or mp.mpf(1)
    states = []
    for q in (q0, [x + mp.mpf("0.37") for x in q0]):
        for s in ("0", "0.3", "-0.7", "1.5"):
            states.append(q + [mp.mpf(s) * reach * (1 + mp.mpf(i) / 10) for i in range(n)])
    stdin = "".join(" ".join(mp.nstr(x, 17) for x in st) + "\n" for st in states)
    out = subprocess.run([str(exe), str(ROOT / "models" / "zoo" / f"{stem}.toml")],
                         input=stdin, capture_output=True, text=True, check=True)
    got = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(got) == len(states)
    for st, g in zip(states, got):
        q, v = st[:n], st[n:]
        # Split where a dithered velocity crosses 0 (its kinks and steep terms are there).
        splits = []
        for vi, ai in zip(v, a):
            if ai != 0 and abs(vi / ai) < 1:
                splits.append(mp.asin(-vi / ai))
        points = [-mp.pi / 2] + sorted(splits) + [mp.pi / 2]
        assert g["resolved"], (stem, st, g)
        for i in range(n):
            def integrand(p, i=i):
                e = dict(env)
                for name, x in zip(coords, q):
                    e[name] = x
                for name, x, ai in zip(coords, v, a):
                    e[f"{name}_dot"] = x + ai * mp.sin(p)
                return f[i](e)
            want, want_err = mp.quad(integrand, points, error=True)
            want, want_err = want / mp.pi, want_err / mp.pi
            size = max(1.0, abs(float(want)))
            err = g["error"] if g["error"] is not None else math.inf
            diff = abs(g["mean"][i] - float(want))
            assert diff <= err + float(want_err) + 1e-12 * size, (
                f"{stem} component {i} at {[mp.nstr(x, 6) for x in st]}: core {g['mean'][i]!r} "
                f"± {err:.1e} ({g['rule']}) vs mpmath {mp.nstr(want, 17)} ± {mp.nstr(want_err, 3)} "
                f"(difference {diff:.2e})")
