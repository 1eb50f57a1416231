#!/usr/bin/env python3
"""A `vocesc sweep` of the learning rate k as a dask.distributed computation over the FMUs.

Each dask worker holds one instance of the model's ESC FMU and one of its plant FMU (fmpy),
instantiated and initialised once; right after initialisation it takes an FMU state of each
(fmi2GetFMUstate), and every case it runs starts from those states (fmi2SetFMUstate), so a case
costs its co-simulation only. A case is the closed loop over [0, t_end] with a first-order-hold
master (u and J passed with their time derivatives, both FMUs stepping from the same point, as
tests/hosts/test_fmpy.py's master), at communication step h = T/N (T = 2*pi/omega).

What can vary: the FMUs declare every gain and parameter `fixed` (fmu/src/variables.rs: settable
only before fmi2ExitInitializationMode), so nothing can be set after fmi2SetFMUstate but the
inputs. The ESC sees its input only through k*J (eq. (3): du_hat/dt = k*J*omega*cos(omega*t)),
so the master varies k by a factor on the J connection (an SSP-style linear transformation):
J_esc = (k/k_model)*J, and likewise its derivative. That is the same loop as the model file with
that k; other gains and parameters need an instance per value (fmi2Instantiate ... or fmi2Reset,
then fmi2SetReal before initialisation), which this example does not do.

Per case it reports the last-period means of q and u_hat (trapezoid over the last N steps, the
period ending at t_end), as `final_mean_q[...]` and `final_mean_u_hat` in vocesc's sweep.csv.
Give a t_end that is a whole number of periods, so both windows are the same interval. The
co-simulation differs from vocesc's in-process run by the master's coupling error, O(h^2) (first
order hold); docs/sweep.md ("Past one machine") states the tolerance and how tests/hosts/
test_dask_sweep.py derives it from a halving of h.

Usage (FMUs from `vocesc fmu models/mass_spring.toml --out fmus`):

    python examples/dask_sweep.py models/mass_spring.toml --fmu-dir fmus \
        --vary k=2,3,4,5 --t-end 5.026548245743669 --steps-per-period 50 --workers 2 --out k.csv

`--scheduler tcp://host:8786` uses a running cluster instead of a LocalCluster (each worker then
needs the FMUs at the same --fmu-dir path, and fmpy).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import pathlib
import shutil
import sys
import threading
import tomllib

from distributed import WorkerPlugin

PLUGIN = "vocesc-fmu-pair"


def k_values(arg: str) -> list[float]:
    """`k=a,b,c`, `k=lo:hi:lin:n` or `k=lo:hi:log:n` (both ends included), as `vocesc sweep`."""
    name, _, spec = arg.partition("=")
    if name.strip() not in ("k", "esc.k") or not spec:
        raise SystemExit(f"--vary {arg!r}: this example varies k only (k=RANGE); see its doc")
    parts = spec.split(":")
    if len(parts) == 1:
        return [float(v) for v in spec.split(",")]
    if len(parts) != 4 or parts[2] not in ("lin", "log"):
        raise SystemExit(f"--vary {arg!r}: expected k=lo:hi:lin|log:n or k=a,b,c")
    lo, hi, n = float(parts[0]), float(parts[1]), int(parts[3])
    if n < 1 or (parts[2] == "log" and lo * hi <= 0):
        raise SystemExit(f"--vary {arg!r}: no values (n < 1, or a log range through 0)")
    if n == 1:
        return [lo]
    if parts[2] == "lin":
        return [lo + (hi - lo) * i / (n - 1) if i < n - 1 else hi for i in range(n)]
    a, b = math.log(abs(lo)), math.log(abs(hi))
    sign = math.copysign(1.0, lo)
    return [sign * math.exp(a + (b - a) * i / (n - 1)) if 0 < i < n - 1 else (lo if i == 0 else hi) for i in range(n)]


class Model:
    """What the master needs from the model file (read with tomllib, not through vocesc)."""

    def __init__(self, path: str | os.PathLike):
        with open(path, "rb") as f:
            m = tomllib.load(f)
        self.stem = pathlib.Path(path).stem
        self.coordinates = list(m["plant"]["coordinates"])
        self.k = float(m["esc"]["k"])
        self.omega = float(m["esc"]["omega"])
        self.t_end = float(m["simulation"]["t_end"])


class Slave:
    """One unpacked, instantiated and initialised FMU with a name -> value reference map and its
    FMU state taken right after initialisation."""

    def __init__(self, path: pathlib.Path, name: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(path))
        self.unzipdir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.initialised = self.fmu.getFMUstate()

    def restart(self):
        """Back to the state right after initialisation (t = 0)."""
        self.fmu.setFMUstate(self.initialised)

    def close(self):
        try:
            self.fmu.freeFMUstate(self.initialised)
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            shutil.rmtree(self.unzipdir, ignore_errors=True)


class Pair:
    """The ESC and plant FMUs of one model, wired as a first-order-hold master."""

    def __init__(self, fmu_dir: pathlib.Path, model: Model):
        self.model = model
        self.esc = Slave(fmu_dir / f"{model.stem}_esc.fmu", "esc")
        self.plant = Slave(fmu_dir / f"{model.stem}_plant.fmu", "plant")
        self.lock = threading.Lock()
        self.cases = 0

    def run(self, k: float, t_end: float, per_period: int) -> dict:
        """The closed loop with learning rate k over [0, t_end] at h = T/per_period: the
        last-period means of q and u_hat."""
        with self.lock:
            self.cases += 1
            return self._run(k, t_end, per_period)

    def _run(self, k, t_end, per_period):
        m = self.model
        n = len(m.coordinates)
        T = 2 * math.pi / m.omega
        h = T / per_period
        steps = round(t_end / h)
        if steps < per_period:
            raise ValueError(f"t_end = {t_end} is shorter than one dither period ({T})")
        scale = k / m.k
        esc, plant = self.esc, self.plant
        esc.restart()
        plant.restart()
        us = [f"u[{i + 1}]" for i in range(n)]
        uvr_e = [esc.vr[u] for u in us]
        uvr_p = [plant.vr[u] for u in us]
        qvr = [plant.vr[c] for c in m.coordinates]
        j_p, j_e, u_hat = plant.vr["J"], esc.vr["J"], esc.vr["u_hat"]
        ones = [1] * n
        # The last period's samples only (steps - per_period .. steps).
        window = []
        first_kept = steps - per_period
        for step in range(steps):
            t = step * h
            if step >= first_kept:
                window.append(plant.fmu.getReal(qvr) + esc.fmu.getReal([u_hat]))
            # J first, so the ESC's du/dt at t uses the J just measured (scaled: k).
            J = plant.fmu.getReal([j_p])[0]
            dJ = plant.fmu.getRealOutputDerivatives([j_p], [1])[0]
            esc.fmu.setReal([j_e], [scale * J])
            esc.fmu.setRealInputDerivatives([j_e], [1], [scale * dJ])
            plant.fmu.setReal(uvr_p, esc.fmu.getReal(uvr_e))
            plant.fmu.setRealInputDerivatives(uvr_p, ones, esc.fmu.getRealOutputDerivatives(uvr_e, ones))
            esc.fmu.doStep(t, h)
            plant.fmu.doStep(t, h)
        window.append(plant.fmu.getReal(qvr) + esc.fmu.getReal([u_hat]))
        means = [
            (0.5 * (window[0][i] + window[-1][i]) + sum(w[i] for w in window[1:-1])) / per_period
            for i in range(n + 1)
        ]
        row = {f"final_mean_q[{c}]": means[i] for i, c in enumerate(m.coordinates)}
        row["final_mean_u_hat"] = means[n]
        row["t_end"] = steps * h
        return row

    def close(self):
        self.esc.close()
        self.plant.close()


class FmuPair(WorkerPlugin):
    """A dask worker plugin: one `Pair` per worker, made when the worker joins (or when the
    plugin is registered) and freed when it leaves."""

    name = PLUGIN

    def __init__(self, fmu_dir: str, model_file: str):
        self.fmu_dir = fmu_dir
        self.model_file = model_file
        self.pair = None

    def setup(self, worker):
        self.pair = Pair(pathlib.Path(self.fmu_dir), Model(self.model_file))
        self.pid = os.getpid()

    def teardown(self, worker):
        if self.pair is not None:
            self.pair.close()
            self.pair = None


def run_case(case: int, k: float, t_end: float, per_period: int) -> dict:
    """A dask task: case `case` on this worker's FMU pair."""
    from distributed import get_worker

    plugin = get_worker().plugins[PLUGIN]
    row = {"case": case, "k": k}
    row.update(plugin.pair.run(k, t_end, per_period))
    row["worker_pid"] = plugin.pid
    row["instance"] = id(plugin.pair)
    row["cases_on_instance"] = plugin.pair.cases
    return row


def sweep(client, fmu_dir, model_file, ks, t_end=None, per_period=50) -> list[dict]:
    """Run one case per k on the client's workers (one FMU pair each); rows in case order."""
    if __name__ != "__main__":
        # Imported as a module: the workers import it by name, so send them this file (workers
        # that join later get it too).
        client.upload_file(__file__)
    model = Model(model_file)
    t_end = model.t_end if t_end is None else t_end
    client.register_plugin(FmuPair(str(pathlib.Path(fmu_dir).resolve()), str(pathlib.Path(model_file).resolve())))
    futures = [client.submit(run_case, i, k, t_end, per_period, pure=False) for i, k in enumerate(ks)]
    return client.gather(futures)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model", help="the model file the FMUs were built from")
    p.add_argument("--fmu-dir", required=True, help="folder with STEM_esc.fmu and STEM_plant.fmu")
    p.add_argument("--vary", required=True, help="k=a,b,c or k=lo:hi:lin|log:n")
    p.add_argument("--t-end", type=float, help="end time [default: the model's simulation.t_end]")
    p.add_argument("--steps-per-period", type=int, default=50, help="communication steps per dither period [50]")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers [2]")
    p.add_argument("--scheduler", help="address of a running dask scheduler (instead of a LocalCluster)")
    p.add_argument("--out", help="CSV to write [default: stdout]")
    a = p.parse_args(argv)
    from distributed import Client, LocalCluster

    ks = k_values(a.vary)
    if a.scheduler:
        client, cluster = Client(a.scheduler), None
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True)
        client = Client(cluster)
    try:
        rows = sweep(client, a.fmu_dir, a.model, ks, a.t_end, a.steps_per_period)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    columns = [c for c in rows[0] if c not in ("worker_pid", "instance", "cases_on_instance")]
    out = open(a.out, "w", newline="") if a.out else sys.stdout
    w = csv.DictWriter(out, fieldnames=columns, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({c: repr(v) if isinstance(v, float) else v for c, v in r.items()})
    if a.out:
        out.close()


if __name__ == "__main__":
    main()
