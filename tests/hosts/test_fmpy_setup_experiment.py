"""fmi2SetupExperiment's tolerance: not used by either FMU (the ESC steps exactly, the plant's
DP5 takes rtol/atol from its parameters), and the log says so when the host defines one
(category logEvents), so a host that sets a tolerance learns it had no effect."""

import pytest

from conftest import Slave, fmu_dir


@pytest.mark.parametrize("kind", ["esc", "plant"])
def test_a_defined_tolerance_is_logged_as_ignored(kind):
    for defined in (True, False):
        s = Slave(fmu_dir() / f"mass_spring_{kind}.fmu", "setup")
        try:
            s.fmu.instantiate(callbacks=s.log.callbacks)
            s.fmu.setDebugLogging(True, ["logEvents"])
            s.fmu.setupExperiment(tolerance=1e-6 if defined else None, startTime=0.0)
            s.fmu.enterInitializationMode()
            s.fmu.exitInitializationMode()
            s.fmu.doStep(0.0, 1e-3)
            rtol = s.get("rtol")[0] if kind == "plant" else None
            start = {v.name: v.start for v in s.md.modelVariables}
        finally:
            s.close()
        ignored = [m for _, c, m in s.log.lines if "tolerance" in m and "ignored" in m]
        print(kind, defined, ignored)
        if defined:
            assert len(ignored) == 1 and "0.000001" in ignored[0], ignored
            assert s.log.lines[[m for _, _, m in s.log.lines].index(ignored[0])][1] == "logEvents"
        else:
            assert ignored == []
        if kind == "plant":
            # Not used: rtol keeps its declared start value.
            assert rtol == float(start["rtol"])
