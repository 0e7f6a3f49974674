"""A cheap, turn-aware estimate of a route's flight time, for ranking candidates (never for the plan).

At 50 m/s and 0.1 rad/s the turn radius v/ω is 500 m, as large as the spacing of the sites, so
straight-line distance misranks orders: the estimate has to trade speed against turning. It models
each leg as a Dubins path (shortest curve with bounded curvature between two headed points) flown at
one of a few candidate airspeeds, with the heading at every site and the airspeed of every leg chosen
by dynamic programming over a grid (headings × speeds), plus the time lost changing speed under the
acceleration limits. Leg tensors are cached per (UAV, from, to), so a route costs a few array minima
per leg once its legs have been seen.

The Dubins word lengths are written here because no maintained library evaluates them vectorised
(the ``dubins`` package on PyPI is scalar and unmaintained since 2018); the formulas are those of
Shkel & Lumelsky (2001).
"""

from __future__ import annotations

import contextlib
import math
import os
import stat
import threading
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from gcs_planner.model import Problem, Vehicle

_TWO_PI = 2.0 * math.pi
# Set once the compiled route DP has run in this process: from then on it costs nothing more, and
# small searches use it too (SurrogateOptions.compiled None)
_COMPILED_READY = threading.Event()
_PREFIX_STATES = 100_000  # DP states kept for route prefixes (RouteEstimator._prefixes, the numpy DP)


def _mod2pi(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    m = np.asarray(a - _TWO_PI * np.floor(a * (1.0 / _TWO_PI)))  # np.mod is several times slower on large arrays
    # Round-off just below 2π would add a full spurious loop to a word (e.g. an exact quarter circle).
    m[m > _TWO_PI - 1e-9] = 0.0  # in place: np.where cost as much as the rest of the function
    return m


def dubins_length(
    x0: np.ndarray, y0: np.ndarray, h0: np.ndarray, x1: np.ndarray, y1: np.ndarray, h1: np.ndarray, radius_m: np.ndarray
) -> np.ndarray:
    """Shortest bounded-curvature path length between headed points (arrays broadcast together).

    Parameters
    ----------
    x0, y0, h0 : ndarray
        Start positions (m, local east/north) and headings (rad from east, counter-clockwise).
    x1, y1, h1 : ndarray
        End positions (m) and headings (rad).
    radius_m : ndarray
        Minimum turn radius (m).

    Returns
    -------
    ndarray
        Dubins path length (m), broadcast shape of the inputs.

    The time goes into arctan2 and arccos (a microsecond each per thousand points, fifty times an
    addition), so each is evaluated only where its word exists: the two words of three arcs exist
    only for points less than about 6.5 radii apart, which on a leg table are few.
    """
    dx = np.asarray(x1, dtype=float) - x0
    dy = np.asarray(y1, dtype=float) - y0
    r = np.asarray(radius_m, dtype=float)
    d = np.hypot(dx, dy) / r
    phi = np.arctan2(dy, dx)
    a = _mod2pi(np.asarray(h0, dtype=float) - phi)
    b = _mod2pi(np.asarray(h1, dtype=float) - phi)
    sa, sb, ca, cb = np.sin(a), np.sin(b), np.cos(a), np.cos(b)
    cab = np.cos(a - b)
    shape = np.broadcast_shapes(d.shape, a.shape, b.shape)
    inf = np.inf
    with np.errstate(invalid="ignore"):
        # LSL
        p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
        tmp = np.arctan2(cb - ca, d + sa - sb)
        root = np.sqrt(np.maximum(p2, 0))
        lsl = np.asarray(_mod2pi(-a + tmp) + root + _mod2pi(b - tmp))
        lsl[p2 < 0] = inf
        # With no straight part the tangent direction is round-off; the word is then one left arc
        # (plus what straight part there is: for a chord of 1e-6 r the arc alone came out 0).
        _arc_only(lsl, p2, b - a, root)
        # RSR
        p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
        tmp_rsr = np.arctan2(ca - cb, d - sa + sb)
        root = np.sqrt(np.maximum(p2, 0))
        best = np.asarray(_mod2pi(a - tmp_rsr) + root + _mod2pi(-b + tmp_rsr))
        best[p2 < 0] = inf
        _arc_only(best, p2, a - b, root)
        np.minimum(best, lsl, out=best)
        # LSR
        p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
        p = np.sqrt(np.maximum(p2, 0))
        tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        word = np.asarray(_mod2pi(-a + tmp) + p + _mod2pi(-b + tmp))
        word[p2 < 0] = inf
        np.minimum(best, word, out=best)
        # RSL
        p2 = d * d - 2 + 2 * cab - 2 * d * (sa + sb)
        p = np.sqrt(np.maximum(p2, 0))
        tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        word = np.asarray(_mod2pi(a - tmp) + p + _mod2pi(b - tmp))
        word[p2 < 0] = inf
        np.minimum(best, word, out=best)
        # RLR, on the points where it exists (|c| ≤ 1)
        c = np.broadcast_to((6 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8, shape)
        on = np.abs(c) <= 1
        if on.any():
            at = [np.broadcast_to(x, shape)[on] for x in (a, b, tmp_rsr)]
            p = _mod2pi(_TWO_PI - np.arccos(c[on]))
            t = _mod2pi(at[0] - at[2] + p / 2)
            best[on] = np.minimum(best[on], t + p + _mod2pi(at[0] - at[1] - t + p))
        # LRL
        c = np.broadcast_to((6 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8, shape)
        on = np.abs(c) <= 1
        if on.any():
            at = [np.broadcast_to(x, shape)[on] for x in (a, b, ca - cb, d + sa - sb)]
            p = _mod2pi(_TWO_PI - np.arccos(c[on]))
            t = _mod2pi(-at[0] - np.arctan2(at[2], at[3]) + p / 2)
            best[on] = np.minimum(best[on], t + p + _mod2pi(at[1] - at[0] - t + p))
    return best * r


def _arc_only(word: np.ndarray, p2: np.ndarray, turn: np.ndarray, root: np.ndarray) -> None:
    """Where a CSC word has no straight part (|p²| < 1e-12), it is the one arc ``turn`` (mod 2π)."""
    near = np.abs(p2) < 1e-12
    if near.any():
        word[near] = _mod2pi(np.broadcast_to(turn, near.shape)[near]) + np.broadcast_to(root, near.shape)[near]


@dataclass(frozen=True)
class SurrogateOptions:
    headings: int = 12  # heading grid at each site
    speeds: int = 4  # candidate airspeeds between the vehicle's bounds
    # The route DP compiled (numba) over leg tensors stored per UAV kind, or the numpy DP, which
    # resumes from the longest prefix seen. Both give the same value bit for bit (the same additions,
    # and minima are exact). The numpy one spends most of its time in the overhead of two array calls
    # per leg on 12 × 4 arrays (a third of the search's serial time at 96 sites); the compiled one
    # costs about half a second once per process (numba's import and its cached machine code), more
    # than a small instance's whole DP. None: compiled above ``compiled_above`` sites, and at any
    # size once the process has paid that (a large plan, or warm_compiled_dp at a service's start).
    compiled: bool | None = None
    compiled_above: int = 16
    # RouteEstimator.fill_site_legs fills every UAV kind's site-to-site legs at once (in threads: numpy
    # lets go of the GIL in the Dubins arithmetic) only while they take at most this much memory; past
    # it a search's lazily filled rows are fewer than the whole (200 sites: 184 MB a kind)
    fill_all_max_mb: float = 128.0


class RouteEstimator:
    """Turn-aware time estimates t̃(m, sequence) for every UAV of ``problem`` (cached).

    The heading grid is absolute (not relative to a UAV's start heading), so every UAV of one kind
    (same airspeeds and turn rate) shares the site-to-site leg tensors; only the legs from and back
    to a UAV's start are its own. Legs are computed a row at a time (one source, every target) in one
    vectorised Dubins evaluation.
    """

    def __init__(self, problem: Problem, options: SurrogateOptions | None = None, *, wind: bool = True):
        self.problem = problem
        self.options = options or SurrogateOptions()
        self._mu = problem.disturbance.mu if wind else np.zeros(2)
        self._ids = [s.id for s in problem.sites]
        self._xy = {s.id: np.array(s.xy_m, dtype=float) for s in problem.sites}
        self._xy_all = np.array([s.xy_m for s in problem.sites], dtype=float).reshape(-1, 2)
        self._veh = {v.id: _VehicleGrid.build(v, self.options) for v in problem.vehicles}
        self._site_legs: dict[tuple[tuple[float, ...], str, str], np.ndarray] = {}
        self._start_legs: dict[tuple[str, str, bool], np.ndarray] = {}
        self._routes: dict[tuple[str, tuple[str, ...]], float] = {}
        self._site_pos = {sid: i for i, sid in enumerate(self._ids)}
        self._bounds: dict[str, np.ndarray] = {}
        # DP state after each route prefix: a local search's moves mostly change a route's tail, so
        # a new route resumes from its longest prefix seen (the same operations, so the same value)
        self._prefixes: dict[tuple[str, tuple[str, ...]], np.ndarray] = {}
        self.evaluations = 0
        # for the compiled DP: site → site legs per UAV kind [a, b, h_a, h_b, s], filled a source row
        # at a time (np.empty: untouched rows take no memory); the start legs per UAV
        self._kind_legs: dict[tuple[float, ...], tuple[np.ndarray, set[int]]] = {}
        self._out_legs: dict[str, np.ndarray] = {}
        self._back_legs: dict[str, np.ndarray] = {}
        compiled = self.options.compiled
        if compiled is None:
            compiled = len(self._ids) > self.options.compiled_above or _COMPILED_READY.is_set()
        self.compiled = compiled
        self._route_dp = _load_compiled_dp() if compiled else None
        self._state = problem.terminal == "state"

    def _times(self, g: _VehicleGrid, p: np.ndarray, q: np.ndarray, ha: np.ndarray, hb: np.ndarray) -> np.ndarray:
        """Leg times for points p → q (broadcast over trailing target axes) at the grid's speeds."""
        s = g.speeds[None, None, :, None]
        length = dubins_length(p[0], p[1], ha, q[..., 0], q[..., 1], hb, s / g.turn_rate)
        chord = q - p
        norm = np.hypot(chord[..., 0], chord[..., 1])
        along = np.where(norm > 0, (chord @ self._mu) / np.where(norm > 0, norm, 1.0), 0.0)
        ground = np.maximum(s + along, 0.2 * s)  # mean wind along the chord; a head wind never stops it
        return length / ground

    def _times_to(self, g: _VehicleGrid, p: np.ndarray, q: np.ndarray, ha: np.ndarray, hb: np.ndarray) -> np.ndarray:
        """Leg times from every point of ``p`` (N, 2) to the one point ``q``: (H, Hb, S, N)."""
        s = g.speeds[None, None, :, None]
        length = dubins_length(p[:, 0], p[:, 1], ha, q[0], q[1], hb, s / g.turn_rate)
        chord = q[None, :] - p
        norm = np.hypot(chord[:, 0], chord[:, 1])
        along = np.where(norm > 0, (chord @ self._mu) / np.where(norm > 0, norm, 1.0), 0.0)
        ground = np.maximum(s + along, 0.2 * s)
        return length / ground

    def _row(self, g: _VehicleGrid, p: np.ndarray) -> np.ndarray:
        """Leg times from point ``p`` to every site on the heading grid: T[h_p, h_site, s, site]."""
        q = self._xy_all[None, None, None, :, :]
        return self._times(g, p, q, g.heads[:, None, None, None], g.heads[None, :, None, None])

    def _site_leg(self, vid: str, a: str, b: str) -> np.ndarray:
        """Time tensor T[h_a, h_b, s] for flying site a → site b at leg airspeed s."""
        g = self._veh[vid]
        got = self._site_legs.get((g.kind, a, b))
        if got is not None:
            return got
        # One row: a → every site, in one vectorised evaluation (a route's next leg is usually there).
        t = self._row(g, self._xy[a])
        for j, tid in enumerate(self._ids):
            self._site_legs[(g.kind, a, tid)] = t[..., j]
        return self._site_legs[(g.kind, a, b)]

    def _start_leg(self, vid: str, site: str, outbound: bool) -> np.ndarray:
        """From the start (fixed heading) to ``site``: T[h_site, s]; or back: T[h_site, h_end, s]."""
        key = (vid, site, outbound)
        got = self._start_legs.get(key)
        if got is not None:
            return got
        g = self._veh[vid]
        one = np.full((1, 1, 1, 1), g.start_heading)
        grid_a, grid_b = g.heads[:, None, None, None], g.heads[None, :, None, None]
        q = self._xy_all[None, None, None, :, :]
        if outbound:
            # start → every site at once: (1, H, S, N) from the one start point
            t = self._times(g, g.start_xy, q, one, grid_b)[0]
            for j, sid in enumerate(self._ids):
                self._start_legs[(vid, sid, True)] = t[..., j]
        else:
            # every site → start; a "state" terminal ends on the start heading exactly, a "position"
            # one on any heading. Points broadcast: p is per target here, q the one start point.
            end = one if self.problem.terminal == "state" else grid_b
            t = self._times_to(g, self._xy_all, g.start_xy, grid_a, end)
            for j, sid in enumerate(self._ids):
                self._start_legs[(vid, sid, False)] = t[..., j]
        return self._start_legs[key]

    def estimate(self, vehicle_id: str, sequence: Sequence[str]) -> float:
        seq = tuple(sequence)
        key = (vehicle_id, seq)
        got = self._routes.get(key)
        if got is not None:
            return got
        self.evaluations += 1
        if not seq:
            val = 0.0
        elif self.compiled:
            val = self._compiled_dp(vehicle_id, seq)
        else:
            val = self._dp(vehicle_id, seq)
        self._routes[key] = val
        return val

    def _compiled_dp(self, vid: str, seq: tuple[str, ...]) -> float:
        route_dp = self._route_dp
        assert route_dp is not None  # bound in __init__ when compiled
        g = self._veh[vid]
        legs, filled = self._kind_legs.get(g.kind) or self._new_kind(g)
        pos = self._site_pos
        rows = [pos[s] for s in seq]
        for a in rows[:-1]:
            if a not in filled:
                self._fill_row(g, a, legs, filled)
        idx = np.array(rows, dtype=np.int64)
        out = self._out_legs.get(vid)
        if out is None:
            out, back = self._vehicle_legs(vid)
        else:
            back = self._back_legs[vid]
        return float(route_dp(out, legs, back, idx, g.penalty, g.start_penalty, g.end_penalty, self._state))

    def _kind_shape(self, g: _VehicleGrid) -> tuple[int, int, int, int, int]:
        """A UAV kind's site-to-site leg table: [a, b, h_a, h_b, s]."""
        n, h = len(self._ids), len(g.heads)
        return (n, n, h, h, len(g.speeds))

    def _new_kind(self, g: _VehicleGrid) -> tuple[np.ndarray, set[int]]:
        got = (np.empty(self._kind_shape(g)), set[int]())
        self._kind_legs[g.kind] = got
        return got

    def _fill_row(self, g: _VehicleGrid, a: int, legs: np.ndarray, filled: set[int]) -> None:
        legs[a] = np.moveaxis(self._row(g, self._xy_all[a]), -1, 0)
        filled.add(a)

    def fill_site_legs(self, threads: int | None = None) -> bool:
        """Fill every UAV kind's site-to-site legs now, ``threads`` rows at a time (default: the
        cores this process may use, at most 4), if they take at most ``fill_all_max_mb``; whether it did.

        For a search whose workers each need the whole table (:meth:`share_site_legs`): the rows
        are the ones a lazy fill would compute, bit for bit, in half the time on two cores.
        """
        from gcs_planner.assignment.executor import default_workers  # loaded wherever a search runs

        kinds = {g.kind: g for g in self._veh.values()}
        size = sum(math.prod(self._kind_shape(g)) * 8 for g in kinds.values())
        if not self.compiled or size > self.options.fill_all_max_mb * 1e6:
            return False
        todo = []
        for g in kinds.values():
            legs, filled = self._kind_legs.get(g.kind) or self._new_kind(g)
            todo += [(g, a, legs, filled) for a in range(len(self._ids)) if a not in filled]
        with ThreadPoolExecutor(threads or min(4, default_workers()), thread_name_prefix="legs") as pool:
            for _ in pool.map(lambda job: self._fill_row(*job), todo):
                pass
        return True

    def share_site_legs(self) -> SharedLegs | None:
        """The site-to-site leg rows filled so far, in an anonymous memory file that other processes
        of this machine read (:meth:`adopt_site_legs`) instead of computing them again; None where the
        system has no such files. The file lives until :meth:`SharedLegs.close` or this process's end."""
        if not hasattr(os, "memfd_create"):
            return None
        tag = uuid.uuid4().bytes
        kinds = []
        try:
            fd = os.memfd_create("gcs-planner-legs", os.MFD_CLOEXEC)
        except OSError:
            return None
        try:
            with os.fdopen(os.dup(fd), "wb") as f:
                f.write(tag)
                for kind, (legs, filled) in self._kind_legs.items():
                    rows = tuple(sorted(filled))
                    for a in rows:
                        f.write(memoryview(legs[a]).cast("B"))
                    kinds.append((kind, legs.shape, rows))
        except OSError:  # no memory for it (a container's limit): the workers compute their rows
            os.close(fd)
            return None
        return SharedLegs(os.getpid(), fd, tag, tuple(kinds))

    def adopt_site_legs(self, shared: SharedLegs) -> int:
        """Take the rows of ``shared`` (another process's :meth:`share_site_legs`) as filled: how many.

        0 when its file is not reachable from here (another machine, its process gone, no access):
        the rows are then computed when first read, as without it. Only kinds of this problem's UAVs
        with the same table shape are taken.
        """
        grids = {g.kind: g for g in self._veh.values()}
        taken = 0
        try:
            # Non-blocking, and only a regular file is read: once the owner has closed the file its
            # number may name a pipe or a socket of the owner's, which must be neither waited on nor read
            fd = os.open(f"/proc/{shared.owner_pid}/fd/{shared.fd}", os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
            with open(fd, "rb", buffering=0) as f:
                if not stat.S_ISREG(os.fstat(fd).st_mode) or f.read(len(shared.tag)) != shared.tag:
                    return 0  # another process's file under that number (a reused pid, another machine's)
                for kind, shape, rows in shared.kinds:
                    g = grids.get(kind)
                    legs, filled = (self._kind_legs.get(kind) or self._new_kind(g)) if g is not None else (None, set())
                    if legs is None or legs.shape != shape:
                        f.seek(len(rows) * math.prod(shape[1:]) * 8, os.SEEK_CUR)
                        continue
                    for a in rows:
                        row = memoryview(legs[a]).cast("B")
                        if f.readinto(row) != row.nbytes:
                            return taken
                        filled.add(a)
                        taken += 1
        except OSError:
            return taken
        return taken

    def _vehicle_legs(self, vid: str) -> tuple[np.ndarray, np.ndarray]:
        """Start → every site (N, H, S) and every site → start (N, H, H_end, S), as the numpy DP reads them."""
        out = np.stack([self._start_leg(vid, sid, True) for sid in self._ids])
        back = np.stack([self._start_leg(vid, sid, False) for sid in self._ids])
        self._out_legs[vid], self._back_legs[vid] = out, back
        return out, back

    def _dp(self, vid: str, seq: tuple[str, ...]) -> float:
        g = self._veh[vid]
        # state after arriving at a point: cost[h, s] with h the heading there, s the last leg's airspeed
        done = len(seq)
        while done > 1 and (vid, seq[:done]) not in self._prefixes:
            done -= 1
        if done > 1:
            cost = self._prefixes[(vid, seq[:done])]
        else:
            cost = self._start_leg(vid, seq[0], True) + g.start_penalty[None, :]
        if len(self._prefixes) > _PREFIX_STATES:
            self._prefixes.clear()  # bounded memory (about 0.5 kB a state); only speed is lost
        for i in range(done, len(seq)):
            leg = self._site_leg(vid, seq[i - 1], seq[i])
            through = (cost[:, :, None] + g.penalty[None, :, :]).min(axis=1)  # (H, S'): after speed change
            cost = (through[:, None, :] + leg).min(axis=0)
            self._prefixes[(vid, seq[: i + 1])] = cost
        back = self._start_leg(vid, seq[-1], False)  # (H, H_end, S) towards the start
        through = (cost[:, :, None] + g.penalty[None, :, :]).min(axis=1)
        total = through[:, :, None] + back.transpose(0, 2, 1)  # (H_a, S, H_end)
        if self.problem.terminal == "state":
            return float((total[:, :, 0] + g.end_penalty[None, :]).min())
        return float(total.min())

    def lower_bound(self, vehicle_id: str, sequence: Sequence[str]) -> float:
        """A valid lower bound on any trajectory's time: discs of radius ε, each leg at top airspeed
        plus the mean wind (see :func:`leg_lower_bound_s`)."""
        if not sequence:
            return 0.0
        idx = [0, *(self._site_pos[s] + 1 for s in sequence), 0]
        legs = self.bound_matrix(vehicle_id)
        return float(sum(legs[a, b] for a, b in zip(idx[:-1], idx[1:], strict=True)))

    def bound_matrix(self, vehicle_id: str) -> np.ndarray:
        """Per-leg lower bounds (s) for ``vehicle_id``: [a, b] from point a to b, 0 = the start, n + 1 = site n.

        Always with the scenario's mean wind (the nominal dynamics'), also when the estimate ignores it.
        """
        got = self._bounds.get(vehicle_id)
        if got is not None:
            return got
        g = self._veh[vehicle_id]
        pts = np.vstack([g.start_xy[None, :], self._xy_all])
        rad = np.r_[0.0, np.full(len(self._ids), g.radius_m)]
        chord = pts[None, :, :] - pts[:, None, :]
        out = leg_lower_bound_s(chord, rad[:, None] + rad[None, :], g.speeds[-1], self.problem.disturbance.mu)
        self._bounds[vehicle_id] = out
        return out


@dataclass(frozen=True)
class SharedLegs:
    """Where a process's leg rows can be read by others of its machine (small: it goes in a task)."""

    owner_pid: int
    fd: int
    tag: bytes  # the file's first bytes: a file found under the same pid and number that is not it never matches
    kinds: tuple[tuple[tuple[float, ...], tuple[int, ...], tuple[int, ...]], ...]  # (kind, table shape, rows in file order)

    def close(self) -> None:
        """Release the file (in its owner only; a copy elsewhere does nothing)."""
        if os.getpid() == self.owner_pid:
            with contextlib.suppress(OSError):
                os.close(self.fd)


def warm_compiled_dp() -> None:
    """Pay the compiled route DP's one-off cost now (numba's import, its cached machine code: about
    half a second), so every later search of this process uses it, small ones too. A long-lived
    process calls it at start, in the background (the service does)."""
    _load_compiled_dp()


def _load_compiled_dp() -> Callable[..., float]:
    """The compiled route DP, run once on a one-point route so its machine code is loaded, and the
    process marked as having paid for it (:data:`_COMPILED_READY`)."""
    from gcs_planner.assignment._route_dp import route_dp  # numba: only where it is wanted

    if not _COMPILED_READY.is_set():
        one = np.zeros((1, 1, 1))
        route_dp(one, np.zeros((1, 1, 1, 1, 1)), np.zeros((1, 1, 1, 1)), np.zeros(1, dtype=np.int64), np.zeros((1, 1)), np.zeros(1), np.zeros(1), True)
        _COMPILED_READY.set()
    return route_dp


def leg_lower_bound_s(chord_m: np.ndarray, radii_m: np.ndarray, airspeed_max_m_s: float, wind_m_s: np.ndarray) -> np.ndarray:
    """Least time (s) to fly between two discs whose centres are ``chord_m`` apart (…, 2), radii summing to ``radii_m``.

    Valid for any trajectory of the nominal dynamics p' = v + μ with |v| ≤ v_max: over a time T the
    air displacement is at most v_max·T, so the UAV from p' (within r_a of a) reaches q' (within r_b
    of b) only if |q' − p' − μT| ≤ v_max·T, and |q' − p' − μT| ≥ |c − μT| − R with c the chord and
    R = r_a + r_b. f(T) = |c − μT| − R − v_max·T falls strictly (slope ≤ |μ| − v_max < 0), so T is at
    least its root, a quadratic's: (|μ|² − v²)T² − 2(c·μ + R·v)T + |c|² − R² = 0. Tighter than
    |c| − R over v_max + |μ| on every leg not flown straight down the wind. A wind as fast as the
    airspeed gives no bound (0).
    """
    mu = np.asarray(wind_m_s, dtype=float)
    v = float(airspeed_max_m_s)
    a = float(mu @ mu) - v * v
    c2 = np.einsum("...i,...i->...", chord_m, chord_m)
    r = np.broadcast_to(radii_m, c2.shape)
    if a >= 0.0:
        return np.zeros_like(c2)
    h = chord_m @ mu + r * v
    disc = np.maximum(h * h - a * (c2 - r * r), 0.0)
    t = (h - np.sqrt(disc)) / a
    return np.where(c2 > r * r, np.maximum(t, 0.0), 0.0)


@dataclass(frozen=True)
class _VehicleGrid:
    start_xy: np.ndarray
    start_heading: float
    heads: np.ndarray
    speeds: np.ndarray
    turn_rate: float
    penalty: np.ndarray  # (S, S): time lost changing airspeed s → s'
    start_penalty: np.ndarray  # (S,)
    end_penalty: np.ndarray  # (S,)
    radius_m: float
    kind: tuple[float, ...]  # what site legs depend on: UAVs with equal kinds share them

    @classmethod
    def build(cls, v: Vehicle, opt: SurrogateOptions) -> _VehicleGrid:
        vmin, vmax = v.speed_bounds_m_s
        speeds = np.linspace(max(vmin, 0.3 * vmax), vmax, opt.speeds) if opt.speeds > 1 else np.array([vmax])
        heads = np.arange(opt.headings) * (_TWO_PI / opt.headings)
        turn = min(abs(v.turn_rate_bounds_rad_s[0]), abs(v.turn_rate_bounds_rad_s[1]))
        amin, amax = v.accel_bounds_m_s2

        def lost(s_a: np.ndarray, s_b: np.ndarray) -> np.ndarray:
            # Changing speed takes Δv/a; against flying that stretch at the faster speed it loses
            # Δt·|Δv| / (2·max(s_a, s_b)).
            dv = s_b - s_a
            dt = np.where(dv > 0, dv / amax, -dv / abs(amin))
            return dt * np.abs(dv) / (2 * np.maximum(s_a, s_b))

        v0 = v.start_speed_m_s
        return cls(
            start_xy=np.array(v.start_xy_m, dtype=float),
            start_heading=float(_mod2pi(np.array(v.start_heading_rad))),
            heads=heads,
            speeds=speeds,
            turn_rate=turn,
            penalty=lost(speeds[:, None], speeds[None, :]),
            start_penalty=lost(np.array(v0), speeds),
            end_penalty=lost(speeds, np.array(v0)),
            radius_m=v.delivery_radius_m,
            kind=(turn, *speeds.tolist()),
        )
