"""examples/dask_sweep.py on a dask LocalCluster (2 workers, 8 cases of k) against `vocesc sweep`
of the same cases, within the co-simulation tolerance derived here from a halving of the
communication step.

The example's first-order-hold master differs from vocesc's in-process run by O(h^2) (h the
communication step; fmu/tests/flapper.rs pins that order for a first-order-hold master). With m(h) a
case's final period mean from the co-simulation and m* vocesc's (its RK4 at h <= 1e-4 s is
closer to the exact loop by orders of magnitude), m(h) - m* = C h^2 + o(h^2), so the Richardson
estimate of the error at h is E(h) = (4/3)|m(h) - m(h/2)|. The test asserts, per case and
metric, 0.8 E(h) <= |m(h) - m*| <= 1.25 E(h) (measured: 1.01 to 1.05 E(h)): the error is what
the O(h^2) model predicts, pinned on both sides (an error of another order, or a master that
ignores k, falls outside). docs/sweep.md ("Past one machine") describes the example.
"""

import csv
import importlib.util
import math
import os
import pathlib
import subprocess
import sys

import pytest

from conftest import ROOT, fmu_dir, model_toml

STEM = "mass_spring"
KS = [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
PER_PERIOD = 50
METRICS = ["final_mean_q[x]", "final_mean_u_hat"]


def example():
    spec = importlib.util.spec_from_file_location("dask_sweep", ROOT / "examples" / "dask_sweep.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["dask_sweep"] = mod
    spec.loader.exec_module(mod)
    return mod


def vocesc_bin() -> pathlib.Path:
    b = pathlib.Path(os.environ.get("VOCESC_BIN", ROOT / "target" / "release" / "vocesc"))
    if not b.exists():
        pytest.fail(f"{b} not found; run scripts/test-fmu (it builds the release binary)")
    return b


@pytest.fixture(scope="module")
def t_end():
    # 40 whole dither periods, so the last-period windows of both runs are one interval.
    return 40 * 2 * math.pi / model_toml(STEM)["esc"]["omega"]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory, t_end):
    out = tmp_path_factory.mktemp("sweep") / "sweep"
    subprocess.run(
        [str(vocesc_bin()), "sweep", str(ROOT / "models" / f"{STEM}.toml"),
         "--vary", "k=" + ",".join(repr(k) for k in KS), "--t-end", repr(t_end),
         "--out", str(out), "--quiet"],
        check=True,
    )
    with open(out / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["k"]) for r in rows] == KS
    assert all(r["status"] == "ok" for r in rows), rows
    return rows


@pytest.fixture(scope="module")
def cosim(t_end):
    from distributed import Client, LocalCluster

    mod = example()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = Client(cluster)
    try:
        model = ROOT / "models" / f"{STEM}.toml"
        # The first case again, last: on an instance that has run other cases since, from the
        # restored FMU state, it must repeat exactly.
        coarse = mod.sweep(client, fmu_dir(), model, KS + KS[:1], t_end, PER_PERIOD)
        fine = mod.sweep(client, fmu_dir(), model, KS, t_end, 2 * PER_PERIOD)
    finally:
        client.close()
        cluster.close()
    return coarse[:-1], fine, coarse[-1]


def test_one_fmu_pair_per_worker_restored_per_case(cosim):
    coarse, fine, again = cosim
    workers = {r["worker_pid"] for r in coarse}
    assert len(workers) == 2, f"the 8 cases ran on {len(workers)} workers"
    for pid in workers:
        # Every case on a worker ran on that worker's one instance.
        assert len({r["instance"] for r in coarse if r["worker_pid"] == pid}) == 1
    assert again["cases_on_instance"] > 1, "the repeated case ran on a fresh instance"
    for name in METRICS:
        assert again[name] == coarse[0][name], "a case from the restored state did not repeat"


def test_cases_match_vocesc_sweep_within_the_cosimulation_tolerance(cosim, in_process, t_end):
    coarse, fine, _ = cosim
    assert [r["k"] for r in coarse] == KS
    for c, f, ref in zip(coarse, fine, in_process):
        assert math.isclose(c["t_end"], t_end, rel_tol=1e-12)
        for name in METRICS:
            m_star = float(ref[name])
            err = abs(c[name] - m_star)
            estimate = 4.0 / 3.0 * abs(c[name] - f[name])
            print(f"k = {c['k']}: {name}: |cosim(T/{PER_PERIOD}) - vocesc| = {err:.3e}, "
                  f"Richardson estimate {estimate:.3e}, at T/{2 * PER_PERIOD}: {abs(f[name] - m_star):.3e}")
            assert 0.8 * estimate <= err <= 1.25 * estimate, (c["k"], name, err, estimate)
