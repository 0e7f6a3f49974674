"""Deliveries measured from a vehicle's telemetry: where it was at each release, how close it came.

A tracker follows one vehicle through one uploaded mission. It is fed the telemetry stream
(positions, MISSION_ITEM_REACHED, STATUSTEXT) and turns it into one delivery per site:

- ``release``: the vehicle reported a payload release for the site's release item; the position is
  the last one reported before it;
- ``reached``: no release report came, but the delivery waypoint was reached; the position is the
  one the vehicle reported with its MISSION_ITEM_REACHED (the last one before it, if none came with it).

Each is judged by :func:`gcs_planner.operation.judge_release`, the rule the live operation uses too:
the reported position against the site's delivery radius ε (not ε − γ: the margin is the planner's
business, landing within ε is the operator's). A miss the vehicle states of itself in the text (the
emulator, like an autopilot, states the one it believes) is kept beside it as ``reported_miss_m``
and never decides.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from gcs_planner.geodesy import geodetic_to_local
from gcs_planner.operation import judge_release

_RELEASE_TEXT = re.compile(r"released\D*?item\s+(?P<seq>\d+)", re.IGNORECASE)
_MISS_TEXT = re.compile(r"miss\s+(?P<miss>[0-9]+(?:\.[0-9]+)?)\s*m", re.IGNORECASE)


@dataclass(frozen=True)
class SiteTarget:
    site: str
    waypoint_seq: int
    release_seq: int
    xy_m: tuple[float, float]  # local east/north about the scenario origin
    epsilon_m: float
    planned_time_s: float | None = None
    margin_m: float | None = None


@dataclass
class DeliveryTracker:
    """Follow one vehicle through one mission; ``on_*`` return the deliveries that became known."""

    uav_id: str
    origin: tuple[float, float, float]  # lat_deg, lon_deg, alt_m of the local frame
    targets: tuple[SiteTarget, ...]
    _last: tuple[float, float, float, float] | None = None  # x, y, lat, lon
    _done: dict[str, dict[str, Any]] = field(default_factory=dict)

    def local_xy_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        e, n = geodetic_to_local(lat_deg, lon_deg, self.origin)
        return float(e), float(n)

    @property
    def deliveries(self) -> list[dict[str, Any]]:
        return list(self._done.values())

    @property
    def complete(self) -> bool:
        return all(t.site in self._done and self._done[t.site]["source"] == "release" for t in self.targets)

    def on_position(self, lat_deg: float, lon_deg: float) -> list[dict[str, Any]]:
        x, y = self.local_xy_m(lat_deg, lon_deg)
        self._last = (x, y, lat_deg, lon_deg)
        return []

    def on_reached(self, seq: int, lat_deg: float = math.nan, lon_deg: float = math.nan) -> list[dict[str, Any]]:
        """A MISSION_ITEM_REACHED, with the position the vehicle reported with it (NaN: the last one known)."""
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            self.on_position(lat_deg, lon_deg)
        if self._last is None:
            return []
        x, y, lat, lon = self._last
        return [self._record(t, "reached", (x, y), (lat, lon), None)
                for t in self.targets if t.waypoint_seq == seq and t.site not in self._done]

    def on_text(self, text: str) -> list[dict[str, Any]]:
        m = _RELEASE_TEXT.search(text)
        if m is None or self._last is None:
            return []
        seq = int(m.group("seq"))
        target = next((t for t in self.targets if t.release_seq == seq), None)
        if target is None:
            return []
        if target.site in self._done and self._done[target.site]["source"] == "release":
            return []  # a repeated STATUSTEXT
        x, y, lat, lon = self._last
        miss = _MISS_TEXT.search(text)
        return [self._record(target, "release", (x, y), (lat, lon), float(miss.group("miss")) if miss else None)]

    def _record(
        self,
        t: SiteTarget,
        source: str,
        xy_m: tuple[float, float],
        lat_lon_deg: tuple[float, float],
        reported_miss_m: float | None,
    ) -> dict[str, Any]:
        j = judge_release(t.xy_m, xy_m, t.epsilon_m, reported_miss_m=reported_miss_m)
        rec = {
            "uav_id": self.uav_id,
            "site_id": t.site,
            "source": source,
            "planned_time_s": t.planned_time_s,
            "margin_m": t.margin_m,
            "radius_m": t.epsilon_m,
            "x_m": xy_m[0],
            "y_m": xy_m[1],
            "lat_deg": lat_lon_deg[0],
            "lon_deg": lat_lon_deg[1],
            "position_miss_m": j.miss_m,
            "reported_miss_m": j.reported_miss_m,
            "miss_distance_m": j.miss_m,  # what is judged: the reported position's
            "within_radius": j.within_eps,
        }
        self._done[t.site] = rec
        return rec


def targets_for(plan: Any, mission: Any) -> tuple[SiteTarget, ...]:
    """One target per delivery of a UAV's mission, with the plan's arrival time, margin and ε."""
    problem = plan.problem()
    veh = problem.vehicle(mission.vehicle_id)
    arrivals = {a.site: a for a in plan.vehicle(mission.vehicle_id).route.arrivals}
    out = []
    for note in mission.deliveries:
        site = problem.site(note.site)
        arr = arrivals.get(note.site)
        out.append(
            SiteTarget(
                site=note.site,
                waypoint_seq=int(note.seq),
                release_seq=int(note.release_seq),
                xy_m=site.xy_m,
                epsilon_m=veh.delivery_radius_m,
                planned_time_s=arr.time_s if arr else None,
                margin_m=arr.margin_m if arr else None,
            )
        )
    return tuple(out)
