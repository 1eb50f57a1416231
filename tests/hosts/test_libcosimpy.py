"""libcosimpy (libcosim, a second FMI 2.0 host): load both FMUs, connect them, run the loop."""

import math

import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from conftest import Slave, fmu_dir, model_toml, reference


def vrs(path):
    s = Slave(path, "inspect")
    vr = dict(s.vr)
    import shutil

    shutil.rmtree(s.unzipdir, ignore_errors=True)
    return vr


def test_libcosim_runs_the_loop_and_converges(stem):
    m = model_toml(stem)
    q = m["plant"]["coordinates"][0]
    T = 2 * math.pi / m["esc"]["omega"]
    step_ns = int(round(T / 100 * 1e9))
    t_end = m["simulation"]["t_end"]
    esc_path, plant_path = fmu_dir() / f"{stem}_esc.fmu", fmu_dir() / f"{stem}_plant.fmu"
    evr, pvr = vrs(esc_path), vrs(plant_path)

    log_output_level(CosimLogLevel.WARNING)  # libcosim turns on the FMUs' call tracing
    ex = CosimExecution.from_step_size(step_ns)
    e = ex.add_local_slave(CosimLocalSlave(fmu_path=str(esc_path), instance_name="esc"))
    p = ex.add_local_slave(CosimLocalSlave(fmu_path=str(plant_path), instance_name="plant"))
    assert e >= 0 and p >= 0
    ex.connect_real_variables(p, pvr["J"], e, evr["J"])
    ex.connect_real_variables(e, evr["u[1]"], p, pvr["u[1]"])
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)

    warm = int((t_end - T) / (step_ns * 1e-9))
    assert ex.step(warm)
    samples = []
    for _ in range(100):
        assert ex.step(1)
        samples.append(obs.last_real_values(p, [pvr[q]])[0])
    mean = float(np.mean(samples))
    ref = reference(stem)[q][-1]
    print(f"libcosim {stem}: last-period mean of {q} = {mean:.5f} (in-process {ref:.5f})")
    assert math.isfinite(mean) and abs(mean - ref) < 1e-2


def flapper_period_means(per, t_end):
    """The two-coordinate flapper in libcosim, step T/per: means of z, phi over the last period."""
    m = model_toml("flapper")
    assert m["esc"]["omega"] == "2*pi*f_flap"
    T = 1 / m["parameters"]["f_flap"]
    step_ns = int(round(T / per * 1e9))
    esc_path, plant_path = fmu_dir() / "flapper_esc.fmu", fmu_dir() / "flapper_plant.fmu"
    evr, pvr = vrs(esc_path), vrs(plant_path)
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_ns)
    e = ex.add_local_slave(CosimLocalSlave(fmu_path=str(esc_path), instance_name="esc"))
    p = ex.add_local_slave(CosimLocalSlave(fmu_path=str(plant_path), instance_name="plant"))
    assert e >= 0 and p >= 0
    ex.connect_real_variables(p, pvr["J"], e, evr["J"])
    for u in ("u[1]", "u[2]"):
        ex.connect_real_variables(e, evr[u], p, pvr[u])
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    # Whole nanoseconds per step: the run ends at steps * step_ns, not exactly t_end.
    steps = int(round(t_end / (step_ns * 1e-9)))
    assert ex.step(steps - per)
    rows = [obs.last_real_values(p, [pvr["z"], pvr["phi"]])]
    for _ in range(per):
        assert ex.step(1)
        rows.append(obs.last_real_values(p, [pvr["z"], pvr["phi"]]))
    s = np.array(rows)
    assert np.all(np.isfinite(s))
    means = (0.5 * (s[0] + s[-1]) + s[1:-1].sum(axis=0)) / per
    return steps * step_ns * 1e-9, means


def test_libcosim_runs_the_two_coordinate_flapper():
    # Both forces u[1], u[2] connected. libcosim's fixed-step master holds values over a step
    # (zero-order hold), an O(h) coupling error that the flapper's loop amplifies (over 1 s to
    # O(1); fmu/tests/flapper.rs): so 0.2 s (5.3 periods), where halving the step halves the
    # error. Measured against the in-process run (same as ecos: |z - ref| 0.078 at T/200,
    # 0.039 at T/400).
    ref = reference("flapper")
    dev = {}
    for per in (200, 400):
        t, (z, phi) = flapper_period_means(per, 0.2)
        dz = abs(z - np.interp(t, ref["t"], ref["z"]))
        dphi = abs(phi - np.interp(t, ref["t"], ref["phi"]))
        dev[per] = (dz, dphi)
        print(f"libcosim flapper T/{per} at t = {t:.6f}: z = {z:.5f}, phi = {phi:.5f}, |dev| = {dz:.3e}, {dphi:.3e}")
    assert dev[400][0] < 0.06 and dev[400][1] < 2e-3, dev
    for i in range(2):
        ratio = dev[200][i] / dev[400][i]
        assert 1.6 < ratio < 2.6, (i, ratio)
