"""The online and torch back ends through the public API: ``Spec.online``, ``Monitor.online``,
``Monitor.torch`` and ``Spec.torch`` agree with the offline monitors of the same spec."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sgda_spec
from sgda_spec import Status

ROOT = Path(__file__).resolve().parents[2]
INTERSECTION = ROOT / "specs" / "intersection.spec"
PERIOD = 0.05  # the simulator's 20 Hz

# Bounds in seconds at 20 Hz: a 1 s future window over a 0.5 s one, a 0.25 s past window, an until.
TIMED = """
signal gap: float
signal speed: float
signal brake: float
property keeps_moving: always[0:1] ((gap < 1) implies eventually[0:0.5] (speed > 0.5))
property gentle: historically[0:0.25] (brake < 0.5)
property clears: (speed > 0.2) until[0.1:0.6] (gap > 2)
"""


@pytest.fixture(scope="module")
def intersection() -> sgda_spec.Spec:
    return sgda_spec.load_spec(INTERSECTION)


@pytest.fixture(scope="module")
def timed() -> sgda_spec.Spec:
    return sgda_spec.parse_spec(TIMED, source="timed.spec")


def episode(rng: np.random.Generator, length: int) -> dict[str, np.ndarray]:
    """``length`` samples at 20 Hz; at least 2 for the timed spec, since a one-sample time column
    tells no period and the offline monitor would compile for period 1."""
    return {"time": np.arange(length) * PERIOD,
            "gap": 2.0 + np.cumsum(rng.normal(0.0, 0.4, length)),
            "speed": np.abs(1.0 + np.cumsum(rng.normal(0.0, 0.2, length))),
            "brake": rng.uniform(0.0, 0.6, length)}


def stream(monitor: sgda_spec.OnlineMonitor, trace: dict[str, np.ndarray]) -> list[tuple[float, float, bool]]:
    """Every sample the monitor decides, from its updates and its finish."""
    decided = []
    for k, t in enumerate(trace["time"].tolist()):
        sample = monitor.update(t, **{name: float(trace[name][k]) for name in monitor.signals})
        if sample is not None:
            decided.append(sample)
    return decided + monitor.finish()


def test_backend_names_are_public() -> None:
    for name in ("OnlineMonitor", "PartitionOnlineMonitor", "PartitionVerdict", "Verdict", "Status"):
        assert name in sgda_spec.__all__
    assert not any("torch" in name.lower() for name in sgda_spec.__all__)


def test_the_spec_online_monitor_decides_the_cell_at_contact(intersection: sgda_spec.Spec) -> None:
    live = intersection.online(period=PERIOD)
    assert isinstance(live, sgda_spec.PartitionOnlineMonitor)
    assert live.names == tuple(p.name for p in intersection.properties)
    assert live.signals == intersection.required_signals
    gap = [3.0, 2.0, 1.0, 0.4, -0.1, 0.5]  # contact at sample 4
    for k, g in enumerate(gap[:4]):
        verdict = live.update(k * PERIOD, gap=g, speed=2.0, brake=0.1, throttle=0.3)  # extra keys ignored
        assert verdict["avoid_collisions"].status is Status.OPEN
        assert verdict.cell is None and verdict.possible(0b111)
    verdict = live.update(4 * PERIOD, gap=gap[4], speed=2.0, brake=0.1)
    collision = verdict["avoid_collisions"]
    assert collision.status is Status.VIOLATED and collision.holds is False
    assert collision.lower <= -0.1 <= collision.upper <= -0.1  # the robustness can only fall further
    assert not verdict.possible(0b111) and verdict.possible(0b110)
    assert verdict["do_not_halt"].status is Status.OPEN and verdict.cell is None


def test_the_cell_is_decided_once_every_property_is(intersection: sgda_spec.Spec) -> None:
    live = intersection.online(period=PERIOD)
    live.update(0.0, gap=1.0, speed=2.0, brake=0.9)  # hard braking: do_not_abruptly_brake fails
    live.update(PERIOD, gap=-0.5, speed=1.0, brake=0.9)  # contact
    verdict = live.update(2 * PERIOD, gap=-0.5, speed=0.0, brake=0.9)  # halted: all three fail now
    assert verdict.decided and verdict.cell == 0
    assert [v.status for v in verdict.verdicts] == [Status.VIOLATED] * 3


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), length=st.integers(1, 60))
def test_the_spec_online_monitor_ends_with_the_offline_verdicts(intersection: sgda_spec.Spec, seed: int,
                                                                 length: int) -> None:
    trace = episode(np.random.default_rng(seed), length)
    live = intersection.online(period=PERIOD)
    for k, t in enumerate(trace["time"].tolist()):
        live.update(t, **{name: float(trace[name][k]) for name in live.signals})
    final = live.finish()
    offline = intersection.evaluate(trace)
    assert final.decided and final.cell == int(offline.cells[0])
    assert [v.lower for v in final.verdicts] == offline.robustness[0].tolist()
    assert [v.upper for v in final.verdicts] == offline.robustness[0].tolist()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), length=st.integers(2, 80))
def test_a_monitor_streamed_equals_its_offline_signal(timed: sgda_spec.Spec, seed: int, length: int) -> None:
    trace = episode(np.random.default_rng(seed), length)
    for prop in timed.properties:
        monitor = timed.monitor(prop.name)
        online = monitor.online(period=PERIOD)
        assert online.delay == monitor.program(period=PERIOD).future_horizon()
        decided = stream(online, trace)
        assert [t for t, _, _ in decided] == trace["time"].tolist()
        # Bit for bit, infinities included (assert_array_equal treats equal infinities as equal).
        np.testing.assert_array_equal([r for _, r, _ in decided], monitor.robustness(trace))
        np.testing.assert_array_equal([s for _, _, s in decided], monitor.satisfied(trace))
        assert online.verdict.lower == online.verdict.upper == monitor.robustness(trace)[0]


def test_online_delays_are_in_samples_of_the_period(timed: sgda_spec.Spec) -> None:
    assert timed.online(period=PERIOD).delays == (30, 0, 12)
    assert timed.monitor("keeps_moving").online(period=0.1).delay == 15
    with pytest.raises(sgda_spec.SpecValueError, match=r"not a multiple of the sampling period 0\.3"):
        timed.online(period=0.3)


def test_an_unbounded_monitor_reports_through_its_verdict(intersection: sgda_spec.Spec) -> None:
    monitor = intersection.monitor("do_not_halt")
    online = monitor.online(period=PERIOD)
    assert online.delay is None
    trace = episode(np.random.default_rng(7), 40)
    assert stream(online, trace) == []
    assert online.verdict.lower == online.verdict.upper == monitor.robustness(trace)[0]


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), length=st.integers(2, 80))
def test_the_torch_monitor_equals_the_offline_one_in_float64(timed: sgda_spec.Spec, seed: int,
                                                             length: int) -> None:
    torch = pytest.importorskip("torch")
    trace = episode(np.random.default_rng(seed), length)
    tensors = {name: torch.tensor(trace[name], dtype=torch.float64) for name in ("gap", "speed", "brake")}
    for prop in timed.properties:
        monitor = timed.monitor(prop.name)
        exact = monitor.torch(period=PERIOD)
        np.testing.assert_array_equal(exact.robustness(tensors).numpy(), monitor.robustness(trace))
        np.testing.assert_array_equal(exact.satisfied(tensors).numpy(), monitor.satisfied(trace))


def test_the_torch_monitor_takes_padded_batches_and_a_temperature(timed: sgda_spec.Spec) -> None:
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(3)
    lengths = [50, 23]
    traces = [episode(rng, n) for n in lengths]
    columns = {name: torch.zeros((2, 50), dtype=torch.float64) for name in ("gap", "speed", "brake")}
    for k, trace in enumerate(traces):
        for name, column in columns.items():
            column[k, : lengths[k]] = torch.from_numpy(trace[name])
    monitor = timed.monitor("keeps_moving")
    robustness = monitor.torch(period=PERIOD).robustness(columns, torch.tensor(lengths))
    for k, trace in enumerate(traces):
        np.testing.assert_array_equal(robustness[k, : lengths[k]].numpy(), monitor.robustness(trace))
    smooth = monitor.torch(period=PERIOD, temperature=0.01)
    gap = columns["gap"].clone().requires_grad_(True)
    soft = smooth.robustness({**columns, "gap": gap}, torch.tensor(lengths))
    soft[:, 0].sum().backward()
    assert gap.grad is not None and torch.isfinite(gap.grad).all() and gap.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="temperature must be positive"):
        monitor.torch(period=PERIOD, temperature=-1.0)


def padded(traces: list[dict[str, np.ndarray]], names: tuple[str, ...]) -> dict[str, Any]:
    import torch

    width = max(len(t[names[0]]) for t in traces)
    columns = {name: torch.zeros((len(traces), width), dtype=torch.float64) for name in names}
    for k, trace in enumerate(traces):
        for name, column in columns.items():
            column[k, : len(trace[name])] = torch.from_numpy(trace[name])
    return columns


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_spec_torch_monitor_gives_the_offline_verdicts_cells_and_cell_robustness(
    intersection: sgda_spec.Spec, seed: int
) -> None:
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(seed)
    lengths = rng.integers(2, 60, size=6).tolist()
    traces = [episode(rng, n) for n in lengths]
    offline = intersection.evaluate(traces)
    live = intersection.torch(period=PERIOD)
    columns = padded(traces, intersection.required_signals)
    robustness, satisfied = live.evaluate(columns, torch.tensor(lengths))
    np.testing.assert_array_equal(robustness.numpy(), offline.robustness)
    np.testing.assert_array_equal(satisfied.numpy(), offline.satisfied)
    np.testing.assert_array_equal(live.cells(columns, torch.tensor(lengths)).numpy(), offline.cells)
    for cell in intersection.partition:
        np.testing.assert_array_equal(
            live.cell_robustness(columns, cell.index, torch.tensor(lengths)).numpy(),
            intersection.partition.cell_robustness(offline.robustness, cell),
        )
    one = {name: torch.from_numpy(traces[0][name]) for name in intersection.required_signals}
    assert live.robustness(one).shape == (len(intersection.properties),)
    assert int(live.cells(one)) == offline.cells[0]


def test_smooth_cell_robustness_reaches_every_property_and_keeps_the_cells(
    intersection: sgda_spec.Spec,
) -> None:
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(7)
    traces = [episode(rng, 40) for _ in range(4)]
    columns = padded(traces, intersection.required_signals)
    exact = intersection.torch(period=PERIOD)
    smooth = intersection.torch(period=PERIOD, temperature=1e-3)
    inputs = {name: column.clone().requires_grad_(True) for name, column in columns.items()}
    # A cell that no trace is in and that needs every property's robustness to move: the target of
    # a falsifier that looks for collisions with hard braking but no halt.
    target = 0b010
    soft = smooth.cell_robustness(inputs, target)
    soft.sum().backward()
    for name, column in inputs.items():
        assert column.grad is not None and torch.isfinite(column.grad).all(), name
    assert sum(float(column.grad.abs().sum()) > 0 for column in inputs.values()) >= 2
    hard = exact.cell_robustness(columns, target)
    assert torch.allclose(soft.detach(), hard, atol=0.05)
    assert torch.equal(smooth.cells(columns), exact.cells(columns))


def test_the_spec_torch_monitor_refuses_bad_cells_and_handles_no_properties(
    intersection: sgda_spec.Spec,
) -> None:
    torch = pytest.importorskip("torch")
    columns = padded([episode(np.random.default_rng(1), 10)], intersection.required_signals)
    live = intersection.torch(period=PERIOD)
    with pytest.raises(IndexError, match=r"cell 8 out of range for 3 formulas \(8 cells\)"):
        live.cell_robustness(columns, 8)
    with pytest.raises(ValueError, match="temperature must be positive"):
        intersection.torch(temperature=0.0)
    empty = sgda_spec.parse_spec("signal x: float\n").torch()
    x = {"x": torch.zeros((3, 5), dtype=torch.float64)}
    assert empty.robustness(x).shape == (3, 0)
    assert empty.cells(x).tolist() == [0, 0, 0]
    assert empty.cell_robustness(x, 0).tolist() == [float("inf")] * 3


def test_online_monitors_do_not_import_torch() -> None:
    code = ("import sys, sgda_spec; spec = sgda_spec.load_spec(sys.argv[1]); spec.online(); "
            "spec.monitor('avoid_collisions').online(); assert 'torch' not in sys.modules, 'torch imported'")
    subprocess.run([sys.executable, "-c", code, str(INTERSECTION)], check=True)
