"""The FMI cross-check entries of `vocesc fmu --cross-check DIR` (scripts/test-fmu writes them
into $VOCESC_FMU_DIR/cross-check for mass_spring and the flapper):

- fmpy's own validator of a vendor repository (fmpy.cross_check.validate_vendor_repo, which
  the cross-check repository's CI applies) finds no problem: the layout
  fmus/2.0/cs/linux64/vocesc/VERSION/MODEL/, the FMU's description, `_ref.opt`'s required
  entries, the CSVs' format and variable names, the size limits;
- each FMU, simulated alone by fmpy with the inputs of its `_in.csv`, reproduces its
  `_ref.csv` (the in-process closed loop): within the cross-check's comparison band
  (fmpy.cross_check.validate_result) and within a stated tolerance.
"""

import math
import pathlib

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.cross_check import validate_result
from fmpy.cross_check.validate_vendor_repo import read_csv, validate_repo
from fmpy.util import read_ref_opt_file

from conftest import Slave, fmu_dir

STEMS = ["mass_spring", "flapper"]


def xc_dir() -> pathlib.Path:
    d = fmu_dir() / "cross-check"
    if not d.is_dir():
        pytest.fail(f"{d} missing; scripts/test-fmu writes it with `vocesc fmu --cross-check`")
    return d


def entries():
    return sorted(p for p in (xc_dir() / "fmus").glob("2.0/cs/linux64/vocesc/*/*") if p.is_dir())


def run_alone(path, inp, outputs, opt):
    """The FMU alone, steps of StepSize, each input the CSV's straight line through the step's
    start, given as value and slope (fmi2SetRealInputDerivatives: the rules' "linear
    interpolation is to be applied"; fmpy 0.3.32's simulate_fmu fails with
    set_input_derivatives=True, so this loop does it). Returns the outputs at every step end."""
    t0, t1, h = opt["StartTime"], opt["StopTime"], opt["StepSize"]
    steps = int(round((t1 - t0) / h))
    t = t0 + h * np.arange(steps + 1)
    t[-1] = t1
    ti = inp["time"]
    seg = np.clip(np.searchsorted(ti, t, side="right") - 1, 0, len(ti) - 2)
    cols = inp.dtype.names[1:]
    val = {c: np.interp(t, ti, inp[c]) for c in cols}
    slope = {c: np.diff(inp[c])[seg] / np.diff(ti)[seg] for c in cols}
    s = Slave(path, "alone").start(t0=t0, stop=t1)
    rows = [s.get(*outputs)]
    try:
        for k in range(steps):
            s.set(**{c: val[c][k] for c in cols})
            s.fmu.setRealInputDerivatives([s.vr[c] for c in cols], [1] * len(cols), [slope[c][k] for c in cols])
            s.fmu.doStep(t[k], t[k + 1] - t[k])
            rows.append(s.get(*outputs))
    finally:
        s.close()
    out = np.array(rows)
    res = np.zeros(len(t), dtype=[("time", float)] + [(o, float) for o in outputs])
    res["time"] = t
    for i, o in enumerate(outputs):
        res[o] = out[:, i]
    return res


def test_layout_passes_fmpys_vendor_repository_validator():
    fmus, results, problems = validate_repo(str(xc_dir()))
    names = sorted(p.name for p in entries())
    print(f"cross-check: {fmus} FMUs validated: {names}")
    assert problems == [], problems
    assert names == sorted(f"{s}_{k}" for s in STEMS for k in ("esc", "plant"))
    assert fmus == len(names)
    for p in entries():
        files = sorted(f.name for f in p.iterdir())
        m = p.name
        assert files == sorted([f"{m}.fmu", f"{m}_in.csv", f"{m}_ref.csv", f"{m}_ref.opt", "ReadMe.md"])
        for f in p.iterdir():
            if f.suffix == ".csv":
                assert f.stat().st_size <= 1_000_000, f
                # Appendix B: quoted names in the header, time first.
                assert f.read_text().split("\n", 1)[0].startswith('"time",')


@pytest.mark.parametrize("name", [f"{s}_{k}" for s in STEMS for k in ("esc", "plant")])
def test_fmu_alone_with_its_inputs_reproduces_its_reference(name):
    p = next(e for e in entries() if e.name == name)
    opt = read_ref_opt_file(str(p / f"{name}_ref.opt"))
    md = read_model_description(str(p / f"{name}.fmu"))
    names = [v.name for v in md.modelVariables]
    ref = read_csv(str(p / f"{name}_ref.csv"), variable_names=names)
    inp = read_csv(str(p / f"{name}_in.csv"), variable_names=names)
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert set(inp.dtype.names[1:]) == inputs
    assert ref["time"][0] == opt["StartTime"] and ref["time"][-1] == opt["StopTime"]
    res = run_alone(p / f"{name}.fmu", inp, list(ref.dtype.names[1:]), opt)
    problem = validate_result(result=res, reference=ref, t_start=opt["StartTime"], t_stop=opt["StopTime"])
    assert problem is None, problem
    for col in ref.dtype.names[1:]:
        y = np.interp(ref["time"], res["time"], res[col])
        span = np.ptp(ref[col])
        dev = np.max(np.abs(y - ref[col]))
        print(f"{name} {col}: max |alone - closed loop| = {dev:.3e} (range {span:.3e}, relative {dev / span:.2e})")
        assert dev < TOL * span, (col, dev, span)


# The FMU alone sees its inputs as straight lines between the CSV's rows (2 x T/128 apart for
# mass_spring after thinning to 1 MB, T/128 for the flapper's 0.5 s) instead of the closed
# loop's exact signals, and their ten digits: it departs from the reference by what that
# leaves out. Measured at most 1.2e-4 (mass_spring) and 1.6e-4 (flapper) of each signal's
# range; 1e-3 leaves a factor 6. (The flapper's plant is stable only in the loop: replayed
# alone over 25 s from inputs T/16 apart, its height drifts by 2 m, hence its short entry.)
TOL = 1e-3
