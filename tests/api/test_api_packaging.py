"""The wheel ships the grammar, and installed copies (regular and editable) find it from any working
directory. These build with the venv's hatchling, offline; they skip when no build backend is
available rather than fail for want of a network."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC_TEXT = "signal gap: float\\nproperty safe weight 0.1: always[0:0.1] (gap > 0)\\n"

# Imports sgda_spec from wherever the path puts it, says which copy it is and whether a grammar sits
# inside that copy, and parses and monitors a spec (which needs the grammar from somewhere).
PROBE = """
SETUP
import numpy as np
import sgda_spec
from importlib.resources import files
print(sgda_spec.__file__)
print((files("sgda_spec") / "grammar" / "spec.lark").is_file())
spec = sgda_spec.parse_spec("SPEC_TEXT")
ev = spec.evaluate({"gap": np.array([1.0, 0.5, -1.0]), "time": np.array([0.0, 0.05, 0.1])})
print(spec.properties[0].formula, ev.satisfied.tolist())
"""

needs_backend = pytest.mark.skipif(importlib.util.find_spec("hatchling") is None,
                                   reason="hatchling (the build backend) is not installed, and building "
                                          "in isolation would need the network")
pytestmark = [pytest.mark.slow, needs_backend]


def pip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pip", *args, "--quiet", "--disable-pip-version-check"],
                          capture_output=True, text=True, cwd=ROOT, check=False)


def probe(tmp_path: Path, pythonpath: Path, setup: str = "") -> list[str]:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(pythonpath)}
    code = PROBE.replace("SETUP", setup).replace("SPEC_TEXT", SPEC_TEXT)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True,
                            text=True, cwd=elsewhere, env=env, check=False)
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    result = pip("wheel", ".", "--no-deps", "--no-build-isolation", "-w", str(out))
    assert result.returncode == 0, result.stderr
    (built,) = out.glob("sgda_spec-*.whl")
    return built


def test_wheel_ships_the_grammar_and_the_type_marker(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        assert "sgda_spec/grammar/spec.lark" in names
        assert archive.read("sgda_spec/grammar/spec.lark") == (ROOT / "grammar" / "spec.lark").read_bytes()
        assert "sgda_spec/py.typed" in names
        (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
        declared = archive.read(entry_points).decode()
        assert "sgda-spec = sgda_spec.cli:main" in declared
        # This package's commands and problems are registered in code, not as entry points of its own.
        assert "[sgda_spec.commands]" not in declared and "[sgda_spec.problems]" not in declared
    assert not any(n.startswith("tests/") for n in names)


def test_installed_wheel_works_from_another_directory(wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    result = pip("install", "--no-deps", "--no-index", "--target", str(target), str(wheel))
    assert result.returncode == 0, result.stderr
    location, grammar, verdict = probe(tmp_path, target)
    # Nothing but the installed copy is on the path, so the grammar it parsed with is the packaged one.
    assert location == str(target / "sgda_spec" / "__init__.py")
    assert grammar == "True"
    assert verdict == "always[0:0.1] (gap > 0) [[False]]"
    # The console script of the installed copy.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(target)}
    spec = tmp_path / "elsewhere" / "demo.spec"
    spec.write_text(SPEC_TEXT.replace("\\n", "\n"))
    result = subprocess.run([str(target / "bin" / "sgda-spec"), "check", str(spec)], capture_output=True,
                            text=True, cwd=tmp_path / "elsewhere", env=env, check=False)
    assert result.returncode == 0, result.stderr
    assert "safe  0.1     always[0:0.1] (gap > 0)" in result.stdout
    # Every command, registered in the installed copy's code, and every problem.
    result = subprocess.run([str(target / "bin" / "sgda-spec"), "--help"], capture_output=True, text=True,
                            cwd=tmp_path / "elsewhere", env=env, check=False)
    assert result.returncode == 0, result.stderr
    listed = [line.split()[0] for line in result.stdout.splitlines() if line[:4] == "    " and line[4] != " "]
    assert listed == ["check", "experiment", "simulate", "render", "import-rtamt", "report", "export-minari"]
    result = subprocess.run([str(target / "bin" / "sgda-spec"), "experiment", "--list"], capture_output=True,
                            text=True, cwd=tmp_path / "elsewhere", env=env, check=False)
    assert result.returncode == 0, result.stderr
    assert "\n  intersection " in result.stdout and "\n  toy " in result.stdout


def test_editable_install_finds_the_checkout_grammar(tmp_path: Path) -> None:
    target = tmp_path / "site"
    # hatchling builds editable wheels with the 'editables' package; without it in this environment,
    # let pip fetch both from the configured (local) index in an isolated build.
    isolation = ["--no-build-isolation"] if importlib.util.find_spec("editables") else []
    result = pip("install", "--no-deps", *isolation, "--target", str(target), "-e", ".")
    if result.returncode != 0 and "No matching distribution" in result.stderr:
        pytest.skip(f"no build backend for an editable install offline: {result.stderr.strip()[-200:]}")
    assert result.returncode == 0, result.stderr
    # .pth files are read only in site directories, which --target is not: add it as one.
    setup = f"import site; site.addsitedir({str(target)!r})"
    location, grammar, verdict = probe(tmp_path, target, setup=setup)
    assert location == str(ROOT / "sgda_spec" / "__init__.py")
    assert grammar == "False"  # so the parser found the checkout's top-level grammar/
    assert verdict == "always[0:0.1] (gap > 0) [[False]]"


def test_sgda_spec_testing_declares_what_it_imports() -> None:
    # Every library the shipped sgda_spec.testing imports is a dependency or in its extra, "testing".
    import ast as python_ast
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {d.split(">")[0].split("=")[0].split("[")[0].split("<")[0] for d in
                [*project["dependencies"], *project["optional-dependencies"]["testing"]]}  # fmt: skip
    imported = set()
    for path in (ROOT / "sgda_spec" / "testing").glob("*.py"):
        for node in python_ast.walk(python_ast.parse(path.read_text())):
            if isinstance(node, python_ast.Import):
                imported |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, python_ast.ImportFrom) and node.level == 0 and node.module:
                imported.add(node.module.split(".")[0])
    third_party = {name for name in imported if name not in sys.stdlib_module_names and name != "sgda_spec"}
    assert third_party == {"hypothesis", "numpy"} and third_party <= declared
