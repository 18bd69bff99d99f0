"""Which bits the toy golden run gets on this machine under each MKL and ATen code-path setting, against
the committed golden results (tests/sgda/golden/toy.json, computed on an Intel CPU on MKL's AVX2 path).

    python benchmarks/cpu_paths.py                       # every setting below, ~1-2 min each
    python benchmarks/cpu_paths.py --settings native AVX2

Each setting runs the golden test's tiny toy experiment in a fresh process with only that setting's
variables set (MKL reads them at its first matrix product), then compares its results with the golden
file by ``reproducibility.differences``: "cells exact" says whether everything but the trained floats
(cells, counts, outcome rates, compositions) is the same, "max rel." is the largest relative difference
of a trained float (DTW, L1), "same bits as" groups the settings whose results are identical, and "MKL
branch" is the branch MKL reports it computed on (``fingerprint()["mkl_branch"]``). Prints a table
and writes ``benchmarks/results/cpu_paths.json`` (with this machine's fingerprint).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "sgda"))

from benchmarks._common import RESULTS  # noqa: E402

VARIABLES = ("MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS", "ATEN_CPU_CAPABILITY", "MKL_DEBUG_CPU_TYPE")
SETTINGS: dict[str, dict[str, str]] = {
    "native": {},
    "AUTO": {"MKL_CBWR": "AUTO"},
    "COMPATIBLE": {"MKL_CBWR": "COMPATIBLE"},
    "SSE4_2": {"MKL_CBWR": "SSE4_2"},
    "AVX": {"MKL_CBWR": "AVX"},
    "AVX2": {"MKL_CBWR": "AVX2"},  # what the suite and `sgda-spec experiment` set
    "AVX2+ENABLE=SSE4_2": {"MKL_CBWR": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
    "AVX2+ENABLE=AVX": {"MKL_CBWR": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX"},
    "AVX2+ENABLE=AVX2": {"MKL_CBWR": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "AVX2+ATEN=default": {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "default"},
    "AVX2+ATEN=avx2": {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2"},
    "COMPATIBLE+ATEN=default": {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default"},
    "AVX2+DEBUG_CPU_TYPE=5": {"MKL_CBWR": "AVX2", "MKL_DEBUG_CPU_TYPE": "5"},
}


def run_one(out: Path) -> None:
    """The golden toy run in this process, its results in ``out``, its fingerprint beside them."""
    import test_sgda_golden as golden

    from sgda_spec.sgda import CallbackReporter, toy
    from sgda_spec.sgda.reproducibility import fingerprint
    from sgda_spec.sgda.runner import run_experiment

    run_experiment(toy.problem(), golden.TOY, out, workers=0, reporter=CallbackReporter(lambda _: None))
    (out / "fingerprint.json").write_text(json.dumps(fingerprint()))


def measure(name: str, environment: dict[str, str], scratch: Path) -> dict[str, Any]:
    import test_sgda_golden as golden

    from sgda_spec.sgda.layout import RunLayout
    from sgda_spec.sgda.reproducibility import differences

    out = scratch / name
    env = {k: v for k, v in os.environ.items() if k not in VARIABLES} | environment
    env["OPENBLAS_NUM_THREADS"] = "1"
    done = subprocess.run(
        [sys.executable, __file__, "--one", str(out)], env=env, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        return {"setting": name, "environment": environment, "error": done.stderr.strip().splitlines()[-1]}
    found = golden.comparable(json.loads((RunLayout(out).report / RunLayout.RESULTS).read_text()))
    expected = golden.comparable(json.loads((golden.GOLDEN / "toy.json").read_text()))
    found_differences = differences(expected, found)
    trained = [d.relative for d in found_differences if d.relative is not None]
    return {
        "setting": name,
        "environment": environment,
        "mkl_branch": json.loads((out / "fingerprint.json").read_text())["mkl_branch"],
        "cells_exact": all(d.relative is not None for d in found_differences),
        "trained_values_differing": len(trained),
        "max_relative_difference": max(trained, default=0.0),
        "accepted": all(d.tolerated for d in found_differences),
        "results": found,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=list(SETTINGS))
    parser.add_argument("--one", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        run_one(args.one)
        return
    from sgda_spec.sgda.reproducibility import fingerprint

    with tempfile.TemporaryDirectory() as scratch:
        rows = []
        for name in args.settings:
            rows.append(measure(name, SETTINGS[name], Path(scratch)))
            print(f"{name}: done", file=sys.stderr, flush=True)
    groups: list[dict[str, Any]] = []
    print("| Setting | MKL branch | cells exact | trained floats differing | max rel. | same bits as |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        if "error" in row:
            print(f"| {row['setting']} | error: {row['error']} | | | | |")
            continue
        same = next((g["setting"] for g in groups if g["results"] == row["results"]), None)
        if same is None:
            groups.append(row)
        print(
            f"| {row['setting']} | {row['mkl_branch']} | {'yes' if row['cells_exact'] else 'NO'} | "
            f"{row['trained_values_differing']} | {row['max_relative_difference']:.1e} | {same or '-'} |"
        )
    RESULTS.mkdir(parents=True, exist_ok=True)
    for row in rows:
        row.pop("results", None)
    found = {"fingerprint": fingerprint(), "rows": rows}
    (RESULTS / "cpu_paths.json").write_text(json.dumps(found, indent=1))


if __name__ == "__main__":
    main()
