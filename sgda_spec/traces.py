"""Traces: what users pass (one trace, a list of traces, padded columns, files), validated and stacked
into float64 batches of one sampling period each, which is what the monitors run on.

A trace is a mapping of signal name to a 1-D array, plus an optional ``"time"`` column. Keys that are
not signals a formula reads are ignored, so simulator episodes that also hold observations, actions or
metadata are accepted as they are.

Traces are taken in slices of the caller's order: each slice's columns are laid end to end, signal by
signal, checked (NaN, int and bool values, time steps) and cut into padded ``(n, T)`` batches with a
fixed number of numpy calls, so validating ten thousand traces has no Python loop over traces or
samples beyond key lookups. Only a slice in which some trace is malformed is looked at trace by trace,
which is how every error names the earliest bad trace, its signal and its sample.
"""

from __future__ import annotations

import csv
import difflib
import io
import itertools
import math
import operator
import os
import re
import struct
import zipfile
import zlib
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping, Sequence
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
# Traces are validated and batched in slices of about this many samples (512 KiB per float64
# column), whose intermediates stay in cache and whose buffers are reused from slice to slice: on
# 1,000 x 500 traces this measured 1.5-2x faster than whole batches, which touch fresh pages, and
# than slices of a quarter or four times the size (fixed costs per slice; caches).
_SLICE_SAMPLES = 1 << 16
# Padded columns are not copied into slices but viewed, so only fixed costs per slice count: their
# slices are larger (best of 2^14 .. 2^18 on 1,000 x 500).
_COLUMN_SLICE_SAMPLES = 1 << 18

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
PathLike = str | os.PathLike[str]


@dataclass(frozen=True, slots=True, eq=False)
class Batch:
    """Validated traces of one sampling period, padded to a common length.

    ``signals`` maps each signal to an ``(n, T)`` float64 array whose samples past a row's length repeat
    the row's last sample; ``lengths`` (n,) holds the true lengths, ``rows`` (n,) each row's position
    in the caller's collection and ``names`` what errors call each row (made when asked for)."""

    signals: dict[str, FloatArray]
    lengths: IntArray
    rows: IntArray
    period: float
    names: Sequence[str]


class _Numbered(Sequence[str]):
    """The names of traces the caller did not name, ``trace 0``, ``trace 1``, ..., made when an
    error or a batch asks for one rather than ten thousand at a time."""

    __slots__ = ("_count",)

    def __init__(self, count: int) -> None:
        self._count = count

    def __len__(self) -> int:
        return self._count

    @overload
    def __getitem__(self, index: int) -> str: ...
    @overload
    def __getitem__(self, index: slice) -> list[str]: ...

    def __getitem__(self, index: int | slice) -> str | list[str]:
        if isinstance(index, slice):
            return [f"trace {k}" for k in range(*index.indices(self._count))]
        if not -self._count <= index < self._count:
            raise IndexError(f"trace {index} of {self._count}")
        return f"trace {index % self._count}"


class _Picked(Sequence[str]):
    """``names[rows[i]]`` for each i: a batch's names, looked up when asked for."""

    __slots__ = ("_names", "_rows")

    def __init__(self, names: Sequence[str], rows: IntArray) -> None:
        self._names, self._rows = names, rows

    def __len__(self) -> int:
        return len(self._rows)

    @overload
    def __getitem__(self, index: int) -> str: ...
    @overload
    def __getitem__(self, index: slice) -> list[str]: ...

    def __getitem__(self, index: int | slice) -> str | list[str]:
        if isinstance(index, slice):
            return [self._names[row] for row in self._rows[index].tolist()]
        return self._names[int(self._rows[index])]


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


def collect(traces: object, *, signals: Mapping[str, SignalType],
            reuse: bool = False) -> tuple[int, Iterator[Batch]]:
    """Validates ``traces`` for the given signals and groups them into batches by sampling period.

    ``traces`` is one trace (a mapping of 1-D arrays), a sequence of traces (any lengths, any periods),
    a ``TraceSet``, or a mapping of ``(N, T)`` columns with an optional ``lengths`` vector (all rows full
    length without it). Returns the number of traces and an iterator over the batches, whose ``rows``
    partition ``range(N)``.

    The traces are validated and batched in slices of the caller's order of a bounded number of
    samples, as the batches are consumed: memory stays bounded and in cache. A bad trace raises
    ``TraceError`` from the iteration (or at once, for malformed padded columns); it is always the
    problem of the earliest bad trace, since a slice is validated whole before any of its batches is
    produced. With ``reuse``, the arrays of a batch may be overwritten once the next batch is asked
    for: for consumers done with each batch by then, which saves touching fresh memory (page faults
    cost more than the stacking itself here)."""
    if isinstance(traces, Mapping):
        if is_columns(traces, signals):
            return _from_columns(traces, signals)
        one = _one_valid(traces, signals)
        return 1, iter([one]) if one is not None else _from_sequence([traces], ["trace"], signals, reuse)
    if isinstance(traces, TraceSet):
        return len(traces), _from_sequence(traces, traces.names, signals, reuse)
    if isinstance(traces, Sequence) and not isinstance(traces, str | bytes):
        return len(traces), _from_sequence(traces, _Numbered(len(traces)), signals, reuse)
    raise TypeError(
        "expected a trace (a mapping of signal name to 1-D array), a sequence of traces, or a mapping "
        f"of signal name to (N, T) array with 'lengths'; got {type(traces).__name__}"
    )


def _one_valid(trace: Mapping[Any, Any], signals: Mapping[str, SignalType]) -> Batch | None:
    """One trace in a handful of numpy calls, for callers that monitor traces one at a time (the
    general path costs about five times as many); None when any check fails or is in doubt, and the
    general path then finds and reports the problem."""
    needed = sorted(signals)
    try:
        row, time, length = _shape_checked(trace, "trace", needed)
    except (TraceError, TypeError):
        return None
    block: dict[str, FloatArray] = {}
    for signal, array in zip(needed, row, strict=True):
        values = np.asarray(array, dtype=np.float64)
        kind = signals[signal]
        if kind == "float":
            good = not np.isnan(values.min())
        elif kind == "int":
            good = bool(np.isfinite(values).all() and (values == np.floor(values)).all())
        else:
            good = bool(((values == 0) | (values == 1)).all())
        if not good:
            return None
        block[signal] = values[None, :]
    period = 1.0  # also for one sample with a time column: no other trace lends it a period
    if time is not None:
        stamps = np.asarray(time, dtype=np.float64)
        if length == 1:
            if not math.isfinite(stamps[0]):
                return None
        else:
            # As in _periods: steps within 1% of each other are within 1% of their median; a
            # non-finite time makes this false.
            with np.errstate(invalid="ignore", over="ignore"):
                steps = np.diff(stamps)
                smallest, largest = steps.min(), steps.max()
                if not (smallest > 0 and largest - smallest <= UNIFORM_TOLERANCE * smallest):
                    return None
            period = snap_period(float((stamps[-1] - stamps[0]) / (length - 1)))
    return Batch(block, np.array([length], dtype=np.int64), np.zeros(1, dtype=np.int64), period, ("trace",))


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


def _from_sequence(traces: Sequence[Any], names: Sequence[str], signals: Mapping[str, SignalType],
                   reuse: bool) -> Iterator[Batch]:
    """The batches of a sequence of traces (see ``collect``), slice by slice."""
    needed = sorted(signals)
    held, scratch = _Held(), _Scratch()
    plan = _plan(traces, needed)
    if plan is not None:
        columns, lengths = plan
        for start, stop in _slice_bounds(lengths):
            gathered = _concatenated(columns, lengths, start, stop, needed, scratch if reuse else None,
                                     scratch)
            yield from _handed_over(_sequence_slice(traces, start, stop, gathered, names, signals, held,
                                                    scratch))
    else:
        size = max(1, _SLICE_SAMPLES // _first_length(traces, needed))
        for start in range(0, len(traces), size):
            stop = min(len(traces), start + size)
            yield from _handed_over(_sequence_slice(traces, start, stop, None, names, signals, held, scratch))
    yield from _handed_over(held.rest())


_Gathered = tuple[dict[str, FloatArray], IntArray, FloatArray | None, IntArray]


def _sequence_slice(traces: Sequence[Any], start: int, stop: int, gathered: _Gathered | None,
                    names: Sequence[str], signals: Mapping[str, SignalType], held: _Held,
                    scratch: _Scratch) -> list[Batch]:
    """The batches of the traces ``start..stop-1``: from their columns as ``_concatenated`` gathered
    them, or else (None) checked one by one, which finds and names any problem."""
    needed = sorted(signals)
    problems = _Earliest()
    if gathered is None:
        # Every Sequence indexes by int; not every one slices.
        part = (traces[start:stop] if isinstance(traces, list | tuple)
                else [traces[k] for k in range(start, stop)])
        gathered = _gathered_one_by_one(part, start, names, needed, problems)
    values, lengths, time, timed = gathered
    rows = np.arange(start, start + len(lengths), dtype=np.int64)
    layout = _Layout(_starts(lengths), lengths, rows, names)
    for signal in needed:
        _check_values(values[signal], signals[signal], signal, layout, problems)
    if time is None:
        periods = np.ones(len(lengths))
    elif len(timed) == len(lengths):
        periods = _periods(time, layout, problems, scratch)
    else:
        periods = np.ones(len(lengths))
        own = _Layout(_starts(lengths[timed]), lengths[timed], rows[timed], names)
        periods[timed] = _periods(time, own, problems, scratch)
    problems.raise_first()
    return held.batches(values, layout, periods)


def _handed_over(batches: list[Batch]) -> Iterator[Batch]:
    """Yields the batches keeping no reference to those already yielded, so that a slice's memory
    is free for the next one once the consumer is done with it."""
    batches.reverse()
    while batches:
        yield batches.pop()


def _first_length(traces: Sequence[Any], needed: Sequence[str]) -> int:
    """The first trace's length as far as a glance tells (1 if it does not), to size slices."""
    try:
        return max(1, len(traces[0][needed[0]]))
    except (IndexError, KeyError, TypeError):
        return 1


def _plan(traces: Sequence[Any], needed: Sequence[str]) -> tuple[dict[str, Sequence[Any]], IntArray] | None:
    """Every trace's columns, key by key, and the traces' lengths, with no Python work per trace
    beyond C-level key lookups and ``len``. None if any trace is in doubt (not a mapping, a missing
    key, a time column in some traces only, ragged or empty): the traces are then checked one by
    one, slice by slice."""
    count = len(traces)
    if not needed or not count or not all(issubclass(kind, Mapping) for kind in set(map(type, traces))):
        return None
    timed = TIME in traces[0]
    if not timed and any(map(operator.contains, traces, itertools.repeat(TIME))):
        return None
    keys = (*needed, TIME) if timed else tuple(needed)
    try:
        rows = list(map(operator.itemgetter(*keys), traces)) if len(keys) > 1 else [
            (trace[keys[0]],) for trace in traces]
        columns: dict[str, Sequence[Any]] = dict(zip(keys, zip(*rows, strict=True), strict=True))
        # Lists of ints compare in C: cheaper than arrays of the lengths, key by key.
        first, *others = (list(map(len, column)) for column in columns.values())
    except (KeyError, TypeError):  # a missing key (or time), or a column without a length
        return None
    if any(lengths != first for lengths in others) or min(first) < 1:
        return None
    return columns, np.array(first, dtype=np.int64)


def _slice_bounds(lengths: IntArray) -> list[tuple[int, int]]:
    """Consecutive traces of about ``_SLICE_SAMPLES`` samples (at least one trace) per slice."""
    ends = np.cumsum(lengths)
    bounds: list[tuple[int, int]] = []
    start = 0
    while start < len(lengths):
        limit = (int(ends[start - 1]) if start else 0) + _SLICE_SAMPLES
        stop = max(start + 1, int(np.searchsorted(ends, limit, side="right")))
        bounds.append((start, stop))
        start = stop
    return bounds


def _concatenated(columns: Mapping[str, Sequence[Any]], lengths: IntArray, start: int, stop: int,
                  needed: Sequence[str], reused: _Scratch | None, scratch: _Scratch) -> _Gathered | None:
    """The columns of traces ``start..stop-1`` laid end to end, signal by signal, in buffers of
    ``reused`` if given (else fresh), the time column in ``scratch`` (it never leaves the slice);
    None if one is not a 1-D array of numbers."""
    own = lengths[start:stop]
    total = int(own.sum())
    try:
        # Casting to float64 the same_kind way accepts exactly the bool, int and float dtypes.
        values = {key: np.concatenate(columns[key][start:stop], dtype=np.float64) if reused is None
                  else np.concatenate(columns[key][start:stop], out=reused.get(f"signal {key}", total))
                  for key in needed}
        time = (np.concatenate(columns[TIME][start:stop], out=scratch.get(TIME, total))
                if TIME in columns else None)
    except (TypeError, ValueError):
        return None
    if any(v.shape != (total,) for v in values.values()):
        return None
    return values, own, time, np.arange(len(own) if time is not None else 0, dtype=np.int64)


class _Scratch:
    """Buffers reused from slice to slice, by name: for arrays that never leave a slice (time
    columns and their steps), and with ``collect(reuse=True)`` for the batches' signal columns.
    Fresh memory costs more than the work done on it here (page faults)."""

    __slots__ = ("_buffers",)

    def __init__(self) -> None:
        self._buffers: dict[str, FloatArray] = {}

    def get(self, name: str, size: int) -> FloatArray:
        buffer = self._buffers.get(name)
        if buffer is None or buffer.size < size:
            buffer = self._buffers[name] = np.empty(max(size, _SLICE_SAMPLES))
        return buffer[:size]


def _gathered_one_by_one(traces: Sequence[Any], start: int, names: Sequence[str], needed: Sequence[str],
                         problems: _Earliest) -> _Gathered:
    """As ``_concatenated`` for the traces at ``start..`` of the caller's collection, checking each
    trace's shape in turn; the traces before the first bad one are gathered, so that value problems
    in earlier traces can still be reported first."""
    columns: list[list[np.ndarray]] = []
    times: list[np.ndarray] = []
    timed: list[int] = []
    lengths: list[int] = []
    for k, trace in enumerate(traces):
        try:
            row, time, length = _shape_checked(trace, names[start + k], needed)
        except (TraceError, TypeError) as exc:
            problems.add(start + k, exc)
            break
        columns.append(row)
        lengths.append(length)
        if time is not None:
            times.append(time)
            timed.append(k)
    values = {signal: _float_concatenated([row[j] for row in columns]) for j, signal in enumerate(needed)}
    return (values, np.array(lengths, dtype=np.int64), _float_concatenated(times) if times else None,
            np.array(timed, dtype=np.int64))


def _float_concatenated(arrays: Sequence[np.ndarray]) -> FloatArray:
    return np.concatenate(arrays, dtype=np.float64) if arrays else np.empty(0)


def _starts(lengths: IntArray) -> IntArray:
    """Where each of traces laid end to end starts."""
    starts = np.zeros(len(lengths), dtype=np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    return starts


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


def _from_columns(columns: Mapping[Any, Any],
                  signals: Mapping[str, SignalType]) -> tuple[int, Iterator[Batch]]:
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
    names = _Numbered(n)
    for k in np.flatnonzero((lengths < 1) | (lengths > width)).tolist():
        if lengths[k] < 1:
            raise TraceError(f"empty trace: length {lengths[k]}", file=names[k])
        raise TraceError(f"length {lengths[k]} exceeds the {width} columns", file=names[k], signal=LENGTHS)
    return n, _column_batches(arrays, lengths, width, names, signals)


def _column_batches(arrays: Mapping[str, FloatArray], lengths: IntArray, width: int, names: Sequence[str],
                    signals: Mapping[str, SignalType]) -> Iterator[Batch]:
    """Padded columns validated and batched in slices of rows (see ``collect``)."""
    held, scratch = _Held(), _Scratch()
    step = max(1, _COLUMN_SLICE_SAMPLES // max(width, 1))
    for start in range(0, len(lengths), step):
        part = slice(start, start + step)
        columns = {signal: values[part] for signal, values in arrays.items()}
        yield from _handed_over(_column_slice(columns, lengths[part], start, width, names, signals, held,
                                              scratch))
    yield from _handed_over(held.rest())


def _column_slice(columns: Mapping[str, FloatArray], lengths: IntArray, start: int, width: int,
                  names: Sequence[str], signals: Mapping[str, SignalType], held: _Held,
                  scratch: _Scratch) -> list[Batch]:
    # Row k's samples start at k * width of a flattened slice; the padding after them repeats the
    # row's last sample, so a whole flattened column is checked without a mask: its first bad value
    # is never padding.
    layout = _Layout(np.arange(len(lengths), dtype=np.int64) * width, lengths,
                     np.arange(start, start + len(lengths), dtype=np.int64), names)
    flat = {signal: _edge_padded(values, lengths).reshape(-1) for signal, values in columns.items()}
    problems = _Earliest()
    for signal in sorted(signals):
        _check_values(flat[signal], signals[signal], signal, layout, problems)
    periods = _periods(flat.pop(TIME), layout, problems, scratch) if TIME in flat else np.ones(len(lengths))
    problems.raise_first()
    return held.batches(flat, layout, periods)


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


@dataclass(frozen=True, slots=True, eq=False)
class _Layout:
    """Where traces lie in flat columns: trace ``rows[i]`` (a position in the caller's collection,
    called ``names[rows[i]]``) holds samples ``starts[i] .. starts[i] + lengths[i] - 1``. Starts
    increase with the caller's order, so a column's first bad sample is in the earliest bad trace."""

    starts: IntArray
    lengths: IntArray
    rows: IntArray
    names: Sequence[str]

    def error(self, index: int, message: str, *, signal: str, offset: int = 0,
              hint: str | None = None) -> tuple[int, TraceError]:
        """The caller's row of flat sample ``index`` and an error naming that trace and sample."""
        position = int(np.searchsorted(self.starts, index, side="right")) - 1
        row = int(self.rows[position])
        return row, TraceError(message, file=self.names[row], signal=signal,
                               sample=index - int(self.starts[position]) + offset, hint=hint)


class _Earliest:
    """The problem found in the earliest trace of the caller's order, across checks made apart
    (on a tie, the first one found): a ``TraceError``, or a ``TypeError`` for a trace that is not a
    mapping."""

    __slots__ = ("error", "row")

    def __init__(self) -> None:
        self.row = -1
        self.error: TraceError | TypeError | None = None

    def add(self, row: int, error: TraceError | TypeError) -> None:
        if self.error is None or row < self.row:
            self.row, self.error = row, error

    def raise_first(self) -> None:
        if self.error is not None:
            raise self.error


def _first(bad: BoolArray) -> int | None:
    """The index of the first True, or None."""
    index = int(np.argmax(bad)) if bad.size else 0
    return index if bad.size and bad[index] else None


def _check_values(values: FloatArray, kind: SignalType, signal: str, layout: _Layout,
                  problems: _Earliest) -> None:
    if not values.size:
        return
    # min is NaN if and only if some value is: a float signal is checked with one pass and no mask.
    if kind == "float" and not math.isnan(values.min()):
        return
    checks: list[tuple[BoolArray, str]] = [(np.isnan(values), "NaN value")]
    if kind == "int":
        checks.append((~np.isfinite(values) | (values != np.floor(values)), "int signal has value {v}"))
    elif kind == "bool":
        checks.append(((values != 0) & (values != 1),
                       "bool signal has value {v}, expected 0/1 or true/false"))
    for bad, message in checks:
        index = _first(bad)
        if index is not None:
            problems.add(*layout.error(index, message.format(v=f"{values[index]:g}"), signal=signal))


# Infinite and NaN times, reported as such, give infinite and NaN steps: no warnings about them.
@np.errstate(invalid="ignore", over="ignore", divide="ignore")
def _periods(stamps: FloatArray, layout: _Layout, problems: _Earliest, scratch: _Scratch) -> FloatArray:
    """Each trace's sampling period from its time column (NaN for one-sample traces, which have
    none), vectorised over traces laid out flat. The steps must be uniform: within 1% of the trace's
    median step, so that a bad step is blamed on itself and not on its neighbours."""
    starts, lengths = layout.starts, layout.lengths
    every = bool(lengths.min() > 1)  # the usual case: no one-sample traces
    timed = np.arange(len(lengths)) if every else np.flatnonzero(lengths > 1)
    first = starts if every else starts[timed]
    span = (lengths if every else lengths[timed]) - 1  # steps per trace
    last = first + span
    steps = smallest = spread = None
    uniform = True
    if timed.size:
        steps = np.subtract(stamps[1:], stamps[:-1], out=scratch.get("steps", len(stamps) - 1))
        # reduceat reduces from each index to the next: with the indices [first_0, last_0, first_1,
        # ...] every even entry covers one trace's steps (first_k up to last_k - 1) and every odd
        # entry the step between two traces, which is dropped (as is an index past the last step).
        bounds = np.empty(2 * len(first), dtype=np.int64)
        bounds[0::2], bounds[1::2] = first, last
        bounds = bounds[:-1] if bounds[-1] == len(steps) else bounds
        smallest = np.minimum.reduceat(steps, bounds)[::2]
        spread = np.maximum.reduceat(steps, bounds)[::2] - smallest
        # Every step positive and within 1% of the trace's smallest: then all of them are within 1%
        # of its median too, and no time is infinite or NaN (the steps next to one are not finite).
        uniform = bool(((smallest > 0) & (spread <= UNIFORM_TOLERANCE * smallest)).all())
    if not (every and uniform):
        _time_problems(stamps, layout, timed, steps, smallest, spread, problems)
    mean = (stamps[last] - stamps[first]) / span
    periods = np.full(len(lengths), math.nan)
    # One snap per distinct period, not per trace.
    distinct, inverse = _distinct(mean)
    snapped = np.array([snap_period(p) if p > 0 else math.nan for p in distinct.tolist()])
    periods[timed] = snapped[inverse]
    return periods


def _time_problems(stamps: FloatArray, layout: _Layout, timed: IntArray, steps: FloatArray | None,
                   smallest: FloatArray | None, spread: FloatArray | None, problems: _Earliest) -> None:
    """Finds what ``_periods`` saw is wrong with some time column: the earliest non-finite time,
    the earliest step that does not increase, and the earliest non-uniform step."""
    starts, lengths = layout.starts, layout.lengths
    # Traces that may hold a non-finite time: one-sample traces whose time is, and traces with a
    # non-finite step (every step next to an infinite or NaN time is one). Only those are searched.
    single = np.flatnonzero(lengths == 1)
    suspicious = [single[~np.isfinite(stamps[starts[single]])]]
    if steps is None or smallest is None or spread is None:
        steps = smallest = spread = np.zeros(0)
    else:
        suspicious.append(timed[~np.isfinite(spread)])  # finite if both bounds are (or in vain)
    for position in np.sort(np.concatenate(suspicious)).tolist():
        own = stamps[starts[position]: starts[position] + lengths[position]]
        index = _first(~np.isfinite(own))
        if index is not None:
            problems.add(*layout.error(int(starts[position]) + index, f"time is {own[index]:g}", signal=TIME))
            break
    # A trace with a non-finite time (reported above, before anything else about it) has NaN steps,
    # which these comparisons treat as neither decreasing nor uneven.
    first = starts[timed]
    decreasing = np.flatnonzero(smallest <= 0)
    if decreasing.size:
        start = int(first[decreasing[0]])
        at = start + int(np.argmax(steps[start: start + int(lengths[timed[decreasing[0]]]) - 1] <= 0))
        problems.add(*layout.error(at, f"time does not increase: {stamps[at + 1]:g} after {stamps[at]:g}",
                                   signal=TIME, offset=1))
    # A trace whose widest and narrowest steps are within 1% of each other is uniform; for the
    # others, each step is compared with the trace's median.
    for position in np.flatnonzero(spread > UNIFORM_TOLERANCE * smallest).tolist():
        start = int(first[position])
        own = steps[start: start + int(lengths[timed[position]]) - 1]
        typical = float(np.median(own))
        uneven = _first(np.abs(own - typical) > UNIFORM_TOLERANCE * typical)
        if uneven is not None:
            at = start + uneven
            problems.add(*layout.error(
                at, f"non-uniform time: step {steps[at]:g} before this sample, but the typical step is "
                    f"{typical:g}", signal=TIME, offset=1,
                hint="monitors need uniform sampling; resample the trace or drop the time column"))
            break


def snap_period(period: float) -> float:
    """The round value a period estimated from a time column stands for: 0.05 for 0.0500000001, 1/30
    for 0.0333333. Returns ``period`` itself when no round value is within 1e-4 of it.

    Idempotent: a round value is taken only if it is its own snap, so re-estimating the period of a
    trace written with a snapped period gives the same period (200.125 would otherwise go to 200.12,
    and that to 200.1)."""
    for candidate in _round_values(period):
        if next(_round_values(candidate), None) == candidate:
            return candidate
    return period


def _round_values(period: float) -> Iterator[float]:
    """The round values within 1e-4 of ``period``, roundest first: whole-number rates (1/30 rounded
    to five decimals is also close to 0.03333), then the fewest decimals."""
    rate = round(1 / period)
    if rate >= 1 and abs(1 / rate - period) <= _SNAP_TOLERANCE * period:
        yield 1 / rate
    for decimals in range(7):
        candidate = round(period, decimals)
        if candidate > 0 and abs(candidate - period) <= _SNAP_TOLERANCE * period:
            yield candidate


class _Held:
    """Batches slices as they are validated, except for one-sample traces with a time column, which
    have no period of their own: those are held back and batched last, with the most common period
    of all the other traces (a one-sample trace's verdicts do not depend on it), or 1."""

    __slots__ = ("known", "layouts", "values")

    def __init__(self) -> None:
        self.known: list[FloatArray] = []  # the periods of the other traces, slice by slice
        self.values: list[dict[str, FloatArray]] = []
        self.layouts: list[_Layout] = []

    def batches(self, values: Mapping[str, FloatArray], layout: _Layout, periods: FloatArray) -> list[Batch]:
        if not math.isnan(periods.min()):  # no unknown period
            self.known.append(periods)
            return _assemble(values, layout, periods)
        unknown = np.isnan(periods)
        held, rest = np.flatnonzero(unknown), np.flatnonzero(~unknown)
        self.known.append(periods[rest])
        self.values.append({signal: column[layout.starts[held]] for signal, column in values.items()})
        self.layouts.append(_Layout(np.arange(len(held), dtype=np.int64), layout.lengths[held],
                                    layout.rows[held], layout.names))
        return _assemble(values, _Layout(layout.starts[rest], layout.lengths[rest], layout.rows[rest],
                                         layout.names), periods[rest])

    def rest(self) -> list[Batch]:
        if not self.layouts:
            return []
        # Counted in the traces' order, so that a tie goes to the period seen first.
        counts = Counter(np.concatenate(self.known).tolist())
        period = counts.most_common(1)[0][0] if counts else 1.0
        count = sum(len(layout.rows) for layout in self.layouts)
        values = {signal: np.concatenate([v[signal] for v in self.values]) for signal in self.values[0]}
        layout = _Layout(np.arange(count, dtype=np.int64), np.ones(count, dtype=np.int64),
                         np.concatenate([layout.rows for layout in self.layouts]), self.layouts[0].names)
        return _assemble(values, layout, np.full(count, period))


def _distinct(values: FloatArray) -> tuple[FloatArray, npt.NDArray[np.intp]]:
    """``np.unique(values, return_inverse=True)``, without its sort in the usual case of one value."""
    if values.size and values.min() == values.max():
        return values[:1], np.zeros(len(values), dtype=np.intp)
    distinct, inverse = np.unique(values, return_inverse=True)
    return distinct, inverse


def _assemble(values: Mapping[str, FloatArray], layout: _Layout, periods: FloatArray) -> list[Batch]:
    """Validated flat columns as padded batches of one period each: traces sorted by length, each
    batch's widest trace at most twice as long as its shortest, so that padding at most doubles the
    work. Padding repeats each trace's last sample."""
    lengths = layout.lengths
    count = len(lengths)
    if not count:
        return []
    width = int(lengths.max())
    if int(lengths.min()) == width and periods.min() == periods.max() \
            and all(v.size == count * width for v in values.values()):
        # The usual case: traces of one length and period laid out one after another, so the flat
        # columns are the batch.
        return [Batch({signal: v.reshape(count, width) for signal, v in values.items()}, lengths, layout.rows,
                      float(periods[0]), _Picked(layout.names, layout.rows))]
    batches: list[Batch] = []
    distinct, inverse = _distinct(periods)
    for k, period in enumerate(distinct.tolist()):
        members = np.arange(count) if len(distinct) == 1 else np.flatnonzero(inverse == k)
        members = members[np.argsort(lengths[members], kind="stable")]
        sorted_lengths = lengths[members]
        lo = 0
        while lo < len(members):
            hi = int(np.searchsorted(sorted_lengths, 2 * sorted_lengths[lo], side="right"))
            group = members[lo:hi]
            width = int(sorted_lengths[hi - 1])
            # Each row's samples, its last one repeated up to the width.
            take = layout.starts[group][:, None] + np.minimum(np.arange(width), lengths[group][:, None] - 1)
            block = {signal: v[take] for signal, v in values.items()}
            rows = layout.rows[group]
            batches.append(Batch(block, lengths[group], rows, float(period), _Picked(layout.names, rows)))
            lo = hi
    return batches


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
