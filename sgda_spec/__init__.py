"""sgda-spec: temporal-logic properties of trajectories, compiled monitors and the weighted semantic
partition used for specification-guided data aggregation.

    spec = sgda_spec.load_spec("specs/intersection.spec", params={"brake_limit": 0.5})
    spec.monitor("avoid_collisions").robustness(trace)    # (T,)
    ev = spec.evaluate(sgda_spec.read_traces("runs/"))    # verdicts at t = 0 and partition cells
"""

from .errors import SpecError, SpecNameError, SpecSyntaxError, SpecTypeError, SpecValueError, TraceError
from .partition import Cell, CellCount, Coverage, Partition
from .spec import Evaluation, Monitor, Property, Spec, load_spec, parse_spec
from .traces import TraceSet, read_traces

__all__ = [
    "Cell",
    "CellCount",
    "Coverage",
    "Evaluation",
    "Monitor",
    "Partition",
    "Property",
    "Spec",
    "SpecError",
    "SpecNameError",
    "SpecSyntaxError",
    "SpecTypeError",
    "SpecValueError",
    "TraceError",
    "TraceSet",
    "load_spec",
    "parse_spec",
    "read_traces",
]
