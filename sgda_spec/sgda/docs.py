"""``python -m sgda_spec.sgda.docs``: docs/results.md generated from the committed results.

    python -m sgda_spec.sgda.docs                    # docs/results/<setting>/*.json -> docs/results.md
    python -m sgda_spec.sgda.docs --check            # exit 1 if docs/results.md is not what they give

It also rewrites the summary table between the README's ``results-summary`` markers: per setting, SGDA's
outcome matching and its difference from each of the paper's baselines, with the bootstrap interval
and the verdict, and the best upper reference.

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
from dataclasses import dataclass
from pathlib import Path

from sgda_spec.files import atomic_file

from . import plots
from ._references import Reference, find_references, reference_lines
from ._statistics import METRIC_NAMES, PROPOSED, bounds_text, points, verdict
from .config import INITIAL
from .merge import MergeError, merge
from .merge import load as load_results
from .methods import PAPER_METHODS
from .report import cell_key, label_of, provenance_lines, tables
from .results import Results
from .stats import Difference

__all__ = [
    "PAPER_SETTINGS",
    "Committed",
    "Setting",
    "load",
    "main",
    "render",
    "with_summary",
]

RESULTS = Path("docs/results")
OUT = Path("docs/results.md")
README = Path("README.md")
SUMMARY_START = "<!-- results-summary:start (python -m sgda_spec.sgda.docs writes this table) -->"
SUMMARY_END = "<!-- results-summary:end -->"
FIGURES = Path("docs/images")
FIGURE_METRICS = {"outcome_matching": "overall", "rare_macro": "rare cells"}
"""The figures of SGDA minus each baseline: ``results-<metric>.png`` per metric, its name in the text."""
PAPER_SETTINGS = ("autopilot-straight", "autopilot-left", "autopilot-right", "student-straight")
"""The paper's four settings, in its order, each followed by its variants; other settings follow
alphabetically."""
LEARNABILITY = "learnability"
"""The learnability study's directory: not a setting; its ceilings are the settings' upper references."""
NOT_SETTINGS = (LEARNABILITY,)
EXIT_BAD_INPUT = 2


def _rank(name: str) -> int:
    """A setting's place: its paper setting's, for variants of it too (``autopilot-left-frames20``)."""
    found = (i for i, paper in enumerate(PAPER_SETTINGS) if name == paper or name.startswith(f"{paper}-"))
    return next(found, len(PAPER_SETTINGS))


def settings(root: Path) -> list[Path]:
    """The settings under ``root``: the paper's in its order, each followed by its variants, then the
    others alphabetically."""
    found = [p for p in root.iterdir() if p.is_dir() and p.name not in NOT_SETTINGS and any(p.glob("*.json"))]
    return sorted(found, key=lambda p: (_rank(p.name), p.name))


def shown_root(root: Path) -> str:
    """How the results directory is named in the text: its last two parts (``docs/results``), so the
    text does not depend on where the checkout is."""
    return "/".join(part for part in (root.resolve().parent.name, root.resolve().name) if part)


@dataclass(frozen=True, kw_only=True)
class Setting:
    """One setting's committed results files (as the text names them), merged, and the upper
    references found for it, with why the others of its problem are not shown."""

    name: str
    files: list[str]
    results: Results
    references: list[Reference]
    skipped: list[str]


@dataclass(frozen=True, kw_only=True)
class Committed:
    """Everything the generated files are made of: the results directory's name in the text, and its
    settings in order. Loaded once (merging a setting recomputes its bootstrap)."""

    shown: str
    settings: list[Setting]


def load(root: Path) -> Committed:
    """The committed results under ``root``; raises MergeError naming a damaged or malformed file."""
    shown = shown_root(root)
    loaded = []
    for directory in settings(root):
        paths = sorted(directory.glob("*.json"))
        files = [f"{shown}/{directory.name}/{f.name}" for f in paths]  # as the text names them
        results = merge([(name, load_results(path)) for name, path in zip(files, paths, strict=True)])
        references, skipped = find_references(root / LEARNABILITY, results, shown=f"{shown}/{LEARNABILITY}")
        loaded.append(
            Setting(name=directory.name, files=files, results=results, references=references, skipped=skipped)
        )
    return Committed(shown=shown, settings=loaded)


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


def _section(setting: Setting) -> list[str]:
    name, files, results = setting.name, setting.files, setting.results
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
    return [
        *lines,
        *_bumped(tables(results)),
        *_bumped(reference_lines(results, setting.references, setting.skipped)),
        *_bumped(provenance_lines(results)),
        "",
    ]


def _difference_cell(d: Difference | None) -> str:
    if d is None or d.mean is None:
        return "-"
    text = f"{points(d.mean)} {bounds_text(d.bootstrap_interval or d.t_interval)}"
    return {"beats": f"**{text}**", "is beaten by": f"*{text}*"}.get(verdict(d), text)


def _reference_cell(top: Reference | None, cells: Sequence[int] | None) -> str:
    """The reference's overall rate, or its average over ``cells`` (as the rare-cell metric averages)."""
    if top is None:
        return "-"
    if cells is None:
        return f"{100 * top.overall:.1f}% (BC, {top.variant}, {top.episodes} episodes)"
    rates = [rate for c in cells if (rate := top.per_cell[c]) is not None]
    return f"{100 * sum(rates) / len(rates):.1f}%" if rates else "-"


def summary_table(committed: Committed) -> list[str]:
    """The README's table: a row per setting and metric (overall, rare cells)."""
    others = [m for m in PAPER_METHODS if m != PROPOSED] + [INITIAL]
    lines = [
        SUMMARY_START,
        "",
        "SGDA's outcome matching and SGDA minus each baseline, in points, paired by seed, with the "
        "bootstrap 95% interval (seeds and test episodes); **bold**: SGDA beats it, *italic*: SGDA is "
        "beaten by it (both the bootstrap and the paired t interval on that side of 0); plain: neither. "
        "Reference: the best BC on many prior demonstrations without selection (one seed), on the same "
        "test set. Details, per cell and per variant: [docs/results.md](docs/results.md).",
        "",
    ]
    if not committed.settings:
        return [*lines, "No results are committed yet.", "", SUMMARY_END]
    lines += [
        "| Setting | Seeds | Metric | SGDA | "
        + " | ".join(f"− {label_of(m)}" for m in others)
        + " | Reference |",
        "|---|---|---|---|" + "---|" * len(others) + "---|",
    ]
    for setting in committed.settings:
        results = setting.results
        comparisons = results.statistics.comparisons if results.statistics else {}
        own = results.methods.get(PROPOSED)
        top = max(setting.references, key=lambda r: r.overall, default=None)
        for metric, attribute in (("overall", "outcome_matching"), ("rare cells", "rare_macro")):
            mean = getattr(own.summary, attribute).mean if own else None
            reference = _reference_cell(top, results.test_set.rare_cells if metric == "rare cells" else None)
            cells = [_difference_cell(comparisons.get(m, {}).get(attribute)) for m in others]
            first_cells = [setting.name, str(len(results.config.seeds))] if metric == "overall" else ["", ""]
            lines.append(
                f"| {' | '.join(first_cells)} | {metric} | {'-' if mean is None else f'{100 * mean:.1f}%'} | "
                f"{' | '.join(cells)} | {reference} |"
            )
    links = [
        f"![SGDA minus each baseline, {text}](docs/images/results-{m}.png)"
        for m, text in FIGURE_METRICS.items()
    ]
    return [*lines, "", *links, "", SUMMARY_END]


def figures(committed: Committed) -> dict[str, bytes]:
    """The forest plots, by file name: SGDA minus each of the paper's baselines per setting."""
    others = [m for m in PAPER_METHODS if m != PROPOSED] + [INITIAL]
    found = [
        (s.name, s.results.statistics.comparisons if s.results.statistics else {}) for s in committed.settings
    ]
    labels = {m: label_of(m) for m in others}
    return {
        f"results-{metric}.png": plots.differences(
            [
                (name, {m: d[metric] for m, d in comparisons.items() if metric in d})
                for name, comparisons in found
            ],
            metric=text,
            labels=labels,
        )
        for metric, text in FIGURE_METRICS.items()
    }


def with_summary(readme: str, committed: Committed) -> str:
    """``readme`` with the text between the summary markers replaced by :func:`summary_table`."""
    start, end = readme.find(SUMMARY_START), readme.find(SUMMARY_END)
    if start < 0 or end < start:
        raise MergeError(f"the README has no summary markers ({SUMMARY_START} ... {SUMMARY_END})")
    return readme[:start] + "\n".join(summary_table(committed)) + readme[end + len(SUMMARY_END) :]


def render(committed: Committed) -> str:
    """docs/results.md for the committed results."""
    shown = committed.shown
    names = [s.name for s in committed.settings]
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
    if committed.settings:
        lines += [f"Cells: {cell_key(committed.settings[0].results.properties)}.", ""]
        lines += [
            f"![SGDA minus each baseline, {t}](images/results-{m}.png)" for m, t in FIGURE_METRICS.items()
        ]
        lines.append("")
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
    for setting in committed.settings:
        lines += _section(setting)
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sgda_spec.sgda.docs", description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"results directory ({RESULTS})")
    parser.add_argument("--out", type=Path, default=OUT, help=f"the Markdown file to write ({OUT})")
    parser.add_argument(
        "--readme", type=Path, default=README, help=f"the file holding the summary markers ({README})"
    )
    parser.add_argument(
        "--figures", type=Path, default=FIGURES, help=f"directory of the summary's figures ({FIGURES})"
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 if a Markdown file is stale (figures are not compared: their bytes "
        "depend on the matplotlib version)",
    )
    args = parser.parse_args(argv)
    try:
        committed = load(args.results)
        texts = {args.out: render(committed), args.readme: with_summary(args.readme.read_text(), committed)}
    except (MergeError, OSError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.check:
        stale = [
            path for path, text in texts.items() if (path.read_text() if path.exists() else None) != text
        ]
        for path in stale:
            print(f"{path} is not what {args.results} gives: run {parser.prog}", file=sys.stderr)
        return 1 if stale else 0
    for path, text in texts.items():
        path.write_text(text)
    args.figures.mkdir(parents=True, exist_ok=True)
    for name, png in figures(committed).items():
        with atomic_file(args.figures / name) as handle:
            handle.write(png)
    print(f"wrote {args.out} and the summary in {args.readme} ({len(committed.settings)} settings)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
