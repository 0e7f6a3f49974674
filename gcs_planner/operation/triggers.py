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

def silence_limit_wall_s(lost_after_s: float, *, clock_rate: float = 1.0, min_wall_s: float = 2.5) -> float:
    """The heartbeat silence (wall seconds) after which a flying UAV is lost.

    ``lost_after_s`` counts the vehicle's seconds (the flight's time, as the rest of the operation
    does): where the vehicle's clock runs ``clock_rate`` times faster than the wall's (an emulator's
    speed-up) the limit is that much shorter in wall time — but never under ``min_wall_s`` (nor
    ``lost_after_s`` itself, if smaller), because heartbeats come at a wall rate (MAVLink's 1 Hz) and
    a limit inside their period would call every gap between two of them a loss. A clock running
    slower than the wall (a starved emulator, a real vehicle's jitter) never lengthens it: a real
    link is lost after ``lost_after_s`` of silence, as the option says.
    """
    rate = clock_rate if math.isfinite(clock_rate) and clock_rate > 1.0 else 1.0
    return max(lost_after_s / rate, min(min_wall_s, lost_after_s))


def uav_lost_reason(uav: UavState, *, lost_after_s: float, clock_rate: float = 1.0, min_wall_s: float = 2.5) -> str | None:
    """Why a flying UAV counts as lost (None: it does not): silent link or a mode it took by itself.

    The silence limit is :func:`silence_limit_wall_s` (``lost_after_s`` of the vehicle's clock).
    """
    if uav.phase != UavPhase.FLYING:
        return None
    limit_s = silence_limit_wall_s(lost_after_s, clock_rate=clock_rate, min_wall_s=min_wall_s)
    if uav.heartbeat_age_s > limit_s:
        if math.isinf(uav.heartbeat_age_s):
            return f"no heartbeat ever (limit {lost_after_s:g} s)"
        rate = max(clock_rate, 1.0) if math.isfinite(clock_rate) else 1.0
        flown = f", {uav.heartbeat_age_s * rate:.1f} s of flight at {rate:.1f}× wall" if rate > 1.0 else ""
        return f"no heartbeat for {uav.heartbeat_age_s:.1f} s{flown} (limit {lost_after_s:g} s of flight, {limit_s:.1f} s wall)"
    if uav.mode in FAILSAFE_MODES:
        return f"failsafe: the vehicle switched to {uav.mode} by itself"
    return None
