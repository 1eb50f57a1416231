"""SymPy oracle for verify's exact first-order averages of nonsmooth velocity terms (issue 9).

For a plant with abs/sign of a velocity, `verify --json` prints the phase average
<f(q, v + A sin θ)> in closed form (asin, sqrt, sat). Here SymPy computes the same average on its
own: it splits θ ∈ [−π/2, 3π/2) at the two roots of v + A sin θ = 0, replaces |u| and sign(u) on
each arc by their constant sign, integrates the resulting polynomial in sin θ exactly, and the
test compares the two at states inside and outside the dither's reach of the kink. The Bessel
terms (sin/cos of a velocity) are compared with mpmath's adaptive quadrature instead.
"""

import json
import os
import subprocess
from pathlib import Path

import mpmath
import pytest
import sympy as sp
from sympy.parsing.sympy_parser import convert_xor, parse_expr, standard_transformations

ROOT = Path(__file__).resolve().parents[2]
VERIFY = Path(os.environ.get("VOCESC_VERIFY", ROOT / "target" / "release" / "verify"))

theta = sp.Symbol("theta", real=True)

# f(x, x_dot), the dither amplitude A and parameter values (all exact rationals).
CASES = [
    ("-abs(x_dot)", "1/2", {}),
    ("-mu*sign(x_dot) - (c_d/m)*x_dot*abs(x_dot) - (k_s/m)*x", "1/2",
     {"mu": "1/2", "c_d": "3/10", "m": "2", "k_s": "4"}),
    ("x_dot^3*abs(x_dot) - 2*x*sign(x_dot)*x_dot^2 + x_dot^2", "7/10", {}),
    ("-abs(x_dot)*x_dot^4", "-3/5", {}),  # negative amplitude
    ("-max(x_dot, 0) + 3*min(x_dot, 0)*x_dot", "9/10", {}),  # one-sided damping
]
STATES = [("1/3", "1/5"), ("-1", "-2/5"), ("2", "3/4"), ("0", "0"), ("1/2", "-1")]


def sympy_of(text, params):
    """An expression printed by verify, as SymPy (model syntax: ^ is power, sat clamps)."""
    funcs = {
        "abs": sp.Abs, "sign": sp.sign, "sqrt": sp.sqrt, "asin": sp.asin, "pi": sp.pi,
        "sat": lambda u: sp.Max(-1, sp.Min(1, u)),
        "besselj0": lambda u: sp.besselj(0, u), "besselj1": lambda u: sp.besselj(1, u),
        "sin": sp.sin, "cos": sp.cos, "exp": sp.exp, "min": sp.Min, "max": sp.Max,
    }
    e = parse_expr(text, local_dict=funcs,
                   transformations=standard_transformations + (convert_xor,))
    return e.subs({sp.Symbol(k): sp.Rational(v) for k, v in params.items()})


def derive(tmp_path, f, a, params):
    body = "".join(f"{k} = {float(sp.Rational(v))!r}\n" for k, v in params.items())
    model = tmp_path / "oracle.toml"
    model.write_text(
        f'name = "oracle"\n[parameters]\n{body}[plant]\ncoordinates = ["x"]\nf = ["{f}"]\n'
        f'J = "(x - 1)^2"\n[esc]\nc = [1]\na = [{float(sp.Rational(a))!r}]\nk = 1\n'
        f"omega = 50\n[initial]\nq = [0]\n[simulation]\nt_end = 1\n"
    )
    report = tmp_path / "oracle.json"
    subprocess.run([str(VERIFY), str(model), "--derive-only", "--json", str(report)],
                   check=True, capture_output=True)
    return json.loads(report.read_text())


def arc_average(f_sym, x, v, a):
    """(1/2π)∫ f(x, v + A sin θ) dθ, exactly, arcs split at the kink of the velocity."""
    u = sp.Symbol("u", real=True)
    g = f_sym.subs(sp.Symbol("x_dot"), u).subs(sp.Symbol("x"), x).rewrite(sp.Abs)
    lo, hi = -sp.pi / 2, 3 * sp.pi / 2
    cuts = [lo, hi]
    r = -v / a
    if abs(r) < 1:
        cuts = [lo, sp.asin(r), sp.pi - sp.asin(r), hi]
    total = 0
    for t0, t1 in zip(cuts, cuts[1:]):
        mid = (t0 + t1) / 2
        sgn = sp.sign(sp.N(v + a * sp.sin(mid), 30))
        piece = g.replace(sp.Abs, lambda w: sgn * w).replace(sp.sign, lambda w: sgn)
        piece = sp.expand(piece.subs(u, v + a * sp.sin(theta)))
        total += sp.integrate(piece, (theta, t0, t1))
    return sp.N(total / (2 * sp.pi), 30)


@pytest.mark.parametrize("f,a,params", CASES)
def test_exact_average_matches_sympy_arc_integrals(tmp_path, f, a, params):
    report = derive(tmp_path, f, a, params)
    exact = {c["state"]: c["expr"] for c in report["exact_average"]["components"]}
    assert report["exact_average"]["closed"], report["exact_average"]["terms"]
    kinds = {t["method"] for t in report["exact_average"]["terms"]}
    assert "kink" in kinds, kinds
    gains = {"a1": a, "c1": "1", "k": "1", "u_hat": "0"}
    ours = sympy_of(exact["x_dot"], {**params, **gains})
    f_sym = sympy_of(f, params)
    a_r = sp.Rational(a)
    for x, v in STATES:
        x_r, v_r = sp.Rational(x), sp.Rational(v)
        want = arc_average(f_sym, x_r, v_r, a_r)
        got = sp.N(ours.subs({sp.Symbol("x"): x_r, sp.Symbol("x_dot"): v_r}), 30)
        assert abs(got - want) <= 1e-12 * max(1, abs(want)), (f, x, v, got, want)


def test_bessel_terms_match_adaptive_quadrature(tmp_path):
    f, a = "sin(x_dot) + x*cos(2*x_dot + x) - x_dot*abs(x_dot)", "13/10"
    report = derive(tmp_path, f, a, {})
    exact = {c["state"]: c["expr"] for c in report["exact_average"]["components"]}
    kinds = [t["method"] for t in report["exact_average"]["terms"]]
    assert kinds.count("bessel") == 2, kinds
    ours = sympy_of(exact["x_dot"], {"a1": a, "c1": "1", "k": "1", "u_hat": "0"})
    mpmath.mp.dps = 30
    for x, v in [(0.25, 0.4), (-1.5, 2.0), (1.0, -0.3)]:
        g = lambda t: (mpmath.sin(v + 1.3 * mpmath.sin(t)) + x * mpmath.cos(2 * (v + 1.3 * mpmath.sin(t)) + x)
                       - (v + 1.3 * mpmath.sin(t)) * abs(v + 1.3 * mpmath.sin(t)))
        kink = [] if abs(v / 1.3) >= 1 else [mpmath.asin(-v / 1.3), mpmath.pi - mpmath.asin(-v / 1.3)]
        want = mpmath.quad(g, [-mpmath.pi / 2, *kink, 3 * mpmath.pi / 2]) / (2 * mpmath.pi)
        got = sp.N(ours.subs({sp.Symbol("x"): sp.Float(x, 30), sp.Symbol("x_dot"): sp.Float(v, 30)}), 30)
        assert abs(float(got) - float(want)) <= 1e-12, (x, v, got, want)
