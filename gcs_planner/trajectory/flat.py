"""The paper's own lower-level transcription (§3.1 eq. 39–50, §3.2.6 eq. 106), kept as a baseline.

State X̃ = (x, y, vx, vy) with v the airspeed vector, control ũ = (ax, ay) constant over each of the K
steps of a segment, step length Δt_i = T_i/K free per segment, and the exact discretisation of
eq. 52: p_{k+1} = p_k + Δt (v_k + μ) + Δt²/2 a_k, v_{k+1} = v_k + Δt a_k. The limits are the
quadratic forms of eq. 46–50, imposed at the nodes only (node k with the control of step k):

    vmin² ≤ |v_k|² ≤ vmax²
    (v_k · a_k)² ≤ amax² |v_k|²                 (symmetric accel bounds, the paper's form)
    amin |v_k| ≤ v_k · a_k ≤ amax |v_k|         (asymmetric bounds: the squared form would lose the sign)
    ωmin |v_k|² ≤ v_k × a_k ≤ ωmax |v_k|²

Between nodes nothing is imposed: with a constant a, v(t) = v_k + a t is affine, so |v| can dip under
vmin, the turn rate (v × a)/|v|² — v × a is constant over the step — peaks where |v| is least, and the
tangential acceleration (v · a)/|v| grows monotonically over the step, so it is largest just before the
next node, where the node constraint applies to the *next* control. The sampled trajectory includes
both points of every step, so the independent check and :func:`limit_excess` see the worst case.

The two-stage robust method, fallback and refinement are the planner's own (shared with the unicycle
transcription); only the NLP, its initial guesses and the sampling differ. Results are checked by the
same :func:`~gcs_planner.trajectory.check.check_route`, but for this baseline the findings are kept in
``RouteResult.violations`` instead of turning the status into a failure: measuring them is the point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from gcs_planner.model import Problem, Vehicle
from gcs_planner.trajectory import _nlp
from gcs_planner.trajectory._casadi import (
    Bounds,
    Guess,
    SolveOutcome,
    SolverArgs,
    SolverCache,
    build_nlpsol,
    solve_from_starts,
    solver_args,
)
from gcs_planner.trajectory.result import RouteResult, Trajectory
from gcs_planner.trajectory.transcription import RouteSpec, Transcription, uniform_node_times
from gcs_planner.trajectory.unicycle import UnicycleTranscription

NX = 4  # x, y, vx, vy
NU = 2  # ax, ay


@dataclass(frozen=True)
class FlatStructure(_nlp.SegmentGrid):
    """The flat NLP's shape: one compiled solver per distinct value (the cache key)."""

    segments: int  # sites + 1 (the return leg)
    k: int
    terminal: str  # "position" | "state"
    symmetric_accel: bool  # the paper's squared form; the signed pair otherwise
    solver_options: tuple[tuple[str, Any], ...]

    @property
    def layout(self) -> _nlp.Layout:
        # same block shapes as the unicycle's decision vector (4 states, 2 controls per step)
        return _nlp.Layout(_nlp.Structure(self.segments, self.k, self.terminal, 1, ()))


@dataclass(frozen=True)
class BuiltFlatNlp:
    structure: FlatStructure
    solver: ca.Function
    n_g_dyn: int
    n_g_wp_offset: int
    n_g_wp_radius: int
    n_g_speed: int
    n_g_accel: int
    n_g_turn: int


def _build(st: FlatStructure) -> BuiltFlatNlp:
    lay = st.layout
    n_sites, n = st.sites, st.intervals
    w = ca.SX.sym("w", lay.d0 + 2 * n_sites)
    p = ca.SX.sym("p", 2 * n_sites + 6)  # site xy…, μx, μy, amin, amax, ωmin, ωmax
    mu = p[2 * n_sites : 2 * n_sites + 2]
    a_min, a_max, w_min, w_max = (p[2 * n_sites + 2 + j] for j in range(4))
    seg_t = w[: st.segments]
    xs = ca.reshape(w[lay.x0 : lay.u0], NX, n + 1)
    us = ca.reshape(w[lay.u0 : lay.d0], NU, n)
    ds = ca.reshape(w[lay.d0 :], 2, n_sites) if n_sites else ca.SX(2, 0)
    dt = ca.reshape(ca.repmat(seg_t.T / st.k, st.k, 1), 1, n)
    dt2 = ca.repmat(dt, 2, 1)
    pos, vel = xs[0:2, :-1], xs[2:4, :-1]
    # eq. 52: A_d X + B_d u + C_d μ, exact for piecewise-constant acceleration
    nxt = ca.vertcat(pos + dt2 * (vel + ca.repmat(mu, 1, n)) + 0.5 * dt2**2 * us, vel + dt2 * us)
    g_dyn = ca.reshape(xs[:, 1:] - nxt, -1, 1)
    g_off, g_rad = [], []
    for i in range(n_sites):
        node = (i + 1) * st.k
        g_off.append(xs[0:2, node] - p[2 * i : 2 * i + 2] - ds[:, i])
        g_rad.append(ca.sumsqr(ds[:, i]))
    # node 0 is the fixed start: its speed row would be constant (and active when v0 = vmin)
    speed2_all = xs[2, :] ** 2 + xs[3, :] ** 2
    g_speed = speed2_all[1:].T
    vx, vy, ax, ay = xs[2, :-1], xs[3, :-1], us[0, :], us[1, :]
    s2 = speed2_all[:-1]
    dot = vx * ax + vy * ay
    cross = vx * ay - vy * ax
    if st.symmetric_accel:
        g_acc = (dot**2 - a_max**2 * s2).T
    else:
        speed = ca.sqrt(s2)
        g_acc = ca.vertcat((dot - a_max * speed).T, (dot - a_min * speed).T)
    g_turn = ca.vertcat((cross - w_max * s2).T, (cross - w_min * s2).T)
    g = ca.vertcat(g_dyn, *g_off, *g_rad, g_speed, g_acc, g_turn)
    nlp = {"x": w, "p": p, "f": ca.sum1(seg_t), "g": g}
    solver = build_nlpsol("route_flat", nlp, st.solver_options)
    return BuiltFlatNlp(
        st,
        solver,
        int(g_dyn.shape[0]),
        2 * n_sites,
        n_sites,
        int(g_speed.shape[0]),
        int(g_acc.shape[0]),
        int(g_turn.shape[0]),
    )


SOLVERS: SolverCache[FlatStructure, BuiltFlatNlp] = SolverCache(_build)


def get_nlp(st: FlatStructure) -> BuiltFlatNlp:
    """The compiled solver for this structure (see :class:`~._casadi.SolverCache`)."""
    return SOLVERS.get(st)


def cache_size() -> int:
    return len(SOLVERS)


def _symmetric(veh: Vehicle) -> bool:
    lo, hi = veh.accel_bounds_m_s2
    return abs(lo + hi) <= 1e-12 * max(abs(lo), abs(hi), 1.0)


class PaperFlatTranscription(Transcription):
    """The paper's flat double integrator with node-only limits; guesses come from the unicycle's."""

    name = "paper-flat"
    keeps_violations = True  # measuring what the node-only limits let through is the point

    def __init__(self, route: RouteSpec):
        super().__init__(route)
        self.guide = UnicycleTranscription(route)
        s = self.guide.structure
        self.structure = FlatStructure(
            segments=s.segments,
            k=s.k,
            terminal=s.terminal,
            symmetric_accel=_symmetric(route.vehicle),
            solver_options=s.solver_options,
        )

    def params(self) -> np.ndarray:
        """The NLP's parameters: site positions, μ, then the accel and turn-rate bounds."""
        veh = self.route.vehicle
        return np.concatenate(
            [
                self.route.sites_xy_m.T.ravel(),
                self.route.mu,
                np.array([*veh.accel_bounds_m_s2, *veh.turn_rate_bounds_rad_s], dtype=float),
            ]
        )

    def bounds(self, radii_m: np.ndarray) -> Bounds:
        """Variable and constraint bounds for waypoint radii ``radii_m``."""
        st, veh = self.structure, self.route.vehicle
        lay = st.layout
        nb = get_nlp(st)
        inf = np.inf
        n_nodes = st.intervals + 1
        vmin, vmax = veh.speed_bounds_m_s
        amin, amax = veh.accel_bounds_m_s2
        wmin, wmax = veh.turn_rate_bounds_rad_s
        t_lo, t_hi = self.segment_time_bounds()
        # |vx|, |vy| ≤ vmax and the |a| box below are implied by the node constraints (for vmin > 0);
        # they only keep IPOPT's iterates in a sane region
        x_lo = np.tile([[-inf], [-inf], [-vmax], [-vmax]], (1, n_nodes))
        x_hi = np.tile([[inf], [inf], [vmax], [vmax]], (1, n_nodes))
        x0, y0 = veh.start_xy_m
        vx0, vy0 = veh.start_velocity_m_s
        x_lo[:, 0] = x_hi[:, 0] = (x0, y0, vx0, vy0)
        x_lo[0:2, -1] = x_hi[0:2, -1] = self.route.return_xy_m
        if st.terminal == "state":
            v_end, th_end = self.route.return_speed_m_s, self.route.return_heading_rad
            x_lo[2:4, -1] = x_hi[2:4, -1] = (v_end * math.cos(th_end), v_end * math.sin(th_end))
        a_box = math.hypot(max(abs(amin), abs(amax)), max(abs(wmin), abs(wmax)) * vmax)
        u_lo = np.full((NU, st.intervals), -a_box)
        u_hi = np.full((NU, st.intervals), a_box)
        r = np.maximum(np.asarray(radii_m, dtype=float), 0.0)
        d_lo, d_hi = np.vstack([-r, -r]), np.vstack([r, r])
        lbx = lay.join(t_lo, x_lo, u_lo, d_lo)
        ubx = lay.join(t_hi, x_hi, u_hi, d_hi)
        # an exact pass (radius 0) is held by the offset bounds; its quadratic row is released
        rad_ub = np.where(r > 0.0, r**2, np.inf)
        zeros = np.zeros(nb.n_g_dyn + nb.n_g_wp_offset)
        n = st.intervals
        if st.symmetric_accel:
            acc_lo, acc_hi = np.full(n, -inf), np.zeros(n)
        else:
            acc_lo = np.concatenate([np.full(n, -inf), np.zeros(n)])
            acc_hi = np.concatenate([np.zeros(n), np.full(n, inf)])
        lbg = np.concatenate(
            [
                zeros,
                np.full(nb.n_g_wp_radius, -inf),
                np.full(nb.n_g_speed, vmin**2),
                acc_lo,
                np.full(n, -inf),
                np.zeros(n),
            ]
        )
        ubg = np.concatenate(
            [zeros, rad_ub, np.full(nb.n_g_speed, vmax**2), acc_hi, np.zeros(n), np.full(n, inf)]
        )
        return lbx, ubx, lbg, ubg

    def solve(self, radii_m: np.ndarray, guesses: Sequence[Guess]) -> SolveOutcome:
        nb = get_nlp(self.structure)
        p = self.params()
        bounds = self.bounds(radii_m)

        def start_from(make: Guess) -> SolverArgs:
            return lambda: solver_args(make(), p, bounds)

        return solve_from_starts(nb.solver, [start_from(g) for g in guesses])

    def segment_times(self, w: np.ndarray) -> np.ndarray:
        return self.structure.layout.split(w)[0]

    def sample(self, w: np.ndarray) -> tuple[np.ndarray, Trajectory, np.ndarray]:
        seg_t, xs, us, _ = self.structure.layout.split(w)
        node_t = uniform_node_times(seg_t, self.k)
        traj, node_idx = sample_flat(node_t, xs, us, self.route.mu, self.route.options.sample_dt_s)
        return node_t, traj, node_idx

    def cold_starts(self) -> list[Guess]:
        """The unicycle's cold starts (polygon, pursuit flights) in flat coordinates, then a coarse-K solve."""
        vmin, vmax = self.route.vehicle.speed_bounds_m_s
        k = self.k

        def pursuit(speed_m_s: float) -> Guess:
            def make() -> np.ndarray:
                w = self.guide.pursuit_guess(speed_m_s)
                if w is None:
                    w = self.guide.polygon_guess(speed_m_s, k)
                return self._from_unicycle(w, k)

            return make

        starts: list[Guess] = [
            self._polygon(0.5 * (vmin + vmax)),
            pursuit(vmin + 0.25 * (vmax - vmin)),
            pursuit(vmin),
        ]
        if k > 6:
            starts.append(self._coarse_guess)
        return starts

    def _polygon(self, speed_m_s: float) -> Guess:
        return lambda: self._from_unicycle(self.guide.polygon_guess(speed_m_s, self.k), self.k)

    def _coarse_guess(self) -> np.ndarray:
        """A flat solve on K/3 steps from polygon guesses, resampled onto this K."""
        vmin, vmax = self.route.vehicle.speed_bounds_m_s
        k_c = max(4, self.k // 3)
        sub = PaperFlatTranscription(self.route.with_k(k_c))
        radii = np.full(len(self.route.sequence), self.route.eps_m)
        res = sub.solve(radii, [sub._polygon(0.5 * (vmin + vmax)), sub._polygon(vmin)])
        if res.w is None:
            return self._from_unicycle(self.guide.polygon_guess(vmax, self.k), self.k)
        t, xs, _, d = sub.structure.layout.split(res.w)
        return self._resample(t, xs, d, k_c)

    def _from_unicycle(self, w_uni: np.ndarray, k_uni: int) -> np.ndarray:
        """A unicycle-coordinates guess (on K = ``k_uni``) as a flat one on this K."""
        st = self.structure
        src = _nlp.Layout(_nlp.Structure(st.segments, k_uni, st.terminal, 1, ()))
        t, xs, _, d = src.split(w_uni)
        return self._resample(t, np.vstack([xs[0], xs[1], xs[2] * np.cos(xs[3]), xs[2] * np.sin(xs[3])]), d, k_uni)

    def _resample(self, t: np.ndarray, xs: np.ndarray, d: np.ndarray, k_from: int) -> np.ndarray:
        """Flat node states on K = ``k_from`` onto this K; controls from the velocity differences."""
        st = self.structure
        k = st.k
        s_from = np.linspace(0.0, 1.0, k_from + 1)
        s_to = np.linspace(0.0, 1.0, k + 1)
        out = np.empty((NX, st.intervals + 1))
        for j in range(st.segments):
            seg = xs[:, j * k_from : (j + 1) * k_from + 1]
            for r in range(NX):
                out[r, j * k : (j + 1) * k + 1] = np.interp(s_to, s_from, seg[r])
        dts = np.repeat(np.asarray(t, dtype=float) / k, k)
        u = np.diff(out[2:4], axis=1) / dts
        return st.layout.join(t, out, u, d)

def sample_flat(
    node_t_s: np.ndarray, states: np.ndarray, accel_m_s2: np.ndarray, mu_m_s: np.ndarray, sample_dt_s: float
) -> tuple[Trajectory, np.ndarray]:
    """Fly the piecewise-constant (ax, ay) from each node in closed form; return samples and node indices.

    Besides a regular grid, every step is sampled where its speed is least (the turn-rate peak) and
    just before its end (the tangential-acceleration peak), so the samples hold each step's extremes.
    Positions and velocities restart from the node values, which equal the flown motion because the
    discretisation is exact.
    """
    dts = np.diff(node_t_s)
    chunks_t: list[np.ndarray] = []
    chunks_k: list[np.ndarray] = []
    node_idx = np.empty(len(node_t_s), dtype=int)
    j = 0
    for k, dt in enumerate(dts):
        m = max(1, math.ceil(dt / sample_dt_s - 1e-9))
        taus = list(np.arange(m) * (dt / m))
        a = accel_m_s2[:, k]
        v = states[2:4, k]
        aa = float(a @ a)
        if aa > 0.0:
            tau_min = -float(v @ a) / aa
            if 0.0 < tau_min < dt:
                taus.append(tau_min)
        taus.append(dt * (1.0 - 1e-6))
        tau = np.unique(np.asarray(taus))
        # drop extra points that nearly coincide with grid points (finite differences would be noisy)
        keep = np.concatenate([[True], np.diff(tau) > 1e-7 * dt])
        tau = tau[keep]
        node_idx[k] = j
        chunks_t.append(tau)
        chunks_k.append(np.full(tau.size, k))
        j += tau.size
    node_idx[-1] = j
    tau_all = np.concatenate([*chunks_t, [0.0]])
    k_all = np.concatenate([*chunks_k, [len(dts)]]).astype(int)
    n_steps = len(dts)
    # the end node carries the last step's control (there is no next one)
    a_all = accel_m_s2[:, np.minimum(k_all, n_steps - 1)]
    x_k = states[:, k_all]
    t = node_t_s[k_all] + tau_all
    vx = x_k[2] + a_all[0] * tau_all
    vy = x_k[3] + a_all[1] * tau_all
    x = x_k[0] + (x_k[2] + mu_m_s[0]) * tau_all + 0.5 * a_all[0] * tau_all**2
    y = x_k[1] + (x_k[3] + mu_m_s[1]) * tau_all + 0.5 * a_all[1] * tau_all**2
    speed = np.hypot(vx, vy)
    s = np.maximum(speed, 1e-12)
    traj = Trajectory(
        t_s=t,
        x_m=x,
        y_m=y,
        vx_m_s=vx,
        vy_m_s=vy,
        ax_m_s2=a_all[0],
        ay_m_s2=a_all[1],
        speed_m_s=speed,
        tangential_accel_m_s2=(vx * a_all[0] + vy * a_all[1]) / s,
        turn_rate_rad_s=(vx * a_all[1] - vy * a_all[0]) / s**2,
    )
    return traj, node_idx


def limit_excess(problem: Problem, vehicle_id: str, route: RouteResult) -> dict[str, float]:
    """How far the sampled trajectory exceeds each limit, relative to the bound (0 = within it).

    Uses the reported analytic values at the samples; both transcriptions sample each step's extremes.

    Parameters
    ----------
    problem : Problem
        The problem the route was planned for.
    vehicle_id : str
        Whose limits apply.
    route : RouteResult
        The route (its trajectory samples are read).

    Returns
    -------
    dict of str to float
        ``turn_rate``, ``min_speed``, ``max_speed``, ``tangential_accel``: the excess as a fraction of
        the bound (0.4 = 40 % beyond it; the larger side for two-sided limits).
    """
    veh = problem.vehicle(vehicle_id)
    tr = route.trajectory
    if tr is None:
        return {"turn_rate": 0.0, "min_speed": 0.0, "max_speed": 0.0, "tangential_accel": 0.0}

    def two_sided(values: np.ndarray, lo: float, hi: float) -> float:
        up = (float(np.max(values)) - hi) / abs(hi) if hi != 0 else 0.0
        down = (lo - float(np.min(values))) / abs(lo) if lo != 0 else 0.0
        return max(0.0, up, down)

    vmin, vmax = veh.speed_bounds_m_s
    speed = np.asarray(tr.speed_m_s, dtype=float)
    return {
        "turn_rate": two_sided(np.asarray(tr.turn_rate_rad_s, float), *veh.turn_rate_bounds_rad_s),
        "min_speed": max(0.0, (vmin - float(np.min(speed))) / vmin) if vmin > 0 else 0.0,
        "max_speed": max(0.0, (float(np.max(speed)) - vmax) / vmax),
        "tangential_accel": two_sided(np.asarray(tr.tangential_accel_m_s2, float), *veh.accel_bounds_m_s2),
    }
