"""Methods are registered objects: the paper's four are in the registry with their labels and costs,
and a new method is one file plus one registration (through the registry API, or an entry point of
another installed package) and runs in an experiment like the built-in ones. The feasibility-aware
variant and the ablations of SGDA differ from SGDA in the part they change only."""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sgda_spec.sgda import METHODS, PAPER_METHODS, ExperimentConfig, Method, PluginError, Registry, store, toy
from sgda_spec.sgda._seeds import generator
from sgda_spec.sgda.dagger import CellGate, calibrated_margins, nearest_cells, typical_cell
from sgda_spec.sgda.environment import Expert, Shadowed, rollouts
from sgda_spec.sgda.learner import BCConfig
from sgda_spec.sgda.methods import (
    Choice,
    DAggerOptions,
    Demonstrated,
    FeasibilityOptions,
    GateOptions,
    Previous,
    Reference,
    Round,
    streams_of,
)
from sgda_spec.sgda.options import declared, make
from sgda_spec.sgda.outcomes import classify
from sgda_spec.sgda.progress import SILENT
from sgda_spec.sgda.runner import run_experiment
from sgda_spec.sgda.sampling import Pool, SamplingConfig
from sgda_spec.sgda.selection import ec_select, uniform_select

SITE = Path(__file__).parent / "plugin_site"
SELECTED = 3


def tiny() -> ExperimentConfig:
    """A tiny run of the plugin's method alone (a configuration names registered methods only)."""
    return ExperimentConfig(
        methods=("failures-first",), seeds=(0,), initial_episodes=8, rounds=2, samples=6, selected=SELECTED,
        test_episodes=12, test_min_per_cell=0, test_max_draws=12, test_chunk=12,
        learner=BCConfig(hidden=(8,), epochs=2, batch_size=64),
    )  # fmt: skip


@pytest.fixture
def plugin_site(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The directory of an installed package that declares a method in ``sgda_spec.methods``."""
    monkeypatch.syspath_prepend(str(SITE))
    METHODS.refresh()
    yield
    METHODS.unregister("failures-first")
    sys.modules.pop("sgda_dummy_plugin", None)
    METHODS.refresh()


def test_the_papers_methods_are_registered_objects() -> None:
    assert METHODS.names()[:4] == PAPER_METHODS
    labels = [METHODS.get(name).label for name in PAPER_METHODS]
    assert labels == ["SGDA", "Ind. Props", "Single-Spec", "Uniform"]
    assert all(isinstance(METHODS.get(name), Method) for name in PAPER_METHODS)
    # Scheduling: the costliest arm starts first.
    costs = [METHODS.get(name).cost for name in ("sgda", "single-spec", "ind-props", "uniform")]
    assert costs == sorted(costs, reverse=True)


def test_unknown_and_duplicate_names_are_refused() -> None:
    with pytest.raises(PluginError, match="unknown method 'safe-dagger'; known: sgda, ind-props"):
        METHODS.get("safe-dagger")
    with pytest.raises(PluginError, match="already registered"):
        METHODS.register("sgda", METHODS.get("uniform"))


def test_a_broken_entry_point_is_reported_when_asked_for(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    info = tmp_path / "broken-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[test.group]\nbad = no_such_module:THING\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registry: Registry[object] = Registry("thing", "test.group")
    assert registry.names() == ("bad",)  # listed without loading it
    with pytest.raises(PluginError, match="thing 'bad' could not be loaded from no_such_module:THING"):
        registry.get("bad")
    assert list(registry) == []  # what loads


def test_a_method_of_another_package_runs_in_an_experiment(plugin_site: None, tmp_path: Path) -> None:
    assert "failures-first" in METHODS
    # In a worker process too: the method travels with its job, the worker needs no registry.
    results = run_experiment(toy.problem(), tiny(), tmp_path, workers=1, progress=False)
    assert results.methods["failures-first"].label == "Failures first"
    assert results.methods["failures-first"].expert_queries == {"0": 8 + 2 * 3}
    state = json.loads((tmp_path / "seed0" / "failures-first" / "round1" / "state.json").read_text())
    cells = np.array([entry["cell"] for entry in state["pool"]])
    chosen = cells[state["selected"]]
    satisfied = len(results.cells) - 1
    # Failures first: no sample where every property holds is chosen while another one is left.
    assert np.sum(chosen != satisfied) == min(SELECTED, int(np.sum(cells != satisfied)))


def test_a_method_registered_in_code_runs_too(tmp_path: Path) -> None:
    sys.path.insert(0, str(SITE))
    try:
        from sgda_dummy_plugin import FAILURES_FIRST

        METHODS.register("failures-first", FAILURES_FIRST)
        results = run_experiment(toy.problem(), tiny(), tmp_path, workers=0, progress=False)
    finally:
        METHODS.unregister("failures-first")
        sys.path.remove(str(SITE))
    assert set(results.methods) == {"initial", "failures-first"}
    assert "Failures first" in str(results)


def test_a_plugin_methods_own_option_is_in_help_and_in_its_rounds(
    plugin_site: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sgda_spec.sgda import cli

    assert cli.main(["--problem", "toy", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "options of Failures first: --failures-first-share X share of the m selections made" in text
    assert "(1; read by Failures first)" in text
    argv = ["--problem", "toy", "--methods", "failures-first", "--no-progress", "--workers", "0",
            "--initial", "8", "--rounds", "1", "--samples", "6", "--selected", str(SELECTED),
            "--test-episodes", "12", "--test-min-per-cell", "0", "--test-max-draws", "12", "--epochs", "2",
            "--hidden", "8"]  # fmt: skip
    assert cli.main([*argv, "--failures-first-share", "2", "--run-dir", str(tmp_path / "bad")]) == 2
    assert "failures first share must lie in [0, 1], got 2.0" in capsys.readouterr().err
    assert cli.main([*argv, "--failures-first-share", "0", "--run-dir", str(tmp_path / "run")]) == 0
    # Share 0: the pool's first m, not failures first; the option is the run's, as a method's option.
    state = json.loads((tmp_path / "run" / "seed0" / "failures-first" / "round0" / "state.json").read_text())
    assert state["selected"] == list(range(SELECTED))
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["config"]["sampling"]["failures_first_share"] == 0.0


# The feasibility-aware variant and the ablations of SGDA ------------------------------------------


def gap_keeper(observations: np.ndarray) -> np.ndarray:
    """A fixed learner for the toy: throttle with room ahead, brake in proportion as the gap closes
    (it reaches several cells, so the guided samplers have members to compare)."""
    gap = observations[:, 0]
    brake = np.clip((12.0 - gap) / 8.0, 0.0, 1.0)
    return np.stack([np.where(brake > 0, 0.0, 0.6), brake], axis=1)


def toy_round(name: str, sampling: SamplingConfig, previous: Previous | None = None, index: int = 0,
              **options: Any) -> Round:
    """A round of method ``name`` on the toy, with its own options (the method's ``Options``) ``options``."""
    problem = toy.problem()
    own = declared(METHODS.get(name))
    return Round(
        method=name, seed=3, index=index, environment=problem.environment(), spec=problem.specification(),
        policy=gap_keeper, samples=12, selected=4, sampling=sampling, previous=previous,
        reporter=SILENT, streams=streams_of(METHODS.get(name)),
        options=None if own is None else make(own, options),
    )  # fmt: skip


def pool_of(name: str, sampling: SamplingConfig, previous: Previous | None = None) -> tuple[Pool, Choice]:
    method = METHODS.get(name)
    round = toy_round(name, sampling, previous)
    pool = method.pool(round)
    return pool, method.select(round, pool)


def same(a: tuple[Pool, Choice], b: tuple[Pool, Choice]) -> bool:
    def key(pool: Pool, choice: Choice) -> str:
        samples = [(s.conditions, s.seed, s.cell, s.origin, s.path.tolist()) for s in pool.samples]
        return json.dumps(
            [samples, pool.attempts, choice.conditions, choice.seeds, np.asarray(choice.index).tolist()]
        )

    return key(*a) == key(*b)


FAST = SamplingConfig(sampler="ce")  # cross-entropy: fast, and blind to the bonus at these sizes
PREVIOUS = Previous(np.array([0, 6, 6, 2]), np.array([6, 6, 6, 6]))


def test_the_variant_and_the_ablations_are_registered_beside_the_papers_methods() -> None:
    extra = ("sgda-feasible", "sgda-no-bonus", "sgda-uniform-select")
    assert METHODS.names()[4:7] == extra
    assert PAPER_METHODS == ("sgda", "ind-props", "single-spec", "uniform")  # the default stays the paper's
    assert all(streams_of(METHODS.get(name)) == "sgda" for name in extra)
    assert [streams_of(METHODS.get(name)) for name in PAPER_METHODS] == list(PAPER_METHODS)
    assert declared(METHODS.get("sgda-feasible")) is FeasibilityOptions
    assert declared(METHODS.get("sgda")) is None


def test_sgda_without_bonus_is_sgda_with_exploration_0() -> None:
    # Bayesian optimisation with a large bonus: in this round the bonus moves a proposal.
    sampling = SamplingConfig(exploration=5.0)
    ablated = pool_of("sgda-no-bonus", sampling, PREVIOUS)
    assert same(ablated, pool_of("sgda", dataclasses.replace(sampling, exploration=0.0), PREVIOUS))
    assert not same(ablated, pool_of("sgda", sampling, PREVIOUS))


def test_uniform_selection_selects_from_sgdas_pool_bit_for_bit() -> None:
    ablated, paper = pool_of("sgda-uniform-select", FAST, PREVIOUS), pool_of("sgda", FAST, PREVIOUS)
    assert same((ablated[0], paper[1]), paper)  # the pool
    round = toy_round("sgda-uniform-select", FAST, PREVIOUS)
    cells = np.array([s.cell for s in ablated[0].samples])
    assert np.array_equal(ablated[1].index, uniform_select(cells.size, round.selected, round.rng("select")))
    # In the first round EC-Select is uniform as well: the same choice.
    assert same(pool_of("sgda-uniform-select", FAST), pool_of("sgda", FAST))


def test_feasibility_aware_sgda_repeats_itself_from_a_seed() -> None:
    first = pool_of("sgda-feasible", FAST)
    assert same(first, pool_of("sgda-feasible", FAST))
    assert all(s.origin == "prior" or s.origin.startswith("cell:") for s in first[0].samples)


def test_ablations_train_with_sgdas_seeds(tmp_path: Path) -> None:
    config = ExperimentConfig(
        methods=("sgda", "sgda-uniform-select"), seeds=(0,), initial_episodes=8, rounds=1, samples=4,
        selected=2, test_episodes=12, test_min_per_cell=0, test_max_draws=12, test_chunk=12,
        learner=BCConfig(hidden=(8,), epochs=2, batch_size=64), sampling=FAST,
    )  # fmt: skip
    run_experiment(toy.problem(), config, tmp_path, workers=0, progress=False)
    # One round: EC-Select is uniform in it, so the ablation's round is SGDA's, trained model included.
    ours, sgdas = (
        tmp_path / "seed0" / "sgda-uniform-select" / "round0",
        tmp_path / "seed0" / "sgda" / "round0",
    )
    for name in ("model.pt", "data.npz"):
        assert (ours / name).read_bytes() == (sgdas / name).read_bytes()
    state, sgda_state = (json.loads((d / "state.json").read_text()) for d in (ours, sgdas))
    assert state.pop("timings") and sgda_state.pop("timings")
    assert state == sgda_state


def test_the_reference_trains_on_ten_times_the_budget_from_the_prior(tmp_path: Path) -> None:
    reference = METHODS.get("reference-10x")
    assert reference.label == "BC on 10x prior data" and "reference-10x" not in PAPER_METHODS
    config = ExperimentConfig(
        methods=("uniform", "reference-10x"), seeds=(0,), initial_episodes=6, rounds=2, samples=4,
        selected=2, test_episodes=12, test_min_per_cell=0, test_max_draws=12, test_chunk=12,
        learner=BCConfig(hidden=(8,), epochs=2, batch_size=64),
    )  # fmt: skip
    results = run_experiment(toy.problem(), config, tmp_path, workers=0, progress=False)
    budget = 6 + 2 * 2
    assert results.methods["uniform"].expert_queries == {"0": budget}
    assert results.methods["reference-10x"].expert_queries == {"0": 10 * budget}
    # m prior draws in the first round (like Uniform), the rest of 10x the budget in the last one.
    rounds = results.compositions["reference-10x"]["0"]
    assert [sum(r.selected_expert) for r in rounds] == [2, 10 * budget - 6 - 2]
    assert all(r.pool is None and r.selected_learner is None for r in rounds)
    state = json.loads((tmp_path / "seed0" / "reference-10x" / "round1" / "state.json").read_text())
    assert len(set(state["seeds"])) == len(state["seeds"]) == 10 * budget - 8
    assert "BC on 10x prior data" in str(results)


def test_the_reference_needs_the_runs_rounds() -> None:
    with pytest.raises(ValueError, match="needs the run's rounds"):
        METHODS.get("reference-10x").select(toy_round("reference-10x", FAST), None)
    with pytest.raises(ValueError, match="factor of at least 2"):
        Reference(1)


def test_a_prior_strength_out_of_bounds_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sgda_spec.sgda import cli

    for bad in ("0", "20000"):
        argv = ["--problem", "toy", "--methods", "sgda-feasible", "--feasibility-prior", bad]
        assert cli.main([*argv, "--run-dir", str(tmp_path / "run")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("sgda-spec experiment: error: feasibility prior must lie in (0, 10000]")
        assert err.count("\n") == 1
    assert not (tmp_path / "run").exists()


# DAgger, SGDA x DAgger and the gated SGDA: the expert labels the learner's states ------------------


def shown(n: int = 8) -> Demonstrated:
    """What the toy's expert showed in n demonstrations (the initial data set of a run)."""
    env = toy.problem().environment()
    drawn = env.space.sample(np.random.default_rng(9), n)
    outcomes = classify(
        toy.problem().specification(), rollouts(env, Expert.DEMONSTRATION, drawn, list(range(n)))
    )
    return Demonstrated(tuple(drawn), outcomes.cells, outcomes.always)


def dagger_round(name: str, sampling: SamplingConfig, index: int = 0, **options: Any) -> Round:
    return dataclasses.replace(toy_round(name, sampling, index=index, **options), demonstrated=shown())


def test_the_dagger_methods_share_their_parents_streams_and_keep_the_identities_of_runs() -> None:
    assert [streams_of(METHODS.get(n)) for n in ("dagger", "sgda-dagger", "sgda-gated")] == [
        "uniform", "sgda", "sgda"
    ]  # fmt: skip
    # Their options are their own: DAgger's schedule and labels, the gate's quantile and target.
    assert [declared(METHODS.get(n)) for n in ("dagger", "sgda-dagger", "sgda-gated")] == [
        DAggerOptions, DAggerOptions, GateOptions
    ]  # fmt: skip
    assert not hasattr(SamplingConfig(), "gate_quantile")
    new = ("dagger_beta_decay", "dagger_labels", "gate_quantile", "gate_target")
    assert not set(new) & set(ExperimentConfig().to_json()["sampling"])  # type: ignore[arg-type]
    # A run's configuration keeps the options of the methods that run, at other values than their
    # defaults only, where run directories have always had them (with the sampling options).
    options = {"dagger_beta_decay": 0.0, "gate_target": "typical", "gate_quantile": 0.05}
    changed = ExperimentConfig(methods=("dagger", "sgda-gated"), options=options)
    assert set(new) & set(changed.to_json()["sampling"]) == {"dagger_beta_decay", "gate_target"}  # type: ignore[arg-type]
    assert ExperimentConfig.from_json(changed.to_json()) == changed
    assert changed.options_of(METHODS.get("sgda-gated")) == GateOptions(gate_target="typical")
    others = ExperimentConfig(methods=("sgda", "dagger"), options=options)
    assert others.options == {"dagger_beta_decay": 0.0}  # the gate's: of a method that does not run
    assert ExperimentConfig(methods=("sgda",), options=options).to_json() == ExperimentConfig(
        methods=("sgda",)
    ).to_json()
    with pytest.raises(ValueError, match="dagger labels must be one of all, recoverable"):
        make(DAggerOptions, {"dagger_labels": "some"})
    with pytest.raises(ValueError, match=r"dagger beta decay must lie in \[0, 1\)"):
        ExperimentConfig(methods=("dagger",), options={"dagger_beta_decay": 1.0})


def test_dagger_queries_uniforms_conditions_with_the_shadowing_expert() -> None:
    round = dagger_round("dagger", SamplingConfig(), index=1, dagger_beta_decay=0.5)
    choice = METHODS.get("dagger").select(round, None)
    uniform = METHODS.get("uniform").select(dataclasses.replace(round, method="uniform"), None)
    assert (choice.conditions, choice.seeds) == (uniform.conditions, uniform.seeds)
    assert uniform.driver is Expert.DEMONSTRATION
    driver = choice.driver
    assert isinstance(driver, Shadowed) and driver.takeover is None and not driver.recoverable_only
    assert driver.policy is round.policy and driver.beta == 0.25  # beta of round 1: 0.5^2
    assert driver.seed == round.derived_seed("mixture")
    declining = METHODS.get("dagger").select(
        dagger_round("dagger", SamplingConfig(), dagger_labels="recoverable"), None
    )
    assert isinstance(declining.driver, Shadowed) and declining.driver.recoverable_only
    assert declining.driver.beta == 0.5  # the default schedule, round 0
    learner_only = METHODS.get("dagger").select(
        dagger_round("dagger", SamplingConfig(), index=1, dagger_beta_decay=0.0), None
    )
    assert isinstance(learner_only.driver, Shadowed) and learner_only.driver.beta == 0.0


@pytest.mark.parametrize("name", ["sgda-dagger", "sgda-gated"])
def test_sgda_x_dagger_queries_the_conditions_sgda_selects(name: str) -> None:
    round = dagger_round(name, FAST)
    method = METHODS.get(name)
    pool = method.pool(round)
    choice = method.select(round, pool)
    sgda = pool_of("sgda", FAST)
    assert same((pool, dataclasses.replace(choice, driver=Expert.DEMONSTRATION)), sgda)
    known = shown()
    assert choice.expert_cells is not None
    np.testing.assert_array_equal(
        choice.expert_cells, nearest_cells(toy.SPACE, known.conditions, known.cells, choice.conditions)
    )
    driver = choice.driver
    # The gate lets the learner drive until it fires (HG-DAgger), whatever the beta schedule.
    assert isinstance(driver, Shadowed) and driver.beta == (0.5 if name == "sgda-dagger" else 0.0)
    assert (driver.takeover is None) == (name == "sgda-dagger")
    if name == "sgda-gated":
        assert isinstance(driver.takeover, CellGate)
        assert driver.takeover.margins == tuple(calibrated_margins(known.robustness, known.cells, 0.05))
        for conditions, estimate in zip(choice.conditions, choice.expert_cells, strict=True):
            assert driver.takeover.target(conditions) == estimate
        typical = (
            METHODS.get(name)
            .select(dagger_round(name, FAST, gate_target="typical"), pool)
            .driver
        )
        assert isinstance(typical, Shadowed) and isinstance(typical.takeover, CellGate)
        assert {typical.takeover.target(c) for c in choice.conditions} == {typical_cell(known.cells, 3)}


def test_the_dagger_methods_need_what_the_expert_showed() -> None:
    with pytest.raises(ValueError, match="estimates the expert's cells from its demonstrations and got none"):
        METHODS.get("sgda-dagger").select(toy_round("sgda-dagger", FAST), pool_of("sgda", FAST)[0])
    # A run directory written before the demonstrations' robustness was recorded: refused, one line.
    known = dataclasses.replace(shown(), robustness=None)
    round = dataclasses.replace(toy_round("sgda-gated", FAST), demonstrated=known)
    with pytest.raises(ValueError, match="calibrates its gate on the robustness of the expert's episodes"):
        METHODS.get("sgda-gated").select(round, pool_of("sgda", FAST)[0])


def test_the_dagger_methods_spend_m_labelled_episodes_a_round_and_count_the_labelled_steps(
    tmp_path: Path,
) -> None:
    names = ("uniform", "sgda", "dagger", "sgda-dagger", "sgda-gated")
    config = ExperimentConfig(
        methods=names, seeds=(0,), initial_episodes=8, rounds=2, samples=6, selected=SELECTED,
        test_episodes=12, test_min_per_cell=0, test_max_draws=12, test_chunk=12,
        learner=BCConfig(hidden=(8,), epochs=2, batch_size=64), sampling=FAST,
    )  # fmt: skip
    results = run_experiment(toy.problem(), config, tmp_path, workers=0, progress=False)

    def state(method: str, r: int) -> dict[str, Any]:
        return json.loads((tmp_path / "seed0" / method / f"round{r}" / "state.json").read_text())

    def data(method: str, r: int) -> dict[str, np.ndarray]:
        return store.read_arrays(tmp_path / "seed0" / method / f"round{r}" / "data.npz")

    for name in names:
        assert results.methods[name].expert_queries == {"0": 8 + 2 * SELECTED}
        for r in range(2):
            found, arrays = state(name, r), data(name, r)
            assert found["expert_steps"] == arrays["lengths"].sum() == len(arrays["observations"])
            assert len(found["conditions"]) == len(arrays["lengths"]) == SELECTED
            if name in ("uniform", "sgda"):
                assert "beta" not in found and "executed" not in arrays
                assert np.shape(found["expert_robustness"]) == (SELECTED, 3)
                continue
            assert found["beta"] == (0.0 if name == "sgda-gated" else [0.5, 0.25][r])
            assert "expert_robustness" not in found
            # Labelled from the first row (DAgger) or from the takeover on (the gate).
            firsts = found["labelled_from"]
            assert len(firsts) == SELECTED
            assert (name == "sgda-gated") == any(f != 0 for f in firsts)
            acted = found["expert_acted_steps"]
            if name == "sgda-gated":
                assert acted == found["expert_steps"]
            else:  # the mixture: the expert acted at about beta of the labelled steps
                assert 0 < acted < found["expert_steps"]
            assert arrays["expert_acted"].sum() == acted
            assert arrays["executed"].shape == arrays["actions"].shape
    initial = json.loads((tmp_path / "seed0" / "initial" / "state.json").read_text())
    assert np.shape(initial["expert_robustness"]) == (8, 3) and initial["expert_steps"] > 8
    # Where: DAgger shares Uniform's conditions, SGDA x DAgger SGDA's first selection.
    for r in range(2):
        assert state("dagger", r)["conditions"] == state("uniform", r)["conditions"]
    assert state("sgda-dagger", 0)["conditions"] == state("sgda", 0)["conditions"]
    assert state("sgda-gated", 0)["conditions"] == state("sgda", 0)["conditions"]
    # EC-Select of the second round weighs the first round's learner cells against the estimated
    # expert cells (the expert did not drive there).
    first, second = state("sgda-dagger", 0), state("sgda-dagger", 1)
    assert first["estimated_expert_cells"] is not None
    pool_cells = np.array([p["cell"] for p in second["pool"]])
    previous = (np.array(first["estimated_expert_cells"]), np.array(first["learner_cells"]))
    rng = generator(0, "sgda", 1, "select")
    expected = ec_select(pool_cells, SELECTED, rng, previous=previous, n_cells=len(results.cells))
    assert second["selected"] == expected.tolist()


def test_the_dagger_options_are_named_in_help_and_bad_values_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sgda_spec.sgda import cli

    assert cli.main(["--problem", "toy", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--dagger-labels {all,recoverable}" in text and "--gate-target {nearest,typical}" in text
    assert "read by DAgger, SGDA x DAgger, SGDA gated)" in text
    argv = ["--problem", "toy", "--methods", "dagger", "--dagger-beta-decay", "1"]
    assert cli.main([*argv, "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        "sgda-spec experiment: error: dagger beta decay must lie in [0, 1)"
    )
    assert err.count("\n") == 1
    assert not (tmp_path / "run").exists()
