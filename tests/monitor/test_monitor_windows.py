"""The array kernels against naive references: sliding min/max of every width, running min/max both
ways, the bounded until by doubling and the blocked unbounded scan, for floats and bools."""

from __future__ import annotations

import math
from unittest import mock

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgda_spec.monitor import _windows

REDUCE = {"min": np.minimum, "max": np.maximum}


@st.composite
def rows(draw: st.DrawFn, *, min_columns: int = 1, max_columns: int = 40,
         dtype: type = np.float64) -> np.ndarray:
    """A (n, m) array with many ties: small integers, infinities, or bools."""
    shape = (draw(st.integers(1, 3)), draw(st.integers(min_columns, max_columns)))
    if dtype is np.bool_:
        return draw(hnp.arrays(np.bool_, shape))
    return draw(hnp.arrays(np.float64, shape, elements=st.sampled_from([-2.0, -1.0, 0.0, 1.0, 2.0, math.inf,
                                                                        -math.inf])))


def naive_until(lo: np.ndarray, hi: np.ndarray, steps: int) -> np.ndarray:
    """max over d < steps of min(lo[t + d], hi[t .. t + d - 1])."""
    n, m = lo.shape
    bottom = np.zeros((), dtype=lo.dtype) if lo.dtype == np.bool_ else -math.inf
    out = np.full((n, m - steps + 1), bottom, dtype=lo.dtype)
    for t in range(m - steps + 1):
        for d in range(steps):
            reach = hi[:, t:t + d].min(axis=1, initial=True if lo.dtype == np.bool_ else math.inf)
            out[:, t] = np.maximum(out[:, t], np.minimum(lo[:, t + d], reach))
    return out


def clamps(right: np.ndarray, left: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The until steps as clamps: to [right, max(right, left)]."""
    return right, np.maximum(right, left)


@pytest.mark.parametrize("dtype", [np.float64, np.bool_])
@pytest.mark.parametrize("kind", ["min", "max"])
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_sliding_matches_a_naive_window(kind: str, dtype: type, data: st.DataObject) -> None:
    x = data.draw(rows(dtype=dtype))
    width = data.draw(st.integers(1, x.shape[1]))
    expected = np.lib.stride_tricks.sliding_window_view(x, width, axis=1)
    expected = expected.min(axis=2) if kind == "min" else expected.max(axis=2)
    np.testing.assert_array_equal(_windows.sliding(x, width, REDUCE[kind]), expected, strict=True)


@pytest.mark.parametrize("dtype", [np.float64, np.bool_])
@pytest.mark.parametrize("kind", ["min", "max"])
@pytest.mark.parametrize("reverse", [False, True])
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_accumulate_matches_ufunc_accumulate(kind: str, dtype: type, reverse: bool,
                                             data: st.DataObject) -> None:
    x = data.draw(rows(dtype=dtype))
    reduce = REDUCE[kind]
    expected = reduce.accumulate(x[:, ::-1], axis=1)[:, ::-1] if reverse else reduce.accumulate(x, axis=1)
    got = _windows.accumulate(x, reduce, reverse=reverse)
    np.testing.assert_array_equal(got, expected, strict=True)
    assert got.flags.c_contiguous


@pytest.mark.parametrize("dtype", [np.float64, np.bool_])
@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_until_matches_the_definition(dtype: type, data: st.DataObject) -> None:
    right = data.draw(rows(dtype=dtype, max_columns=24))
    left = np.resize(data.draw(rows(dtype=dtype, max_columns=24)), right.shape)
    steps = data.draw(st.integers(1, right.shape[1]))
    lo, hi = clamps(right, left)
    np.testing.assert_array_equal(_windows.until(lo, hi, steps), naive_until(lo, hi, steps), strict=True)


def sequential_until(right: np.ndarray, left: np.ndarray, bottom: object) -> np.ndarray:
    """rtamt's recurrence u[t] = max(right[t], min(left[t], u[t + 1])), one sample at a time."""
    out = np.empty_like(right)
    following = np.full(right.shape[0], bottom, dtype=right.dtype)
    for t in range(right.shape[1] - 1, -1, -1):
        following = np.maximum(right[:, t], np.minimum(left[:, t], following))
        out[:, t] = following
    return out


@pytest.mark.parametrize("dtype", [np.float64, np.bool_])
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_the_blocked_scan_matches_the_recurrence(dtype: type, data: st.DataObject) -> None:
    right = data.draw(rows(dtype=dtype, max_columns=60))
    left = data.draw(rows(dtype=dtype, min_columns=right.shape[1], max_columns=right.shape[1]))
    left = np.resize(left, right.shape)
    bottom = False if dtype is np.bool_ else -math.inf
    # Scan from 2 columns on with blocks of 2 to 5, so that short rows recurse through several levels.
    with mock.patch.object(_windows, "_SCAN_FROM", 2), \
            mock.patch.object(_windows, "_BLOCK", data.draw(st.integers(2, 5))):
        got = _windows.until_to_end(*clamps(right, left), bottom)
    np.testing.assert_array_equal(got, sequential_until(right, left, bottom), strict=True)


def test_the_blocked_scan_on_long_rows() -> None:
    rng = np.random.default_rng(11)
    for length in (2047, 2048, 5001):
        right, left = (rng.integers(-5, 6, (2, length)).astype(float) for _ in range(2))
        got = _windows.until_to_end(*clamps(right, left), -math.inf)
        np.testing.assert_array_equal(got, sequential_until(right, left, -math.inf), strict=True)
        flags = right > 0, left > 0
        np.testing.assert_array_equal(_windows.until_to_end(*clamps(*flags), False),
                                      sequential_until(*flags, False), strict=True)
