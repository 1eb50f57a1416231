"""The FMUs in fmpy: validation, each FMU alone against closed forms, the closed loop against the
in-process simulation, the SSP."""

import math
import random

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.ssp.simulation import simulate_ssp
from fmpy.validation import validate_fmu

from conftest import Slave, fmu_dir, model_toml, period_means, reference


@pytest.mark.parametrize("kind", ["esc", "plant"])
def test_validate_finds_no_problems(stem, kind):
    problems = validate_fmu(str(fmu_dir() / f"{stem}_{kind}.fmu"))
    assert problems == [], problems


def test_esc_constant_J_matches_closed_form(stem):
    # u_hat(t) = u_hat0 + k*J*sin(omega t); u = c*u_hat + a*omega*cos(omega t): from the model file.
    m = model_toml(stem)
    k, w = m["esc"]["k"], m["esc"]["omega"]
    c, a, u0 = m["esc"]["c"][0], m["esc"]["a"][0], m["initial"]["u_hat"]
    J = 2.5
    sig = np.array([(0.0, J), (3.0, J)], dtype=[("time", float), ("J", float)])
    r = simulate_fmu(str(fmu_dir() / f"{stem}_esc.fmu"), stop_time=3.0, output_interval=0.01, input=sig)
    t = r["time"]
    u_hat = u0 + k * J * np.sin(w * t)
    assert np.max(np.abs(r["u_hat"] - u_hat)) < 1e-9
    assert np.max(np.abs(r["u[1]"] - (c * u_hat + a * w * np.cos(w * t)))) < 1e-9


def test_esc_linear_J_with_input_derivatives_and_variable_steps(stem):
    # J(t) = J0 + J1 t given through fmi2SetRealInputDerivatives; steps of random size.
    # Exact: u_hat = k [J0 sin wt + J1 (t sin wt + (cos wt - 1)/w)].
    m = model_toml(stem)
    k, w = m["esc"]["k"], m["esc"]["omega"]
    J0, J1 = 1.2, -0.7
    s = Slave(fmu_dir() / f"{stem}_esc.fmu", "esc").start()
    rng = random.Random(5)
    t, worst = 0.0, 0.0
    try:
        while t < 2.0:
            s.set(J=J0 + J1 * t)
            s.fmu.setRealInputDerivatives([s.vr["J"]], [1], [J1])
            h = rng.uniform(1e-4, 0.05)
            s.fmu.doStep(t, h)
            t += h
            exact = k * (J0 * math.sin(w * t) + J1 * (t * math.sin(w * t) + (math.cos(w * t) - 1) / w))
            worst = max(worst, abs(s.get("u_hat")[0] - exact))
            # d u_hat/dt = k J(t) w cos wt (output derivative, order 1)
            d = s.fmu.getRealOutputDerivatives([s.vr["u_hat"]], [1])[0]
            assert abs(d - k * (J0 + J1 * t) * w * math.cos(w * t)) < 1e-9
    finally:
        s.close()
    assert worst < 1e-10, worst


def test_plant_alone_matches_damped_oscillator():
    # mass_spring with constant u = 20: y = x - 1 solves y'' + 2y' + 20y = 0, y(0)=2, y'(0)=0.
    sig = np.array([(0.0, 20.0), (5.0, 20.0)], dtype=[("time", float), ("u[1]", float)])
    r = simulate_fmu(str(fmu_dir() / "mass_spring_plant.fmu"), stop_time=5.0, output_interval=1e-3, input=sig)
    t = r["time"]
    wd = math.sqrt(19.0)
    x = 1 + np.exp(-t) * (2 * np.cos(wd * t) + 2 / wd * np.sin(wd * t))
    assert np.max(np.abs(r["x"] - x)) < 1e-8
    assert np.max(np.abs(r["J"] - (r["x"] - 1) ** 2)) < 1e-12


def closed_loop(stem, derivatives):
    """A hand-written FMU2Slave master, step T/100 (Jacobi: both FMUs step from the same point)."""
    m = model_toml(stem)
    n = len(m["plant"]["coordinates"])
    q = m["plant"]["coordinates"]
    T = 2 * math.pi / m["esc"]["omega"]
    h = T / 100
    steps = int(round(m["simulation"]["t_end"] / h))
    esc = Slave(fmu_dir() / f"{stem}_esc.fmu", "esc").start()
    plant = Slave(fmu_dir() / f"{stem}_plant.fmu", "plant").start()
    us = [f"u[{i + 1}]" for i in range(n)]
    uvr_e = [esc.vr[u] for u in us]
    uvr_p = [plant.vr[u] for u in us]
    qvr = [plant.vr[c] for c in q]
    ts, xs = [0.0], [plant.fmu.getReal(qvr) + esc.fmu.getReal([esc.vr["u_hat"]])]
    try:
        for k in range(steps):
            t = k * h
            # J first, so the ESC's du/dt at t uses the J just measured.
            esc.fmu.setReal([esc.vr["J"]], plant.fmu.getReal([plant.vr["J"]]))
            if derivatives:
                dj = plant.fmu.getRealOutputDerivatives([plant.vr["J"]], [1])
                esc.fmu.setRealInputDerivatives([esc.vr["J"]], [1], dj)
            plant.fmu.setReal(uvr_p, esc.fmu.getReal(uvr_e))
            if derivatives:
                plant.fmu.setRealInputDerivatives(uvr_p, [1] * n, esc.fmu.getRealOutputDerivatives(uvr_e, [1] * n))
            esc.fmu.doStep(t, h)
            plant.fmu.doStep(t, h)
            ts.append((k + 1) * h)
            xs.append(plant.fmu.getReal(qvr) + esc.fmu.getReal([esc.vr["u_hat"]]))
    finally:
        esc.close()
        plant.close()
    return np.array(ts), np.array(xs)


def test_closed_loop_master_reproduces_in_process_simulation(stem):
    # First-order hold: u and J are passed with their time derivatives (maxOutputDerivativeOrder=1,
    # canInterpolateInputs). With a zero-order hold the mass_spring transient is off by ~0.1.
    derivatives = True
    t, x = closed_loop(stem, derivatives)
    ref = reference(stem)
    coords = model_toml(stem)["plant"]["coordinates"]
    for i, name in enumerate(coords + ["u_hat"]):
        tm, mean = period_means(t, x[:, i], 100)
        inside = (tm >= ref["t"][0]) & (tm <= ref["t"][-1])  # no extrapolation of the reference
        tm, mean = tm[inside], mean[inside]
        ref_mean = np.interp(tm, ref["t"], ref[name])
        dev = np.max(np.abs(mean - ref_mean))
        print(f"{stem} {name}: max |period mean - in-process| = {dev:.3e}")
        # q within 1e-2 over the whole run (the bound); u_hat within 1e-2 relative.
        tol = 1e-2 if name != "u_hat" else 1e-2 * np.max(np.abs(ref_mean))
        assert dev < tol, dev


def test_simulate_ssp_runs_and_converges(stem):
    m = model_toml(stem)
    T = 2 * math.pi / m["esc"]["omega"]
    r = simulate_ssp(str(fmu_dir() / f"{stem}.ssp"), stop_time=m["simulation"]["t_end"], step_size=T / 100)
    q = m["plant"]["coordinates"][0]
    target = m["parameters"][m["plant"]["minimizer"][q]]
    last = r["time"] > r["time"][-1] - T
    mean = r[f"plant.{q}"][last].mean()
    ref = reference(stem)[q][-1]
    print(f"{stem}.ssp: last-period mean of {q} = {mean:.5f} (in-process {ref:.5f}, minimizer {target})")
    # fmpy's SSP master holds values over a step (zero-order hold): looser than the FOH master.
    assert abs(mean - ref) < 1e-2
    q0 = m["initial"]["q"][0]
    assert abs(mean - target) < 0.05 * abs(q0 - target)
