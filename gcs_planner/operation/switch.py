"""Where a replaced mission takes over: the lead a replan needs and the first item the vehicle flies.

A replan plans each UAV's new route from the state it will be in when the new mission takes effect.
Two things decide whether that works in flight:

- the **lead**: how far ahead of the trigger that start lies. It is learnt in *vehicle* seconds (the
  vehicle's own clock), because the wall time a replan takes says little about how far the vehicle
  flew meanwhile: an emulator at a speed-up, or one starved of CPU by the solve itself, flies a
  different distance per wall second than its average rate. A start the vehicle has not reached yet
  is harmless (it flies its old route on to it); one it has already passed is not: the vehicle is
  then on the old route past the point where the new one turns away, and the turn limit may not bring
  it back onto the new path before its next delivery. So the lead errs long: the largest recent lag
  with a margin.
- the **first item**: found from where the vehicle *is* when the new mission is in place (fresh
  telemetry, not the position seen when the replan began, which is a whole compute time old), matched
  to the new route near its schedule, never past the next delivery still to serve.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_planner.mission import Mission
from gcs_planner.mission._items import CMD_DO_CHANGE_SPEED, CMD_NAV_WAYPOINT
from gcs_planner.operation.state import ActiveRoute
from gcs_planner.trajectory.result import RouteResult

LocalFn = Callable[[float, float], tuple[float, float]]


@dataclass
class LeadModel:
    """The lead of the next replan, learnt from the lags of the replans done.

    A lag is the vehicle time from the trigger (the state the residual was built from) to the new
    mission in effect, measured per switched UAV. ``default_wall_s`` scaled by the vehicle clock's
    rate is the lead before any lag is known.

    Attributes
    ----------
    default_wall_s : float
        Wall seconds from trigger to new mission in effect assumed before any replan was measured (s).
    default_upload_wall_s : float
        The same for the upload and set-current alone (s).
    margin : float
        Factor on the largest recent lag (> 1: err long).
    window : int
        How many recent lags count.
    """

    default_wall_s: float = 2.0
    default_upload_wall_s: float = 0.5
    margin: float = 1.25
    window: int = 5
    lags_vehicle_s: list[float] = field(default_factory=list)
    lags_wall_s: list[float] = field(default_factory=list)
    upload_lags_vehicle_s: list[float] = field(default_factory=list)

    def record(self, lag_vehicle_s: float, lag_wall_s: float, upload_vehicle_s: float = math.nan) -> None:
        """One switch's lag (without any wait for the start), in vehicle and wall seconds, and the upload's part.

        Non-finite values are ignored.
        """
        if math.isfinite(lag_vehicle_s) and math.isfinite(lag_wall_s) and lag_vehicle_s >= 0 and lag_wall_s > 0:
            self.lags_vehicle_s.append(lag_vehicle_s)
            self.lags_wall_s.append(lag_wall_s)
        if math.isfinite(upload_vehicle_s) and upload_vehicle_s >= 0:
            self.upload_lags_vehicle_s.append(upload_vehicle_s)

    def to_dict(self) -> dict[str, list[float]]:
        """The lags learnt so far (for an operation's checkpoint)."""
        return {"lags_vehicle_s": list(self.lags_vehicle_s), "lags_wall_s": list(self.lags_wall_s),
                "upload_lags_vehicle_s": list(self.upload_lags_vehicle_s)}

    def restore(self, d: Mapping[str, Any]) -> None:
        """Take back the lags of :meth:`to_dict` (missing keys: none learnt)."""
        self.lags_vehicle_s = [float(x) for x in d.get("lags_vehicle_s", ())]
        self.lags_wall_s = [float(x) for x in d.get("lags_wall_s", ())]
        self.upload_lags_vehicle_s = [float(x) for x in d.get("upload_lags_vehicle_s", ())]
        if len(self.lags_wall_s) != len(self.lags_vehicle_s):
            self.lags_vehicle_s, self.lags_wall_s = [], []  # a torn record teaches nothing

    def upload_lead_vehicle_s(self, clock_rate: float) -> float:
        """Vehicle seconds from the start of an upload to the new mission in effect (errs long, as the lead)."""
        recent = self.upload_lags_vehicle_s[-self.window:]
        if not recent:
            return self.margin * self.default_upload_wall_s * clock_rate
        return self.margin * max(recent)

    def rate(self, fallback: float) -> float:
        """Vehicle seconds per wall second *during replans* (the median of recent switches), else ``fallback``."""
        if not self.lags_wall_s:
            return fallback
        ratios = sorted(v / w for v, w in zip(self.lags_vehicle_s[-self.window:], self.lags_wall_s[-self.window:], strict=True))
        return ratios[len(ratios) // 2]

    def lead_vehicle_s(self, clock_rate: float, extra_wall_s: float = 0.0) -> float:
        """The lead in vehicle seconds: the largest recent lag × margin, plus ``extra_wall_s`` at the replans' rate.

        ``clock_rate`` (vehicle seconds per wall second, averaged since launch) scales the default
        before any lag is known. The learnt lead never drops below half the default.
        """
        default = self.margin * self.default_wall_s * clock_rate
        base = default if not self.lags_vehicle_s else max(0.5 * default, self.margin * max(self.lags_vehicle_s[-self.window:]))
        return base + extra_wall_s * self.rate(clock_rate)


def item_route_times(mission: Mission, route: RouteResult, local: LocalFn) -> dict[int, float]:
    """Route time of each NAV_WAYPOINT of ``mission`` on ``route``'s trajectory, matched in order.

    The items are sampled from the trajectory in time order, so each is matched to the nearest
    trajectory point not before the previous item's: a route that passes near itself later cannot
    pull an early item onto its later pass.
    """
    tr = route.trajectory
    if tr is None or len(tr.t_s) == 0:
        return {}
    t = np.asarray(tr.t_s, float)
    xs, ys = np.asarray(tr.x_m, float), np.asarray(tr.y_m, float)
    out: dict[int, float] = {}
    lo = 0
    for it in mission.items:
        if it.command != CMD_NAV_WAYPOINT:
            continue
        x, y = local(it.lat_deg, it.lon_deg)
        # the window ahead: the next items are at most a waypoint spacing away along the path
        hi = int(np.searchsorted(t, t[lo] + 60.0, side="right"))
        seg = slice(lo, max(hi, lo + 1))
        j = lo + int(np.argmin(np.hypot(xs[seg] - x, ys[seg] - y)))
        out[it.seq] = float(t[j])
        lo = j
    return out


def first_item(mission: Mission, route: RouteResult, done_sites: Collection[str], vehicle_route_s: float | None,
               local: LocalFn, *, ahead_s: float = 1.0) -> int:
    """The item a replaced mission should fly first.

    Past the deliveries already released (``done_sites``: under the old mission while the new one was
    computed and sent), and past the pass-through waypoints the vehicle has gone by — those whose
    route time is not ``ahead_s`` beyond ``vehicle_route_s``, the vehicle's own position on the new
    route — but never past the next delivery waypoint still to serve, and with the speed commands
    that lead into the chosen item.

    Parameters
    ----------
    mission : Mission
        The new mission.
    route : RouteResult
        The route it was built from (its trajectory maps items to route times).
    done_sites : collection of str
        Sites released since the replan began.
    vehicle_route_s : float or None
        Where the vehicle is on the new route (route seconds; negative: not yet at its start); None: unknown.
    local : callable
        (lat_deg, lon_deg) → local (east_m, north_m).
    ahead_s : float
        How far ahead of the vehicle (route seconds) a waypoint must be to be flown.

    Returns
    -------
    int
        The seq to make current.
    """
    first = 1 if mission.has_home_item else 0
    for note in mission.deliveries:
        if note.site not in done_sites:
            break
        first = note.release_seq + 1
    last = len(mission.items) - 1
    first = min(first, last)
    stop = next((n.seq for n in mission.deliveries if n.site not in done_sites), len(mission.items))
    if vehicle_route_s is None or not math.isfinite(vehicle_route_s):
        return first
    times = item_route_times(mission, route, local)
    chosen = first
    for it in mission.items[first:stop]:
        if it.command != CMD_NAV_WAYPOINT:
            continue
        if times.get(it.seq, math.inf) > vehicle_route_s + ahead_s:
            break
        chosen = it.seq + 1
    chosen = min(chosen, stop)
    while chosen > first and mission.items[chosen - 1].command == CMD_DO_CHANGE_SPEED:
        chosen -= 1
    return min(chosen, last)


def start_and_committed(route: ActiveRoute, open_sites: Sequence[str], lead_s: float, *, clear_s: float = 3.0,
                        after_s: float = 1.0) -> tuple[float, tuple[str, ...]]:
    """Where on its current route a UAV's new route starts, and the sites left to the old mission before it.

    The start lies ``lead_s`` route seconds ahead of the vehicle. A site the old route reaches before
    that, or within ``clear_s`` after it, is *committed*: the old mission serves it (the switch waits
    for its release) and the new route starts ``after_s`` past its arrival. Starting the new route just
    before such a site instead would make the switch race the vehicle to it; a start the vehicle has
    already passed when the new mission arrives leaves it on the old path where the new one turns away.

    Parameters
    ----------
    route : ActiveRoute
        The route the UAV flies now, with its progress (``tau_s``).
    open_sites : sequence of str
        The route's sites still to serve, in route order.
    lead_s : float
        Vehicle seconds from now to the new mission in effect.
    clear_s, after_s : float
        Route seconds: how close after the start a site still counts as committed, and how far past a
        committed site's arrival the start is placed (room to see the release and send the mission).

    Returns
    -------
    tuple of (float, tuple of str)
        The start's route time and the committed sites in order.
    """
    # never past the route's end: a UAV home before the new mission arrives starts from home
    end_s = max(route.tau_s, route.route.total_time_s)
    tau_start = min(route.tau_s + max(0.0, lead_s), end_s)
    committed: list[str] = []
    for site in open_sites:
        arrival = route.arrival_s(site)
        if not arrival <= tau_start + clear_s:
            break
        committed.append(site)
        tau_start = min(max(tau_start, arrival + after_s), end_s)
    return tau_start, tuple(committed)
