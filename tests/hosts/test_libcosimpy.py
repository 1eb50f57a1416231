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
