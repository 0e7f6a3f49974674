"""The operation's event log: one record per thing that happened, in order, each with its reason."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class EventKind(StrEnum):
    """The kinds of entry in an operation's event log."""

    STARTED = "STARTED"  # missions uploaded, verified and started
    ATTACHED = "ATTACHED"  # reattached to its vehicles (after a service restart)
    DELIVERY = "DELIVERY"  # a release, with its position and miss
    TRIGGER = "TRIGGER"  # something that asks for a replan, with its reason
    REPLAN = "REPLAN"  # a new plan: reason, latency, makespan before/after, sequences
    INFEASIBLE = "INFEASIBLE"  # no admissible plan: the vehicles keep their missions (reason)
    UPLOAD = "UPLOAD"  # one vehicle's in-flight mission replacement and its result
    UAV_LOST = "UAV_LOST"
    UAV_DONE = "UAV_DONE"
    ABORTED = "ABORTED"  # every UAV sent home by the operator
    FINISHED = "FINISHED"  # no UAV flying any more
    ERROR = "ERROR"  # something broke (the operation carries on where it can)


@dataclass(frozen=True)
class OperationEvent:
    """One entry of an operation's event log.

    Attributes
    ----------
    seq : int
        Its place in the log, from 0.
    kind : EventKind
        What it records; ``message`` says it in words, ``data`` holds its figures.
    time_s : float
        Operation time (s): the vehicles' clock since the operation began, 0 before.
    wall_time : float
        When it was logged (s since the Unix epoch).
    """

    seq: int
    kind: EventKind
    time_s: float  # operation time (vehicle clock since the operation began; 0 before)
    message: str
    data: dict[str, Any] = field(default_factory=dict)
    wall_time: float = field(default_factory=time.time)

    def to_dict(self) -> dict[str, Any]:
        return {
            "seq": self.seq,
            "kind": self.kind.value,
            "time_s": self.time_s,
            "message": self.message,
            "data": self.data,
            "wall_time": self.wall_time,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> OperationEvent:
        return cls(int(d["seq"]), EventKind(d["kind"]), float(d["time_s"]), str(d["message"]), dict(d.get("data", {})),
                   float(d.get("wall_time", 0.0)))
