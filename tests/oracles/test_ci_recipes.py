"""The CI recipes in docs/ci parse as YAML (PyYAML), name the verify command the README shows,
and that command, run here on the shipped models, passes: so a user who copies a recipe gets a
job that works on day one.
"""

import glob
import os
import shlex
import subprocess
from pathlib import Path

import pytest

yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[2]
RECIPES = {
    "github-actions.yml": lambda doc: [s["run"] for s in doc["jobs"]["verify"]["steps"] if "run" in s],
    "gitlab-ci.yml": lambda doc: doc["verify"]["script"],
}


def verify_binary():
    path = os.environ.get("VOCESC_VERIFY")
    if not path:
        pytest.fail("VOCESC_VERIFY is not set (scripts/test sets it to the built verify)")
    return path


def verify_line(name):
    doc = yaml.safe_load((ROOT / "docs" / "ci" / name).read_text())
    commands = RECIPES[name](doc)
    assert "cargo build --release -p verify" in commands, commands
    (line,) = [c for c in commands if c.startswith("target/release/verify ")]
    return line


@pytest.mark.parametrize("name", sorted(RECIPES))
def test_recipe_parses_and_shows_the_readme_command(name):
    line = verify_line(name)
    # The README shows the same call (with `verify` on the PATH).
    assert line.removeprefix("target/release/") in (ROOT / "README.md").read_text(), line


def test_the_recipes_verify_command_passes_on_the_shipped_models(tmp_path):
    lines = {verify_line(n) for n in RECIPES}
    assert len(lines) == 1, lines
    argv = shlex.split(lines.pop())
    argv[0] = verify_binary()
    # The shell's glob, as the CI runner's shell expands it, in the repository's root.
    expanded = []
    for a in argv:
        expanded.extend(sorted(glob.glob(str(ROOT / a))) if "*" in a else [a])
    report = tmp_path / "verify.xml"
    expanded = [str(report) if a == "verify.xml" else a for a in expanded]
    run = subprocess.run(expanded, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert report.exists() and "<testsuites" in report.read_text()
    shipped = len(glob.glob(str(ROOT / "models" / "*.toml")))
    assert f"{shipped} models: {shipped} as declared" in run.stdout, run.stdout
