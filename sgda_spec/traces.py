"""Traces: what users pass (one trace, a list of traces, padded columns, files), validated and stacked
into float64 batches of one sampling period each, which is what the monitors run on.

A trace is a mapping of signal name to a 1-D array, plus an optional ``"time"`` column. Keys that are
not signals a formula reads are ignored, so simulator episodes that also hold observations, actions or
metadata are accepted as they are. Traces are stacked into padded ``(N, T)`` batches before any check
runs, so validating ten thousand traces costs a few numpy calls per distinct length, not a Python
loop over traces.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import os
import re
import struct
import zipfile
import zlib
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import numpy as np
import numpy.typing as npt

from .ast import SignalType
from .errors import TraceError

TIME = "time"
LENGTHS = "lengths"
TRACE_SUFFIXES = (".csv", ".npz")

# Steps of a time column may differ from their mean by this fraction of the period: CSV writers round
# times, and a 1% jitter moves no window edge; a dropped sample (a 100% step) is still caught.
UNIFORM_TOLERANCE = 0.01
# A mean step this close to a round decimal or to 1/rate for a whole-number rate is snapped to it, so
# that interval bounds such as 0.3 stay exact multiples of a period estimated from rounded times.
_SNAP_TOLERANCE = 1e-4
# Rows per monitor call are capped so that one padded column holds about this many samples: a huge
# batch runs in pieces whose intermediates stay small.
_CHUNK_SAMPLES = 1 << 20

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
PathLike = str | os.PathLike[str]


@dataclass(frozen=True, slots=True, eq=False)
class Batch:
    """Validated traces of one sampling period, padded to a common length.

    ``signals`` maps each signal to an ``(n, T)`` float64 array whose samples past a row's length repeat
    the row's last sample; ``lengths`` (n,) holds the true lengths, ``rows`` (n,) each row's position
    in the caller's collection and ``names`` what errors call each row."""

    signals: dict[str, FloatArray]
    lengths: IntArray
    rows: IntArray
    period: float
    names: tuple[str, ...]


class TraceSet(Sequence[Mapping[str, np.ndarray]]):
    """Traces read from files: a sequence of trace mappings, each with the name that errors quote
    (``runs/ep_0001.npz``, or ``runs/batch.npz[3]`` for row 3 of a batch file)."""

    __slots__ = ("_names", "_traces")

    def __init__(self, traces: Sequence[Mapping[str, np.ndarray]], names: Sequence[str]) -> None:
        if len(traces) != len(names):
            raise ValueError(f"{len(traces)} traces but {len(names)} names")
        self._traces = tuple(traces)
        self._names = tuple(names)

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    def __len__(self) -> int:
        return len(self._traces)

    @overload
    def __getitem__(self, index: int) -> Mapping[str, np.ndarray]: ...
    @overload
    def __getitem__(self, index: slice) -> TraceSet: ...

    def __getitem__(self, index: int | slice) -> Mapping[str, np.ndarray] | TraceSet:
        if isinstance(index, slice):
            return TraceSet(self._traces[index], self._names[index])
        return self._traces[index]

    def __iter__(self) -> Iterator[Mapping[str, np.ndarray]]:
        return iter(self._traces)

    def __repr__(self) -> str:
        return f"<TraceSet of {len(self)} traces>"


# --------------------------------------------------------------------------------------------------
# Normalisation


def collect(traces: object, *, signals: Mapping[str, SignalType]) -> tuple[int, list[Batch]]:
    """Validates ``traces`` for the given signals and groups them into batches by sampling period.

    ``traces`` is one trace (a mapping of 1-D arrays), a sequence of traces (any lengths, any periods),
    a ``TraceSet``, or a mapping of ``(N, T)`` columns with an optional ``lengths`` vector (all rows full
    length without it). Returns the number of traces and the batches; their ``rows`` partition
    ``range(N)``."""
    if isinstance(traces, Mapping):
        if is_columns(traces, signals):
            return _from_columns(traces, signals)
        return _one_valid(traces, signals) or _from_sequence([traces], ["trace"], signals)
    if isinstance(traces, TraceSet):
        return _from_sequence(traces, traces.names, signals)
    if isinstance(traces, Sequence) and not isinstance(traces, str | bytes):
        return _from_sequence(traces, [f"trace {k}" for k in range(len(traces))], signals)
    raise TypeError(
        "expected a trace (a mapping of signal name to 1-D array), a sequence of traces, or a mapping "
        f"of signal name to (N, T) array with 'lengths'; got {type(traces).__name__}"
    )


def _one_valid(trace: Mapping[Any, Any], signals: Mapping[str, SignalType]) -> tuple[int, list[Batch]] | None:
    """One trace in a handful of numpy calls, for callers that monitor traces one at a time; None
    when any check fails or is in doubt, and the general path then finds and reports the problem."""
    needed = sorted(signals)
    try:
        row, time, length = _shape_checked(trace, "trace", needed)
    except TraceError:
        return None
    block: dict[str, FloatArray] = {}
    for signal, array in zip(needed, row, strict=True):
        values = np.asarray(array, dtype=np.float64)
        kind = signals[signal]
        if kind == "float":
            good = not np.isnan(values).any()
        elif kind == "int":
            good = bool(np.isfinite(values).all() and (values == np.floor(values)).all())
        else:
            good = bool(((values == 0) | (values == 1)).all())
        if not good:
            return None
        block[signal] = values[None, :]
    period = 1.0
    if time is not None and length > 1:
        stamps = np.asarray(time, dtype=np.float64)
        steps = np.diff(stamps)
        smallest, largest = steps.min(), steps.max()
        # As in _periods: steps within 1% of each other are within 1% of their median.
        with np.errstate(invalid="ignore"):
            if not (smallest > 0 and largest - smallest <= UNIFORM_TOLERANCE * smallest):
                return None
        period = snap_period(float((stamps[-1] - stamps[0]) / (length - 1)))
    return 1, [Batch(block, np.array([length], dtype=np.int64), np.zeros(1, dtype=np.int64), period,
                     ("trace",))]


def is_columns(mapping: Mapping[Any, Any], signals: Mapping[str, SignalType]) -> bool:
    """Whether a mapping is a padded batch (``lengths``, or 2-D columns) rather than one trace."""
    if LENGTHS in mapping:
        return True
    for name in (*sorted(signals), TIME):
        if name in mapping:
            return bool(np.ndim(mapping[name]) == 2)
    return False


def _column(trace: Mapping[Any, Any], key: str, name: str, ndim: int) -> np.ndarray:
    try:
        array = np.asarray(trace[key])
    except (TypeError, ValueError) as exc:
        raise TraceError(f"cannot convert to an array: {exc}", file=name, signal=key) from None
    if array.ndim != ndim:
        want = "a 1-D array" if ndim == 1 else "an (N, T) array"
        raise TraceError(f"expected {want}, got shape {array.shape}", file=name, signal=key)
    if array.dtype.kind not in "biuf":
        raise TraceError(f"expected numbers, got values of dtype {array.dtype}", file=name, signal=key)
    return array


def _missing(trace: Mapping[Any, Any], signal: str, name: str) -> TraceError:
    keys = sorted(k for k in trace if isinstance(k, str))
    close = difflib.get_close_matches(signal, keys, n=1)
    if close:
        hint: str | None = f"did you mean {close[0]!r}?"
    else:
        hint = f"the trace has {', '.join(map(repr, keys))}" if keys else None
    return TraceError("missing signal", file=name, signal=signal, hint=hint)


def _ragged(name: str, signal: str, got: int, first: str, length: int) -> TraceError:
    return TraceError(f"ragged trace: {got} samples, but signal {first!r} has {length}",
                      file=name, signal=signal, sample=min(got, length))


def _from_sequence(traces: Sequence[Any], names: Sequence[str],
                   signals: Mapping[str, SignalType]) -> tuple[int, list[Batch]]:
    needed = sorted(signals)
    # The Python work per trace is the key lookups and shape checks below; all value checks run on
    # traces of one length stacked together.
    by_length: dict[int, list[int]] = defaultdict(list)
    columns: list[list[np.ndarray]] = []
    times: list[np.ndarray | None] = []
    problems = _Earliest()
    for k, trace in enumerate(traces):
        try:
            row, time, length = _shape_checked(trace, names[k], needed)
        except TraceError as exc:
            # Value problems in earlier traces are reported first: check those before raising.
            problems.add(k, exc)
            break
        by_length[length].append(k)
        columns.append(row)
        times.append(time)

    n = len(columns)
    lengths = np.zeros(n, dtype=np.int64)
    periods = np.ones(n)
    blocks: list[tuple[IntArray, dict[str, FloatArray]]] = []
    for length, members in by_length.items():
        rows = np.asarray(members, dtype=np.int64)
        lengths[rows] = length
        block = {signal: _stack([columns[k][j] for k in members]) for j, signal in enumerate(needed)}
        for signal, values in block.items():
            _check_values(values, signals[signal], signal, names, rows, problems)
        timed = [(k, stamps) for k in members if (stamps := times[k]) is not None]
        if timed:
            timed_rows = np.asarray([k for k, _ in timed], dtype=np.int64)
            periods[timed_rows] = _periods(_stack([stamps for _, stamps in timed]),
                                           np.full(len(timed), length), names, timed_rows, problems)
        blocks.append((rows, block))
    problems.raise_first()
    return n, _assemble(blocks, lengths, periods, needed, names)


def _shape_checked(trace: object, name: str,
                   needed: Sequence[str]) -> tuple[list[np.ndarray], np.ndarray | None, int]:
    """A trace's needed columns, its time column and its length, checked for shape only."""
    if not isinstance(trace, Mapping):
        raise TypeError(f"{name} is a {type(trace).__name__}, expected a mapping of signal name to 1-D array")
    row: list[np.ndarray] = []
    length = -1
    first = ""
    for signal in needed:
        if signal not in trace:
            raise _missing(trace, signal, name)
        array = _column(trace, signal, name, 1)
        if length < 0:
            length, first = len(array), signal
        elif len(array) != length:
            raise _ragged(name, signal, len(array), first, length)
        row.append(array)
    time = _column(trace, TIME, name, 1) if TIME in trace else None
    if time is not None:
        if length < 0:
            length = len(time)
        elif len(time) != length:
            raise _ragged(name, TIME, len(time), first, length)
    if length < 0:
        length = _any_length(trace, name)
    if length == 0:
        raise TraceError("empty trace: no samples", file=name)
    return row, time, length


def _any_length(trace: Mapping[Any, Any], name: str) -> int:
    # A formula that reads no signal (``always true``) still needs the trace's length.
    for value in trace.values():
        if np.ndim(value) == 1:
            return len(value)
    raise TraceError("empty trace: no 1-D columns to tell its length", file=name)


def _stack(arrays: Sequence[np.ndarray]) -> FloatArray:
    """Equal-length columns of any numeric dtype as one float64 (n, T) block."""
    return np.asarray(arrays, dtype=np.float64).reshape(len(arrays), -1)


def _from_columns(columns: Mapping[Any, Any], signals: Mapping[str, SignalType]) -> tuple[int, list[Batch]]:
    needed = sorted(signals)
    name = "batch"
    arrays: dict[str, FloatArray] = {}
    shape: tuple[int, ...] | None = None
    first = ""
    for signal in (*needed, TIME):
        if signal not in columns:
            if signal == TIME:
                continue
            raise _missing(columns, signal, name)
        array = _column(columns, signal, name, 2)
        if shape is None:
            shape, first = array.shape, signal
        elif array.shape != shape:
            raise TraceError(f"shape {array.shape}, but signal {first!r} has shape {shape}",
                             file=name, signal=signal)
        arrays[signal] = np.asarray(array, dtype=np.float64)
    if LENGTHS in columns:
        lengths = _lengths(columns[LENGTHS], name)
    elif shape is not None:
        lengths = np.full(shape[0], shape[1], dtype=np.int64)
    else:
        raise TraceError("cannot tell the number of traces: no signal columns and no lengths", file=name)
    n = len(lengths)
    width = int(lengths.max(initial=0)) if shape is None else shape[1]
    if shape is not None and shape[0] != n:
        raise TraceError(f"lengths has {n} entries, but the columns have {shape[0]} rows",
                         file=name, signal=LENGTHS)
    names = [f"trace {k}" for k in range(n)]
    for k in np.flatnonzero((lengths < 1) | (lengths > width)):
        if lengths[k] < 1:
            raise TraceError(f"empty trace: length {lengths[k]}", file=names[k])
        raise TraceError(f"length {lengths[k]} exceeds the {width} columns", file=names[k], signal=LENGTHS)
    rows = np.arange(n, dtype=np.int64)
    problems = _Earliest()
    block: dict[str, FloatArray] = {}
    for signal in needed:
        values = _edge_padded(arrays[signal], lengths)
        _check_values(values, signals[signal], signal, names, rows, problems)
        block[signal] = values
    periods = np.ones(n)
    if TIME in arrays:
        periods = _periods(arrays[TIME], lengths, names, rows, problems)
    problems.raise_first()
    return n, _assemble([(rows, block)], lengths, periods, needed, names)


def _lengths(value: object, name: str) -> IntArray:
    lengths = np.asarray(value)
    if lengths.ndim != 1 or lengths.dtype.kind not in "iuf" or (
            lengths.dtype.kind == "f" and not np.all(np.isfinite(lengths) & (lengths == np.round(lengths)))):
        raise TraceError(f"expected a 1-D vector of whole numbers, got {lengths.dtype} of shape "
                         f"{lengths.shape}", file=name, signal=LENGTHS)
    return lengths.astype(np.int64)


def _edge_padded(values: FloatArray, lengths: IntArray) -> FloatArray:
    """Samples past each row's length replaced by its last sample, so padding (often NaN) never
    reaches a monitor or a check."""
    width = values.shape[1]
    if bool(np.all(lengths == width)):
        return values
    last = values[np.arange(len(lengths)), lengths - 1]
    return np.where(np.arange(width) < lengths[:, None], values, last[:, None])


class _Earliest:
    """The problem found in the earliest trace of the caller's order, across blocks checked apart
    (on a tie, the first one found)."""

    __slots__ = ("error", "row")

    def __init__(self) -> None:
        self.row = -1
        self.error: TraceError | None = None

    def add(self, row: int, error: TraceError) -> None:
        if self.error is None or row < self.row:
            self.row, self.error = row, error

    def raise_first(self) -> None:
        if self.error is not None:
            raise self.error


def _first_bad(bad: BoolArray, rows: IntArray) -> tuple[int, int] | None:
    """(row position, sample) of the first offending sample in the earliest trace."""
    hit = bad.any(axis=1)
    if not hit.any():
        return None
    candidates = np.flatnonzero(hit)
    position = int(candidates[np.argmin(rows[candidates])])
    return position, int(np.argmax(bad[position]))


def _check_values(values: FloatArray, kind: SignalType, signal: str, names: Sequence[str], rows: IntArray,
                  problems: _Earliest) -> None:
    # Padding repeats a valid sample (see _edge_padded), so whole blocks are checked without a mask.
    checks: list[tuple[BoolArray, str]] = [(np.isnan(values), "NaN value")]
    if kind == "int":
        checks.append((~np.isfinite(values) | (values != np.floor(values)), "int signal has value {v}"))
    elif kind == "bool":
        checks.append(((values != 0) & (values != 1),
                       "bool signal has value {v}, expected 0/1 or true/false"))
    for bad, message in checks:
        found = _first_bad(bad, rows)
        if found is not None:
            position, sample = found
            row = int(rows[position])
            problems.add(row, TraceError(message.format(v=f"{values[position, sample]:g}"), file=names[row],
                                         signal=signal, sample=sample))


def _periods(stamps: FloatArray, lengths: IntArray, names: Sequence[str], rows: IntArray,
             problems: _Earliest) -> FloatArray:
    """Each row's sampling period from its time column (NaN for one-sample rows, which have none).
    The steps must be uniform: within 1% of the row's median step, so that a bad step is blamed on
    itself and not on its neighbours."""
    width = stamps.shape[1]
    valid = np.arange(width) < lengths[:, None]

    def report(bad: BoolArray, message: Callable[[int, int], str], *, offset: int = 0,
               hint: str | None = None) -> None:
        found = _first_bad(bad, rows)
        if found is not None:
            position, sample = found
            row = int(rows[position])
            problems.add(row, TraceError(message(position, sample), file=names[row], signal=TIME,
                                         sample=sample + offset, hint=hint))

    report(~np.isfinite(stamps) & valid, lambda p, s: f"time is {stamps[p, s]:g}")
    if width < 2:
        return np.full(len(lengths), math.nan)
    steps = np.diff(stamps, axis=1)
    valid_steps = np.arange(width - 1) < (lengths - 1)[:, None]
    report((steps <= 0) & valid_steps,
           lambda p, s: f"time does not increase: {stamps[p, s + 1]:g} after {stamps[p, s]:g}", offset=1)
    full = bool(np.all(lengths == width))
    with np.errstate(invalid="ignore", divide="ignore"):
        # Fast path: if the widest and narrowest steps of a row are within 1% of each other, so are
        # all its steps of its median; the median is computed only for rows that fail this.
        if full:
            smallest, largest = steps.min(axis=1), steps.max(axis=1)
        else:
            smallest = np.where(valid_steps, steps, np.inf).min(axis=1)
            largest = np.where(valid_steps, steps, -np.inf).max(axis=1)
        suspect = np.flatnonzero((largest - smallest > UNIFORM_TOLERANCE * smallest) & (lengths > 1))
        mean = (stamps[np.arange(len(lengths)), lengths - 1] - stamps[:, 0]) / (lengths - 1)
    if suspect.size:
        typical = np.array([np.median(steps[k, : lengths[k] - 1]) for k in suspect])
        uneven = (np.abs(steps[suspect] - typical[:, None]) > UNIFORM_TOLERANCE * typical[:, None])
        suspect_rows = rows[suspect]
        found = _first_bad(uneven & valid_steps[suspect], suspect_rows)
        if found is not None:
            position, sample = found
            row = int(suspect_rows[position])
            problems.add(row, TraceError(
                f"non-uniform time: step {steps[suspect[position], sample]:g} before this sample, but the "
                f"typical step is {typical[position]:g}", file=names[row], signal=TIME, sample=sample + 1,
                hint="monitors need uniform sampling; resample the trace or drop the time column"))
    mean = np.where(lengths > 1, mean, np.nan)
    snapped = {p: snap_period(p) for p in set(mean[lengths > 1].tolist()) if p > 0}
    return np.array([snapped.get(p, math.nan) for p in mean.tolist()])


def snap_period(period: float) -> float:
    """The round value a period estimated from a time column stands for: 0.05 for 0.0500000001, 1/30
    for 0.0333333. Returns ``period`` itself when no round value is within 1e-4 of it."""
    # Whole-number rates first: 1/30 rounded to five decimals is also close to 0.03333.
    rate = round(1 / period)
    if rate >= 1 and abs(1 / rate - period) <= _SNAP_TOLERANCE * period:
        return 1 / rate
    for decimals in range(7):
        candidate = round(period, decimals)
        if candidate > 0 and abs(candidate - period) <= _SNAP_TOLERANCE * period:
            return candidate
    return period


def _assemble(blocks: Sequence[tuple[IntArray, dict[str, FloatArray]]], lengths: IntArray,
              periods: FloatArray, needed: Sequence[str], names: Sequence[str]) -> list[Batch]:
    """Regroups validated blocks (each of one padded width) into batches of one period, merging
    widths within a factor of two so that padding at most doubles the work, in chunks of bounded
    size."""
    periods = _settle(periods)
    pieces: dict[float, list[tuple[int, IntArray, dict[str, FloatArray]]]] = defaultdict(list)
    for rows, block in blocks:
        for period in np.unique(periods[rows]):
            select = periods[rows] == period
            sub_rows = rows[select]
            width = int(lengths[sub_rows].max())
            pieces[float(period)].append((width, sub_rows, {s: v[select] for s, v in block.items()}))
    batches: list[Batch] = []
    for period, group in pieces.items():
        group.sort(key=lambda piece: piece[0])
        while group:
            # The narrowest piece left and every piece at most twice as wide.
            take = next((k for k, piece in enumerate(group) if piece[0] > 2 * group[0][0]), len(group))
            chosen, group = group[:take], group[take:]
            width = chosen[-1][0]
            rows = np.concatenate([r for _, r, _ in chosen])
            merged = {signal: _pad_concat([b[signal] for _, _, b in chosen], width) for signal in needed}
            step = max(1, _CHUNK_SAMPLES // width)
            for start in range(0, len(rows), step):
                part = slice(start, start + step)
                batches.append(Batch({s: v[part] for s, v in merged.items()}, lengths[rows[part]],
                                     rows[part], period, tuple(names[k] for k in rows[part].tolist())))
    return batches


def _settle(periods: FloatArray) -> FloatArray:
    """Gives one-sample traces with a time column, which have no period of their own, the most common
    period of the others (a one-sample trace's verdicts do not depend on it), or 1."""
    unknown = np.isnan(periods)
    if not unknown.any():
        return periods
    counts = Counter(periods[~unknown].tolist())
    fallback = counts.most_common(1)[0][0] if counts else 1.0
    return np.where(unknown, fallback, periods)


def _pad_concat(parts: Sequence[FloatArray], width: int) -> FloatArray:
    if len(parts) == 1 and parts[0].shape[1] == width:
        return parts[0]
    out = np.empty((sum(len(p) for p in parts), width))
    start = 0
    for part in parts:
        part = part[:, :width]
        stop = start + len(part)
        out[start:stop, : part.shape[1]] = part
        out[start:stop, part.shape[1]:] = part[:, -1:]
        start = stop
    return out


# --------------------------------------------------------------------------------------------------
# Files


def read_traces(paths: PathLike | Iterable[PathLike], *, signals: Iterable[str] | None = None) -> TraceSet:
    """Reads trace files: CSV with a header row, NPZ with one trace (1-D arrays) or a batch (2-D
    ``(N, T)`` arrays plus a ``lengths`` vector), or a directory of such files (sorted by name, not
    recursive). With ``signals`` only those columns (and ``time``) are read, which is faster for files
    that carry much else."""
    wanted = None if signals is None else frozenset(signals) | {TIME, LENGTHS}
    traces: list[Mapping[str, np.ndarray]] = []
    names: list[str] = []
    for path in _trace_files(paths):
        name = str(path)
        if path.suffix.lower() == ".csv":
            traces.append(_read_csv(path, wanted))
            names.append(name)
            continue
        members = _read_npz(path, wanted)
        if LENGTHS not in members:
            traces.append(members)
            names.append(name)
            continue
        lengths = _lengths(members.pop(LENGTHS), name)
        columns = {k: v for k, v in members.items() if v.ndim == 2 and v.shape[0] == len(lengths)}
        for k, length in enumerate(lengths.tolist()):
            traces.append({key: value[k, :length] for key, value in columns.items()})
            names.append(f"{name}[{k}]")
    return TraceSet(traces, names)


def _trace_files(paths: PathLike | Iterable[PathLike]) -> list[Path]:
    items = [paths] if isinstance(paths, str | os.PathLike) else list(paths)
    files: list[Path] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix.lower() in TRACE_SUFFIXES and p.is_file())
            if not found:
                raise TraceError("no .csv or .npz trace files in this directory", file=str(path))
            files.extend(found)
        elif not path.exists():
            raise TraceError("no such file or directory", file=str(path))
        elif path.suffix.lower() not in TRACE_SUFFIXES:
            raise TraceError("not a trace file: expected a .csv or .npz file or a directory", file=str(path))
        else:
            files.append(path)
    return files


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise TraceError(f"cannot read: {exc.strerror or exc}", file=str(path)) from None


# CSV ----------------------------------------------------------------------------------------------

_WORDS = {"true": 1.0, "false": 0.0}


def _data_line(line: str) -> bool:
    # Blank lines and '#' comment lines hold no data.
    stripped = line.strip()
    return bool(stripped) and not stripped.startswith("#")


def _read_csv(path: Path, wanted: frozenset[str] | None) -> dict[str, np.ndarray]:
    try:
        text = _read_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise TraceError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", file=str(path)) from None
    stream = io.StringIO(text, newline=None)
    header_line = 0
    while True:
        line = stream.readline()
        if not line:
            raise TraceError("empty file: no header row", file=str(path))
        header_line += 1
        if _data_line(line):
            break
    header = [column.strip() for column in next(csv.reader([line]))]
    seen: set[str] = set()
    for column in header:
        if column and column in seen:
            raise TraceError("duplicate column in the header row", file=str(path), signal=column)
        seen.add(column)
    use = [i for i, column in enumerate(header) if column and (wanted is None or column in wanted)]
    body = stream.read()
    if not use or not any(_data_line(line) for line in body.splitlines()):
        return {header[i]: np.empty(0) for i in use}
    try:
        # numpy's C reader: the fast path for plain numeric files.
        table = np.loadtxt(io.StringIO(body), delimiter=",", usecols=use, ndmin=2, dtype=np.float64,
                           comments="#")
    except ValueError:
        rows = [(number, line) for number, line in enumerate(body.splitlines(), header_line + 1)
                if _data_line(line)]
        table = _parse_csv_rows(path, header, use, rows)
    return {header[i]: table[:, j] for j, i in enumerate(use)}


def _parse_csv_rows(path: Path, header: Sequence[str], use: Sequence[int],
                    body: Sequence[tuple[int, str]]) -> FloatArray:
    """The slow, precise reader: accepts quoted fields and true/false, and names the offending cell
    when a row cannot be read."""
    table = np.empty((len(body), len(use)))
    for sample, (number, line) in enumerate(body):
        fields = next(csv.reader([line]))
        if len(fields) != len(header):
            raise TraceError(f"{len(fields)} fields, but the header row has {len(header)}", file=str(path),
                             sample=sample, hint=f"line {number} of the file")
        for j, i in enumerate(use):
            cell = fields[i].strip()
            try:
                table[sample, j] = _WORDS[cell.lower()] if cell.lower() in _WORDS else float(cell)
            except ValueError:
                raise TraceError(f"cannot read {cell!r} as a number", file=str(path), signal=header[i],
                                 sample=sample, hint=f"line {number} of the file") from None
    return table


# NPZ ----------------------------------------------------------------------------------------------


class _Unusual(Exception):
    """An archive the fast reader does not handle; numpy's reader takes over."""


_NPY_HEADER = re.compile(
    r"\{'descr': '([^']+)', 'fortran_order': (True|False), 'shape': \(([0-9, ]*)\), \}\s*\Z")


def _read_npz(path: Path, wanted: frozenset[str] | None) -> dict[str, np.ndarray]:
    data = _read_bytes(path)
    if not data.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        raise TraceError("not an NPZ file (no zip header)", file=str(path))
    try:
        return _npz_members(data, wanted)
    except _Unusual:
        return _npz_numpy(path, data, wanted)


def _npz_numpy(path: Path, data: bytes, wanted: frozenset[str] | None) -> dict[str, np.ndarray]:

    members: dict[str, np.ndarray] = {}
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            for key in archive.files:
                if wanted is not None and key not in wanted:
                    continue
                try:
                    members[key] = archive[key]
                except ValueError:
                    if wanted is None:  # a pickled non-signal member, e.g. metadata: not ours to read
                        continue
                    raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise TraceError(f"cannot read NPZ file: {exc}", file=str(path)) from None
    return members


def _npz_members(data: bytes, wanted: frozenset[str] | None) -> dict[str, np.ndarray]:
    """Reads the ``.npy`` members of a plain zip archive as written by ``np.savez`` (stored or
    deflated, one disk, sizes in the central directory). About ten times faster than ``np.load``
    for small archives, which matters when a data set is ten thousand episode files; anything else
    raises ``_Unusual``. Never unpickles: object arrays go to numpy's reader, which refuses them."""
    end = data.rfind(b"PK\x05\x06", max(0, len(data) - 65557))
    if end < 0 or len(data) < end + 22:
        raise _Unusual
    _, disk, cd_disk, here, count, _, position, _ = struct.unpack_from("<4s4H2LH", data, end)
    if disk or cd_disk or here != count or 0xFFFF in (here, count) or position == 0xFFFFFFFF:
        raise _Unusual
    # Member names compared as bytes: decoding every name of every archive costs more than the rest.
    wanted_raw = None if wanted is None else {key.encode() + b".npy" for key in wanted if key.isascii()}
    members: dict[str, np.ndarray] = {}
    for _ in range(count):
        if data[position : position + 4] != b"PK\x01\x02":
            raise _Unusual
        (_, _, _, flags, method, _, _, crc, packed, size, name_length, extra_length, comment_length,
         _, _, _, local) = struct.unpack_from("<4s6H3L5H2L", data, position)
        raw_name = data[position + 46 : position + 46 + name_length]
        position += 46 + name_length + extra_length + comment_length
        if wanted_raw is not None and raw_name.isascii() and raw_name not in wanted_raw:
            continue
        name = raw_name.decode("utf-8" if flags & 0x800 else "cp437")
        if not name.endswith(".npy"):
            continue
        key = name[:-4]
        if wanted is not None and key not in wanted:
            continue
        if flags & 0x1 or method not in (0, 8) or 0xFFFFFFFF in (packed, size, local):
            raise _Unusual
        if data[local : local + 4] != b"PK\x03\x04":
            raise _Unusual
        local_name, local_extra = struct.unpack_from("<2H", data, local + 26)
        start = local + 30 + local_name + local_extra
        payload = data[start : start + packed]
        if method == 8:
            try:
                payload = zlib.decompress(payload, -15)
            except zlib.error:
                raise _Unusual from None
        if len(payload) != size or zlib.crc32(payload) != crc:
            raise _Unusual
        array = _npy(payload)
        if array is None:
            if wanted is None:
                continue
            raise _Unusual
        members[key] = array
    return members


def _npy(payload: bytes) -> np.ndarray | None:
    """One ``.npy`` payload; None for object arrays (never unpickled here)."""
    if payload[:6] != b"\x93NUMPY" or len(payload) < 10:
        raise _Unusual
    if payload[6] == 1:
        (header_length,) = struct.unpack_from("<H", payload, 8)
        start = 10
    elif payload[6] in (2, 3):
        (header_length,) = struct.unpack_from("<I", payload, 8)
        start = 12
    else:
        raise _Unusual
    match = _NPY_HEADER.match(payload[start : start + header_length].decode("latin1"))
    if match is None:
        raise _Unusual
    descr, fortran, shape_text = match.groups()
    try:
        dtype = np.dtype(descr)
    except TypeError:
        raise _Unusual from None
    if dtype.hasobject:
        return None
    shape = tuple(int(part) for part in shape_text.split(",") if part.strip())
    offset = start + header_length
    items = math.prod(shape)
    if len(payload) - offset != items * dtype.itemsize:
        raise _Unusual
    array = np.frombuffer(payload, dtype=dtype, count=items, offset=offset)
    return array.reshape(shape, order="F" if fortran == "True" else "C")
