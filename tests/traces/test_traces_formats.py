"""Every format gives the same traces, hence the same cells, as CSV and NPZ files of the same
episodes; and each way a format can go wrong has its one-line error."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import warnings
from collections.abc import Iterator
from importlib.metadata import EntryPoint
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sgda_spec import load_spec, read_traces
from sgda_spec.cli import main
from sgda_spec.errors import TraceError
from sgda_spec.spec import Evaluation, Spec
from sgda_spec.traces import Reader, TraceSet
from sgda_spec.traces import _read as read_module

pd = pytest.importorskip("pandas")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
feather = pytest.importorskip("pyarrow.feather")
h5py = pytest.importorskip("h5py")

SPEC = """\
signal x: float
signal n: int
signal b: bool
property low: always (x > -1)
property counted: eventually[0:0.2] (n >= 2)
property flagged: eventually b
"""
LENGTHS = (7, 5, 9, 4)


@pytest.fixture
def spec(tmp_path: Path) -> Spec:
    path = tmp_path / "s.spec"
    path.write_text(SPEC)
    return load_spec(path)


def episodes() -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(7)
    found = []
    for length in LENGTHS:
        observations = rng.normal(size=(length, 3))
        found.append({"time": np.arange(length) * 0.05, "x": observations[:, 1],
                      "n": rng.integers(0, 4, length), "b": rng.random(length) > 0.7,
                      "observations": observations})
    return found


def table() -> dict[str, np.ndarray]:
    """The episodes as one table, rows grouped by an ``episode`` column (labels not in order)."""
    eps = episodes()
    labels = [10, 3, 7, 1]
    columns = {"episode": np.concatenate([np.full(len(e["x"]), label) for e, label in zip(eps, labels,
                                                                                         strict=True)])}
    for key in ("time", "x", "n", "b", "observations"):
        columns[key] = np.concatenate([e[key] for e in eps])
    return columns


def same(a: Evaluation, b: Evaluation) -> None:
    assert a.cells.tolist() == b.cells.tolist()
    np.testing.assert_array_equal(a.robustness, b.robustness)
    np.testing.assert_array_equal(a.periods, b.periods)


@pytest.fixture
def reference(spec: Spec, tmp_path: Path) -> Evaluation:
    """The cells from one CSV file per episode, checked against one NPZ file per episode."""
    csv_dir, npz_dir = tmp_path / "csv", tmp_path / "npz"
    csv_dir.mkdir()
    npz_dir.mkdir()
    for k, e in enumerate(episodes()):
        rows = "\n".join(f"{t!r},{x!r},{n},{int(b)}" for t, x, n, b in zip(
            e["time"].tolist(), e["x"].tolist(), e["n"].tolist(), e["b"].tolist(), strict=True))
        (csv_dir / f"ep{k}.csv").write_text("time,x,n,b\n" + rows + "\n")
        np.savez(npz_dir / f"ep{k}.npz", **e)  # type: ignore[arg-type]
    from_csv = spec.evaluate(read_traces(csv_dir))
    same(from_csv, spec.evaluate(read_traces(npz_dir)))
    return from_csv


def frame() -> Any:
    columns = table()
    observations = columns.pop("observations")
    data = pd.DataFrame(columns)
    data["observations"] = list(observations)
    return data


def arrow_table() -> Any:
    columns = table()
    observations = columns.pop("observations")
    flat = pa.array(observations.reshape(-1))
    return pa.table({**columns, "observations": pa.FixedSizeListArray.from_arrays(flat, 3)})


def write_hdf5(path: Path) -> None:
    with h5py.File(path, "w") as handle:
        for key, value in table().items():
            handle[key] = value


def write_hdf5_groups(path: Path) -> None:
    with h5py.File(path, "w") as handle:
        for k, e in enumerate(episodes()):
            for key, value in e.items():
                handle[f"runs/ep{k}/{key}"] = value


WRITERS = {
    "parquet": lambda path: pq.write_table(arrow_table(), path),
    "feather": lambda path: feather.write_feather(arrow_table(), path),
    "arrow": lambda path: feather.write_feather(arrow_table(), path),
    "h5": write_hdf5,
    "hdf5": write_hdf5_groups,
}


@pytest.mark.parametrize("suffix", sorted(WRITERS))
def test_files_of_every_format_give_the_cells_of_csv_and_npz(spec: Spec, reference: Evaluation,
                                                             tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"episodes.{suffix}"
    WRITERS[suffix](path)
    traces = read_traces(path)
    assert len(traces) == len(LENGTHS)
    same(spec.evaluate(traces), reference)


def test_tables_in_memory_give_the_same_cells(spec: Spec, reference: Evaluation) -> None:
    for value in (frame(), arrow_table()):
        same(spec.evaluate(value), reference)  # spec.evaluate takes them as they are
        same(spec.evaluate(read_traces(value)), reference)


def test_episodes_keep_their_first_appearance_order_and_are_named(tmp_path: Path) -> None:
    path = tmp_path / "t.parquet"
    pq.write_table(arrow_table(), path)
    assert read_traces(path).names == tuple(f"{path}[episode={label}]" for label in (10, 3, 7, 1))
    # Interleaved rows are gathered per episode, in table order.
    data = pd.DataFrame({"episode": [1, 2, 1, 2, 1], "x": [0.0, 10.0, 1.0, 11.0, 2.0]})
    traces = read_traces(data)
    assert [t["x"].tolist() for t in traces] == [[0.0, 1.0, 2.0], [10.0, 11.0]]


def test_another_episode_column(spec: Spec, reference: Evaluation, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    data = frame().rename(columns={"episode": "run"})
    same(spec.evaluate(read_traces(data, episode_column="run")), reference)
    assert len(read_traces(data)) == 1  # without it: one long trace
    path = tmp_path / "t.parquet"
    data.drop(columns="observations").to_parquet(path)
    assert main(["check", spec.source, str(path), "--episode-column", "run", "--json"]) == 0
    assert '"count": 4' in capsys.readouterr().out


def test_signals_from_array_columns(spec: Spec, reference: Evaluation, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    mapping = {"x": "observations:1"}
    for value in (frame().drop(columns="x"), arrow_table().drop_columns(["x"])):
        same(spec.evaluate(read_traces(value, mapping=mapping)), reference)
    npz_dir = tmp_path / "obs"
    npz_dir.mkdir()
    for k, e in enumerate(episodes()):
        np.savez(npz_dir / f"ep{k}.npz", **{key: v for key, v in e.items() if key != "x"})  # type: ignore[arg-type]
    same(spec.evaluate(read_traces(npz_dir, mapping=mapping, signals=spec.required_signals)), reference)
    assert main(["check", spec.source, str(npz_dir), "--signal", "x=observations:1", "--json"]) == 0
    assert '"count": 4' in capsys.readouterr().out


@pytest.mark.parametrize(("mapping", "message"), [
    ({"x": "observation:1"}, "signal 'x': no column or key 'observation' (source 'observation:1')\n"
                             "  hint: did you mean 'observations'?"),
    ({"x": "observations:3"},
     "signal 'x': index 3 is out of range for observations of shape (7, 3) (source 'observations:3')"),
    ({"x": "observations:1:0"},
     "signal 'x': observations:1 has shape (7,): no axis to index with 0 (source 'observations:1:0')"),
    ({"x": "observations:a"},
     "signal 'x': observations is an array, not a mapping: cannot take key 'a' (source 'observations:a')"),
])
def test_bad_signal_sources(tmp_path: Path, mapping: dict[str, str], message: str) -> None:
    path = tmp_path / "ep.npz"
    np.savez(path, **episodes()[0])  # type: ignore[arg-type]
    with pytest.raises(TraceError) as excinfo:
        read_traces(path, mapping=mapping)
    assert str(excinfo.value) == f"{path}: {message}"


@pytest.mark.parametrize("option", ["x", "=observations:1", "x=", "x=observations:", "x=a::1"])
def test_bad_signal_options_are_usage_errors(spec: Spec, option: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", spec.source, "--signal", option]) == 2
    assert "--signal" in capsys.readouterr().err


def test_a_missing_column_is_named(spec: Spec, tmp_path: Path) -> None:
    path = tmp_path / "t.parquet"
    frame().drop(columns=["n", "observations"]).to_parquet(path)
    with pytest.raises(TraceError, match=r"\[episode=10\]: signal 'n': missing signal"):
        spec.evaluate(read_traces(path, signals=spec.required_signals))


@pytest.mark.parametrize(("module", "suffix", "extra"), [
    ("pyarrow", "parquet", "formats"), ("pyarrow", "feather", "formats"), ("h5py", "h5", "formats")])
def test_a_missing_extra_is_one_line_naming_it(spec: Spec, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str], module: str, suffix: str,
                                               extra: str) -> None:
    path = tmp_path / f"t.{suffix}"
    WRITERS[suffix](path)
    for name in [m for m in sys.modules if m == module or m.startswith(f"{module}.")]:
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError
    with pytest.raises(TraceError) as excinfo:
        read_traces(path)
    assert f"pip install 'sgda-spec[{extra}]'" in str(excinfo.value)
    assert main(["check", spec.source, str(path)]) == 2
    err = capsys.readouterr().err
    assert f"needs {module}, which is not installed" in err and "Traceback" not in err


def test_damaged_table_files_are_trace_errors(spec: Spec, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    for suffix in ("parquet", "feather", "h5"):
        path = tmp_path / f"t.{suffix}"
        WRITERS[suffix](path)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
        assert main(["check", spec.source, str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(str(path)) and "internal error" not in err


def test_directories_are_searched_recursively_in_sorted_order(tmp_path: Path) -> None:
    e = episodes()[0]
    for relative in ("b/2.npz", "a/z/1.csv", "a/3.npz", "c.npz", "a/z/0.npz"):
        path = tmp_path / "data" / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".csv":
            path.write_text("x\n1\n")
        else:
            np.savez(path, **e)  # type: ignore[arg-type]
    root = tmp_path / "data"
    assert read_traces(root).names == tuple(
        str(root / r) for r in ("a/3.npz", "a/z/0.npz", "a/z/1.csv", "b/2.npz", "c.npz"))
    assert read_traces(root, recursive=False).names == (str(root / "c.npz"),)
    (root / "c.npz").unlink()
    with pytest.raises(TraceError, match="not searched recursively"):
        read_traces(root, recursive=False)


def test_a_symlinked_directory_loop_is_not_followed(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    np.savez(tmp_path / "d" / "ep.npz", **episodes()[0])  # type: ignore[arg-type]
    (tmp_path / "d" / "loop").symlink_to(tmp_path / "d")
    assert len(read_traces(tmp_path / "d")) == 1


def test_an_sgda_aggregated_data_file_is_explained_or_read_with_names(spec: Spec, reference: Evaluation,
                                                                      tmp_path: Path) -> None:
    eps = episodes()
    path = tmp_path / "round1" / "data.npz"
    path.parent.mkdir()
    np.savez(path, lengths=np.array([len(e["x"]) for e in eps]),
             observations=np.concatenate([e["observations"] for e in eps]),
             actions=np.zeros((sum(LENGTHS), 2)))
    with pytest.raises(TraceError) as excinfo:
        read_traces(path)
    assert "aggregated data set (4 episodes of actions, observations laid end to end" in str(excinfo.value)
    assert "pass the episode files instead" in str(excinfo.value)
    traces = read_traces(path, mapping={"x": "observations:1", "n": "observations:0", "b": "observations:2"})
    assert [len(t["x"]) for t in traces] == list(LENGTHS)
    assert traces[2]["x"].tolist() == eps[2]["x"].tolist()


class Trajectory:
    """Shaped like imitation.data.types.TrajectoryWithRew, without importing imitation."""

    def __init__(self, obs: np.ndarray, acts: np.ndarray, infos: list[dict[str, Any]] | None) -> None:
        self.obs, self.acts, self.infos, self.terminal = obs, acts, infos, True
        self.rews = np.zeros(len(acts))


def test_imitation_trajectories(spec: Spec, reference: Evaluation) -> None:
    # infos entries are signals of their own; here, as a recording wrapper would, with one info per
    # observation (imitation's own have one per action: a spec mixing both is a ragged trace).
    trajectories = [Trajectory(e["observations"], np.zeros((len(e["x"]) - 1, 2)),
                               [{"n": int(n), "b": bool(b), "time": float(time)}
                                for n, b, time in zip(e["n"], e["b"], e["time"], strict=True)])
                    for e in episodes()]
    traces = read_traces(trajectories, mapping={"x": "obs:1"})
    assert traces.names == tuple(f"Trajectory {k}" for k in range(4))
    same(spec.evaluate(traces), reference)
    with pytest.raises(TraceError, match="ragged trace"):
        spec.evaluate(read_traces(trajectories[0], mapping={"x": "acts:0"}))


@pytest.fixture
def minari_dataset(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """A small dataset made with minari's API, whose infos hold nested dicts as the gym wrapper's do."""
    minari = pytest.importorskip("minari")
    gymnasium = pytest.importorskip("gymnasium")
    from minari.data_collector.episode_buffer import EpisodeBuffer

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    buffers = []
    for k, e in enumerate(episodes()):
        length = len(e["x"])
        buffers.append(EpisodeBuffer(
            id=k, observations=list(e["observations"]), actions=list(np.zeros(length - 1, dtype=np.int64)),
            rewards=list(np.zeros(length - 1)), terminations=[False] * (length - 2) + [True],
            truncations=[False] * (length - 1),
            infos={"gap": list(e["x"]),
                   "spec": {"n": list(e["n"]), "b": list(e["b"]), "time": list(e["time"])}}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # minari warns about the missing env, author, ...
        minari.create_dataset_from_buffers(
            "sgda/toy-v0", buffers, observation_space=gymnasium.spaces.Box(-np.inf, np.inf, (3,)),
            action_space=gymnasium.spaces.Discrete(2), algorithm_name="test")
    yield "sgda/toy-v0"


MINARI_MAPPING = {"x": "infos:gap", "n": "infos:spec:n", "b": "infos:spec:b", "time": "infos:spec:time"}


def test_minari_by_id_by_path_and_as_an_object(spec: Spec, reference: Evaluation, minari_dataset: str,
                                               tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import minari

    path = tmp_path / "minari" / minari_dataset
    by_id = read_traces(minari_dataset, mapping=MINARI_MAPPING)
    assert by_id.names == tuple(f"{minari_dataset}[episode {k}]" for k in range(4))
    same(spec.evaluate(by_id), reference)
    same(spec.evaluate(read_traces(path, mapping=MINARI_MAPPING)), reference)
    same(spec.evaluate(read_traces(path / "data", mapping=MINARI_MAPPING)), reference)
    same(spec.evaluate(read_traces(minari.load_dataset(minari_dataset), mapping=MINARI_MAPPING)), reference)
    # A directory holding datasets finds them; the CLI names signals with --signal.
    options = [f"--signal={k}={v}" for k, v in MINARI_MAPPING.items()]
    assert main(["check", spec.source, minari_dataset, *options, "--json"]) == 0
    assert '"count": 4' in capsys.readouterr().out
    assert main(["check", spec.source, str(tmp_path / "minari"), *options, "--json"]) == 0
    assert '"count": 4' in capsys.readouterr().out


def test_minari_infos_entries_are_signals_of_their_own(minari_dataset: str) -> None:
    (first, *_) = read_traces(minari_dataset)
    assert first["gap"].tolist() == episodes()[0]["x"].tolist()
    assert first["observations"].shape == (7, 3) and first["actions"].shape == (6,)


def test_an_unknown_dataset_id_is_no_such_file(spec: Spec, minari_dataset: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    assert main(["check", spec.source, "sgda/other-v0"]) == 2
    assert capsys.readouterr().err == (
        "sgda/other-v0: no such file or directory\n"
        f"  hint: no Minari dataset sgda/other-v0 in the local Minari data directory {tmp_path / 'minari'} "
        "(MINARI_DATASETS_PATH): set MINARI_DATASETS_PATH to the directory that holds it, or give the "
        "dataset's directory\n")
    monkeypatch.delenv("MINARI_DATASETS_PATH")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert main(["check", spec.source, "sgda/other-v0"]) == 2
    assert (f"in the local Minari data directory {tmp_path / '.minari' / 'datasets'} (the default, as "
            "MINARI_DATASETS_PATH is not set)") in capsys.readouterr().err
    assert main(["check", spec.source, "no/such/file.csv"]) == 2  # no id: no word of Minari
    assert capsys.readouterr().err == "no/such/file.csv: no such file or directory\n"


def test_a_dataset_on_disk_needs_only_its_storage_format(minari_dataset: str,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # Read by the HDF5 reader, not by minari (which opens the files itself, unchecked).
    monkeypatch.setitem(sys.modules, "minari", None)
    assert len(read_traces(minari_dataset)) == 4
    monkeypatch.setitem(sys.modules, "h5py", None)
    with pytest.raises(TraceError, match=r"(?s)datasets in HDF5 storage needs h5py.*'sgda-spec\[formats\]'"):
        read_traces(minari_dataset)


def test_a_plugin_reader_through_the_entry_point_group(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    plugin = Reader("lines", lambda path, name, options: [(name, {"x": np.loadtxt(path, ndmin=1)})],
                    suffixes=(".lines",))
    module = type(sys)("fake_plugin")
    module.READER = plugin  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "fake_plugin", module)
    entries = [EntryPoint("lines", "fake_plugin:READER", read_module.PLUGIN_GROUP),
               EntryPoint("broken", "no_such_module:READER", read_module.PLUGIN_GROUP)]
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group: entries if group == read_module.PLUGIN_GROUP else [])
    read_module.registry.cache_clear()
    try:
        (tmp_path / "t.lines").write_text("1\n2\n3\n")
        traces = read_traces(tmp_path / "t.lines")
        assert isinstance(traces, TraceSet) and traces[0]["x"].tolist() == [1.0, 2.0, 3.0]
        (tmp_path / "t.other").write_text("")
        with pytest.raises(TraceError, match="reader plugin 'broken' failed to load: ModuleNotFoundError"):
            read_traces(tmp_path / "t.other")
    finally:
        read_module.registry.cache_clear()


def test_the_core_import_loads_no_format_library() -> None:
    code = ("import sys, sgda_spec; sgda_spec.read_traces; "
            "print(sorted(m for m in ('pandas', 'pyarrow', 'h5py', 'minari') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_format_dependencies_are_optional_extras_included_in_test() -> None:
    import tomllib

    project = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    assert {d.split(">")[0] for d in extras["formats"]} == {"pandas", "pyarrow", "h5py"}
    assert [d.split(">")[0] for d in extras["minari"]] == ["minari"]
    test_extras = next(d for d in extras["test"] if d.startswith("sgda-spec["))
    assert {"formats", "minari"} <= set(test_extras.removeprefix("sgda-spec[").removesuffix("]").split(","))
    assert sorted(d.split(">")[0] for d in project["dependencies"]) == ["lark", "numpy"]


def test_damaged_parquet_metadata_does_not_abort_the_process(spec: Spec, tmp_path: Path) -> None:
    # Found by the fuzz suite: with these bits flipped, pyarrow 26 aborts the whole process when a
    # column chunk's metadata is looked at (a C++ exception through a noexcept path), while reading
    # the data raises cleanly. Run in a child process, so that a regression fails this test only.
    columns = {"episode": np.array([0, 0, 1, 1, 1]), "time": np.array([0, 0.5, 0, 0.5, 1.0]),
               "x": np.array([1.5, 2, -3, 1, 2]), "n": np.array([0, 1, 2, 1, 0]),
               "b": np.array([True, False, True, True, False])}
    path = tmp_path / "damaged.parquet"
    pq.write_table(pa.table(columns), path)
    data = bytearray(path.read_bytes())
    if len(data) != 1557:
        pytest.skip("the flips were found in the bytes pyarrow 26 writes; this version writes others")
    for offset, bits in ((427, 8), (485, 32), (551, 2)):
        data[offset] ^= bits
    path.write_bytes(data)
    done = subprocess.run([sys.executable, "-m", "sgda_spec.cli", "check", spec.source, str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"{path}: cannot read Parquet file: ")


@pytest.mark.parametrize("write", ["zstd feather", "ipc stream"])
def test_arrow_ipc_is_bounded_unpacked_and_reads_both_formats(tmp_path: Path, write: str) -> None:
    path = tmp_path / "t.arrow"
    data = pa.table({"x": np.zeros(200_000), "y": np.ones(200_000)})  # 3.2 MB unpacked
    if write == "zstd feather":
        feather.write_feather(data, path, compression="zstd")
    else:
        options = pa.ipc.IpcWriteOptions(compression="zstd")
        with pa.ipc.new_stream(path, data.schema, options=options) as writer:
            writer.write_table(data, max_chunksize=50_000)
    assert path.stat().st_size < 100_000  # compressed: its size on disk says nothing of its size unpacked
    (trace,) = read_traces(path)
    assert trace["y"].shape == (200_000,)
    with pytest.raises(TraceError, match=r"batches take \d+ bytes unpacked, more than the limit of 3000000"):
        read_traces(path, max_bytes=3_000_000)


def test_episode_labels_that_do_not_compare_are_a_trace_error() -> None:
    data = pd.DataFrame({"episode": ["a", 1, "a"], "x": [1.0, 2.0, 3.0]})
    with pytest.raises(TraceError, match="the 'episode' column mixes values that do not compare"):
        read_traces(data)


@pytest.mark.parametrize("form", ["parquet", "feather", "table", "frame"])
def test_text_columns_read_as_one_object_per_distinct_value(tmp_path: Path, form: str) -> None:
    # Text is read through a dictionary (a Parquet dictionary page of one long string and a million
    # indices would otherwise decode to a million copies), in every chunk layout and with nulls.
    table = pa.Table.from_batches([
        pa.record_batch({"episode": pa.array(["e1", "e1"]), "note": pa.array(["a", None]), "x": [1.0, 2.0]}),
        pa.record_batch({"episode": pa.array(["e2", "e2"]), "note": pa.array(["a", "b"]), "x": [3.0, 4.0]})])
    source: object = table
    if form == "parquet":
        source = tmp_path / "t.parquet"
        pq.write_table(table, source, row_group_size=2)
    elif form == "feather":
        source = tmp_path / "t.feather"
        feather.write_feather(table, source, chunksize=2)
    elif form == "frame":
        source = table.to_pandas()
    traces = read_traces(source)
    assert [name.rsplit("[", 1)[1] for name in traces.names] == ["episode=e1]", "episode=e2]"]
    notes = [[None if v != v else v for v in trace["note"].tolist()] for trace in traces]  # pandas: NaN
    assert notes == [["a", None], ["a", "b"]]
