"""Our ESC FMU with a plant FMU from another exporter: pythonfmu builds a mass_spring plant here,
its equations written in this file (m x'' = -alpha x - beta x' + m u, J = (x - x_desired)^2, the
paper's Section III.A) with the values read from models/mass_spring.toml by tomllib; none of
our plant code is involved. fmpy runs the two FMUs in a hand-written master.

Checked: the period mean of u_hat at the end of the run against the paper's equilibrium
u_hat* = alpha*x_desired/c = 20/3, and against the in-process run (the reference CSV that
scripts/test-fmu writes with `vocesc fmu --reference`).
"""

import math
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import Slave, fmu_dir, model_toml, period_means, reference

PLANT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class {cls}(Fmi2Slave):
    """mass_spring written by hand: x'' = -(alpha/m) x - (beta/m) x_dot + u; J = (x - x_desired)^2."""

    author = "vocesc host test"
    description = "mass_spring plant, independent of vocesc's plant FMU"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = {m!r}
        self.alpha = {alpha!r}
        self.beta = {beta!r}
        self.x_desired = {x_desired!r}
        self.u = 0.0
        self.x = {x0!r}
        self.x_dot = {v0!r}
        self.J = (self.x - self.x_desired) ** 2
        self.substeps = {substeps!r}
        for name in ("m", "alpha", "beta", "x_desired"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        for name in ("x", "x_dot", "J"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def accel(self, x, v):
        return -(self.alpha / self.m) * x - (self.beta / self.m) * v + self.u

    def do_step(self, current_time, step_size):
        # Classical RK4 with u held over the step (the master gives no input derivatives).
        h = step_size / self.substeps
        x, v = self.x, self.x_dot
        for _ in range(self.substeps):
            k1x, k1v = v, self.accel(x, v)
            k2x, k2v = v + 0.5 * h * k1v, self.accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = v + 0.5 * h * k2v, self.accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = v + h * k3v, self.accel(x + h * k3x, v + h * k3v)
            x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        self.x, self.x_dot = x, v
        self.J = (x - self.x_desired) ** 2
        return True
'''


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    """Build the pythonfmu plant from the model file's values."""
    m = model_toml("mass_spring")
    p = m["parameters"]
    assert m["plant"]["coordinates"] == ["x"]
    d = tmp_path_factory.mktemp("pythonfmu")
    cls = "MassSpringPy"
    src = d / "plant.py"
    src.write_text(textwrap.dedent(PLANT).format(
        cls=cls, m=float(p["m"]), alpha=float(p["alpha"]), beta=float(p["beta"]),
        x_desired=float(p["x_desired"]), x0=float(m["initial"]["q"][0]),
        v0=float(m["initial"]["q_dot"][0]), substeps=2))
    out = subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(d)],
        capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    fmu = d / f"{cls}.fmu"
    assert fmu.is_file(), list(d.iterdir())
    return fmu


def test_pythonfmu_plant_alone_is_the_damped_oscillator(plant_fmu):
    # The independent plant itself against the closed form (u = 20: y = x - 1 solves
    # y'' + 2y' + 20y = 0, y(0) = 2, y'(0) = 0), so a wrong plant cannot pass the loop test.
    s = Slave(plant_fmu, "py_plant").start()
    h, wd = 1e-3, math.sqrt(19.0)
    worst = 0.0
    try:
        s.set(u=20.0)
        for k in range(2000):
            s.fmu.doStep(k * h, h)
            t = (k + 1) * h
            x = 1 + math.exp(-t) * (2 * math.cos(wd * t) + 2 / wd * math.sin(wd * t))
            worst = max(worst, abs(s.get("x")[0] - x))
    finally:
        s.close()
    # RK4 with h = 5e-4 on a system of frequency ~4.5 rad/s: error ~ (h w)^4 ~ 1e-11.
    assert worst < 1e-8, worst


def test_esc_fmu_with_pythonfmu_plant_reaches_the_paper_equilibrium(plant_fmu):
    m = model_toml("mass_spring")
    p = m["parameters"]
    c = m["esc"]["c"][0]
    u_star = p["alpha"] * p["x_desired"] / c  # the paper: u_hat* = 20/3 on mass_spring
    assert abs(u_star - 20 / 3) < 1e-15
    T = 2 * math.pi / m["esc"]["omega"]
    per = 100
    h = T / per
    steps = int(round(m["simulation"]["t_end"] / h))
    esc = Slave(fmu_dir() / "mass_spring_esc.fmu", "esc").start()
    plant = Slave(plant_fmu, "py_plant").start()
    ts, xs, us = [0.0], [plant.get("x")[0]], [esc.get("u_hat")[0]]
    try:
        for k in range(steps):
            t = k * h
            # Gauss-Seidel-free Jacobi step with zero-order hold: J(t) to the ESC, u(t) to the plant.
            esc.set(J=plant.get("J")[0])
            plant.set(u=esc.get("u[1]")[0])
            esc.fmu.doStep(t, h)
            plant.fmu.doStep(t, h)
            ts.append((k + 1) * h)
            xs.append(plant.get("x")[0])
            us.append(esc.get("u_hat")[0])
    finally:
        esc.close()
        plant.close()
    t, x, u_hat = np.array(ts), np.array(xs), np.array(us)
    _, x_mean = period_means(t, x, per)
    tm, u_mean = period_means(t, u_hat, per)
    ref = reference("mass_spring")
    print(f"pythonfmu plant + ESC FMU: period mean at t = {tm[-1]:.4f}: x = {x_mean[-1]:.5f}, "
          f"u_hat = {u_mean[-1]:.5f} (paper u_hat* = {u_star:.5f}; in-process x = {ref['x'][-1]:.5f}, "
          f"u_hat = {ref['u_hat'][-1]:.5f} at t = {ref['t'][-1]:.4f})")
    # Against the paper's equilibrium: the ESC settles with a bias of order a^2 (the averaged
    # system's second-order term; the in-process run sits 0.32 % below 20/3, this loop 0.36 %)
    # and the residual of the exponential approach at t = 25 s. 1 % of u_hat* bounds both; a
    # plant of wrong stiffness (alpha = 21 instead of 20) moves u_hat to 7.0 and fails.
    assert abs(u_mean[-1] - u_star) < 1e-2 * u_star
    # Against the in-process run (core's RK4 of the closed loop, continuous in u and J): this
    # master holds u and J over T/100, a phase lag of half a step in the dither loop, which
    # shifts the period means by O(h) (measured 3.8e-4 relative for u_hat, 3.9e-4 in x);
    # 1.5e-3 leaves a factor 4.
    u_ref = np.interp(tm[-1], ref["t"], ref["u_hat"])
    x_ref = np.interp(tm[-1], ref["t"], ref["x"])
    assert abs(u_mean[-1] - u_ref) < 1.5e-3 * abs(u_ref)
    assert abs(x_mean[-1] - x_ref) < 1.5e-3
