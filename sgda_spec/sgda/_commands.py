"""The SGDA application's ``sgda-spec`` subcommands, registered in the entry point group
``sgda_spec.commands`` like the simulator's.

``sgda-spec --help`` calls every ``configure`` for its command's summary, so this module imports only
the standard library and ``sgda_spec.cli``: the modules that do the work (torch, optuna, matplotlib)
are imported when the command runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from sgda_spec.cli import OwnParser

__all__ = ["configure_experiment", "configure_export_minari", "configure_report"]


def configure_experiment(parser: argparse.ArgumentParser) -> OwnParser:
    """``sgda-spec experiment``: its options depend on ``--problem``, so it parses its own arguments."""
    parser.description = "Run SGDA against its baselines on a problem (--problem) and write a report."
    return OwnParser(_experiment)


def _experiment(argv: Sequence[str]) -> int:
    from .cli import run

    return run(argv)


def configure_report(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """``sgda-spec report``: one report over several runs of one experiment (see ``merge``)."""
    parser.description = (
        "Merge the results of one experiment run in several run directories (other seeds, or other "
        "methods on the same seeds) into one report: results.json, report.md and the plots in --out, "
        "or report.md on stdout. Refuses results of different experiments or that disagree on a seed."
    )
    parser.add_argument("inputs", nargs="+", type=Path, metavar="RUN_OR_RESULTS",
                        help="run directories (their report/results.json) or results.json files")  # fmt: skip
    parser.add_argument("--out", type=Path, help="directory to write results.json, report.md and plots into")
    parser.add_argument(
        "--json",
        type=Path,
        metavar="FILE",
        help="also write the merged results.json as FILE, with its FILE.sha256 (e.g. "
        "docs/results/<setting>/<name>.json, which docs/results.md is made from)",
    )
    parser.add_argument(
        "--allow-code-change",
        action="store_true",
        help="merge results whose simulator or spec fingerprints differ, if all else agrees, the test "
        "episodes included (for a code change that cannot move the numbers); the report lists it",
    )
    parser.add_argument(
        "--across-machines",
        action="store_true",
        help="merge seeds that runs on machines of other fingerprints computed differently beyond the low "
        "bits (paper-size trainings drift apart across CPUs): the first input's numbers are kept and "
        "every such seed is listed in the report (e.g. methods added on an AMD machine to seeds an Intel "
        "machine ran)",
    )
    return _report


def _report(args: argparse.Namespace) -> int:
    from . import store
    from .layout import RunLayout
    from .merge import merge_paths
    from .report import markdown, write_results

    results = merge_paths(
        args.inputs, allow_code_change=args.allow_code_change, across_machines=args.across_machines
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        store.write_json(args.json, results.to_json())
    if args.out is None:
        if args.json is None:
            sys.stdout.write(markdown(results))
        return 0
    write_results(results, args.out)
    print(f"{results.summary()}\nreport: {args.out / RunLayout.REPORT}")
    return 0


def configure_export_minari(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """``sgda-spec export-minari RUN``: a run's data sets, one Minari dataset per seed and round."""
    parser.description = (
        "Write a run's data sets as Minari datasets: each seed's initial data set and every round of "
        "every method, one dataset each (NAME/seed0-sgda-round1-v0), with the expert's labels as actions."
    )
    parser.add_argument("run", type=Path, metavar="RUN", help="a run directory")
    parser.add_argument("--out", type=Path,
                        help="the Minari data directory to write into (default: RUN/minari)")  # fmt: skip
    parser.add_argument("--name", help="the datasets' namespace (default: the run directory's name)")
    return _export_minari


def _export_minari(args: argparse.Namespace) -> int:
    from .export import export_minari
    from .layout import RunLayout

    out = args.out if args.out is not None else RunLayout(args.run).minari
    exported = export_minari(args.run, out, name=args.name)
    for dataset in exported.ids:
        print(dataset)
    left = f"; {exported.skipped} episode(s) of fewer than two rows left out" if exported.skipped else ""
    print(f"{len(exported.ids)} dataset(s) in {out} (MINARI_DATASETS_PATH={out}){left}", file=sys.stderr)
    return 0
