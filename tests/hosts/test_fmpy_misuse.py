"""Misuse through fmpy: each case must end in an error status or NULL plus a log line, never a
crash. The full suite is in Rust (fmu/tests/misuse.rs); these check that a real host sees it."""

import ctypes
import os
import shutil

import pytest
from fmpy import extract
from fmpy.fmi1 import FMICallException

from conftest import Log, Slave, fmu_dir, model_toml

CASES = []


def case(f):
    CASES.append(f.__name__)
    return f


@case
def guid_mismatch():
    log = Log()
    s = Slave(fmu_dir() / "mass_spring_esc.fmu", "bad-guid", log=log, guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="instantiate"):
        s.fmu.instantiate(callbacks=log.callbacks)
    assert "GUID mismatch" in log.text()


@case
def missing_resources_folder():
    log = Log()
    d = extract(str(fmu_dir() / "mass_spring_plant.fmu"))
    shutil.rmtree(os.path.join(d, "resources"))
    s = Slave(fmu_dir() / "mass_spring_plant.fmu", "no-res", log=log, unzipdir=d)
    with pytest.raises(Exception, match="instantiate"):
        s.fmu.instantiate(callbacks=log.callbacks)
    assert "resources folder" in log.text() and "does not exist" in log.text()


@case
def bad_model_file_gives_located_error():
    log = Log()
    d = extract(str(fmu_dir() / "mass_spring_plant.fmu"))
    path = os.path.join(d, "resources", "mass_spring.toml")
    text = open(path).read().replace('f = ["-(alpha/m)*x - (beta/m)*x_dot"]', 'f = ["-(alpha/m)*x - (beta/m)*"]')
    open(path, "w").write(text)
    line = next(i + 1 for i, l in enumerate(text.splitlines()) if l.startswith("f = "))
    s = Slave(fmu_dir() / "mass_spring_plant.fmu", "bad-model", log=log, unzipdir=d)
    with pytest.raises(Exception, match="instantiate"):
        s.fmu.instantiate(callbacks=log.callbacks)
    assert f"mass_spring.toml:{line}:" in log.text(), log.text()


@case
def do_step_before_initialization():
    log = Log()
    s = Slave(fmu_dir() / "mass_spring_esc.fmu", "early", log=log)
    s.fmu.instantiate(callbacks=log.callbacks)
    with pytest.raises(FMICallException) as e:
        s.fmu.doStep(0.0, 0.01)
    assert e.value.status == 3
    assert "not allowed in state Instantiated" in log.text()
    s.fmu.freeInstance()


@case
def mismatched_communication_point_and_zero_step():
    for t, h, msg in [(0.5, 0.01, "does not match"), (0.0, 0.0, "must be positive"), (0.0, -1.0, "must be positive")]:
        log = Log()
        s = Slave(fmu_dir() / "mass_spring_esc.fmu", "clock", log=log).start()
        with pytest.raises(FMICallException):
            s.fmu.doStep(t, h)
        assert msg in log.text()
        s.fmu.freeInstance()


@case
def nan_input_and_unknown_value_reference():
    for vr, v, msg in [(0, float("nan"), "not finite"), (999, 1.0, "unknown Real value reference 999")]:
        log = Log()
        s = Slave(fmu_dir() / "mass_spring_esc.fmu", "values", log=log).start()
        with pytest.raises(FMICallException):
            s.fmu.setReal([vr], [v])
        assert msg in log.text()
        s.fmu.freeInstance()


@case
def serialized_state_round_trip_is_bit_exact():
    s = Slave(fmu_dir() / "mass_spring_plant.fmu", "state").start()
    try:
        t, h = 0.0, 1e-3
        for k in range(50):
            s.set(**{"u[1]": 3.0 * k})
            s.fmu.doStep(t, h)
            t += h
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        s.fmu.freeFMUstate(state)

        def run(n):
            out, tt = [], t
            for k in range(n):
                s.set(**{"u[1]": -2.0 * k})
                s.fmu.doStep(tt, h)
                tt += h
                out.append(s.get("x", "x_dot", "J"))
            return out

        first = run(30)
        restored = s.fmu.deSerializeFMUstate(blob)
        s.fmu.setFMUstate(restored)
        second = run(30)
        s.fmu.freeFMUstate(restored)
        assert first == second  # bit for bit: Python float equality
    finally:
        s.close()


@pytest.mark.parametrize("name", CASES)
def test_misuse_through_fmpy(name):
    globals()[name]()


def test_count_cases():
    print(f"fmpy misuse cases: {len(CASES)}")
    assert len(CASES) == 7
