"""The FMI 3.0 FMUs (`vocesc fmu --fmi 3`, in $VOCESC_FMU_DIR/fmi3) in fmpy: validation, the
description against the FMI 2.0 FMU's and the standard's names, the ESC alone against its closed
form, an FMU3Slave master loop of ESC + plant against the FMI 2.0 loop, and what a host sees of
the refused calls."""

import math
import random
import shutil
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

from conftest import ROOT, fmu_dir, model_toml, period_means
from test_fmpy import closed_loop as fmi2_closed_loop


def fmi3_dir():
    return fmu_dir() / "fmi3"


@pytest.mark.parametrize("kind", ["esc", "plant"])
def test_validate_finds_no_problems(stem, kind):
    problems = validate_fmu(str(fmi3_dir() / f"{stem}_{kind}.fmu"))
    assert problems == [], problems


# The CoSimulation capability flags, as decided (docs/fmu.md says what each means).
FLAGS = {
    "needsExecutionTool": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canGetAndSetFMUState": "true",
    "canSerializeFMUState": "true",
    "providesDirectionalDerivatives": "true",
    "providesAdjointDerivatives": "false",
    "providesPerElementDependencies": "false",
    "canHandleVariableCommunicationStepSize": "true",
    "maxOutputDerivativeOrder": "1",
    "providesIntermediateUpdate": "false",
    "mightReturnEarlyFromDoStep": "false",
    "canReturnEarlyAfterIntermediateUpdate": "false",
    "hasEventMode": "false",
    "providesEvaluateDiscreteStates": "false",
}


@pytest.mark.parametrize("kind", ["esc", "plant"])
def test_description_is_the_fmi2_description_in_fmi3_terms(stem, kind):
    path = fmi3_dir() / f"{stem}_{kind}.fmu"
    md3 = read_model_description(str(path))
    md2 = read_model_description(str(fmu_dir() / f"{stem}_{kind}.fmu"))
    ident = f"{stem}_{kind}"
    assert md3.fmiVersion == "3.0"
    # Same resources, same token (FMI 2.0's guid is FMI 3.0's instantiationToken).
    assert md3.guid == md2.guid
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("modelDescription.xml"))
    # FMI 3.0, section 2.5: binaries/<platformTuple>/ with the tuple x86_64-linux.
    assert f"binaries/x86_64-linux/{ident}.so" in names
    assert not any(n.startswith("binaries/linux64") for n in names)
    assert "documentation/index.html" in names
    cs = root.find("CoSimulation")
    assert cs.get("modelIdentifier") == ident
    assert {k: v for k, v in cs.attrib.items() if k != "modelIdentifier"} == FLAGS
    assert root.find("ModelExchange") is None and root.find("ScheduledExecution") is None
    # The variables: FMI 2.0's, Real -> Float64 and Integer -> Int32, plus one independent `time`
    # in the model file's time unit; value references unique across all of them.
    time = [v for v in md3.modelVariables if v.causality == "independent"]
    assert [v.name for v in time] == ["time"]
    assert time[0].unit == model_toml(stem)["plant"].get("units", {}).get("t", "s")
    vars3 = [v for v in md3.modelVariables if v.causality != "independent"]
    assert [v.name for v in vars3] == [v.name for v in md2.modelVariables]
    refs = [v.valueReference for v in md3.modelVariables]
    assert len(set(refs)) == len(refs)
    n_reals = sum(v.type == "Real" for v in md2.modelVariables)
    for v2, v3 in zip(md2.modelVariables, vars3):
        assert v3.type == {"Real": "Float64", "Integer": "Int32"}[v2.type], v2.name
        expected_vr = v2.valueReference + (n_reals if v2.type == "Integer" else 0)
        assert v3.valueReference == expected_vr, v2.name
        for a in ["causality", "variability", "initial", "start", "unit", "min", "max", "description"]:
            assert getattr(v3, a) == getattr(v2, a), (v2.name, a)
        assert (v3.derivative and v3.derivative.name) == (v2.derivative and v2.derivative.name)
    # The model structure: the same unknowns with the same dependencies, by name.
    for s2, s3 in [(md2.outputs, md3.outputs), (md2.derivatives, md3.derivatives),
                   (md2.initialUnknowns, md3.initialUnknowns)]:
        deps = lambda s: [(u.variable.name, sorted(d.name for d in (u.dependencies or []))) for u in s]
        assert deps(s3) == deps(s2)


def slave(path, name, log):
    md = read_model_description(str(path))
    unzip = extract(str(path))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)

    def cb(env, status, category, message):
        log.append((status, category.decode(), message.decode()))

    fmu.instantiate(logMessage=cb)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr, unzip


def test_esc_alone_matches_closed_form_with_variable_steps(stem):
    # u_hat(t) = u_hat0 + k*J*sin(omega t), u = c*u_hat + a*omega*cos(omega t), J constant:
    # from the model file, steps of random size.
    m = model_toml(stem)
    k, w = m["esc"]["k"], m["esc"]["omega"]
    c, a, u0 = m["esc"]["c"][0], m["esc"]["a"][0], m["initial"]["u_hat"]
    log = []
    fmu, vr, unzip = slave(fmi3_dir() / f"{stem}_esc.fmu", "esc3", log)
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        J = 2.5
        fmu.setFloat64([vr["J"]], [J])
        rng = random.Random(3)
        t, worst = 0.0, 0.0
        while t < 2.0:
            h = rng.uniform(1e-4, 0.05)
            event, terminate, early, last = fmu.doStep(t, h)
            assert (event, terminate, early) == (False, False, False)
            t += h
            assert abs(last - t) <= 1e-12 * max(1.0, t)
            u_hat, u = fmu.getFloat64([vr["u_hat"], vr["u[1]"]])
            exact = u0 + k * J * math.sin(w * t)
            worst = max(worst, abs(u_hat - exact), abs(u - (c * exact + a * w * math.cos(w * t))))
            # the independent variable reads back as the FMU's time
            assert abs(fmu.getFloat64([vr["time"]])[0] - t) <= 1e-12 * max(1.0, t)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)
    assert worst < 1e-9, worst


def test_fmpys_own_fmi3_master_runs_both_fmus():
    # fmpy's simulate_fmu drives FMI 3.0 co-simulation itself (its calling sequence, not ours).
    # Plant of mass_spring with u = 20: y = x - 1 solves y'' + 2y' + 20y = 0, y(0) = 2, y'(0) = 0.
    sig = np.array([(0.0, 20.0), (5.0, 20.0)], dtype=[("time", float), ("u[1]", float)])
    r = simulate_fmu(str(fmi3_dir() / "mass_spring_plant.fmu"), stop_time=5.0, output_interval=1e-3, input=sig)
    t = r["time"]
    assert len(t) == 5001
    wd = math.sqrt(19.0)
    x = 1 + np.exp(-t) * (2 * np.cos(wd * t) + 2 / wd * np.sin(wd * t))
    assert np.max(np.abs(r["x"] - x)) < 1e-8  # the plant's DP5 default rtol is 1e-8
    # ESC with J = 2.5: u_hat = k*J*sin(omega t) (k = 5, omega = 50 from the model file).
    sig = np.array([(0.0, 2.5), (3.0, 2.5)], dtype=[("time", float), ("J", float)])
    r = simulate_fmu(str(fmi3_dir() / "mass_spring_esc.fmu"), stop_time=3.0, output_interval=0.01, input=sig)
    assert np.max(np.abs(r["u_hat"] - 5 * 2.5 * np.sin(50 * r["time"]))) < 1e-9


def fmi3_closed_loop(stem):
    """An FMU3Slave master, step T/100, Jacobi (both FMUs step from the same point). FMI 3.0 has no
    input derivatives, so the inputs are held over each step (zero-order hold)."""
    m = model_toml(stem)
    q = m["plant"]["coordinates"]
    n = len(q)
    T = 2 * math.pi / m["esc"]["omega"]
    h = T / 100
    steps = int(round(m["simulation"]["t_end"] / h))
    log = []
    esc, evr, ez = slave(fmi3_dir() / f"{stem}_esc.fmu", "esc3", log)
    plant, pvr, pz = slave(fmi3_dir() / f"{stem}_plant.fmu", "plant3", log)
    us = [f"u[{i + 1}]" for i in range(n)]
    try:
        for f in (esc, plant):
            f.enterInitializationMode(startTime=0.0)
            f.exitInitializationMode()
        qvr = [pvr[c] for c in q]
        ts, xs = [0.0], [plant.getFloat64(qvr) + esc.getFloat64([evr["u_hat"]])]
        for k in range(steps):
            t = k * h
            esc.setFloat64([evr["J"]], plant.getFloat64([pvr["J"]]))
            plant.setFloat64([pvr[u] for u in us], esc.getFloat64([evr[u] for u in us]))
            for f in (esc, plant):
                event, terminate, early, _ = f.doStep(t, h)
                assert not (event or terminate or early)
            ts.append((k + 1) * h)
            xs.append(plant.getFloat64(qvr) + esc.getFloat64([evr["u_hat"]]))
        for f in (esc, plant):
            f.terminate()
    finally:
        for f, z in ((esc, ez), (plant, pz)):
            f.freeInstance()
            shutil.rmtree(z, ignore_errors=True)
    assert not [l for l in log if l[0] >= 2], log
    return np.array(ts), np.array(xs)


def test_fmi3_master_loop_matches_the_fmi2_loop():
    stem = "mass_spring"
    t3, x3 = fmi3_closed_loop(stem)
    # The FMI 2.0 loop of test_fmpy.py with the same step and the same hold (no input derivatives).
    t2, x2 = fmi2_closed_loop(stem, derivatives=False)
    assert np.array_equal(t3, t2)
    dev = np.max(np.abs(x3 - x2))
    print(f"{stem}: max |FMI 3.0 loop - FMI 2.0 loop| over {len(t3)} points = {dev:.3e}")
    # Tolerance 0: both APIs call the same slave code with the same f64 inputs at the same times,
    # so any difference is a value changed by the FMI 3.0 layer.
    assert dev == 0.0
    # And the loop does what the paper says (independent of both FMUs): x -> x_desired = 1 and
    # u_hat -> alpha*x_desired/c1 = 20/3 (Section III.A). Held inputs leave an O(h) bias: the
    # last-period means are asserted to 1e-2 of the paper's values.
    m = model_toml(stem)
    T = 2 * math.pi / m["esc"]["omega"]
    p = m["parameters"]
    tm, xm = period_means(t3, x3[:, 0], 100)
    tm, um = period_means(t3, x3[:, 1], 100)
    x_eq, u_eq = p["x_desired"], p["alpha"] * p["x_desired"] / m["esc"]["c"][0]
    print(f"{stem}: last-period means x = {xm[-1]:.5f} (paper {x_eq}), u_hat = {um[-1]:.5f} (paper {u_eq:.5f})")
    assert abs(xm[-1] - x_eq) < 1e-2
    assert abs(um[-1] - u_eq) < 1e-2 * u_eq


def test_refused_calls_as_a_host_sees_them():
    path = fmi3_dir() / "mass_spring_plant.fmu"
    md = read_model_description(str(path))
    unzip = extract(str(path))
    try:
        # Model exchange: the FMU is co-simulation only, instantiation gives NULL.
        me = FMU3Model(guid=md.guid, unzipDirectory=unzip,
                       modelIdentifier=md.coSimulation.modelIdentifier, instanceName="me")
        with pytest.raises(Exception, match="Failed to instantiate"):
            me.instantiate()
        me.freeLibrary()
        # Event mode asked for: NULL with a log line.
        log = []
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ev")
        cb = lambda env, status, category, message: log.append((status, message.decode()))
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(eventModeUsed=True, logMessage=cb)
        assert any(s == 3 and "hasEventMode" in m for s, m in log), log
        # A step before fmi3ExitInitializationMode: fmi3Error, logged; then fmi3Reset recovers.
        log.clear()
        fmu.instantiate(logMessage=cb)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as e:
            fmu.doStep(0.0, 0.01)
        assert e.value.status == 3
        assert any("not allowed in Initialization Mode" in m for _, m in log), log
        with pytest.raises(FMICallException):
            fmu.fmi3EnterEventMode(fmu.component)
        fmu.reset()
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 0.01)
        # u = 0: x'' + 2x' + 20x = 0, x(0) = 3, x'(0) = 0 (the model file).
        t, wd = 0.01, math.sqrt(19.0)
        exact = math.exp(-t) * (3 * math.cos(wd * t) + 3 / wd * math.sin(wd * t))
        assert abs(fmu.getFloat64([vr["x"]])[0] - exact) < 1e-8
        fmu.terminate()
        fmu.freeInstance()
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
