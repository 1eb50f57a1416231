"""fmi2GetDirectionalDerivative through fmpy on the built .fmu files, against central
differences of the FMUs' own values (fmi2SetReal / fmi2GetReal), with a step-size study.

Unknowns and knowns are read from the modelDescription as fmpy parses it: the unknowns are
ModelStructure/Outputs and /Derivatives, the knowns the inputs and the states (the variables the
`derivative` attributes point to). An input is perturbed with setReal at a communication point;
a state through its start parameter before initialization (the plant at t = 0; the ESC's u_hat
through u_hat_start with J = 0 over the first steps, which keeps u_hat constant).

Central differences err by f'''*h^2/6: where that is above rounding (the pendulum's sin(theta))
halving h must divide the error by 4 (+-0.5); elsewhere (linear or quadratic in the perturbed
value) the error must stay at rounding (1e-9 relative) for both h. Every nonzero partial must be
a declared dependency and every declared dependency nonzero at the chosen point.
"""

import math

import pytest
from fmpy.validation import validate_fmu

from conftest import Slave, fmu_dir, model_toml

STEMS = ["mass_spring", "inverted_pendulum", "flapper"]


def structure(md):
    """(unknowns, knowns, declared) by value reference: declared[u] = set of known vrs."""
    unknowns, declared = [], {}
    for u in list(md.outputs) + list(md.derivatives):
        vr = u.variable.valueReference
        if vr not in declared:
            unknowns.append(vr)
            declared[vr] = set()
        declared[vr] |= {d.valueReference for d in (u.dependencies or [])}
    states = [v.derivative.valueReference for v in md.modelVariables if v.derivative is not None]
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    return unknowns, inputs + states, declared


def jacobian(s, unknowns, knowns):
    """Rows per unknown, one getDirectionalDerivative call per unit seed."""
    cols = []
    for j in range(len(knowns)):
        seed = [0.0] * len(knowns)
        seed[j] = 1.0
        cols.append(s.fmu.getDirectionalDerivative(unknowns, knowns, seed))
    return [[cols[j][i] for j in range(len(knowns))] for i in range(len(unknowns))]


def study(what, dd, g, x, h):
    """Compare one column with central differences at h and h/2; return the truncation
    errors (h, h/2) of the entries where they show."""
    def central(h):
        p, m = g(x + h), g(x - h)
        return [(a - b) / (2 * h) for a, b in zip(p, m)]

    a, b = central(h), central(h / 2)
    shown = []
    for i, d in enumerate(dd):
        scale = max(abs(d), 1.0)
        ea, eb = abs(a[i] - d), abs(b[i] - d)
        if ea <= 1e-9 * scale and eb <= 1e-9 * scale:
            continue
        assert 3.5 < ea / eb < 4.5 and ea < 1e-3 * scale, (what, i, d, a[i], b[i])
        shown.append((ea, eb))
    return shown


def check_declared(md, unknowns, knowns, jac, declared):
    names = {v.valueReference: v.name for v in md.modelVariables if v.type == "Real"}
    for r, u in enumerate(unknowns):
        nonzero = {k for c, k in enumerate(knowns) if jac[r][c] != 0.0}
        assert nonzero == declared[u], (names[u], sorted(nonzero), sorted(declared[u]))


@pytest.mark.parametrize("kind", ["esc", "plant"])
@pytest.mark.parametrize("stem", STEMS)
def test_validates_and_provides_directional_derivatives(stem, kind):
    path = fmu_dir() / f"{stem}_{kind}.fmu"
    assert validate_fmu(str(path)) == []
    s = Slave(path, "dd")
    try:
        assert s.md.coSimulation.providesDirectionalDerivative
        assert len(s.md.derivatives) == (1 if kind == "esc" else 2 * len(model_toml(stem)["plant"]["coordinates"]))
    finally:
        shutil_close(s)


def shutil_close(s):
    s.fmu.freeInstance()
    import shutil

    shutil.rmtree(s.unzipdir, ignore_errors=True)


# (state, inputs) of the plant test points, away from |phi_dot|'s kink for the flapper.
POINTS = {
    "mass_spring": ({"x": 3.0, "x_dot": -0.7}, [0.4]),
    "inverted_pendulum": ({"theta": 0.6, "theta_dot": 0.3}, [0.0]),
    "flapper": ({"z": 0.2, "phi": 0.3, "z_dot": 0.5, "phi_dot": -40.0}, [1.5, -2.0]),
}


@pytest.mark.parametrize("stem", STEMS)
def test_plant_against_central_differences(stem):
    path = fmu_dir() / f"{stem}_plant.fmu"
    state, u0 = POINTS[stem]
    probe = Slave(path, "probe")
    md = probe.md
    unknowns, knowns, declared = structure(md)
    names = {v.valueReference: v.name for v in md.modelVariables if v.type == "Real"}
    inputs = [vr for vr in knowns if names[vr].startswith("u[")]

    def read(x, u):
        s = Slave(path, "fd", unzipdir=probe.unzipdir)
        s.start(params={f"{k}_start": v for k, v in x.items()})
        s.fmu.setReal(inputs, list(u))
        out = s.fmu.getReal(unknowns)
        s.fmu.terminate()
        s.fmu.freeInstance()
        return out

    s = Slave(path, "dd", unzipdir=probe.unzipdir)
    s.start(params={f"{k}_start": v for k, v in state.items()})
    s.fmu.setReal(inputs, list(u0))
    jac = jacobian(s, unknowns, knowns)
    check_declared(md, unknowns, knowns, jac, declared)
    shown = {}
    for c, k in enumerate(knowns):
        col = [row[c] for row in jac]
        if k in inputs:
            j = inputs.index(k)
            x0 = u0[j]
            g = lambda v, j=j: read(state, [v if i == j else ui for i, ui in enumerate(u0)])
        else:
            name = names[k]
            x0 = state[name]
            g = lambda v, name=name: read({**state, name: v}, u0)
        h = 1e-3 * max(abs(x0), 1.0)
        e = study(f"{stem}: d/d{names[k]}", col, g, x0, h)
        if e:
            shown[names[k]] = e
    s.fmu.terminate()
    s.fmu.freeInstance()

    row = {names[u]: r for r, u in enumerate(unknowns)}
    col = {names[k]: c for c, k in enumerate(knowns)}
    p = model_toml(stem)["parameters"]
    if stem == "mass_spring":
        d = jac[row["der(x_dot)"]]
        assert d[col["x"]] == pytest.approx(-p["alpha"] / p["m"], rel=1e-12)
        assert d[col["x_dot"]] == pytest.approx(-p["beta"] / p["m"], rel=1e-12)
        assert d[col["u[1]"]] == 1.0
        assert jac[row["J"]][col["x"]] == pytest.approx(2 * (3.0 - p["x_desired"]), rel=1e-12)
        assert shown == {}
    elif stem == "inverted_pendulum":
        theta = state["theta"]
        expect = p["g"] / p["L"] * math.cos(theta)
        assert jac[row["der(theta_dot)"]][col["theta"]] == pytest.approx(expect, rel=1e-12)
        # Only d/dtheta has truncation error: (g/L)*cos(theta)*h^2/6 at h = 1e-3 (measured
        # 1.349e-6, then /4.00 at h/2).
        assert list(shown) == ["theta"] and len(shown["theta"]) == 1
        ea, eb = shown["theta"][0]
        assert ea == pytest.approx(expect * 1e-6 / 6, rel=0.01)
        assert eb == pytest.approx(expect * 0.25e-6 / 6, rel=0.01)
    else:
        zd, pd = state["z_dot"], state["phi_dot"]
        d1, d2 = jac[row["der(z_dot)"]], jac[row["der(phi_dot)"]]
        assert d1[col["phi_dot"]] == pytest.approx(
            -p["k_d1"] * math.copysign(1, pd) * zd - 2 * p["k_L"] * pd, rel=1e-12
        )
        assert d1[col["z_dot"]] == pytest.approx(-p["k_d1"] * abs(pd), rel=1e-12)
        assert d2[col["z_dot"]] == pytest.approx(-p["k_d3"] * pd, rel=1e-12)
        assert d2[col["phi_dot"]] == pytest.approx(-p["k_d3"] * zd - 2 * p["k_d2"] * abs(pd), rel=1e-12)
        assert shown == {}
    shutil_close(probe)


@pytest.mark.parametrize("stem", STEMS)
def test_esc_against_central_differences(stem):
    path = fmu_dir() / f"{stem}_esc.fmu"
    probe = Slave(path, "probe")
    md = probe.md
    unknowns, knowns, declared = structure(md)
    names = {v.valueReference: v.name for v in md.modelVariables if v.type == "Real"}
    omega = float(next(v.start for v in md.modelVariables if v.name == "omega"))
    k_gain = float(next(v.start for v in md.modelVariables if v.name == "k"))
    h, steps = 2 * math.pi / omega / 7, 5
    t = h * steps

    def at(u_hat, j):
        s = Slave(path, "esc", unzipdir=probe.unzipdir)
        s.start(params={"u_hat_start": u_hat})
        for i in range(steps):
            s.fmu.doStep(currentCommunicationPoint=i * h, communicationStepSize=h)
        s.set(J=j)
        return s

    def read(u_hat, j):
        s = at(u_hat, j)
        out = s.fmu.getReal(unknowns)
        s.fmu.terminate()
        s.fmu.freeInstance()
        return out

    u_hat0, j0 = 0.8, 2.5
    s = at(u_hat0, j0)
    assert s.get("u_hat")[0] == u_hat0
    jac = jacobian(s, unknowns, knowns)
    s.fmu.terminate()
    s.fmu.freeInstance()
    check_declared(md, unknowns, knowns, jac, declared)
    col = {names[k]: c for c, k in enumerate(knowns)}
    for name, x0, g in [
        ("J", j0, lambda v: read(u_hat0, v)),
        ("u_hat", u_hat0, lambda v: read(v, j0)),
    ]:
        assert study(f"{stem} ESC d/d{name}", [r[col[name]] for r in jac], g, x0, 1e-3) == []
    row = {names[u]: r for r, u in enumerate(unknowns)}
    expect = k_gain * omega * math.cos(omega * t)
    assert jac[row["der(u_hat)"]][col["J"]] == pytest.approx(expect, rel=1e-12)
    for i, c in enumerate(model_toml(stem)["esc"]["c"]):
        assert jac[row[f"u[{i + 1}]"]][col["u_hat"]] == pytest.approx(c, rel=1e-15)
    shutil_close(probe)
