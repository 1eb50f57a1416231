#!/usr/bin/env python3
"""Speed at equal accuracy: scipy solve_ivp (DOP853, rtol 1e-10) vs vocesc on the mass-spring loop.

The problem is paper Section III.A's closed loop (models/mass_spring.toml), 25 s, omega = 50:
    x'' = -20 x - 2 x' + 3 u + 0.3 w cos(w t),   u' = 5 (x - 1)^2 w cos(w t).
A reference final state comes from DOP853 at rtol = atol = 1e-13. scipy at rtol 1e-10 is timed
(best of 3) and its final-state error measured; then vocesc's RK4 (through the model file, via
`examples/final_state.rs`) is run at increasing steps per dither period until its error is at most
scipy's, and the two times are compared. vocesc at the authors' step (h ~ 1e-4 s) is shown too.
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = os.path.join(ROOT, "models", "mass_spring.toml")
W, T_END = 50.0, 25.0


def rhs(t, s):
    x, v, u = s
    d = W * np.cos(W * t)
    return [v, -20.0 * x - 2.0 * v + 3.0 * u + 0.3 * d, 5.0 * (x - 1.0) ** 2 * d]


def scipy_run(rtol, atol):
    best, sol = float("inf"), None
    for _ in range(3):
        start = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, T_END), [3.0, 0.0, 0.0], method="DOP853", rtol=rtol, atol=atol)
        best = min(best, time.perf_counter() - start)
    return best, sol.y[:, -1], sol.nfev


def vocesc_run(steps_per_period):
    exe = os.path.join(ROOT, "target", "release", "examples", "final_state")
    out = subprocess.run([exe, MODEL, "rk4", str(steps_per_period)], check=True,
                         capture_output=True, text=True).stdout
    r = json.loads(out)
    return r["seconds"], np.array(r["state"]), r["rhs_evals"], r["t_end"]


def main():
    subprocess.run(["cargo", "build", "--release", "--quiet", "--example", "final_state"],
                   cwd=ROOT, check=True)
    ref = solve_ivp(rhs, (0.0, T_END), [3.0, 0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    t_sp, y_sp, nfev = scipy_run(1e-10, 1e-12)
    err_sp = np.max(np.abs(y_sp - ref))
    print(f"reference: DOP853 rtol=atol=1e-13, final state {ref}")
    print(f"scipy DOP853 rtol 1e-10: {t_sp * 1e3:9.2f} ms, {nfev} RHS calls, error {err_sp:.2e}")
    # vocesc's grid ends at t_end exactly only when the period divides t_end; compare at its own t_end
    # via a reference to that time.
    chosen = None
    for n in [32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024, 1536, 2048]:
        t_v, y_v, evals, t_end = vocesc_run(n)
        ref_v = solve_ivp(rhs, (0.0, t_end), [3.0, 0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
        err_v = np.max(np.abs(y_v - ref_v))
        print(f"vocesc RK4 {n:5d} steps/period: {t_v * 1e3:9.2f} ms, {evals} RHS calls, error {err_v:.2e}")
        if err_v <= err_sp:
            chosen = (n, t_v, err_v)
            break
    t_a, y_a, evals_a, t_end = vocesc_run(1257)
    ref_a = solve_ivp(rhs, (0.0, t_end), [3.0, 0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    print(f"vocesc RK4 at the authors' h (1257 steps/period): {t_a * 1e3:.2f} ms, "
          f"error {np.max(np.abs(y_a - ref_a)):.2e}")
    if chosen is None:
        print("vocesc RK4 did not reach scipy's accuracy on the ladder")
        return 1
    n, t_v, err_v = chosen
    print(f"speed ratio at equal accuracy (scipy time / vocesc time): {t_sp / t_v:.1f}x "
          f"(vocesc RK4 {n} steps/period, error {err_v:.2e} <= {err_sp:.2e})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
