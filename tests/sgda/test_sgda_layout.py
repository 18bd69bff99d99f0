"""The run directory's paths are spelled in one module, ``sgda_spec.sgda.layout``: no other module of the
application (the SGDA package, its test helpers, the simulator, the benchmarks) joins a run-directory
segment onto a path or names one of the run's files."""

from __future__ import annotations

import ast
from pathlib import Path

from sgda_spec.sgda.layout import INITIAL, RunLayout

ROOT = Path(__file__).resolve().parents[2]
SOURCES = [ROOT / "sgda_spec" / "sgda", ROOT / "sgda_spec" / "testing", ROOT / "sim", ROOT / "benchmarks"]
LAYOUT = ROOT / "sgda_spec" / "sgda" / "layout.py"

# Every file name of a run directory, and the directories joined onto a path by name.
FILES = {"run.json", "invocations.json", ".lock", "testset.json", "testset.npz", "eval.json", "state.json",
         "data.npz", "model.pt", "results.json", "report.md"}  # fmt: skip
DIRECTORIES = {"test", "report", "minari", INITIAL}
PREFIXES = ("seed", "round", "chunk")  # f"seed{seed}", f"round{r}", f"chunk{i:04d}"


def _segment(node: ast.expr) -> str | None:
    """The run-directory segment ``node`` spells, if it is one."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str) and (
        node.value in FILES or node.value in DIRECTORIES or node.value.startswith(("chunk*", "round*"))
    ):
        return node.value
    if isinstance(node, ast.JoinedStr) and node.values:
        head = node.values[0]
        if isinstance(head, ast.Constant) and str(head.value) in PREFIXES and len(node.values) > 1:
            return f"{head.value}{{...}}"
    return None


def spelled_paths(source: str) -> list[tuple[int, str]]:
    """(line, segment) of every run-directory segment in ``source``: a file name anywhere (outside
    docstrings), a directory joined with ``/``, a pattern globbed."""
    tree = ast.parse(source)
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            for side in (node.left, node.right):
                segment = _segment(side)
                if segment is not None:
                    found.append((node.lineno, segment))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in (
            "glob", "rglob"
        ):
            for arg in node.args:
                if isinstance(arg, ast.Constant) and str(arg.value).startswith(PREFIXES):
                    found.append((node.lineno, str(arg.value)))
        elif (isinstance(node, ast.Constant) and node.value in FILES and id(node) not in docstrings):
            found.append((node.lineno, str(node.value)))
    return sorted(set(found))


def test_only_the_layout_spells_a_run_directory_path() -> None:
    offenders = [
        f"{path.relative_to(ROOT)}:{line}: {segment}"
        for folder in SOURCES
        for path in sorted(folder.rglob("*.py"))
        if path != LAYOUT
        for line, segment in spelled_paths(path.read_text())
    ]
    assert offenders == []


def test_the_check_finds_what_it_looks_for() -> None:
    source = '\n'.join([
        'root / f"seed{seed}" / "sgda"',
        'ctx.path / "test"',
        'tmp / "model.pt"',
        'NAME = "invocations.json"',
        'test.glob("chunk*.json")',
        'label = f"seed{seed}-{method}"',  # a dataset's name, no path
        'parser.add_argument("report")',  # a command's name, no path
    ])  # fmt: skip
    assert spelled_paths(source) == [(1, "seed{...}"), (2, "test"), (3, "model.pt"),
                                     (4, "invocations.json"), (5, "chunk*.json")]  # fmt: skip
    assert spelled_paths(LAYOUT.read_text())  # the layout itself spells them all


def test_the_layout_is_the_run_directory_on_disk(tmp_path: Path) -> None:
    layout = RunLayout(tmp_path)
    assert layout.round(3, "sgda", 1) == tmp_path / "seed3" / "sgda" / "round1"
    assert layout.initial(0) == tmp_path / "seed0" / "initial"
    assert layout.evaluation(0, "uniform") == tmp_path / "seed0" / "uniform" / "eval.json"
    assert layout.chunk(12) == (tmp_path / "test" / "chunk0012.npz", tmp_path / "test" / "chunk0012.json")
    assert layout.test_set == (tmp_path / "test" / "testset.npz", tmp_path / "test" / "testset.json")
    assert layout.trained(0, "sgda", 3) == layout.round(0, "sgda", 2)
    assert layout.trained(0, "sgda", 0) == layout.trained(0, INITIAL, 3) == layout.initial(0)
    assert [layout.manifest.name, layout.invocations.name, layout.lock.name] == [
        "run.json", "invocations.json", ".lock"]  # fmt: skip
