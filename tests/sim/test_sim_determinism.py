"""Same conditions and seed, same trajectory bit for bit: in another process, in any order."""

from __future__ import annotations

from sim_cases import MLPPolicy, arrays, assert_identical, prior

from sim import Episode, make_expert, rollout, rollout_batch
from sim.parallel import process_pool

_DRAWN, _SEEDS = prior(6, seed=21)


def _episodes(order: list[int]) -> list[Episode]:
    out: dict[int, Episode] = {}
    for i in order:
        expert = ("autopilot", "student")[i % 2]
        out[i] = rollout(
            make_expert(expert), _DRAWN[i], seed=_SEEDS[i], action_noise=0.1 if i % 3 == 0 else None
        )
    batch = rollout_batch(MLPPolicy(), [_DRAWN[i] for i in order], seeds=[_SEEDS[i] for i in order])
    return [out[i] for i in range(len(order))] + [batch[order.index(i)] for i in range(len(order))]


def _fingerprint(order: list[int]) -> list[dict[str, bytes]]:
    return [arrays(e) for e in _episodes(order)]


def test_same_process_any_order() -> None:
    forward = _episodes(list(range(6)))
    backward = _episodes(list(range(5, -1, -1)))
    for a, b in zip(forward, backward, strict=True):
        assert_identical(a, b)


def test_other_processes_reproduce_every_array() -> None:
    # Spawned workers start from a fresh interpreter: nothing carries over from this one.
    here = _fingerprint(list(range(6)))
    with process_pool(2) as pool:
        there = list(pool.map(_fingerprint, [[3, 1, 5, 0, 2, 4], list(range(5, -1, -1))]))
    assert there == [here, here]
