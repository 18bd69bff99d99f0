"""The registry of trace readers and ``read_traces``: which reader takes a path (by suffix, or a
directory a reader claims whole, such as a Minari dataset) or an object (a pandas DataFrame, a
pyarrow Table, ...), and the steps every reader's output goes through on its way to a ``TraceSet``.

A reader turns one source into named raw traces: mappings of key to array, whose arrays may be 2-D
(observations) or nested mappings (infos). ``_layouts`` then splits batches and episode columns and
picks the ``--signal`` names, the same way for every format. Plugins add readers through the entry
point group ``sgda_spec.readers``: each entry point names a ``Reader``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sgda_spec.errors import TraceError
from sgda_spec.plugins import Registry

from ._arrow import ARROW_READERS
from ._base import LENGTHS, TIME, Recording, TraceSet, checked_tolerance
from ._csv import CSV
from ._hdf5 import HDF5
from ._imitation import TRAJECTORY
from ._layouts import MAPPING, Options, Reader, source_roots, traces_of
from ._mapping import SignalSource, parse_sources
from ._minari import MINARI, MINARI_PATHS
from ._npz import NPZ
from ._source import DEFAULT_MAX_BYTES, checked_limit

PLUGIN_GROUP = "sgda_spec.readers"
DEFAULT_EPISODE_COLUMN = "episode"
MAX_PERIOD = 1e9  # a sample a few decades apart in seconds; beyond that a period is a mistake


@dataclass(frozen=True, slots=True)
class _Registry:
    readers: tuple[Reader, ...]
    broken: tuple[str, ...] = field(default=())  # plugins that failed to load, for the error that needs one

    def by_suffix(self, path: Path) -> Reader | None:
        suffix = path.suffix.lower()
        return next((r for r in self.readers if suffix in r.suffixes), None)

    def claiming(self, path: Path) -> Reader | None:
        return next((r for r in self.readers if r.claims is not None and r.claims(path)), None)

    def accepting(self, value: object) -> Reader | None:
        return next((r for r in self.readers if r.accepts is not None and r.accepts(value)), None)

    @property
    def suffixes(self) -> tuple[str, ...]:
        return tuple(s for r in self.readers for s in r.suffixes)


def _is_reader(found: object) -> None:
    if not isinstance(found, Reader):
        raise TypeError(f"a {type(found).__name__}, not a sgda_spec Reader")


READERS: Registry[Reader] = Registry("reader", PLUGIN_GROUP, check=_is_reader)
"""The trace readers by name: this package's (registered here), then the plugins' (entry point group
``sgda_spec.readers``, each naming a ``Reader``)."""
for _reader in (CSV, NPZ, *ARROW_READERS, HDF5, MINARI_PATHS, MINARI, TRAJECTORY):
    READERS.register(_reader.name, _reader)


@functools.cache
def registry() -> _Registry:
    """The built-in readers, then the plugins' (a built-in wins a suffix both claim). Cached: entry
    points are looked up once per process, when traces are first read."""
    READERS.refresh()
    readers = tuple(reader for _, reader in READERS)
    broken = tuple(f"reader plugin {name!r} failed to load: {type(exc).__name__}: {exc}"
                   for name, (_, exc) in READERS.broken().items())  # fmt: skip
    return _Registry(readers, broken)


def accepted(value: object) -> bool:
    """Whether a reader takes this object (a DataFrame, a Table, a Trajectory, ...)."""
    return registry().accepting(value) is not None


def read_traces(sources: object, *, signals: Iterable[str] | None = None,
                mapping: Mapping[str, str | SignalSource] | None = None,
                episode_column: str = DEFAULT_EPISODE_COLUMN,
                recursive: bool = True, max_bytes: int = DEFAULT_MAX_BYTES, period: float | None = None,
                time_tolerance: float | None = None) -> TraceSet:
    """Reads traces from files, directories or objects, or a list of them.

    Files: CSV (a header row), NPZ (one trace, or a batch of ``(N, T)`` arrays with ``lengths``),
    Parquet, Feather / Arrow IPC, HDF5; a Minari dataset by its directory or its id in the local
    Minari data directory. Objects: a pandas DataFrame, a pyarrow Table, a Minari dataset, an
    imitation ``Trajectory`` (anything with ``obs``, ``acts``, ``infos`` and ``terminal``).
    Directories are searched for trace files, ``recursive``-ly by default, in sorted path order.

    A table whose rows hold many episodes is split by ``episode_column`` when it has one. ``mapping``
    names signals held in array columns or nested keys: ``{"speed": "observations:6", "gap":
    "infos:gap"}`` (a key, then ``:``-separated indices into its sample axis or keys into a mapping).
    ``mapping``'s values may also be ``SignalSource``s, as ``Spec.sources`` holds them: a spec's
    source gives way to the signal's own column in data without the key the source starts with (a
    CSV file holding the signal by name), and to the ``signals=`` a Minari dataset recorded through
    ``SpecMonitor`` keeps (what the wrapper read); source texts override both. With ``signals`` only
    those columns (and ``time``) are read. No file larger than ``max_bytes`` (1 GiB by default, at most
    64 GiB) is loaded, and only regular files are read.

    A trace's sampling period comes from its ``time`` column. A trace without one counts one time unit
    per sample, unless ``period`` gives it its period (in the unit of the time column, a positive
    finite number up to 1e9); traces with a time column keep theirs.

    A time column must be uniform (steps within 1% of each other, for times written rounded), unless
    ``time_tolerance`` is given: a fraction of the period, at least 0 and below 0.5. Then each sample
    may lie that far from its time on a uniform grid, whose period is ``period`` if given (for traces
    with a time column too) or else the roundest period the trace's samples fit; the monitors take
    every sample at its grid time, and ``Spec.evaluate`` reports how many were off it
    (``Evaluation.sampling``). The returned ``TraceSet`` carries both options to ``Spec.evaluate``."""
    if period is not None:
        period = checked_period(period)
    if time_tolerance is not None:
        time_tolerance = checked_tolerance(time_tolerance)
    asked = None if signals is None else frozenset(signals)
    sources_of = parse_sources(mapping or {})
    wanted = None
    if asked is not None:
        # A signal with a source is still read by its own name where the data holds it so.
        wanted = asked | {TIME, LENGTHS, episode_column} | source_roots(sources_of)
    options = Options(wanted=wanted, mapping=sources_of, episode_column=episode_column,
                      max_bytes=checked_limit(max_bytes))
    traces: list[Mapping[str, Any]] = []
    names: list[str] = []
    recordings: list[Recording | None] = []
    for reader, source, name in _located(sources, recursive=recursive):
        recording = reader.recording(source) if reader.recording is not None else None
        own, own_period = options, period
        if recording is not None:
            # What the recording says (SpecMonitor's signals and period) where the caller says nothing.
            # Its signals are what the wrapper read, whose signals= overrode the spec's sources: so
            # they override a spec's sources here too, and a caller's own mapping overrides them.
            recorded = {signal: where for signal, where in recording.signals.items()
                        if asked is None or signal in asked}
            spec_given = {signal: where for signal, where in sources_of.items() if where.from_spec}
            caller_given = {signal: where for signal, where in sources_of.items() if not where.from_spec}
            mapping = {**spec_given, **recorded, **caller_given}
            own = dataclasses.replace(options, mapping=mapping, wanted=None if options.wanted is None
                                      else options.wanted | source_roots(mapping))
            own_period = period if period is not None else recording.period
        for trace_name, raw in reader.read(source, name, own):
            for final_name, trace in traces_of(trace_name, raw, own):
                traces.append(trace if own_period is None else _timed(trace, own_period, asked))
                names.append(final_name)
                recordings.append(recording)
    return TraceSet(traces, names, time_tolerance=time_tolerance,
                    period=period if time_tolerance is not None else None,
                    recordings=recordings if any(r is not None for r in recordings) else None)


def checked_period(period: float) -> float:
    """``period`` if it can be the sampling period of a trace, else a ``ValueError`` saying why."""
    value = float(period)
    if not (math.isfinite(value) and 0 < value <= MAX_PERIOD):
        raise ValueError(f"the sampling period must be a positive number up to {MAX_PERIOD:g}, "
                         f"got {period!r}")
    return value


def _timed(trace: Mapping[str, Any], period: float, signals: frozenset[str] | None) -> Mapping[str, Any]:
    """``trace`` with a time column of ``period`` steps if it has none, as long as its first signal
    column (of those asked for, when ``signals`` names them: other columns, such as actions, may be
    shorter). Columns of other lengths are then reported as ragged, the same as without ``period``."""
    if TIME in trace:
        return trace
    columns = [v for k, v in trace.items() if signals is None or k in signals]
    length = next((len(v) for v in columns if not isinstance(v, Mapping) and np.ndim(v) >= 1), None)
    if length is None:
        return trace
    return {**trace, TIME: np.arange(length, dtype=np.float64) * period}


def _located(sources: object, *, recursive: bool) -> list[tuple[Reader, Any, str]]:
    """Each source with its reader and name, directories expanded."""
    table = registry()
    if isinstance(sources, str | os.PathLike) or table.accepting(sources) is not None \
            or isinstance(sources, Mapping):
        items: Sequence[object] = [sources]
    elif isinstance(sources, Iterable):
        items = list(sources)
    else:
        raise TypeError(f"expected paths or trace objects, got {type(sources).__name__}")
    found: list[tuple[Reader, Any, str]] = []
    for k, item in enumerate(items):
        if isinstance(item, str | os.PathLike):
            found.extend(_located_path(Path(item), table, recursive=recursive))
            continue
        reader = table.accepting(item)
        if reader is None:
            if isinstance(item, Mapping):
                found.append((MAPPING, item, "trace" if len(items) == 1 else f"trace {k}"))
                continue
            raise TypeError(f"cannot read traces from a {type(item).__name__}: expected a path, a trace "
                            "mapping or one of " + ", ".join(r.name for r in table.readers if r.accepts))
        kind = type(item).__name__
        found.append((reader, item, kind if len(items) == 1 else f"{kind} {k}"))
    return found


def _located_path(path: Path, table: _Registry, *, recursive: bool) -> list[tuple[Reader, Any, str]]:
    claimed = table.claiming(path) if path.is_dir() else None
    if claimed is not None:
        return [(claimed, path, str(path))]
    if path.is_dir():
        found = _directory(path, table, recursive=recursive)
        if not found:
            suffixes = ", ".join(table.suffixes)
            raise TraceError(f"no trace files ({suffixes}) in this directory"
                             + ("" if recursive else " (not searched recursively)"), file=str(path))
        return found
    if not path.exists() and not path.is_symlink():
        for reader in table.readers:
            located = reader.locate(str(path)) if reader.locate is not None else None
            if located is not None:
                return [(reader, located, str(path))]
        looked = [note for reader in table.readers if reader.missing is not None
                  for note in [reader.missing(str(path))] if note is not None]
        raise TraceError("no such file or directory", file=str(path), hint="; ".join(looked) or None)
    by_suffix = table.by_suffix(path)
    if by_suffix is None:
        hint = "; ".join(table.broken) or None
        raise TraceError(f"not a trace file: expected one of {', '.join(table.suffixes)} or a directory",
                         file=str(path), hint=hint)
    return [(by_suffix, path, str(path))]


def _directory(root: Path, table: _Registry, *, recursive: bool) -> list[tuple[Reader, Any, str]]:
    """The trace files under ``root`` in sorted path order (a claimed directory counts as one file;
    symlinked directories are not followed, so a link cycle cannot loop)."""
    found: list[tuple[Reader, Any, str]] = []
    for entry in sorted(root.iterdir(), key=lambda p: p.name):
        if entry.is_dir():
            claimed = table.claiming(entry)
            if claimed is not None:
                found.append((claimed, entry, str(entry)))
            elif recursive and not entry.is_symlink():
                found.extend(_directory(entry, table, recursive=True))
            continue
        reader = table.by_suffix(entry)
        if reader is not None:
            found.append((reader, entry, str(entry)))
    return found
