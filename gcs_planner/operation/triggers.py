"""Why an operation replans: each trigger carries its kind and a reason a person can act on."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any

from gcs_planner.operation.state import UavPhase, UavState


class TriggerKind(StrEnum):
    """What departed from the plan and so asks for a replan."""

    UAV_LOST = "UAV_LOST"  # no heartbeat, a failsafe mode, or a refused command
    DELIVERY_MISSED = "DELIVERY_MISSED"  # released farther than ε from the site: the site goes back to the pool
    SITE_ADDED = "SITE_ADDED"
    SITE_CANCELLED = "SITE_CANCELLED"
    SITE_VALUE_CHANGED = "SITE_VALUE_CHANGED"
    WIND_CHANGED = "WIND_CHANGED"  # the operator gave a new disturbance description
    WIND_ESTIMATE = "WIND_ESTIMATE"  # the vehicles' wind estimate lies outside the planned set (gcs_planner.wind.WindWatch)
    UPLOAD_REFUSED = "UPLOAD_REFUSED"  # a vehicle kept its old mission: plan the others around it
    OPERATOR = "OPERATOR"  # asked for a replan
    IMPROVE = "IMPROVE"  # after a quick repair: the search may find a clearly better plan


@dataclass(frozen=True)
class Trigger:
    """One reason to replan.

    Attributes
    ----------
    kind : TriggerKind
        What happened; ``reason`` says it in words.
    time_s : float
        Operation time (s) at which it happened.
    uav_id, site_id : str or None
        The UAV and the site it concerns, where it concerns one.
    detail : dict or None
        What the trigger rests on, where there is more than the reason: for ``WIND_ESTIMATE`` the
        wind check's verdict (status, reasons, the estimate, the set it was held against).
    """

    kind: TriggerKind
    reason: str
    time_s: float  # operation time
    uav_id: str | None = None
    site_id: str | None = None
    detail: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "kind": self.kind.value}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Trigger:
        return cls(TriggerKind(d["kind"]), str(d["reason"]), float(d["time_s"]), d.get("uav_id"), d.get("site_id"),
                   d.get("detail"))


# Modes an autopilot enters by itself when something failed (GCS or battery failsafe, geofence).
FAILSAFE_MODES = frozenset({"RTL", "LAND", "LOITER"})

def uav_lost_reason(uav: UavState, *, lost_after_s: float) -> str | None:
    """Why a flying UAV counts as lost (None: it does not): silent link or a mode it took by itself."""
    if uav.phase != UavPhase.FLYING:
        return None
    if uav.heartbeat_age_s > lost_after_s:
        age = "ever" if math.isinf(uav.heartbeat_age_s) else f"{uav.heartbeat_age_s:.1f} s"
        return f"no heartbeat for {age} (limit {lost_after_s:g} s)"
    if uav.mode in FAILSAFE_MODES:
        return f"failsafe: the vehicle switched to {uav.mode} by itself"
    return None
