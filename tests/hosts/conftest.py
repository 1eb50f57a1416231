"""Shared fixtures of the FMI host tests.

scripts/test-fmu builds the FMUs and the in-process references into $VOCESC_FMU_DIR
(`<stem>_esc.fmu`, `<stem>_plant.fmu`, `<stem>.ssp`, `<stem>_reference.csv`) before pytest runs.
"""

import ctypes
import math
import os
import pathlib
import shutil
import tomllib

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy import calloc, free

MODELS = ["mass_spring", "inverted_pendulum"]
ROOT = pathlib.Path(__file__).resolve().parents[2]


def fmu_dir() -> pathlib.Path:
    d = os.environ.get("VOCESC_FMU_DIR")
    if not d:
        pytest.fail("VOCESC_FMU_DIR is not set; run scripts/test-fmu")
    return pathlib.Path(d)


def model_toml(stem: str) -> dict:
    """The model file itself, read independently of the FMU code."""
    with open(ROOT / "models" / f"{stem}.toml", "rb") as f:
        return tomllib.load(f)


class Log:
    """Captures the FMU's log lines through fmpy's native variadic-formatting proxy."""

    def __init__(self):
        self.lines = []

        def cb(env, name, status, category, message):
            self.lines.append((status, (category or b"").decode(), (message or b"").decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(cb)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(self.callbacks))

    def text(self):
        return "\n".join(m for _, _, m in self.lines)


class Slave:
    """An unpacked FMU with its description and a name -> value reference map."""

    def __init__(self, path, name, log=None, guid=None, unzipdir=None):
        self.md = read_model_description(str(path))
        self.unzipdir = unzipdir or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log = log or Log()
        self.fmu = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )

    def start(self, t0=0.0, params=None, stop=None):
        self.fmu.instantiate(callbacks=self.log.callbacks)
        self.fmu.setupExperiment(startTime=t0, stopTime=stop)
        for k, v in (params or {}).items():
            self.fmu.setReal([self.vr[k]], [v])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def set(self, **values):
        self.fmu.setReal([self.vr[k] for k in values], list(values.values()))

    def close(self):
        try:
            self.fmu.terminate()
        except Exception:
            pass
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def reference(stem):
    """In-process `vocesc_core::simulate` period means (t, q_1..q_n) on the T/128 grid."""
    data = np.genfromtxt(fmu_dir() / f"{stem}_reference.csv", delimiter=",", names=True)
    return data


def period_means(t, x, per_period):
    """Trailing trapezoid means over one period of samples spaced T/per_period."""
    out_t, out_m = [], []
    for k in range(per_period, len(x)):
        w = x[k - per_period : k + 1]
        out_t.append(t[k])
        out_m.append((0.5 * (w[0] + w[-1]) + w[1:-1].sum()) / per_period)
    return np.array(out_t), np.array(out_m)


@pytest.fixture(params=MODELS)
def stem(request):
    return request.param
