"""``python -m sgda_spec.sgda.docs``: docs/results.md generated from the committed results.

    python -m sgda_spec.sgda.docs                    # docs/results/<setting>/*.json -> docs/results.md
    python -m sgda_spec.sgda.docs --check            # exit 1 if docs/results.md is not what they give

Every subdirectory of the results directory but ``learnability`` (which ``python -m sim.learnability
report`` documents; its ceilings of a setting's problem and test set are shown as the setting's upper
reference) is a setting: its results.json files (each with its ``.sha256`` sidecar, as runs
and ``sgda-spec report --out`` write them; seeds or methods run apart) are merged as ``sgda-spec
report`` merges them, and the setting's section states, per other learner, whether SGDA beats it (from
the statistics: both 95% intervals on one side of 0), then the report's tables, the commands, commits
and machines that computed them. Nothing is typed by hand and nothing depends on the time or the
machine the generator runs on: the same files give the same text.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ._references import find_references, reference_lines
from ._statistics import METRIC_NAMES, bounds_text, points, verdict
from .config import INITIAL
from .merge import MergeError, merge
from .merge import load as load_results
from .report import cell_key, provenance_lines, tables
from .results import Results
from .stats import Difference

__all__ = ["PAPER_SETTINGS", "main", "render", "setting_results"]

RESULTS = Path("docs/results")
OUT = Path("docs/results.md")
PAPER_SETTINGS = ("autopilot-straight", "autopilot-left", "autopilot-right", "student-straight")
"""The paper's four settings, in its order; other settings follow alphabetically."""
LEARNABILITY = "learnability"
"""The learnability study's directory: not a setting; its ceilings are the settings' upper references."""
NOT_SETTINGS = (LEARNABILITY,)
EXIT_BAD_INPUT = 2


def settings(root: Path) -> list[Path]:
    found = [p for p in root.iterdir() if p.is_dir() and p.name not in NOT_SETTINGS and any(p.glob("*.json"))]
    rank = {name: i for i, name in enumerate(PAPER_SETTINGS)}
    return sorted(found, key=lambda p: (rank.get(p.name, len(rank)), p.name))


def shown_root(root: Path) -> str:
    """How the results directory is named in the text: its last two parts (``docs/results``), so the
    text does not depend on where the checkout is."""
    return "/".join(part for part in (root.resolve().parent.name, root.resolve().name) if part)


def setting_results(directory: Path, *, shown: str) -> Results:
    """The merged results of a setting's files, named ``shown/<setting>/<file>``."""
    files = sorted(directory.glob("*.json"))
    return merge([(f"{shown}/{directory.name}/{f.name}", load_results(f)) for f in files])


def _sentence(results: Results, other: str, metrics: dict[str, Difference]) -> str:
    """E.g. "SGDA does not beat Uniform: +1.2 points [-0.5, +3.0] overall (...); on the rare cells
    SGDA beats it: +12.0 points [+3.0, +20.1]"."""
    proposed = results.methods[results.statistics.proposed if results.statistics else "sgda"].label
    overall = metrics["outcome_matching"]
    parts = [
        f"{proposed} {verdict(overall)} {results.methods[other].label}: {points(overall.mean)} points "
        f"{bounds_text(overall.bootstrap_interval or overall.t_interval)} overall "
        f"(paired t {bounds_text(overall.t_interval)}; {proposed} higher on {overall.wins} of "
        f"{len(overall.seeds)} seeds)"
    ]
    for metric in ("cell_macro", "rare_macro"):
        d = metrics.get(metric)
        if d is not None and d.mean is not None:
            parts.append(
                f"on the {METRIC_NAMES[metric]} {proposed} {verdict(d)} it: {points(d.mean)} points "
                f"{bounds_text(d.bootstrap_interval or d.t_interval)}"
            )
    return "; ".join(parts) + "."


def _bumped(lines: Sequence[str]) -> list[str]:
    """The report's sections one heading level down, under the setting's."""
    return ["#" + line if line.startswith("## ") else line for line in lines]


def _section(name: str, files: list[str], results: Results, *, root: Path, shown: str) -> list[str]:
    seeds = ", ".join(str(s) for s in results.config.seeds)
    lines = [
        f"## {name} ({len(results.config.seeds)} seeds: {seeds})",
        "",
        f"Problem: {', '.join(f'{k}={v}' for k, v in results.problem.items())}.",
        f"Files: {', '.join(f'`{s}`' for s in files)}; the results they hold were merged from "
        f"{', '.join(f'`{s}`' for s in results.sources)}.",
        "",
    ]
    comparisons = results.statistics.comparisons if results.statistics else {}
    others = [m for m in comparisons if m != INITIAL] + [m for m in comparisons if m == INITIAL]
    lines += [f"- {_sentence(results, other, comparisons[other])}" for other in others]
    if not others:
        lines.append("- No SGDA row in these results: nothing to compare.")
    references = find_references(root / LEARNABILITY, results, shown=f"{shown}/{LEARNABILITY}")
    return [
        *lines,
        *_bumped(tables(results)),
        *_bumped(reference_lines(results, *references)),
        *_bumped(provenance_lines(results)),
        "",
    ]


def render(root: Path) -> str:
    """docs/results.md for the results directory ``root``."""
    shown = shown_root(root)
    names = [d.name for d in settings(root)]
    files = {n: [f"{shown}/{n}/{f.name}" for f in sorted((root / n).glob("*.json"))] for n in names}
    sections = [setting_results(root / name, shown=shown) for name in names]
    lines = [
        "# Results",
        "",
        f"Generated by `python -m sgda_spec.sgda.docs` from `{shown}/<setting>/*.json` (the "
        "results.json of runs at the paper's sizes, merged per setting as `sgda-spec report` merges "
        "them); do not edit it: commit results files and run the command again. What behaviour cloning "
        "can reach at all, with far more data than any method gets, is in "
        "[learnability.md](learnability.md); what repeats bit for bit is in the README's "
        "Reproducibility section.",
        "",
        'A verdict "beats" needs both 95% intervals of the difference (the two-way bootstrap over seeds '
        'and test episodes, shown first, and the paired t over seeds) above 0; "is beaten by" both '
        'below; otherwise "does not beat". Differences are in points of outcome matching.',
        "",
    ]
    if sections:
        lines += [f"Cells: {cell_key(sections[0].properties)}.", ""]
    else:
        lines += [f"No results are committed under `{shown}` yet.", ""]
    missing = [name for name in PAPER_SETTINGS if name not in names]
    if missing:
        lines += [
            f"Not measured yet (no results committed): {', '.join(missing)}. The hand-copied three-seed "
            "tables of 2026-12-17, whose run directories were not kept, are in this file's git history "
            "from before it was generated.",
            "",
        ]
    for name, results in zip(names, sections, strict=True):
        lines += _section(name, files[name], results, root=root, shown=shown)
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sgda_spec.sgda.docs", description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"results directory ({RESULTS})")
    parser.add_argument("--out", type=Path, default=OUT, help=f"the Markdown file to write ({OUT})")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if --out is stale")
    args = parser.parse_args(argv)
    try:
        text = render(args.results)
    except (MergeError, OSError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.check:
        current = args.out.read_text() if args.out.exists() else None
        if current != text:
            print(f"{args.out} is not what {args.results} gives: run {parser.prog}", file=sys.stderr)
            return 1
        return 0
    args.out.write_text(text)
    print(f"wrote {args.out} ({len(text.splitlines())} lines, {len(settings(args.results))} settings)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
