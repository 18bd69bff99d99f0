"""sgda-spec: temporal-logic properties of trajectories, compiled monitors and the weighted semantic
partition used for specification-guided data aggregation.

    spec = sgda_spec.load_spec("specs/intersection.spec", params={"brake_limit": 0.5})
    spec.monitor("avoid_collisions").robustness(trace)    # (T,)
    ev = spec.evaluate(sgda_spec.read_traces("runs/"))    # verdicts at t = 0 and partition cells
    live = spec.online(period=0.05)                       # inside a step loop:
    verdict = live.update(t, gap=gap, speed=speed, brake=brake)  # .cell once every property is decided

``Monitor.torch()`` and ``Spec.torch()`` give the same monitors (and cells) on torch tensors; torch is
imported only then.
"""

from ._rtamt import from_rtamt
from .errors import (
    BadInput,
    SpecError,
    SpecNameError,
    SpecSyntaxError,
    SpecTypeError,
    SpecValueError,
    TraceError,
)
from .monitor.online import OnlineMonitor, PartitionOnlineMonitor, PartitionVerdict, Status, Verdict
from .partition import Cell, CellCount, Coverage, Partition
from .spec import Evaluation, Monitor, Property, Spec, load_spec, parse_spec
from .traces import TraceSet, read_traces

__all__ = [
    "BadInput",
    "Cell",
    "CellCount",
    "Coverage",
    "Evaluation",
    "Monitor",
    "OnlineMonitor",
    "Partition",
    "PartitionOnlineMonitor",
    "PartitionVerdict",
    "Property",
    "Spec",
    "SpecError",
    "SpecNameError",
    "SpecSyntaxError",
    "SpecTypeError",
    "SpecValueError",
    "Status",
    "TraceError",
    "TraceSet",
    "Verdict",
    "from_rtamt",
    "load_spec",
    "parse_spec",
    "read_traces",
]
