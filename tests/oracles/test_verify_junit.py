"""verify's JUnit report read by a maintained JUnit consumer (junitparser, from PyPI), as a CI
system reads it: the counts of suites, cases, failures and errors against what the run did.

The run: mass_spring (every check passes), zoo/quartic_J (checks 3 and 4 fail, undeclared: its
J is flat at the minimum) and a model file with a syntax error (bad input). So, by hand: three
suites; 6 checks + 1 derivation case for each verified model, plus mass_spring's 3 pinned
equations (the paper's averaged system, [verify.expect.averaged]), and one case for the refused
one: 18 cases; 2 failures, both in quartic_J; 1 error, in the bad file, at its line 3.
"""

import os
import subprocess
from pathlib import Path

import pytest

junitparser = pytest.importorskip("junitparser")

ROOT = Path(__file__).resolve().parents[2]


def verify_binary():
    path = os.environ.get("VOCESC_VERIFY")
    if not path:
        pytest.fail("VOCESC_VERIFY is not set (scripts/test sets it to the built verify)")
    return path


def test_junit_counts_match_the_run(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[plant]\ncoordinates = 3\n')
    report = tmp_path / "verify.xml"
    run = subprocess.run(
        [verify_binary(), "--quiet", str(ROOT / "models/mass_spring.toml"),
         str(ROOT / "models/zoo/quartic_J.toml"), str(bad), "--junit", str(report)],
        capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 2, run.stderr
    xml = junitparser.JUnitXml.fromfile(str(report))
    suites = list(xml)
    assert [s.name for s in suites] == [
        str(ROOT / "models/mass_spring.toml"), str(ROOT / "models/zoo/quartic_J.toml"), str(bad)]
    assert (xml.tests, xml.failures, xml.errors) == (20, 3, 1)
    by_name = {s.name: s for s in suites}
    mass, quartic, refused = (by_name[n] for n in (s.name for s in suites))
    assert (mass.tests, mass.failures, mass.errors) == (11, 0, 0)
    assert sorted(c.name for c in mass if c.name.startswith("pin ")) == [
        "pin averaged.u_hat", "pin averaged.x", "pin averaged.x_dot"]
    assert (quartic.tests, quartic.failures, quartic.errors) == (8, 3, 0)
    failed = sorted(c.name for c in quartic if any(isinstance(r, junitparser.Failure) for r in c.result))
    # Check 7: the orbit is stable (max|μ| 1 − 1.6e-6) where the averaged linearization has a zero
    # eigenvalue (J is quartic at q*), so their decay rates disagree.
    assert failed == ["3 trajectories", "4 equilibrium", "7 periodic_orbit"]
    for case in quartic:
        for r in case.result:
            if isinstance(r, junitparser.Failure):
                assert r.message.startswith(str(ROOT / "models/zoo/quartic_J.toml") + ":1: check "), r.message
    (case,) = list(refused)
    (error,) = case.result
    assert isinstance(error, junitparser.Error)
    assert error.message.startswith(f"{bad}:3:"), error.message
    # The run's timings: every case has a time, and a suite's is at least its checks'.
    assert all(c.time >= 0 for s in suites for c in s)
    assert quartic.time >= sum(c.time for c in quartic if c.name != "derivation")
