"""The simulator's identity is declared (``sim.experiment.SIMULATOR_VERSION``), and this test holds the
code of the modules that decide an episode to it: their code (docstrings and comments aside, so a
help text or a comment changes nothing) is pinned here. A change of that code fails until one says
what it is: a change of behaviour (give SIMULATOR_VERSION a new value, and pin the new code with it)
or the same behaviour (pin the new code under the same version)."""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

from sim.experiment import SIMULATOR_VERSION, simulator_fingerprint

SIM = Path(__file__).resolve().parents[2] / "sim"
BEHAVIOUR = ("conditions.py", "experts.py", "geometry.py", "rollout.py", "world.py")
PINNED = {
    SIMULATOR_VERSION: {
        "conditions.py": "8689d136c590b0b0",
        "experts.py": "bb6ed53b0167404f",
        "geometry.py": "df000ee20b10a4f8",
        "rollout.py": "26ec64e1edb4b5e3",
        "world.py": "53beae74533d62e4",
    }
}


def code_digest(source: str) -> str:
    """The module's code without its docstrings and comments (``ast.unparse`` drops the comments)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):  # fmt: skip
            node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.unparse(tree).encode()).hexdigest()[:16]


def test_the_simulators_code_is_that_of_its_declared_version() -> None:
    found = {name: code_digest((SIM / name).read_text()) for name in BEHAVIOUR}
    assert found == PINNED.get(SIMULATOR_VERSION), (
        f"the code of the simulator changed: {found}. If an episode can change, give SIMULATOR_VERSION a "
        "new value; either way pin these digests under it"
    )


def test_the_fingerprint_is_the_version_and_ignores_texts() -> None:
    assert simulator_fingerprint() == SIMULATOR_VERSION
    original = (SIM / "world.py").read_text()
    assert code_digest(original) == code_digest(original.replace('"""', '"""Reworded. ', 1) + "\n# note\n")
    assert code_digest(original) != code_digest(original + "\nX = 1\n")
