"""What a host shows about the FMUs: fmpy's validation, units, limits, descriptions, the
header attributes and documentation/index.html. Expected values come from the model files
(read here with tomllib) and the FMI 2.0 standard, not from the exporter."""

import re
import zipfile
import xml.etree.ElementTree as ET

import pytest
from fmpy.validation import validate_fmu

from conftest import ROOT, fmu_dir

ALL = [f"{s}_{k}" for s in ["mass_spring", "inverted_pendulum", "spring_dependent"] for k in ["esc", "plant"]]


def description(name):
    with zipfile.ZipFile(fmu_dir() / f"{name}.fmu") as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def variables(root):
    out = {}
    for sv in root.iter("ScalarVariable"):
        ty = next(iter(sv))
        out[sv.get("name")] = (sv, ty)
    return out


@pytest.mark.parametrize("name", ALL)
def test_fmpy_validation_finds_no_problem(name):
    assert validate_fmu(str(fmu_dir() / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", ALL)
def test_header_attributes(name):
    root = description(name)
    for attr in ["version", "author", "license", "copyright", "generationTool"]:
        assert root.get(attr), attr
    # xs:dateTime in UTC.
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", root.get("generationDateAndTime"))


@pytest.mark.parametrize("name", ALL)
def test_every_unit_is_defined_and_every_limit_declared(name):
    root = description(name)
    defined = {u.get("name") for u in root.iter("Unit")}
    used = {ty.get("unit") for _, (sv, ty) in variables(root).items() if ty.get("unit")}
    assert used <= defined and used, (used, defined)
    v = variables(root)
    if name.endswith("_esc"):
        assert v["omega"][1].get("unit") == "rad/s"
        # omega > 0 is enforced: min is the smallest positive (normal) double.
        assert float(v["omega"][1].get("min")) == 2.2250738585072014e-308
    else:
        for var, lo, hi in [("substeps", 1, 1000000), ("max_steps", 1, 1000000), ("method", 0, 1)]:
            t = v[var][1]
            assert (int(t.get("min")), int(t.get("max"))) == (lo, hi), var
        assert (float(v["rtol"][1].get("min")), float(v["rtol"][1].get("max"))) == (1e-14, 1.0)
        assert (float(v["atol"][1].get("min")), float(v["atol"][1].get("max"))) == (0.0, 1.0)


def test_units_follow_the_model_file():
    # mass_spring: units = { x = "m" }, time in s.
    v = variables(description("mass_spring_plant"))
    assert [v[n][1].get("unit") for n in ["x", "x_dot", "u[1]", "x_start", "x_dot_start"]] == [
        "m", "m/s", "m/s2", "m", "m/s"]
    units = {u.get("name"): u for u in description("mass_spring_plant").iter("Unit")}
    base = units["m/s2"].find("BaseUnit")
    assert (base.get("m"), base.get("s")) == ("1", "-2")
    e = variables(description("mass_spring_esc"))
    assert e["u[1]"][1].get("unit") == "m/s2"
    assert e["a[1]"][1].get("unit") == "m/s"
    # inverted_pendulum: theta in rad.
    p = variables(description("inverted_pendulum_plant"))
    assert p["theta_dot"][1].get("unit") == "rad/s"


def test_parameter_descriptions_and_units_come_from_the_model_file():
    import tomllib
    with open(ROOT / "tests" / "hosts" / "spring_dependent.toml", "rb") as f:
        info = tomllib.load(f)["parameter_info"]
    v = variables(description("spring_dependent_plant"))
    for p in ["m", "k"]:
        assert v[p][0].get("description") == info[p]["description"]
        assert v[p][1].get("unit") == info[p]["unit"]
    # w is calculated: the description also says how.
    assert v["w"][0].get("description").startswith(info["w"]["description"])
    assert "sqrt" in v["w"][0].get("description")
    assert v["w"][1].get("unit") == "rad/s"


@pytest.mark.parametrize("name", ALL)
def test_documentation_has_the_equations_the_variables_and_the_model_file(name):
    stem = name.rsplit("_", 1)[0]
    with zipfile.ZipFile(fmu_dir() / f"{name}.fmu") as z:
        doc = z.read("documentation/index.html").decode()
    assert "<h2>Equations</h2>" in doc
    for n in variables(description(name)):
        assert f"<td>{n}</td>" in doc, n
    path = ROOT / ("tests/hosts" if stem == "spring_dependent" else "models") / f"{stem}.toml"
    text = path.read_text()
    esc = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;").replace("'", "&#39;")
    assert esc in doc
