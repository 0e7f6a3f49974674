"""Reattaching a restored operation to its vehicles: what each one flies now, read from the vehicle.

The vehicle is the truth of what it flies: its HEARTBEAT (mode, armed), MISSION_CURRENT (the item
it flies to, and whether its mission is complete) and the mission it holds, downloaded and compared
item by item with the one the operation last gave it. Nothing is uploaded, armed or restarted.
Releases made while nobody listened show only in the mission's progress: a delivery waypoint behind
the current item was completed, and its payload released, at a place the ground station never saw.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from typing import Any

from gcs_planner.errors import GcsPlannerError
from gcs_planner.link import VehicleMonitor, read_mission
from gcs_planner.link._monitor import MISSION_STATE_COMPLETE
from gcs_planner.mission import DeliveryNote, Mission, first_mismatch


@dataclass(frozen=True)
class VehicleFound:
    """What one vehicle showed when the operation reattached to it.

    Attributes
    ----------
    uav_id : str
        The plan's UAV.
    reached : bool
        Whether it answered (a HEARTBEAT) within the bound.
    reason : str
        Why it cannot be followed on (unreachable, its mission unreadable or not the stored one); "" when it can.
    mode, armed : str, bool
        From its HEARTBEAT.
    mission_current : int
        The item it flies to (MISSION_CURRENT), -1 when none came.
    mission_complete : bool
        Its MISSION_CURRENT said the mission is complete.
    mission_items : int or None
        How many items the mission it holds has (None: not read).
    mismatch : str or None
        The first difference between the stored mission and the one it holds (None: the same).
    matched : str
        Which stored mission it holds: "current", "switching" (the one being uploaded when the
        service stopped) or "" (neither).
    """

    uav_id: str
    reached: bool
    reason: str = ""
    mode: str = ""
    armed: bool = False
    mission_current: int = -1
    mission_complete: bool = False
    mission_items: int | None = None
    mismatch: str | None = None
    matched: str = ""

    @property
    def followable(self) -> bool:
        """Reached and flying a mission the operation knows."""
        return self.reached and bool(self.matched)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def read_vehicle(
    uav_id: str,
    monitor: VehicleMonitor,
    stored: Mission | None,
    switching: Mission | None,
    *,
    backend: str,
    signing_key: bytes | None,
    timeout_s: float,
    settle_s: float = 3.0,
) -> VehicleFound:
    """Read a connected vehicle's state and mission and compare it with what the operation stored.

    Parameters
    ----------
    uav_id : str
        The plan's UAV.
    monitor : VehicleMonitor
        Started (its first HEARTBEAT came).
    stored, switching : Mission or None
        The mission the operation last put on the vehicle, and the one it was replacing it with when
        the service stopped (the upload may or may not have finished).
    backend, signing_key : str, bytes or None
        How to download the mission.
    timeout_s : float
        The download's bound (s).
    settle_s : float
        How long to wait for the first MISSION_CURRENT (s; streamed at about 1 Hz).

    Returns
    -------
    VehicleFound
        What it showed; ``reason`` says why it cannot be followed on, if it cannot.
    """
    deadline = time.monotonic() + settle_s
    while monitor.state().mission_current < 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    s = monitor.state()
    base = VehicleFound(uav_id, True, mode=monitor.mode_name(), armed=s.armed, mission_current=s.mission_current,
                        mission_complete=s.mission_state == MISSION_STATE_COMPLETE)
    try:
        held = read_mission(monitor.connection, monitor.system_id, backend=backend,  # type: ignore[arg-type]
                            signing_key=signing_key, timeout_s=timeout_s, heartbeat_timeout_s=timeout_s)
    except GcsPlannerError as exc:
        return replace(base, reason=f"its mission could not be read: {exc}")
    base = replace(base, mission_items=len(held.items))
    mismatch = "the operation stored no mission for it" if stored is None else _mismatch(stored, held)
    if mismatch is None:
        return replace(base, matched="current")
    if switching is not None and _mismatch(switching, held) is None:
        return replace(base, mismatch=mismatch, matched="switching")
    return replace(base, mismatch=mismatch, reason=f"it holds another mission than the operation gave it ({mismatch})")


def _mismatch(mission: Mission, held: Mission) -> str | None:
    return first_mismatch(list(mission.items), list(held.items), home_at_seq0=mission.has_home_item)


def released_while_away(mission: Mission, done: set[str], found: VehicleFound) -> list[DeliveryNote]:
    """The deliveries of ``mission`` its progress shows were made, that the operation has not recorded.

    A delivery waypoint before the current item was completed, and the release command right
    after it runs at once; a complete mission made them all.

    Parameters
    ----------
    mission : Mission
        The mission the vehicle holds (the stored one it matched).
    done : set of str
        The sites of its route already recorded (released, hit or miss).
    found : VehicleFound
        Its MISSION_CURRENT and whether the mission is complete.

    Returns
    -------
    list of DeliveryNote
        In mission order.
    """
    out = []
    for note in mission.deliveries:
        if note.site in done:
            continue
        if found.mission_complete or 0 <= note.seq < found.mission_current:
            out.append(note)
    return out
