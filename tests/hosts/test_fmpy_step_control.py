"""The plant's error control and the shipped binary's exports, seen from fmpy."""

import math
import pathlib
import shutil
import subprocess
import zipfile

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

from conftest import Slave, fmu_dir

# FMI 2.0, sections 2.1 and 4.2: the common and the co-simulation functions (34).
FMI2_CS = """fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset
fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean
fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize
fmi2SerializeFMUstate fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative
fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus
fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus""".split()


@pytest.mark.parametrize("name", ["mass_spring_esc", "mass_spring_plant"])
def test_the_packaged_binary_exports_only_fmi_functions(name, tmp_path):
    # One library serves the FMI 2.0 and the FMI 3.0 FMUs: it exports the FMI 2.0 co-simulation
    # functions and the 75 functions of the FMI 3.0 header (checked name by name against the
    # standard's list in fmu/tests/fmi3.rs), nothing else.
    with zipfile.ZipFile(fmu_dir() / f"{name}.fmu") as z:
        so = z.extract(f"binaries/linux64/{name}.so", tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", so], check=True, capture_output=True, text=True)
    names = {l.split()[2] for l in out.stdout.splitlines() if len(l.split()) == 3}
    fmi3 = {n for n in names if n.startswith("fmi3")}
    assert names - fmi3 == set(FMI2_CS), (names - fmi3 - set(FMI2_CS), set(FMI2_CS) - names)
    assert len(fmi3) == 75, sorted(fmi3)


def test_a_10_s_step_is_accurate():
    # x'' = -20x - 2x' + u, u = 6, x(0) = 3: closed form at t = 10 (see fmu/tests/step_control.rs).
    s = Slave(fmu_dir() / "mass_spring_plant.fmu", "long").start()
    s.set(**{"u[1]": 6.0})
    s.fmu.doStep(0.0, 10.0)
    w = math.sqrt(19.0)
    a = 3.0 - 0.3
    exact = 0.3 + math.exp(-10.0) * (a * math.cos(w * 10.0) + a / w * math.sin(w * 10.0))
    err = abs(s.get("x")[0] - exact)
    print(f"one 10 s step: error {err:.2e}")
    assert err < 1e-9
    s.close()


@pytest.mark.parametrize("u, h, terminated", [(1e300, 1e10, True), (0.0, 100.0, False)])
def test_a_step_that_cannot_be_taken_is_discarded(u, h, terminated):
    s = Slave(fmu_dir() / "mass_spring_plant.fmu", "discard")
    s.fmu.instantiate(callbacks=s.log.callbacks)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.setInteger([s.vr["max_steps"]], [20])
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.set(**{"u[1]": u})
    before = s.get("x", "x_dot")
    with pytest.raises(FMICallException) as e:
        s.fmu.doStep(0.0, h)
    assert e.value.status == 2  # fmi2Discard
    assert s.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.0
    assert bool(s.fmu.getBooleanStatus(fmi2Terminated)) == terminated
    assert s.get("x", "x_dot") == before
    assert "cannot be taken" in s.log.text()
    s.close()
