#!/usr/bin/env python3
"""Speed at equal accuracy: scipy solve_ivp (DOP853, rtol 1e-10) vs vocesc on the mass-spring loop.

The problem is paper Section III.A's closed loop (models/mass_spring.toml), 25 s, omega = 50:
    x'' = -20 x - 2 x' + 3 u + 0.3 w cos(w t),   u' = 5 (x - 1)^2 w cos(w t).
A reference final state comes from DOP853 at rtol = atol = 1e-13. scipy at rtol 1e-10 (atol
1e-12) is timed (best of 3) and its final-state error measured. Then, through the model file (via
`core/examples/final_state.rs`, integration time only, best of 20):
  * vocesc's DOP853 at the same rtol/atol and, if its error is larger than scipy's, at tighter
    rtol down a ladder until its error is at most scipy's; the time ratio is the issue-11 target
    (>= 100x);
  * vocesc's RK4 at increasing steps per dither period until its error is at most scipy's (the
    earlier baseline, 23x), and at the authors' step (h ~ 1e-4 s).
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


def vocesc_adaptive(method, rtol, atol):
    exe = os.path.join(ROOT, "target", "release", "examples", "final_state")
    out = subprocess.run([exe, MODEL, method, repr(rtol), repr(atol)], check=True,
                         capture_output=True, text=True).stdout
    r = json.loads(out)
    return r["seconds"], np.array(r["state"]), r["rhs_evals"], r["steps"], r["t_end"]


def dop853_at_scipy_accuracy(ref, t_sp, err_sp):
    """vocesc DOP853 down an rtol ladder from scipy's 1e-10 until its error <= scipy's."""
    print("vocesc DOP853 (model file, integration only, best of 20):")
    for rtol in [1e-10, 5e-11, 2e-11, 1e-11, 5e-12, 2e-12, 1e-12]:
        t_v, y_v, evals, steps, t_end = vocesc_adaptive("dop853", rtol, 1e-12)
        assert t_end == T_END
        err_v = np.max(np.abs(y_v - ref))
        print(f"  rtol {rtol:.0e}, atol 1e-12: {t_v * 1e3:9.3f} ms, {steps} steps, {evals} RHS calls, "
              f"error {err_v:.2e}")
        if err_v <= err_sp:
            print(f"speed ratio DOP853 at equal accuracy (scipy DOP853 time / vocesc DOP853 time): "
                  f"{t_sp / t_v:.0f}x (vocesc rtol {rtol:.0e}, error {err_v:.2e} <= scipy's "
                  f"{err_sp:.2e}; target >= 100x)")
            return t_sp / t_v
    print("vocesc DOP853 did not reach scipy's accuracy on the ladder")
    return None


def sampled(method, *args, repeats=200):
    """vocesc through `core/examples/sampled_run.rs`: the output samples and the metric grid, as
    `simulate` samples a run (best of `repeats`)."""
    exe = os.path.join(ROOT, "target", "release", "examples", "sampled_run")
    out = subprocess.run([exe, MODEL, method, *map(repr, args), str(repeats)], check=True,
                         capture_output=True, text=True).stdout
    r = json.loads(out)
    # CPU time where the example could read it: the machine is often shared.
    secs = r["cpu_seconds"] if r.get("cpu_seconds") is not None else r["seconds"]
    return secs, np.array(r["t"]), np.array(r["x"]), r["rhs_evals"]


def trajectory_ratio():
    """Issue 31's table: the largest |x - x_ref| over all 2501 output samples, x_ref from RK4 at
    h = T/12570 (checked here against scipy DOP853 at rtol 1e-13), scipy solve_ivp DOP853 at
    rtol 1e-10 (atol 1e-12) with t_eval against vocesc DOP853 sampled as simulate samples a run,
    down an rtol ladder until its error is at most scipy's."""
    _, t, ref, _ = sampled("rk4", 12570, repeats=1)
    x_ref = ref[:, 0]
    fine = solve_ivp(rhs, (0.0, T_END), [3.0, 0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-15,
                     t_eval=t).y[0]
    print(f"trajectory reference: RK4 at T/12570; its largest difference from scipy DOP853 at "
          f"rtol 1e-13 over the {len(t)} samples is {np.max(np.abs(fine - x_ref)):.1e}")
    best, sol = float("inf"), None
    for _ in range(3):
        # CPU time of this process on both sides: the machine is often shared.
        start = time.thread_time()
        sol = solve_ivp(rhs, (0.0, T_END), [3.0, 0.0, 0.0], method="DOP853", rtol=1e-10,
                        atol=1e-12, t_eval=t)
        best = min(best, time.thread_time() - start)
    err_sp = np.max(np.abs(sol.y[0] - x_ref))
    print(f"scipy DOP853 rtol 1e-10, atol 1e-12, t_eval: {best * 1e3:8.2f} ms CPU, {sol.nfev} RHS "
          f"calls, largest error {err_sp:.2e}")
    for rtol in [1e-10, 8e-11, 6e-11, 5e-11, 2e-11, 1e-11, 5e-12]:
        secs, _, x, evals = sampled("dop853", rtol, rtol / 100)
        err = np.max(np.abs(x[:, 0] - x_ref))
        print(f"  vocesc DOP853 rtol {rtol:.0e}, atol {rtol / 100:.0e}, sampled: {secs * 1e3:7.3f} "
              f"ms CPU, {evals} RHS calls, largest error {err:.2e}")
        if err <= err_sp:
            print(f"single-run ratio at equal or smaller trajectory error (scipy / vocesc): "
                  f"{best / secs:.0f}x (issue 31's target >= 250x)")
            hand_secs, _, x_hand, _ = sampled("hand-dop853", rtol, rtol / 100)
            print(f"  the same run with the right-hand side written out in Rust (no tape, no ESC "
                  f"glue): {hand_secs * 1e3:7.3f} ms CPU, largest error "
                  f"{np.max(np.abs(x_hand[:, 0] - x_ref)):.2e}; scipy / it: "
                  f"{best / hand_secs:.0f}x, the model file's run / it: {secs / hand_secs:.2f}")
            process_ratio(best, rtol)
            return
    print("vocesc DOP853 did not reach scipy's trajectory error on the ladder")


def process_ratio(scipy_cpu, rtol):
    """The whole `vocesc simulate` process at that rtol (parse, both systems, metrics, CSV and
    JSON, with and without the figure), best wall time of 10, against scipy's run alone."""
    exe = os.path.join(ROOT, "target", "release", "vocesc")
    out = os.path.join(ROOT, "target", "bench-simulate")
    base = [exe, "simulate", MODEL, "--integrator", "dop853", "--rtol", repr(rtol),
            "--atol", repr(rtol / 100), "--quiet", "--out", out]
    for label, extra, target in [("with figure.png", [], ""),
                                 ("--no-figure", ["--no-figure"], " (issue 31's target >= 40x)")]:
        best = float("inf")
        for _ in range(10):
            start = time.perf_counter()
            subprocess.run(base + extra, check=True)
            best = min(best, time.perf_counter() - start)
        print(f"  whole vocesc simulate process, {label}: {best * 1e3:7.2f} ms wall; scipy's run "
              f"alone / this: {scipy_cpu / best:.0f}x{target}")


def main():
    subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "vocesc-core", "--example",
                    "final_state", "--example", "sampled_run"], cwd=ROOT, check=True)
    subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "vocesc"], cwd=ROOT, check=True)
    trajectory_ratio()
    ref = solve_ivp(rhs, (0.0, T_END), [3.0, 0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    t_sp, y_sp, nfev = scipy_run(1e-10, 1e-12)
    err_sp = np.max(np.abs(y_sp - ref))
    print(f"reference: DOP853 rtol=atol=1e-13, final state {ref}")
    print(f"scipy DOP853 rtol 1e-10, atol 1e-12: {t_sp * 1e3:9.2f} ms, {nfev} RHS calls, "
          f"error {err_sp:.2e}")
    ratio_dop = dop853_at_scipy_accuracy(ref, t_sp, err_sp)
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
    print(f"speed ratio RK4 at equal accuracy (scipy time / vocesc RK4 time): {t_sp / t_v:.1f}x "
          f"(vocesc RK4 {n} steps/period, error {err_v:.2e} <= {err_sp:.2e})")
    return 0 if ratio_dop is not None else 1


if __name__ == "__main__":
    sys.exit(main())
