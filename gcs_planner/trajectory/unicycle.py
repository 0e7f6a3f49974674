"""The unicycle transcription (the default): states (x, y, v, θ), controls (a, ω) constant per step.

Limits on a and ω are bounds on the controls and hold everywhere; v and θ are linear within a step,
so their node bounds hold everywhere too (see :mod:`._nlp` for the NLP and docs/trajectory.md for
why). This module supplies its bounds, its initial guesses (straight polygon, pursuit-law flights, a
coarse-K solve) and the closed-form sampling of a solution.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from gcs_planner.model import Vehicle
from gcs_planner.trajectory import _nlp
from gcs_planner.trajectory._casadi import (
    Bounds,
    Guess,
    SolveOutcome,
    SolverArgs,
    WarmStart,
    ipopt_options,
    solve_from_starts,
    solver_args,
    stop_requested,
    warm_options,
)
from gcs_planner.trajectory.result import Trajectory
from gcs_planner.trajectory.sampling import sample_trajectory
from gcs_planner.trajectory.transcription import RouteSpec, Transcription, uniform_node_times


class UnicycleTranscription(Transcription):
    """Multiple shooting of the unicycle model; limits hold between nodes by construction."""

    name = "unicycle"

    def __init__(self, route: RouteSpec):
        super().__init__(route)
        self.structure = _nlp.Structure(
            segments=len(route.sequence) + 1,
            k=route.options.k,
            terminal=route.problem.terminal,
            substeps=(route.options.rk4_substeps or self._auto_substeps()) if route.options.integration == "rk4" else 1,
            solver_options=ipopt_options(route.options),
            integration=route.options.integration,
        )

    def _auto_substeps(self) -> int:
        veh = self.route.vehicle
        pts = np.column_stack([veh.start_xy_m, self.route.sites_xy_m, self.route.return_xy_m])
        longest_leg_m = float(np.max(np.hypot(*np.diff(pts, axis=1)))) if pts.shape[1] > 1 else 0.0
        w_max = max(abs(w) for w in veh.turn_rate_bounds_rad_s)
        # the slowest plausible interval: the longest leg at mid speed, plus a half turn
        dt_s = (
            longest_leg_m / max(0.5 * sum(veh.speed_bounds_m_s), 1e-3) + math.pi / max(w_max, 1e-6)
        ) / self.route.options.k
        return _substep_rung(math.ceil(w_max * dt_s / 0.2))

    def params(self) -> np.ndarray:
        """The NLP's parameters: site positions, then μ."""
        return np.concatenate([self.route.sites_xy_m.T.ravel(), self.route.mu])

    def bounds(self, radii_m: np.ndarray, end_heading_rad: float) -> Bounds:
        """Variable and constraint bounds for waypoint radii ``radii_m`` and a terminal heading."""
        st, veh = self.structure, self.route.vehicle
        lay = _nlp.Layout(st)
        inf = np.inf
        n_nodes = st.intervals + 1
        t_lo, t_hi = self.segment_time_bounds()
        x_lo = np.tile([[-inf], [-inf], [veh.speed_bounds_m_s[0]], [-inf]], (1, n_nodes))
        x_hi = np.tile([[inf], [inf], [veh.speed_bounds_m_s[1]], [inf]], (1, n_nodes))
        x0, y0 = veh.start_xy_m
        start = np.array([x0, y0, veh.start_speed_m_s, veh.start_heading_rad])
        x_lo[:, 0] = x_hi[:, 0] = start
        x_lo[0:2, -1] = x_hi[0:2, -1] = self.route.return_xy_m
        if st.terminal == "state":
            x_lo[2, -1] = x_hi[2, -1] = self.route.return_speed_m_s
            x_lo[3, -1] = x_hi[3, -1] = end_heading_rad
        u_lo = np.tile([[veh.accel_bounds_m_s2[0]], [0.0]], (1, st.intervals))
        u_hi = np.tile([[veh.accel_bounds_m_s2[1]], [0.0]], (1, st.intervals))
        for j in range(st.segments):
            w_lo, w_hi = self.route.options.turn_rate_bounds_rad_s(veh.turn_rate_bounds_rad_s, j)
            u_lo[1, j * st.k : (j + 1) * st.k] = w_lo
            u_hi[1, j * st.k : (j + 1) * st.k] = w_hi
        r = np.maximum(np.asarray(radii_m, dtype=float), 0.0)
        d_lo, d_hi = np.vstack([-r, -r]), np.vstack([r, r])
        lbx = lay.join(t_lo, x_lo, u_lo, d_lo)
        ubx = lay.join(t_hi, x_hi, u_hi, d_hi)
        nb = _nlp.get_nlp(st)
        # A zero radius (exact pass) is carried by the offset bounds alone; its quadratic row is
        # released so that IPOPT never sees a degenerate active constraint.
        rad_ub = np.where(r > 0.0, r**2, np.inf)
        lbg = np.concatenate([np.zeros(nb.n_g_dyn + nb.n_g_wp_offset), np.full(nb.n_g_wp_radius, -np.inf)])
        ubg = np.concatenate([np.zeros(nb.n_g_dyn + nb.n_g_wp_offset), rad_ub])
        return lbx, ubx, lbg, ubg

    def solve(self, radii_m: np.ndarray, guesses: Sequence[Guess]) -> SolveOutcome:
        nb = _nlp.get_nlp(self.structure)
        p = self.params()
        theta_end = self.route.return_heading_rad

        def start_from(make: Guess) -> SolverArgs:
            def args() -> dict[str, Any]:
                w0 = make()
                # the terminal heading's winding is the one nearest the guess's final heading
                guess_end = float(w0[nb.layout.u0 - 1])
                end_heading = theta_end + 2 * math.pi * round((guess_end - theta_end) / (2 * math.pi))
                out = solver_args(w0, p, self.bounds(radii_m, end_heading))
                if isinstance(make, WarmStart):
                    out.update(lam_x0=make.lam_x, lam_g0=make.lam_g)
                return out

            return args

        def start(make: Guess) -> SolverArgs | tuple[Any, SolverArgs]:
            if isinstance(make, WarmStart):
                # another compiled solver: warm-start options are build options of nlpsol (cheap to
                # build since the closed-form step, 0.06–0.1 s)
                warm = _nlp.get_nlp(replace(self.structure, solver_options=warm_options(self.structure.solver_options)))
                return warm.solver, start_from(make)
            return start_from(make)

        return solve_from_starts(nb.solver, [start(g) for g in guesses])

    def segment_times(self, w: np.ndarray) -> np.ndarray:
        return _nlp.Layout(self.structure).split(w)[0]

    def sample(self, w: np.ndarray) -> tuple[np.ndarray, Trajectory, np.ndarray]:
        seg_t, _, us, _ = _nlp.Layout(self.structure).split(w)
        node_t = uniform_node_times(seg_t, self.k)
        veh = self.route.vehicle
        traj, node_idx = sample_trajectory(
            node_t,
            veh.start_speed_m_s,
            veh.start_heading_rad,
            veh.start_xy_m,
            us[0],
            us[1],
            self.route.mu,
            self.route.options.sample_dt_s,
        )
        return node_t, traj, node_idx

    def cold_starts(self) -> list[Guess]:
        """Polygon at mid speed, pursuit flights at low and minimum speed, then (K > 6) a coarse-K solve."""
        vmin, vmax = self.route.vehicle.speed_bounds_m_s

        def pursuit(speed_m_s: float) -> Guess:
            def make() -> np.ndarray:
                w = self.pursuit_guess(speed_m_s)
                return self.polygon_guess(speed_m_s) if w is None else w

            return make

        starts: list[Guess] = [
            lambda: self.polygon_guess(0.5 * (vmin + vmax)),
            pursuit(vmin + 0.25 * (vmax - vmin)),
            pursuit(vmin),
        ]
        if self.k > 6:
            starts.append(self._coarse_guess)
        return starts

    def _coarse_guess(self) -> np.ndarray:
        """A solve on K/3 steps from polygon guesses, interpolated onto this K (mesh refinement)."""
        vmin, vmax = self.route.vehicle.speed_bounds_m_s
        sub = UnicycleTranscription(self.route.with_k(max(4, self.k // 3)))
        radii = np.full(len(self.route.sequence), self.route.eps_m)
        res = sub.solve(radii, [lambda: sub.polygon_guess(0.5 * (vmin + vmax)), lambda: sub.polygon_guess(vmin)])
        if res.w is None:
            return self.polygon_guess(vmax)
        return self.interpolate(res.w, sub.k)

    def polygon_guess(self, speed_m_s: float, k: int | None = None) -> np.ndarray:
        """Straight legs at one speed with headings along the legs (unwrapped from the start heading)."""
        k = self.structure.k if k is None else k
        st = _nlp.Structure(self.structure.segments, k, self.structure.terminal, 1, ())
        lay = _nlp.Layout(st)
        veh = self.route.vehicle
        mu = self.route.mu
        start = np.array(veh.start_xy_m, dtype=float)
        pts = np.column_stack([start, self.route.sites_xy_m, np.array(self.route.return_xy_m, dtype=float)])
        vmin, vmax = veh.speed_bounds_m_s
        v = float(np.clip(speed_m_s, vmin, vmax))
        t = np.empty(st.segments)
        xs = np.empty((_nlp.NX, st.intervals + 1))
        heading = veh.start_heading_rad
        wmax = max(abs(w) for w in veh.turn_rate_bounds_rad_s) or 1e-3
        for j in range(st.segments):
            d = pts[:, j + 1] - pts[:, j]
            length = float(np.hypot(*d))
            psi = math.atan2(d[1], d[0]) if length > 1e-6 else heading
            psi = heading + math.remainder(psi - heading, 2 * math.pi)
            ground = v + float(np.dot(mu, d / length)) if length > 1e-6 else v
            t[j] = max(length / max(ground, 0.2 * v), abs(psi - heading) / wmax, 0.02 * k)
            frac = np.linspace(0.0, 1.0, k + 1)[1:]
            cols = slice(j * k + 1, (j + 1) * k + 1)
            xs[0, cols] = pts[0, j] + frac * d[0]
            xs[1, cols] = pts[1, j] + frac * d[1]
            xs[2, cols] = v
            xs[3, cols] = psi
            heading = psi
        xs[:, 0] = [start[0], start[1], veh.start_speed_m_s, veh.start_heading_rad]
        u = np.zeros((_nlp.NU, st.intervals))
        return lay.join(t, xs, u, np.zeros((2, st.sites)))

    def pursuit_guess(self, speed_m_s: float, capture: float = 0.5) -> np.ndarray | None:
        """A dynamically consistent start: fly the route with a saturated pursuit law, then resample.

        At one airspeed the vehicle turns at most at its rate limit toward the next site until it is
        within ``capture`` × ε (the start position at the end); a site inside the current turning
        circle is first left behind on a straight line, so the law cannot orbit it. The flown
        states, resampled onto the K-step grid of each segment, satisfy the dynamics up to the
        integration error, which is what IPOPT converges from best on short, turn-limited legs.
        None when the vehicle cannot turn or the flight does not reach every site in time.
        """
        veh = self.route.vehicle
        if min(abs(w) for w in veh.turn_rate_bounds_rad_s) <= 0.0:
            return None
        eps = self.route.eps_m
        targets = [*self.route.sites_xy_m.T, np.array(self.route.return_xy_m, dtype=float)]
        tols = [capture * eps] * (len(targets) - 1) + [max(0.02 * eps, 0.5)]
        flight = _fly_pursuit(veh, self.route.mu, speed_m_s, targets, tols)
        return None if flight is None else self._resample_flight(*flight)

    def _resample_flight(self, samples: np.ndarray, marks: list[float]) -> np.ndarray:
        """A pursuit flight (rows t, x, y, v, θ) on this K-step grid, each segment ending at its mark."""
        veh = self.route.vehicle
        k = self.structure.k
        lay = _nlp.Layout(self.structure)
        seg_edges = np.array([0.0, *marks])
        seg_t = np.maximum(np.diff(seg_edges), 0.02 * k)
        seg_edges = np.concatenate([[0.0], np.cumsum(seg_t)])
        node_t = np.concatenate(
            [[0.0], *[np.linspace(seg_edges[j], seg_edges[j + 1], k + 1)[1:] for j in range(len(seg_t))]]
        )
        tt = samples[0]
        states = np.vstack([np.interp(node_t, tt, c) for c in samples[1:]])
        dts = np.diff(node_t)
        u = np.vstack([np.diff(states[2]) / dts, np.diff(states[3]) / dts])
        u[0] = np.clip(u[0], veh.accel_bounds_m_s2[0], veh.accel_bounds_m_s2[1])
        u[1] = np.clip(u[1], *veh.turn_rate_bounds_rad_s)
        d = states[0:2, [(i + 1) * k for i in range(len(self.route.sequence))]] - self.route.sites_xy_m
        return lay.join(seg_t, states, u, d)

    def interpolate(self, w: np.ndarray, k_from: int) -> np.ndarray:
        """A solution on K = ``k_from`` resampled onto this route's K (mesh refinement start)."""
        src = _nlp.Layout(_nlp.Structure(self.structure.segments, k_from, self.structure.terminal, 1, ()))
        dst = _nlp.Layout(self.structure)
        t, xs, us, d = src.split(w)
        k = self.structure.k
        s_from = np.linspace(0.0, 1.0, k_from + 1)
        s_to = np.linspace(0.0, 1.0, k + 1)
        xs_new = np.empty((_nlp.NX, self.structure.intervals + 1))
        us_new = np.empty((_nlp.NU, self.structure.intervals))
        for j in range(self.structure.segments):
            seg = xs[:, j * k_from : (j + 1) * k_from + 1]
            for r in range(_nlp.NX):
                xs_new[r, j * k : (j + 1) * k + 1] = np.interp(s_to, s_from, seg[r])
            mids = (np.arange(k) + 0.5) / k
            idx = np.minimum((mids * k_from).astype(int), k_from - 1)
            us_new[:, j * k : (j + 1) * k] = us[:, j * k_from + idx]
        return dst.join(t, xs_new, us_new, d)


# The substep counts a route may get: the least rung at or above what it needs. Substeps are part of
# the compiled NLP's structure, so every distinct count is another nlpsol to build (0.3–4 s each);
# a 96-site search met 36 structures in 60 solves, most of its time, with counts 4…16 all in use.
# More substeps only integrate more finely; the ladder costs at most a third more per evaluation.
SUBSTEP_RUNGS = (1, 2, 3, 4, 6, 8, 12, 16)


def _substep_rung(needed: int) -> int:
    return next((r for r in SUBSTEP_RUNGS if r >= needed), SUBSTEP_RUNGS[-1])


def _fly_pursuit(
    veh: Vehicle, mu: np.ndarray, speed_m_s: float, targets: list[np.ndarray], tols: list[float]
) -> tuple[np.ndarray, list[float]] | None:
    """Euler flight of the saturated pursuit law through ``targets``: samples (t, x, y, v, θ) and the
    time each target was reached; None if it takes 20 times the polygon's time (plus a minute)."""
    vmin, vmax = veh.speed_bounds_m_s
    v = float(np.clip(speed_m_s, vmin, vmax))
    w_lo, w_hi = veh.turn_rate_bounds_rad_s
    w_turn = min(abs(w_lo), abs(w_hi))
    radius_m = v / w_turn
    dt = min(0.1, 0.05 / w_turn)
    x, y = veh.start_xy_m
    speed, th = veh.start_speed_m_s, veh.start_heading_rad
    a_max = max(veh.accel_bounds_m_s2[1], 1e-3)
    a_min = min(veh.accel_bounds_m_s2[0], -1e-3)
    rows: list[tuple[float, float, float, float, float]] = [(0.0, x, y, speed, th)]
    marks = []
    t = 0.0
    polygon_m = sum(
        float(np.hypot(*(b - a))) for a, b in zip([targets[-1], *targets[:-1]], targets, strict=True)
    )
    limit_s = 20.0 * (polygon_m / v + 2 * math.pi / w_turn) + 60.0
    steps = 0
    for target, tol in zip(targets, tols, strict=True):
        while math.hypot(target[0] - x, target[1] - y) > tol:
            steps += 1
            # a far site makes this loop long (10⁵–10⁶ steps at 500 km): a stop must not wait for it
            if t > limit_s or (steps % 20_000 == 0 and stop_requested() is not None):
                return None
            bearing = math.atan2(target[1] - y, target[0] - x)
            err = math.remainder(bearing - th, 2 * math.pi)
            side = 1.0 if err > 0 else -1.0
            cx, cy = x - side * radius_m * math.sin(th), y + side * radius_m * math.cos(th)
            inside = math.hypot(target[0] - cx, target[1] - cy) < radius_m * 1.05
            om = 0.0 if inside else float(np.clip(2.0 * err, w_lo, w_hi))
            acc = float(np.clip((v - speed) / dt, a_min, a_max))
            x += (speed * math.cos(th) + mu[0]) * dt
            y += (speed * math.sin(th) + mu[1]) * dt
            speed += acc * dt
            th += om * dt
            t += dt
            rows.append((t, x, y, speed, th))
        marks.append(t)
    return np.asarray(rows, dtype=float).T, marks
