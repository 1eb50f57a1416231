#!/usr/bin/env python3
"""SymPy baseline for the verify tool (issue 4): derive the same Lie brackets with simplify.

For a model file, builds Z = (q_dot, f + C u_hat, 0) and Y = (0, A, k J) of paper eq. (3) with the
parameters as symbols, computes ad_Y^j Z = [Y, ad^{j-1} Z] with [Y, V] = (dV/dx) Y - (dY/dx) V and
sympy.simplify on every component until it is zero, then Z + sum_j even <sin^j>/j! ad^j Z. As in
verify, derivatives of abs/sign are taken almost everywhere (SymPy's DiracDelta terms set to 0).

Prints, per model, the SymPy time against verify's own derivation time (verify --derive-only,
best of several runs, measured in the same run of this script), their ratio, and the expression
sizes (tree nodes) of both results.

    bench/sympy_brackets.py [MODEL.toml ...]        # default: every models/*.toml
    bench/sympy_brackets.py --golden DIR [STEM ...] # write golden values for verify's tests
                                                    # (default: every models/*.toml)

Run through a venv: python3 -m venv .venv && .venv/bin/pip install -r bench/requirements-sympy.txt
"""
import glob
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import time
import tomllib

import sympy
from sympy.parsing.sympy_parser import parse_expr

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TARGET = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
VERIFY = os.path.join(TARGET, "release", "verify")
MAX_ORDER = 8
FUNCS = {
    "sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan, "exp": sympy.exp, "ln": sympy.log,
    "sqrt": sympy.sqrt, "abs": sympy.Abs, "sign": sympy.sign, "tanh": sympy.tanh,
    "cosh": sympy.cosh, "sinh": sympy.sinh, "atan": sympy.atan,
}


class Model:
    def __init__(self, path):
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
        self.name = raw.get("name", os.path.splitext(os.path.basename(path))[0])
        self.params = list(raw.get("parameters", {}).items())
        plant = raw["plant"]
        self.coords = plant["coordinates"]
        self.vels = [c + "_dot" for c in self.coords]
        names = [p for p, _ in self.params] + self.coords + self.vels + ["u_hat"]
        self.syms = {n: sympy.Symbol(n, real=True) for n in names}
        self.local = dict(FUNCS)
        self.local.update(self.syms)
        self.local["pi"] = sympy.pi
        self.state = [self.syms[n] for n in self.coords + self.vels + ["u_hat"]]
        self.f = [self.parse(e) for e in plant["f"]]
        self.J = self.parse(plant["J"])
        esc = raw["esc"]
        self.c = [self.parse(v) for v in esc["c"]]
        self.a = [self.parse(v) for v in esc["a"]]
        self.k = self.parse(esc["k"])
        # Numeric parameter values, in order (each may use the ones above it).
        self.values = {}
        for p, v in self.params:
            self.values[self.syms[p]] = self.parse(v).subs(self.values)

    def parse(self, v):
        if isinstance(v, (int, float)):
            return sympy.Rational(repr(v)) if isinstance(v, float) else sympy.Integer(v)
        return parse_expr(v.replace("^", "**"), local_dict=self.local)


def ae(e):
    """Almost everywhere: drop the DiracDelta terms of d sign/dx."""
    return e.replace(sympy.DiracDelta, lambda *args: sympy.S.Zero)


def derive(m):
    n = len(m.coords)
    x = sympy.Matrix(m.state)
    Z = sympy.Matrix([m.syms[v] for v in m.vels] + [m.f[i] + m.c[i] * m.syms["u_hat"] for i in range(n)] + [0])
    Y = sympy.Matrix([0] * n + m.a + [m.k * m.J])
    DY = Y.jacobian(x)
    orders = []
    V = Z
    for j in range(1, MAX_ORDER + 1):
        W = V.jacobian(x) * Y - DY * V
        W = sympy.Matrix([sympy.simplify(ae(w)) for w in W])
        orders.append(W)
        if all(w == 0 for w in W):
            break
        V = W
    avg = Z
    for j, W in enumerate(orders, start=1):
        if j % 2 == 0:
            weight = sympy.Rational(sympy.factorial2(j - 1), sympy.factorial2(j)) / sympy.factorial(j)
            avg = avg + weight * W
    avg = sympy.Matrix([sympy.simplify(e) for e in avg])
    return orders, avg


def nodes(e):
    return sum(1 for _ in sympy.preorder_traversal(e))


def verify_derive(path, runs=5):
    out = os.path.join(tempfile.mkdtemp(), "r.json")
    best, report = math.inf, None
    for _ in range(runs):
        subprocess.run([VERIFY, "--derive-only", "--quiet", "--json", out, path], check=True,
                       stdout=subprocess.DEVNULL)
        with open(out) as fh:
            report = json.load(fh)
        best = min(best, report["timings"]["derive_s"])
    return best, report


def golden(directory, stems=None):
    """Golden values for verify/tests/it/sympy.rs: every models/*.toml unless `stems` are given."""
    os.makedirs(directory, exist_ok=True)
    if not stems:
        stems = [os.path.splitext(os.path.basename(p))[0]
                 for p in sorted(glob.glob(os.path.join(ROOT, "models", "*.toml")))]
    for stem in stems:
        m = Model(os.path.join(ROOT, "models", stem + ".toml"))
        orders, avg = derive(m)
        rng = random.Random(42)
        points = []
        lam = [sympy.lambdify(m.state, list(orders[j].subs(m.values)), "math") for j in range(2)]
        lam_avg = sympy.lambdify(m.state, list(avg.subs(m.values)), "math")
        for _ in range(20):
            xs = [rng.uniform(-2.0, 2.0) for _ in m.state]
            points.append({
                "x": xs,
                "ad1": [float(v) for v in lam[0](*xs)],
                "ad2": [float(v) for v in lam[1](*xs)],
                "averaged": [float(v) for v in lam_avg(*xs)],
            })
        body = {"model": stem, "source": "bench/sympy_brackets.py --golden (SymPy " + sympy.__version__ + ")",
                "vanishing_order": len(orders), "points": points}
        with open(os.path.join(directory, f"sympy_{stem}.json"), "w") as fh:
            json.dump(body, fh, indent=1)
            fh.write("\n")
        print("wrote", os.path.join(directory, f"sympy_{stem}.json"))


def main(argv):
    if argv[:1] == ["--golden"]:
        golden(argv[1], argv[2:])
        return
    subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "verify"], cwd=ROOT, check=True)
    paths = argv or sorted(glob.glob(os.path.join(ROOT, "models", "*.toml")))
    print(f"{'model':28} {'order':>5} {'sympy s':>9} {'verify ms':>10} {'ratio':>8} {'sympy nodes':>12} {'verify nodes':>13}")
    for path in paths:
        m = Model(path)
        t = time.perf_counter()
        orders, avg = derive(m)
        t_sympy = time.perf_counter() - t
        t_verify, report = verify_derive(path)
        n_sympy = sum(nodes(e) for W in orders for e in W) + sum(nodes(e) for e in avg)
        n_verify = sum(sum(o["tree_nodes"]) for o in report["brackets"]) + sum(report["averaged"]["tree_nodes"])
        assert len(orders) == report["vanishing_order"], (m.name, len(orders), report["vanishing_order"])
        print(f"{m.name:28} {len(orders):>5} {t_sympy:>9.3f} {t_verify * 1e3:>10.1f} "
              f"{t_sympy / t_verify:>7.0f}x {n_sympy:>12} {n_verify:>13}")


if __name__ == "__main__":
    main(sys.argv[1:])
