"""SymPy side of core/tests/expr_sympy.rs: one persistent process, one JSON object a line.

Request:  {"expr": "<SymPy text>", "points": [[x, y], ...]}
Answer:   {"values": [[f, df/dx] or null, ...]}    (null: not real and finite at that point,
          or SymPy cannot evaluate it there: Max/Min of a complex value, sign(zoo), ...)

The numbers are taken as the exact rationals of the doubles sent, and f and ∂f/∂x evaluated to
30 digits. SymPy's d|u|/dx = sign(u)·u' for real u; d sign(u)/dx = 2·DiracDelta(u)·u' is set to 0
(almost everywhere), as core's `Expr::diff` does. The first line written is a greeting with the
SymPy version, or {"error": ...} when SymPy cannot be imported.
"""
import json
import sys

try:
    import sympy as sp
    from sympy.parsing.sympy_parser import parse_expr
except ImportError as e:  # the Rust side turns this into an install hint
    print(json.dumps({"error": f"cannot import sympy: {e}"}), flush=True)
    sys.exit(0)

X, Y = sp.Symbol("x", real=True), sp.Symbol("y", real=True)
LOCALS = {
    "x": X, "y": Y, "pi": sp.pi, "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp,
    "log": sp.log, "sqrt": sp.sqrt, "Abs": sp.Abs, "sign": sp.sign, "tanh": sp.tanh,
    "cosh": sp.cosh, "sinh": sp.sinh, "atan": sp.atan, "asin": sp.asin, "Min": sp.Min,
    "Max": sp.Max, "besselj": sp.besselj, "Rational": sp.Rational,
}


def number(v):
    v = sp.N(v, 30)
    if v.is_real is not True or not v.is_finite or not v.is_Number:
        return None
    return float(v)


def answer(req):
    e = parse_expr(req["expr"], local_dict=LOCALS, evaluate=True)
    d = sp.diff(e, X).replace(sp.DiracDelta, lambda *a: sp.S.Zero)
    out = []
    for px, py in req["points"]:
        at = {X: sp.Rational(px), Y: sp.Rational(py)}
        try:
            v, dv = number(e.subs(at)), number(d.subs(at))
        except Exception:  # noqa: BLE001 — e.g. Max/Min of a complex value, sign(zoo)
            v = dv = None
        out.append(None if v is None or dv is None else [v, dv])
    return {"values": out}


print(json.dumps({"sympy": sp.__version__}), flush=True)
for line in sys.stdin:
    try:
        reply = answer(json.loads(line))
    except Exception as e:  # noqa: BLE001 — reported to the Rust side, which fails the case
        reply = {"error": f"{type(e).__name__}: {e}"}
    print(json.dumps(reply), flush=True)
