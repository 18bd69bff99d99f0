"""The whole suite computes on MKL's AVX2 code path (``MKL_CBWR=AVX2``, what ``sgda-spec experiment``
sets when the variable is unset), unless the environment pins another. MKL reads the variable once per
process, at its first matrix product: without this, the first test to run the command in-process would
decide the path for every later test in the process, and a subprocess run would compare with an
in-process one on another path. The AVX2 path gives the same bits on AVX-512 and AVX2 machines (see
``sgda_spec.sgda.reproducibility``), so the golden results hold on both.
tests/sgda/test_sgda_reproducibility.py runs the command in fresh processes with the variable unset, to
test what users get."""

import os

os.environ.setdefault("MKL_CBWR", "AVX2")
