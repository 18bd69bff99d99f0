"""Every code block of the README and of docs/ runs as written, and the docs site builds.

A page's blocks run in order, in a fresh checkout as far as they see it (a temporary directory holding
the shipped ``specs/``), in a process of their own (a page may register a method or a problem without
touching the other tests): ``python`` blocks share one namespace per page (``__name__`` is
``"__main__"``), ``sh`` blocks run each ``sgda-spec`` command with the exit status its comment
promises (``# exit 1``; 0 otherwise), ``spec`` blocks are parsed by ``sgda_spec.parse_spec`` and
``toml`` blocks by ``tomllib``. ``text`` blocks (outputs, diagrams) are not code. Any other block is an
error, so none goes unchecked.

A block that needs a cluster, a long run or files a fresh checkout does not have (a run directory) is
marked on the line before it with ``<!-- not run: why -->``; it is still checked as far as that goes
without running it: a Python block compiles and its imports resolve, every ``sgda-spec`` invocation of
a shell block parses with the parser of its command (which checks every option it names), every
``python -m`` module exists.

``mkdocs build --strict`` (warnings are errors: a broken link, a docstring the API reference cannot
render) builds the site, and the API reference holds every public name."""

from __future__ import annotations

import argparse
import ast
import importlib
import importlib.metadata
import importlib.util
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LANGUAGES = ("python", "sh", "spec", "toml", "text")
FENCE = re.compile(r"^(?P<indent> *)```(?P<language>[^`\s]*)\s*$")
CONTRACT = (
    "python3 -m venv .venv && .venv/bin/pip install -q '.[sgda]' && .venv/bin/sgda-spec experiment --quick",
    "python3 -m venv .venv && .venv/bin/pip install -q -e '.[test]' && .venv/bin/python -m pytest -q",
)
NOT_RUN = re.compile(r"^\s*<!-- not run: (?P<why>.+?) -->\s*$")


@dataclass(frozen=True)
class Block:
    page: str  # relative to the checkout
    line: int  # of the opening fence, from 1
    language: str
    text: str
    not_run: str | None  # why it is not run, or None

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced code blocks of a Markdown page, in order (fences may be indented, as in a list)."""
    lines = page.read_text().splitlines()
    found = []
    i = 0
    while i < len(lines):
        opening = FENCE.match(lines[i])
        if opening is None:
            i += 1
            continue
        indent = opening.group("indent")
        start = i
        i += 1
        body = []
        while i < len(lines) and lines[i].strip() != "```":
            body.append(lines[i].removeprefix(indent))
            i += 1
        assert i < len(lines), f"{page.relative_to(ROOT)}:{start + 1}: a code block that never closes"
        before = next((line for line in reversed(lines[:start]) if line.strip()), "")
        why = NOT_RUN.match(before)
        found.append(Block(str(page.relative_to(ROOT)), start + 1, opening.group("language"),
                           "\n".join(body) + "\n", why and why.group("why")))  # fmt: skip
        i += 1
    return found


def _commands(block: Block) -> list[tuple[list[str], int]]:
    """The commands of a shell block (also inside ``&&`` chains), each with the exit status its comment
    promises."""
    commands = []
    for line in block.text.splitlines():
        text, _, comment = line.partition("#")
        status = int(m.group(1)) if (m := re.search(r"\bexit (\d)", comment)) else 0
        commands += [(words, status) for part in text.split("&&") if (words := shlex.split(part))]
    return commands


def _parses(argv: list[str]) -> None:
    """Parses ``sgda-spec ARGV`` with the parser of its command, without running it."""
    from sgda_spec import cli

    if argv[0] == "experiment":
        from sgda_spec.sgda import cli as experiment
        from sgda_spec.sgda.problems import PROBLEMS

        name = experiment._problem_name(argv[1:])
        experiment.parser(PROBLEMS.get(name), name).parse_args(argv[1:])
        return
    if argv[0] in cli.COMMANDS and argv[0] != "check":
        parser = argparse.ArgumentParser()
        cli.COMMANDS.get(argv[0])(parser)
        parser.parse_args(argv[1:])
        return
    cli._parser([]).parse_args(argv)


def _check_python(block: Block) -> None:
    """A block that is not run: it compiles and its imports resolve."""
    for node in ast.walk(ast.parse(block.text, block.where)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                importlib.import_module(alias.name)
        elif isinstance(node, ast.ImportFrom) and node.module:
            module = importlib.import_module(node.module)
            for alias in node.names:
                if not hasattr(module, alias.name):  # a submodule, e.g. sgda_spec.sgda.toy
                    importlib.import_module(f"{node.module}.{alias.name}")


def _check_sh(block: Block) -> None:
    """A block that is not run: its ``sgda-spec`` invocations parse, its ``python -m`` modules exist."""
    for words, _ in _commands(block):
        if Path(words[0]).name == "sgda-spec":
            _parses(words[1:])
        elif Path(words[0]).name.startswith("python") and words[1:2] == ["-m"]:
            assert importlib.util.find_spec(words[2]) is not None, f"{block.where}: no module {words[2]}"


def _run_sh(block: Block) -> None:
    from sgda_spec import cli

    for words, status in _commands(block):
        assert Path(words[0]).name == "sgda-spec", (
            f"{block.where}: {shlex.join(words)!r} is no sgda-spec command: mark the block "
            "<!-- not run: why --> or make it one"
        )
        assert cli.main(words[1:]) == status, f"{block.where}: {shlex.join(words)} did not exit {status}"


def run_page(page_blocks: list[Block]) -> None:
    """Runs a page's blocks in order in the current directory (the child process's work)."""
    import sgda_spec

    namespace: dict[str, object] = {"__name__": "__main__"}
    for block in page_blocks:
        print(f"--- {block.where} ({block.language}{', not run' if block.not_run else ''})", flush=True)
        if block.language == "python" and block.not_run:
            _check_python(block)
        elif block.language == "python":
            # Padded so that a traceback names the page's own line numbers.
            exec(compile("\n" * block.line + block.text, block.page, "exec"), namespace)
        elif block.language == "sh" and block.not_run:
            _check_sh(block)
        elif block.language == "sh":
            _run_sh(block)
        elif block.language == "spec":
            sgda_spec.parse_spec(block.text, source=block.where)
        elif block.language == "toml":
            tomllib.loads(block.text)


def _all_blocks() -> list[Block]:
    return [b for page in PAGES for b in blocks(page)]


def test_every_code_block_has_a_language_the_tests_know() -> None:
    unknown = [f"{b.where}: ```{b.language}" for b in _all_blocks() if b.language not in LANGUAGES]
    assert not unknown, f"label each block with one of {', '.join(LANGUAGES)}: {unknown}"
    marked_text = [b.where for b in _all_blocks() if b.language == "text" and b.not_run]
    assert not marked_text, f"text blocks are never run; no marker needed: {marked_text}"


def test_the_front_page_opens_with_the_two_commands_and_ci_runs_the_second() -> None:
    """The project's contract: the README's first block is the two commands, and .ci/run ends with the
    second, verbatim."""
    first = blocks(ROOT / "README.md")[0]
    assert first.language == "sh" and first.not_run
    commands = [line for line in first.text.splitlines() if line and not line.startswith("#")]
    assert commands == list(CONTRACT)
    assert (ROOT / ".ci" / "run").read_text().splitlines()[-1] == CONTRACT[1]
    invocations = [w for b in _all_blocks() if b.language == "sh" for w, _ in _commands(b)]
    assert any(w[1:4] == ["experiment", "--problem", "toy"] for w in invocations)


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p)], ids=lambda p: str(p.relative_to(ROOT)))
def test_the_code_blocks_of_a_page_run(page: Path, tmp_path: Path) -> None:
    shutil.copytree(ROOT / "specs", tmp_path / "specs")
    spec = tmp_path / "blocks.json"
    spec.write_text(json.dumps([asdict(b) for b in blocks(page)]))
    # A fresh machine: Minari's datasets in the temporary directory too, never the user's.
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONPATH": str(ROOT),
           "MINARI_DATASETS_PATH": str(tmp_path / "minari")}  # fmt: skip
    done = subprocess.run([sys.executable, __file__, str(spec)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=900)  # fmt: skip
    assert done.returncode == 0, f"{done.stdout[-4000:]}\n{done.stderr[-8000:]}"


def test_the_site_builds_strictly_and_its_reference_holds_every_public_name(tmp_path: Path) -> None:
    assert importlib.util.find_spec("mkdocs"), "mkdocs is not installed: pip install -e '.[test]' installs it"
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-8000:]
    documented = {found.group(1): page.stem for page in sorted((ROOT / "docs" / "api").glob("*.md"))
                  for found in re.finditer(r"^::: (\S+)$", page.read_text(), re.M)}  # fmt: skip
    assert {"sgda_spec", "sgda_spec.traces", "sgda_spec.gym", "sgda_spec.sgda"} <= set(documented)
    for name, page in documented.items():
        module = importlib.import_module(name)
        html = (site / "api" / page / "index.html").read_text()
        missing = [n for n in getattr(module, "__all__", ()) if f'id="{name}.{n}"' not in html]
        assert not missing, f"api/{page}.md lacks {missing}"

if __name__ == "__main__":
    run_page([Block(**b) for b in json.loads(Path(sys.argv[1]).read_text())])
    # The page ran; skip the interpreter's teardown, where pyarrow's parquet threads abort now and then
    # ("terminate called without an active exception", exit -6: 1 run in 15 of docs/traces.md here;
    # apache/arrow issue 34314).
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
