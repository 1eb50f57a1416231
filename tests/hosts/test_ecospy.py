"""ecospy (ecos, a third FMI 2.0 host) through its SSP support: it reads the `<stem>.ssp` that
`vocesc fmu` writes (SystemStructure.ssd: the two FMUs and their connections), instantiates
both FMUs and runs its own fixed-step master, which holds each connected value over a step
(zero-order hold; it passes no input derivatives). Compared with the in-process run (the
reference CSV of scripts/test-fmu: core's RK4 of the closed loop, period means on the T/128
grid) through the period means of the last dither period.
"""

import math

import numpy as np
import pytest
from ecospy import EcosLib, EcosSimulation

from conftest import fmu_dir, model_toml, reference


def last_period_means(stem, t_end, per):
    """Run `<stem>.ssp` in ecos with step T/per to t_end; trapezoid means of every coordinate
    and of u_hat over the last period. Returns (end time, {name: mean})."""
    m = model_toml(stem)
    coords = m["plant"]["coordinates"]
    omega = m["esc"]["omega"]
    if isinstance(omega, str):  # flapper: omega = "2*pi*f_flap"
        assert omega == "2*pi*f_flap", omega
        omega = 2 * math.pi * m["parameters"]["f_flap"]
    h = 2 * math.pi / omega / per
    steps = int(round(t_end / h))
    names = [f"plant::{q}" for q in coords] + ["esc::u_hat"]
    EcosLib.set_log_level("warn")
    with EcosSimulation(ssp_path=str(fmu_dir() / f"{stem}.ssp"), step_size=h) as sim:
        sim.init()
        sim.step(steps - per)
        rows = [[sim.get_real(n) for n in names]]
        for _ in range(per):
            sim.step(1)
            rows.append([sim.get_real(n) for n in names])
        t = sim.get_time()
    s = np.array(rows)
    assert np.all(np.isfinite(s)), s
    means = (0.5 * (s[0] + s[-1]) + s[1:-1].sum(axis=0)) / per
    return t, dict(zip(coords + ["u_hat"], means))


def ref_at(stem, t, name):
    ref = reference(stem)
    assert ref["t"][0] <= t <= ref["t"][-1] + 1e-9, (t, ref["t"][-1])
    return float(np.interp(t, ref["t"], ref[name]))


def test_ecospy_version():
    v = EcosLib.version()
    print(f"ecos {v}")
    assert (v.major, v.minor) >= (0, 7)


def test_ecospy_runs_the_mass_spring_ssp():
    m = model_toml("mass_spring")
    t, mean = last_period_means("mass_spring", m["simulation"]["t_end"], 100)
    x_ref, u_ref = ref_at("mass_spring", t, "x"), ref_at("mass_spring", t, "u_hat")
    u_star = m["parameters"]["alpha"] * m["parameters"]["x_desired"] / m["esc"]["c"][0]
    print(f"ecos mass_spring.ssp at t = {t:.4f}: x = {mean['x']:.5f} (in-process {x_ref:.5f}), "
          f"u_hat = {mean['u_hat']:.5f} (in-process {u_ref:.5f}, paper {u_star:.5f})")
    # The zero-order hold over T/100 shifts the period means by O(h) against the continuous
    # in-process loop: measured 3.8e-4 in x and 3.8e-4 relative in u_hat; 1.5e-3 leaves 4x.
    assert abs(mean["x"] - x_ref) < 1.5e-3
    assert abs(mean["u_hat"] - u_ref) < 1.5e-3 * abs(u_ref)
    # And the paper's equilibrium u_hat* = 20/3 within 1 % (the a^2 bias is 0.3-0.4 %).
    assert abs(mean["u_hat"] - u_star) < 1e-2 * u_star


def test_ecospy_runs_the_flapper_ssp_with_its_first_order_coupling_error():
    # The two-coordinate flapper is sensitive to the coupling (fmu/tests/flapper.rs: the
    # zero-order hold costs ~48x the first-order hold's error at T/100, and over 1 s the loop
    # amplifies it to O(1)). So: 0.2 s (5.3 dither periods), where the error is still the
    # coupling's, O(h): halving the step halves it. Measured |z - in-process| = 0.078 at T/200,
    # 0.039 at T/400 (ratio 2.0); phi 2.3e-3, 1.0e-3 (ratio 2.2).
    t_end = 0.2
    dev = {}
    for per in (200, 400):
        t, mean = last_period_means("flapper", t_end, per)
        dev[per] = {q: abs(mean[q] - ref_at("flapper", t, q)) for q in ("z", "phi")}
        print(f"ecos flapper.ssp T/{per} at t = {t:.4f}: z = {mean['z']:.5f}, phi = {mean['phi']:.5f}, "
              f"|dev| = {dev[per]}")
    assert dev[400]["z"] < 0.06 and dev[400]["phi"] < 2e-3, dev
    for q in ("z", "phi"):
        ratio = dev[200][q] / dev[400][q]
        # First order in h: 2 (measured 2.0 for z, 2.2 for phi); a coupling bug (e.g. the
        # wrong force to a coordinate) leaves no such law.
        assert 1.6 < ratio < 2.6, (q, ratio)
