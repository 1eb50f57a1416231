"""The generated modelDescription.xml agrees with what the FMU does; plant parameters and
substeps behave as declared."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from conftest import Slave, fmu_dir

ALL = [f"{s}_{k}" for s in ["mass_spring", "inverted_pendulum", "spring_dependent"] for k in ["esc", "plant"]]


@pytest.mark.parametrize("name", ["spring_dependent_esc", "spring_dependent_plant"])
def test_validate_with_a_calculated_parameter(name):
    assert validate_fmu(str(fmu_dir() / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", ALL)
def test_every_declared_variable_behaves_as_declared(name):
    s = Slave(fmu_dir() / f"{name}.fmu", "describe")
    s.fmu.instantiate(callbacks=s.log.callbacks)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    try:
        reals = [v for v in s.md.modelVariables if v.type == "Real"]
        ints = [v for v in s.md.modelVariables if v.type == "Integer"]
        # Value references are dense per type: one past the last is unknown to the FMU.
        assert sorted(v.valueReference for v in reals) == list(range(len(reals)))
        for v in reals:
            got = s.fmu.getReal([v.valueReference])[0]
            if v.start is not None:
                assert got == float(v.start), v.name
        for v in ints:
            assert s.fmu.getInteger([v.valueReference])[0] == int(v.start)
        for v in reals:
            if v.causality in ("output", "calculatedParameter"):
                with pytest.raises(FMICallException):
                    s.fmu.setReal([v.valueReference], [1.0])
                break
    finally:
        s.fmu.freeInstance()
    s2 = Slave(fmu_dir() / f"{name}.fmu", "describe2")
    s2.fmu.instantiate(callbacks=s2.log.callbacks)
    s2.fmu.setupExperiment(startTime=0.0)
    s2.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s2.fmu.getReal([len(reals)])
    assert f"unknown Real value reference {len(reals)}" in s2.log.text()
    s2.fmu.freeInstance()


def test_plant_model_parameters_are_fmu_parameters():
    # k = 18, m = 2 -> w = 3 (calculated); x = cos 3t for u = 0.
    r = simulate_fmu(str(fmu_dir() / "spring_dependent_plant.fmu"), stop_time=2.0, output_interval=0.01,
                     start_values={"k": 18.0}, output=["x", "y", "w"])
    assert np.all(r["w"] == 3.0)
    assert np.max(np.abs(r["x"] - np.cos(3.0 * r["time"]))) < 1e-7
    assert np.all(r["y"] == 0.0)


def test_substeps_give_rk4_order():
    # mass_spring plant with method = 1 (fixed RK4), u = 20, one communication step of 0.1 s:
    # the error against the closed form drops ~16x when the RK4 substeps double.
    wd = math.sqrt(19.0)
    t = 0.1
    exact = 1 + math.exp(-t) * (2 * math.cos(wd * t) + 2 / wd * math.sin(wd * t))
    errs = []
    for m in [2, 4]:
        s = Slave(fmu_dir() / "mass_spring_plant.fmu", "substeps")
        s.fmu.instantiate(callbacks=s.log.callbacks)
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.setInteger([s.vr["method"], s.vr["substeps"]], [1, m])
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        s.set(**{"u[1]": 20.0})
        s.fmu.doStep(0.0, t)
        errs.append(abs(s.get("x")[0] - exact))
        s.close()
    ratio = errs[0] / errs[1]
    print(f"RK4 substeps 2 -> 4: error {errs[0]:.3e} -> {errs[1]:.3e} (ratio {ratio:.1f})")
    assert 12 < ratio < 20


def test_two_coordinate_esc_matches_closed_form():
    # n = 2: u[i] = c_i u_hat + a_i w cos wt with u_hat = k J sin wt (constant J), gains of the
    # host-test model file.
    k, w, c, a, J = 1.0, 20.0, [1.0, 0.5], [0.1, 0.05], 0.8
    sig = np.array([(0.0, J), (2.0, J)], dtype=[("time", float), ("J", float)])
    r = simulate_fmu(str(fmu_dir() / "spring_dependent_esc.fmu"), stop_time=2.0, output_interval=0.01, input=sig)
    t = r["time"]
    u_hat = k * J * np.sin(w * t)
    for i in range(2):
        assert np.max(np.abs(r[f"u[{i + 1}]"] - (c[i] * u_hat + a[i] * w * np.cos(w * t)))) < 1e-12
