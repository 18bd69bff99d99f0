"""The ``sgda-spec`` command.

``sgda-spec check SPEC [TRACES...]`` lives here. Every other subcommand is a plugin: an entry point
in the ``sgda_spec.commands`` group whose value is ``configure(parser) -> run(namespace) -> int``, or
``configure(parser) -> OwnParser(main)`` for a command that parses its own arguments (``experiment``,
whose options depend on its ``--problem``). A plugin is imported only when its subcommand runs (or
for ``--help``, which shows the first sentence of its description), so a missing or broken plugin
(the simulator's ``simulate`` and ``render`` need pymunk) never slows down or breaks ``check``.

``check`` prints the properties (bit, name, weight, canonical formula) and the cell table (index,
weight, label). With traces, the properties table adds how many traces satisfy each property, and
each cell row gives its count, fraction, weight, target and status: the target is
``max(weight * traces, --min-per-cell)``, the share of the traces the cell would hold if they were
spread in proportion to the weights, raised to the floor; the status is ``empty`` (no traces),
``short`` (fewer than ``--min-per-cell``: the exit status becomes 1), ``under`` (fewer than the
target: advisory, since a weight-proportional share is missed by sampling noise about half the time)
or ``ok``. Partitions of more than ``MAX_LISTED_CELLS`` cells list only the cells that hold traces.
With ``--time-tolerance`` it adds how far the traces' times were from their grids; for a Minari
dataset recorded through ``SpecMonitor``, whether the verdicts it stored in ``info["spec"]`` agree
with check's (docs/traces.md). ``--json`` prints the same content as one JSON document.

Exit status (:func:`exit_status`, the same for every command, the plugins' included): 0 success; 1
``check --min-per-cell N`` found a cell with fewer than N traces; 2 bad input or usage (a ``BadInput``
such as a ``SpecError``, or a file that cannot be read: the message names the file, line and column, or
the trace, signal and sample); 130 interrupted; 3 anything else, an internal error (a bug: the traceback
is printed, please report it; ``SGDA_SPEC_DEBUG=1`` lets the exception propagate instead).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import sys
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from .errors import BadInput, SpecError
from .notation import cell_notation
from .parser import DEFAULT_TIME_UNIT, TIME_UNITS
from .partition import Cell, CellCount, Coverage
from .plugins import PluginNotFound, Registry
from .spec import Evaluation, Spec, load_spec, spec_from_record
from .traces import (
    DEFAULT_EPISODE_COLUMN,
    DEFAULT_MAX_BYTES,
    MAX_BYTES_LIMIT,
    MAX_TIME_TOLERANCE,
    UNIFORM_TOLERANCE,
    Sampling,
    TraceSet,
    checked_period,
    checked_tolerance,
    parse_assignment,
    read_traces,
)

EXIT_OK = 0
EXIT_SHORT = 1
EXIT_ERROR = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130

PLUGIN_GROUP = "sgda_spec.commands"
_BUILT_IN = ("check",)

COMMANDS: Registry[Callable[[argparse.ArgumentParser], Any]] = Registry("command", PLUGIN_GROUP)
"""The subcommands besides ``check``: ``configure(parser)`` functions by name. This package's are
registered here as lazy references (so a checkout lists them without an installation, and a missing
extra breaks only its command); other packages add theirs in the entry point group ``sgda_spec.commands``."""
for _name, _reference in (
    ("experiment", "sgda_spec.sgda._commands:configure_experiment"),
    ("simulate", "sim.cli:configure_simulate"),
    ("render", "sim.cli:configure_render"),
    ("import-rtamt", "sgda_spec._rtamt:configure"),
    ("report", "sgda_spec.sgda._commands:configure_report"),
    ("export-minari", "sgda_spec.sgda._commands:configure_export_minari"),
):
    COMMANDS.register(_name, _reference)
# Partitions up to this many cells are listed whole; beyond it only cells holding traces are.
MAX_LISTED_CELLS = 1024

_TARGET_LEGEND = (
    "target: max(weight x traces, --min-per-cell), the cell's weight-proportional share of the traces\n"
    "status: under = fewer traces than target; short = fewer than --min-per-cell (exit status 1); "
    "empty = none"
)

Run = Callable[[argparse.Namespace], int | None]


@dataclass(frozen=True)
class OwnParser:
    """What a plugin's ``configure`` returns for a command that parses its own command line: ``main``
    gets the arguments after the command's name (``--help`` included) and returns the exit status. The
    parser ``configure`` was given serves only for the summary in ``sgda-spec --help`` (the first
    sentence of its description)."""

    main: Callable[[Sequence[str]], int]


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line ``argv`` (default ``sys.argv[1:]``) and returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    plugins = _plugins()
    prog = "sgda-spec"
    try:
        if args and args[0] in plugins:
            prog = f"sgda-spec {args[0]}"
            return _run_plugin(args[0], args[1:])
        namespace = _parser(plugins).parse_args(args)
        run: Run = namespace.run
        return int(run(namespace) or EXIT_OK)
    except SystemExit as exc:  # --help, --version, usage errors, and commands that exit
        return _system_exit_status(exc)
    except (Exception, KeyboardInterrupt) as exc:
        status = exit_status(exc)
        if status == EXIT_INTERNAL and os.environ.get("SGDA_SPEC_DEBUG"):
            raise
        explain(exc, prog=prog, file=sys.stderr)
        return status


def exit_status(error: BaseException | None) -> int:
    """The status a command that raised ``error`` (None: returned) exits with: 2 for bad input (a
    ``BadInput``, e.g. a ``SpecError``, or an ``OSError``: a file that cannot be read or written), 130
    for an interruption, 3 for anything else (a bug, a plugin's own ``ValueError`` included)."""
    if error is None:
        return EXIT_OK
    if isinstance(error, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    return EXIT_ERROR if isinstance(error, BadInput | OSError) else EXIT_INTERNAL


def explain(error: BaseException, *, prog: str, file: TextIO) -> None:
    """What ``sgda-spec`` prints for ``error`` raised by the command ``prog`` (e.g. "sgda-spec
    experiment"): a spec error as it renders itself, other bad input as one line, an internal error as
    its traceback followed by one line asking for a report; nothing for an interruption (the command
    says what it kept)."""
    lead = "sgda-spec: " if prog == "sgda-spec" else f"{prog}: error: "
    if isinstance(error, KeyboardInterrupt):
        return
    if isinstance(error, OSError):
        where = f"{error.filename}: " if error.filename else ""
        print(f"{lead}{where}{error.strerror or error}", file=file)
    elif isinstance(error, SpecError):
        print(error, file=file)
    elif isinstance(error, BadInput):
        print(f"{lead}{error}", file=file)
    else:
        traceback.print_exception(error, file=file)
        head = str(error).strip().splitlines()
        print(f"{prog}: internal error: {type(error).__name__}: {head[0] if head else ''}\n"
              "  please report this with the command line and its input files", file=file)  # fmt: skip


def _system_exit_status(exc: SystemExit) -> int:
    code = exc.code
    if code is None:
        return EXIT_OK
    return code if isinstance(code, int) else EXIT_ERROR


def version() -> str:
    try:
        return importlib.metadata.version("sgda-spec")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


# --------------------------------------------------------------------------------------------------
# Parser and plugins


def _plugins() -> list[str]:
    """The plugin commands' names: this package's, then the entry points' (looked up again on every
    call, as a long-lived process may have installed one since)."""
    COMMANDS.refresh()
    return [name for name in COMMANDS.names() if name not in _BUILT_IN]


def _configured(name: str, parser: argparse.ArgumentParser) -> Any:
    """What the command ``name``'s ``configure`` returns for ``parser``; raises ``_Unloadable`` naming
    where it came from and what loading or configuring it raised."""
    try:
        configure = COMMANDS.get(name)
    except PluginNotFound:
        reference, cause = COMMANDS.broken()[name]
        raise _Unloadable(reference, cause) from None
    try:
        run = configure(parser)
        if not (isinstance(run, OwnParser) or callable(run)):
            raise TypeError(f"configure() returned {run!r}, not a function to run")
    except Exception as exc:  # whatever configuring someone else's command raises
        raise _Unloadable(COMMANDS.reference(name), exc) from None
    return run


class _Unloadable(Exception):
    def __init__(self, reference: str, cause: Exception) -> None:
        super().__init__(reference)
        self.reference, self.cause = reference, cause


def _run_plugin(name: str, argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog=f"sgda-spec {name}")
    try:
        run = _configured(name, parser)
    except _Unloadable as exc:
        print(f"sgda-spec {name}: this command could not be loaded from {exc.reference}: "
              f"{type(exc.cause).__name__}: {exc.cause}\n"
              "  hint: is the package that provides it installed, with its dependencies?", file=sys.stderr)
        return EXIT_ERROR
    if isinstance(run, OwnParser):
        return int(run.main(list(argv)) or EXIT_OK)
    return int(run(parser.parse_args(list(argv))) or EXIT_OK)


def _parser(plugins: Sequence[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sgda-spec",
        description="Temporal-logic properties of trajectories: check specs and how traces cover "
                    "their semantic partition.",
        epilog="exit status: 0 ok, 1 a cell short of --min-per-cell, 2 bad input, 3 internal error")
    parser.add_argument("--version", action="version", version=f"sgda-spec {version()}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    check = commands.add_parser(
        "check", help="Check a spec; with traces, report how they cover its partition",
        description="Parse and check SPEC and print its properties and partition cells.\n"
                    "With TRACES (CSV, NPZ, Parquet, Feather/Arrow IPC or HDF5 files, Minari datasets\n"
                    "by directory or id, or directories searched for them), classify every trace and\n"
                    "print each cell's count, fraction, weight and target.",
        epilog=_TARGET_LEGEND, formatter_class=argparse.RawDescriptionHelpFormatter)
    check.add_argument("spec", metavar="SPEC", help="a .spec file")
    check.add_argument("traces", metavar="TRACES", nargs="*", help="trace files or directories")
    check.add_argument("--set", metavar="NAME=VALUE", dest="params", action="append", default=[],
                       type=assignment, help="override a param of the spec (repeatable)")
    check.add_argument("--min-per-cell", metavar="N", type=whole_number, default=None,
                       help="exit with status 1 when a cell holds fewer than N traces")
    check.add_argument("--time-unit", choices=list(TIME_UNITS), default=DEFAULT_TIME_UNIT,
                       help="the unit of the traces' time column, to which interval bounds written with a "
                            "unit ([0:500ms]) are converted (default: s)")
    check.add_argument("--json", action="store_true", help="print machine-readable JSON")
    reading = check.add_argument_group("reading traces")
    reading.add_argument("--signal", metavar="NAME=SOURCE", dest="sources", action="append", default=[],
                         type=_signal_source,
                         help="a signal held in an array column or a nested key: observations:6 is "
                              "column 6 of observations, infos:gap the gap entry of infos (repeatable); "
                              "overrides the source the spec gives it (signal x: float from observations[6])")
    reading.add_argument("--period", metavar="P", type=_period, default=None,
                         help="the sampling period of traces without a time column, in the time unit "
                              "(--time-unit; default: one time unit per sample); traces with a time "
                              "column keep theirs, except with --time-tolerance, where P is every "
                              "trace's nominal period")
    reading.add_argument("--time-tolerance", metavar="REL", type=_tolerance, default=None,
                         help="accept time columns whose samples lie within REL of a period of their "
                              "times on a uniform grid (0 <= REL < 0.5, e.g. 0.1, rtamt's default "
                              "tolerance): each sample is monitored at its grid time, and the output "
                              "counts the samples off their grid times and the steps outside the "
                              "period +- REL (rtamt's sampling violations). The grid's period is --period "
                              "or else the roundest one a trace's samples fit. Default: time columns "
                              "must be uniform (steps within 1%% of each other)")
    reading.add_argument("--episode-column", metavar="NAME", default=DEFAULT_EPISODE_COLUMN,
                         help="the column that splits a table's rows into episodes (default: %(default)s)")
    reading.add_argument("--no-recursive", dest="recursive", action="store_false",
                         help="read only the files directly in a directory, not in its subdirectories")
    reading.add_argument("--max-file-size", metavar="SIZE", type=_size, default=DEFAULT_MAX_BYTES,
                         help="the most one trace file may load into memory, in bytes or with a K, M or "
                              "G suffix (default 1G, at most 64G)")
    check.set_defaults(run=_check, parser=check)

    # Listed for --help only: main() hands these commands' arguments to their own parsers.
    for name in plugins:
        commands.add_parser(name, help=_summary(name), add_help=False)
    return parser


def _summary(name: str) -> str:
    """The first sentence of the description a plugin gives its parser."""
    probe = argparse.ArgumentParser(prog=name)
    try:
        _configured(name, probe)
    except _Unloadable as exc:  # someone else's module: say it is broken, keep --help working
        return f"(cannot be loaded from {exc.reference}: {type(exc.cause).__name__})"
    text = " ".join((probe.description or "").split())
    sentence = text.split(". ")[0].rstrip(".")
    return sentence or f"(provided by {COMMANDS.reference(name)})"


# Argument types of the check command, shared with the plugin commands so that they read options alike.
def assignment(text: str) -> tuple[str, float]:
    """NAME=VALUE, as in ``--set brake_limit=0.5``: a param override."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), finite_number(value)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None


def finite_number(text: str) -> float:
    """A finite number, as in ``--lr 1e-4``."""
    try:
        number = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError("the value must be finite")
    return number


def whole_number(text: str) -> int:
    """A count: a whole number >= 0."""
    try:
        number = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if number < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {number}")
    return number


def _signal_source(text: str) -> tuple[str, str]:
    try:
        return parse_assignment(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30}


def _size(text: str) -> int:
    """A byte count, optionally with a K, M or G suffix (binary units), within the reader's bound."""
    stripped = text.strip().lower().removesuffix("b").removesuffix("i")
    unit = stripped[-1:] if stripped[-1:] in _UNITS else ""
    try:
        number = float(stripped[: len(stripped) - len(unit)]) * _UNITS[unit]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size such as 500M or 2G, got {text!r}") from None
    if not 1 <= number <= MAX_BYTES_LIMIT:
        raise argparse.ArgumentTypeError(f"the size must be between 1 byte and 64G, got {text!r}")
    return int(number)


def _tolerance(text: str) -> float:
    try:
        return checked_tolerance(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a fraction of the period, at least 0 and below {MAX_TIME_TOLERANCE:g} (e.g. 0.1), "
            f"got {text!r}") from None


def _period(text: str) -> float:
    try:
        number = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number such as 0.05, got {text!r}") from None
    try:
        return checked_period(number)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


# --------------------------------------------------------------------------------------------------
# check


def _check(args: argparse.Namespace) -> int:
    if args.min_per_cell is not None and not args.traces:
        args.parser.error("--min-per-cell needs TRACES to count")
    spec = load_spec(args.spec, params=dict(args.params), time_unit=args.time_unit)
    coverage: Coverage | None = None
    evaluation: Evaluation | None = None
    if args.traces:
        # The spec's sources of the signals its properties read, and --signal's over them.
        mapping = {name: spec.sources[name] for name in spec.required_signals if name in spec.sources}
        mapping.update(args.sources)
        traces = read_traces(args.traces, signals=spec.required_signals, mapping=mapping,
                             episode_column=args.episode_column, recursive=args.recursive,
                             max_bytes=args.max_file_size, period=args.period,
                             time_tolerance=args.time_tolerance)
        evaluation = spec.evaluate(traces)
        coverage = evaluation.coverage(min_per_cell=args.min_per_cell or 0)
    report = _report(spec, args.traces, evaluation, coverage, floor=args.min_per_cell)
    if evaluation is not None:
        report["stored"] = _stored(spec, traces, evaluation)
    if args.json:
        json.dump(report, sys.stdout, indent=2, ensure_ascii=False)
        sys.stdout.write("\n")
    else:
        _print_text(report, sys.stdout)
    if coverage is not None and args.min_per_cell is not None and not coverage.ok:
        return EXIT_SHORT
    return EXIT_OK


def _report(spec: Spec, paths: Sequence[str], evaluation: Evaluation | None, coverage: Coverage | None,
            *, floor: int | None) -> dict[str, Any]:
    """Everything ``check`` prints, as the JSON document ``--json`` writes."""
    size = spec.partition.size
    holds = None if evaluation is None else evaluation.satisfied.sum(axis=0)
    cells: list[dict[str, Any]]
    if coverage is None:
        listed = "all" if size <= MAX_LISTED_CELLS else "none"
        cells = [_cell_entry(spec.partition[i], None) for i in range(size)] if listed == "all" else []
    else:
        listed = "all" if size <= MAX_LISTED_CELLS else "nonempty"
        rows: Iterable[CellCount] = coverage if listed == "all" else coverage.nonempty()
        cells = [_cell_entry(row.cell, row) for row in rows]
    report: dict[str, Any] = {
        "spec": spec.source,
        "params": dict(spec.params),
        "properties": [{"bit": p.index, "name": p.name, "weight": p.weight, "formula": p.formula,
                        "satisfied": None if holds is None else int(holds[p.index])}
                       for p in spec.properties],
        "partition_size": size,
        "cells_listed": listed,
        "cells": cells,
        "traces": None,
        "coverage": None,
        "stored": None,
    }
    if evaluation is not None and coverage is not None:
        report["traces"] = {"count": len(evaluation), "paths": list(paths),
                            "periods": sorted({float(p) for p in np.unique(evaluation.periods)}),
                            "sampling": _sampling_entry(evaluation.sampling)}
        report["coverage"] = {"min_per_cell": floor, "covered": coverage.covered, "empty": coverage.empty,
                              "under": coverage.under, "short": coverage.short,
                              "ok": coverage.ok}
    return report


def _sampling_entry(sampling: Sampling | None) -> dict[str, Any] | None:
    """How far the traces' times were from their grids, with a time tolerance (None without one)."""
    if sampling is None:
        return None
    return {"time_tolerance": sampling.tolerance, "jittered_samples": int(sampling.jittered.sum()),
            "jittered_traces": int(np.count_nonzero(sampling.jittered)),
            "largest_deviation": float(sampling.deviation.max(initial=0.0)),
            "sampling_violations": int(sampling.violations.sum())}


# Episodes whose stored verdicts differ from check's listed in its report, at most.
MAX_LISTED_DIFFERENCES = 20


def _stored(spec: Spec, traces: TraceSet, evaluation: Evaluation) -> dict[str, Any] | None:
    """The verdicts a monitor stored with the traces (``info["spec"]`` of a Minari dataset recorded
    through ``SpecMonitor``: its last step's cell and robustness) against this evaluation, property
    by property where the recording's spec has the same names, cell by cell where it has the same
    properties in the same order. None if no trace has stored verdicts."""
    if traces.recordings is None:
        return None
    names = [p.name for p in spec.properties]
    orders: dict[int, list[str] | None] = {}
    compared, unfinished, same = 0, 0, True
    differ: list[dict[str, Any]] = []
    key = "spec"
    for i, (trace, recording) in enumerate(zip(traces, traces.recordings, strict=True)):
        if recording is None:
            continue
        key = recording.info_key or "spec"
        stored = _final_report(trace, key)
        if stored is None:
            unfinished += 1
            continue
        cell, robustness = stored
        if id(recording) not in orders:
            orders[id(recording)] = _recorded_order(recording.spec)
        order = orders[id(recording)]
        same = same and order == names
        compared += 1
        rows = []
        for j, name in enumerate(names):
            if name not in robustness:
                continue
            holds = None if order is None or name not in order else bool(cell >> order.index(name) & 1)
            ours, rho = bool(evaluation.satisfied[i, j]), float(evaluation.robustness[i, j])
            if holds != ours or not math.isclose(robustness[name], rho, rel_tol=1e-9, abs_tol=1e-12):
                rows.append({"name": name, "stored_holds": holds, "holds": ours,
                             "stored_robustness": robustness[name], "robustness": rho})
        if rows or (order == names and cell != int(evaluation.cells[i])):
            differ.append({"trace": traces.names[i], "stored_cell": cell, "cell": int(evaluation.cells[i]),
                           "properties": rows})
    if not compared and not unfinished:
        return None
    return {"info_key": key, "episodes": compared, "unfinished": unfinished, "same_names": same,
            "agree": compared - len(differ), "differ": len(differ),
            "differences": differ[:MAX_LISTED_DIFFERENCES]}


def _final_report(trace: Mapping[str, Any], key: str) -> tuple[int, dict[str, float]] | None:
    """The cell and robustness a SpecMonitor stored at an episode's last step, if it was final."""
    infos = trace.get("infos")
    report = infos.get(key) if isinstance(infos, Mapping) else None
    if not isinstance(report, Mapping):
        return None
    try:
        final, cell, lower = report["final"], report["cell"], report["lower"]
        if not (len(final) and bool(final[-1]) and isinstance(lower, Mapping)):
            return None
        return int(cell[-1]), {str(name): float(values[-1]) for name, values in lower.items()}
    except (KeyError, TypeError, ValueError, IndexError):
        return None


def _recorded_order(record: Mapping[str, Any] | None) -> list[str] | None:
    """The property names of a recording's spec, in its order (which sets the bits of its cells)."""
    if record is None:
        return None
    try:
        return [p.name for p in spec_from_record(record).properties]
    except SpecError:
        return None


def _cell_entry(cell: Cell, row: CellCount | None) -> dict[str, Any]:
    entry: dict[str, Any] = {"index": cell.index, "label": cell.label,
                             "notation": cell_notation(cell.holds), "weight": cell.weight,
                             "formula": cell.formula}
    if row is not None:
        entry.update(count=row.count, fraction=row.fraction, target=row.target, status=_status(row),
                     empty=row.empty, under=row.under, short=row.short)
    return entry


def _status(row: CellCount) -> str:
    # Nested flags (empty implies under; short implies under): the most severe one says it all.
    if row.empty:
        return "empty"
    if row.short:
        return "short"
    if row.under:
        return "under"
    return "ok"


def _number(value: float) -> str:
    return f"{value:.4g}"


def _print_text(report: Mapping[str, Any], out: TextIO) -> None:
    properties = report["properties"]
    size = report["partition_size"]
    out.write(f"{report['spec']}: {len(properties)} properties, {size} cells\n")
    if report["params"]:
        out.write("params: " + ", ".join(f"{k} = {_number(v)}" for k, v in report["params"].items()) + "\n")
    out.write("\nproperties\n")
    traces = report["traces"]
    if traces is None:
        _table(out, ["bit", "name", "weight", "formula"],
               [[str(p["bit"]), p["name"], _number(p["weight"]), p["formula"]] for p in properties])
    else:
        _table(out, ["bit", "name", "weight", "holds", "formula"],
               [[str(p["bit"]), p["name"], _number(p["weight"]), f"{p['satisfied']}/{traces['count']}",
                 p["formula"]] for p in properties])
    out.write("\ncells (bit i of the index is set iff property i holds; in the notation of SGDA reports "
              "property i is i+1)\n")
    coverage = report["coverage"]
    if coverage is None:
        if report["cells_listed"] == "none":
            out.write(f"  {size} cells: too many to list (more than {MAX_LISTED_CELLS})\n")
        else:
            _table(out, ["cell", "weight", "label", "notation"],
                   [[str(c["index"]), _number(c["weight"]), c["label"], c["notation"]]
                    for c in report["cells"]])
        return
    _table(out, ["cell", "count", "fraction", "weight", "target", "status", "label", "notation"],
           [[str(c["index"]), str(c["count"]), f"{c['fraction']:.3f}", _number(c["weight"]),
             f"{c['target']:.1f}", c["status"], c["label"], c["notation"]] for c in report["cells"]])
    if report["cells_listed"] == "nonempty":
        out.write(f"  ({coverage['empty']} empty cells not listed)\n")
    periods = ", ".join(_number(p) for p in traces["periods"])
    out.write(f"\n{_traces(traces['count'])} (sampling period {periods}): {coverage['covered']} of {size} "
              f"cells covered, {coverage['empty']} empty, {coverage['under']} under target\n")
    sampling = traces["sampling"]
    if sampling is not None:
        jittered, violations = sampling["jittered_samples"], sampling["sampling_violations"]
        out.write(f"time tolerance {sampling['time_tolerance']:.0%} of the period: {jittered} "
                  f"sample{'' if jittered == 1 else 's'} in {_traces(sampling['jittered_traces'])} off "
                  f"their grid times by more than {UNIFORM_TOLERANCE:.0%} (at most "
                  f"{sampling['largest_deviation']:.1%}), {violations} step{'' if violations == 1 else 's'} "
                  f"outside the period +- {sampling['time_tolerance']:.0%} (rtamt's sampling violations)\n")
    out.write(_TARGET_LEGEND + "\n")
    stored = report["stored"]
    if stored is not None:
        _print_stored(stored, out)
    floor = coverage["min_per_cell"]
    if floor is not None:
        if coverage["ok"]:
            out.write(f"ok: every cell holds at least {_traces(floor)} (--min-per-cell {floor})\n")
        else:
            out.write(f"FAILED: {coverage['short']} of {size} cells hold fewer than {_traces(floor)} "
                      f"(--min-per-cell {floor})\n")


def _print_stored(stored: Mapping[str, Any], out: TextIO) -> None:
    where = f"info[{stored['info_key']!r}]"
    episodes = stored["episodes"]
    out.write(f"stored verdicts ({where} at the last step of {episodes} episode{'' if episodes == 1 else 's'}"
              + (f"; {stored['unfinished']} without a final step" if stored["unfinished"] else "")
              + f"): {stored['agree']} agree with this check, {stored['differ']} differ"
              + ("" if stored["same_names"] else
                 " (the recording's spec has other properties: compared by name)") + "\n")
    for entry in stored["differences"]:
        parts = [f"{row['name']}: stored {_verdict(row['stored_holds'])} "
                 f"({_number(row['stored_robustness'])}), here {_verdict(row['holds'])} "
                 f"({_number(row['robustness'])})" for row in entry["properties"]]
        out.write(f"  {entry['trace']}: stored cell {entry['stored_cell']}, here {entry['cell']}"
                  + (f"; {'; '.join(parts)}" if parts else "") + "\n")
    if stored["differ"] > len(stored["differences"]):
        out.write(f"  ... and {stored['differ'] - len(stored['differences'])} more\n")


def _verdict(holds: bool | None) -> str:
    return "?" if holds is None else "holds" if holds else "violated"


def _traces(count: int) -> str:
    return f"{count} trace" if count == 1 else f"{count} traces"


def _table(out: TextIO, header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    widths = [max([len(header[j]), *(len(row[j]) for row in rows)]) for j in range(len(header))]
    for row in [list(header), *rows]:
        cells = [text.ljust(width) for text, width in zip(row, widths, strict=True)]
        out.write("  " + "  ".join(cells).rstrip() + "\n")


if __name__ == "__main__":
    # `python -m sgda_spec.cli` runs this file as __main__, a module apart from the sgda_spec.cli that
    # plugins import (their OwnParser is that module's class): run that module's main.
    from sgda_spec.cli import main as _installed_main

    sys.exit(_installed_main())
