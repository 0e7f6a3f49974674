"""The lower level: one UAV, one site sequence → minimum-time robust trajectory (paper §3.2.6, §4).

Stage 1 plans the nominal route (γ = 0, mean wind kept) and gives arrival times T̂_i; stage 2 plans
again with ε − γ(T̂_i, δ) and falls back to an exact pass where that radius is not positive (§4.2);
optionally the damped time–margin iteration of §4.3 follows. Every returned route with an ok status
has passed :func:`~gcs_planner.trajectory.check.check_route`.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.model import Problem, Vehicle
from gcs_planner.trajectory import _nlp
from gcs_planner.trajectory.check import check_route
from gcs_planner.trajectory.options import TRANSCRIPTIONS, TrajectoryOptions
from gcs_planner.trajectory.result import Arrival, RouteResult, RouteStatus, SolverStats, StepGrid, Trajectory
from gcs_planner.trajectory.sampling import sample_trajectory

MAX_K = 200

_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
_TIME = {"Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded"}
_INFEASIBLE = {"Infeasible_Problem_Detected"}


@dataclass(frozen=True)
class _Solve:
    status: RouteStatus
    ipopt_status: str
    w: np.ndarray | None
    lam_g: np.ndarray | None
    lam_x: np.ndarray | None
    iterations: int
    wall_time_s: float
    starts: int


@dataclass
class _Route:
    """Everything about one (problem, vehicle, sequence) that does not change between stages."""

    problem: Problem
    vehicle: Vehicle
    sequence: tuple[str, ...]
    sites_xy_m: np.ndarray  # 2 × N
    options: TrajectoryOptions
    structure: _nlp.Structure = field(init=False)

    def __post_init__(self) -> None:
        solver_options: dict[str, Any] = {
            # the monotone barrier update stalls in restoration on short turn-limited legs
            "ipopt.mu_strategy": "adaptive",
            "ipopt.tol": self.options.ipopt_tol,
            "ipopt.max_iter": self.options.ipopt_max_iter,
        }
        if self.options.max_wall_time_s is not None:
            solver_options["ipopt.max_wall_time"] = float(self.options.max_wall_time_s)
        solver_options.update(dict(self.options.ipopt_options))
        self.structure = _nlp.Structure(
            segments=len(self.sequence) + 1,
            k=self.options.k,
            terminal=self.problem.terminal,
            substeps=self.options.rk4_substeps or self._auto_substeps(),
            solver_options=tuple(sorted(solver_options.items())),
        )

    def _auto_substeps(self) -> int:
        veh = self.vehicle
        pts = np.column_stack([veh.start_xy_m, self.sites_xy_m, veh.start_xy_m])
        longest_leg_m = float(np.max(np.hypot(*np.diff(pts, axis=1)))) if pts.shape[1] > 1 else 0.0
        w_max = max(abs(w) for w in veh.turn_rate_bounds_rad_s)
        # the slowest plausible interval: the longest leg at mid speed, plus a half turn
        dt_s = (
            longest_leg_m / max(0.5 * sum(veh.speed_bounds_m_s), 1e-3) + math.pi / max(w_max, 1e-6)
        ) / self.options.k
        return int(np.clip(math.ceil(w_max * dt_s / 0.2), 1, 16))

    @property
    def eps_m(self) -> float:
        return self.vehicle.delivery_radius_m

    @property
    def mu(self) -> np.ndarray:
        return self.problem.disturbance.mu

    def params(self) -> np.ndarray:
        return np.concatenate([self.sites_xy_m.T.ravel(), self.mu])

    def bounds(self, radii_m: np.ndarray, end_heading_rad: float) -> tuple[np.ndarray, ...]:
        st, veh = self.structure, self.vehicle
        lay = _nlp.Layout(st)
        inf = np.inf
        n_nodes = st.intervals + 1
        t_lo, t_hi = segment_time_bounds(st.segments, st.k, self.options)
        x_lo = np.tile([[-inf], [-inf], [veh.speed_bounds_m_s[0]], [-inf]], (1, n_nodes))
        x_hi = np.tile([[inf], [inf], [veh.speed_bounds_m_s[1]], [inf]], (1, n_nodes))
        x0, y0 = veh.start_xy_m
        start = np.array([x0, y0, veh.start_speed_m_s, veh.start_heading_rad])
        x_lo[:, 0] = x_hi[:, 0] = start
        x_lo[0:2, -1] = x_hi[0:2, -1] = (x0, y0)
        if st.terminal == "state":
            x_lo[2, -1] = x_hi[2, -1] = veh.start_speed_m_s
            x_lo[3, -1] = x_hi[3, -1] = end_heading_rad
        u_lo = np.tile([[veh.accel_bounds_m_s2[0]], [veh.turn_rate_bounds_rad_s[0]]], (1, st.intervals))
        u_hi = np.tile([[veh.accel_bounds_m_s2[1]], [veh.turn_rate_bounds_rad_s[1]]], (1, st.intervals))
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

    def polygon_guess(self, speed_m_s: float, k: int | None = None) -> np.ndarray:
        """Straight legs at one speed with headings along the legs (unwrapped from the start heading)."""
        k = self.structure.k if k is None else k
        st = _nlp.Structure(self.structure.segments, k, self.structure.terminal, 1, ())
        lay = _nlp.Layout(st)
        veh = self.vehicle
        start = np.array(veh.start_xy_m, dtype=float)
        pts = np.column_stack([start, self.sites_xy_m, start])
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
            ground = v + float(np.dot(self.mu, d / length)) if length > 1e-6 else v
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
        """
        veh = self.vehicle
        vmin, vmax = veh.speed_bounds_m_s
        v = float(np.clip(speed_m_s, vmin, vmax))
        w_lo, w_hi = veh.turn_rate_bounds_rad_s
        w_turn = min(abs(w_lo), abs(w_hi))
        if w_turn <= 0.0:
            return None
        radius_m = v / w_turn
        eps = self.eps_m
        mu = self.mu
        targets = [*self.sites_xy_m.T, np.array(veh.start_xy_m, dtype=float)]
        tols = [capture * eps] * (len(targets) - 1) + [max(0.02 * eps, 0.5)]
        dt = min(0.1, 0.05 / w_turn)
        x, y = veh.start_xy_m
        speed, th = veh.start_speed_m_s, veh.start_heading_rad
        a_max = max(veh.accel_bounds_m_s2[1], 1e-3)
        a_min = min(veh.accel_bounds_m_s2[0], -1e-3)
        ts, xs, ys, vs, ths = [0.0], [x], [y], [speed], [th]
        marks = []
        t = 0.0
        limit_s = (
            20.0
            * (
                sum(
                    float(np.hypot(*(b - a)))
                    for a, b in zip([targets[-1], *targets[:-1]], targets, strict=True)
                )
                / v
                + 2 * math.pi / w_turn
            )
            + 60.0
        )
        for target, tol in zip(targets, tols, strict=True):
            while math.hypot(target[0] - x, target[1] - y) > tol:
                if t > limit_s:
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
                ts.append(t)
                xs.append(x)
                ys.append(y)
                vs.append(speed)
                ths.append(th)
            marks.append(t)
        k = self.structure.k
        lay = _nlp.Layout(self.structure)
        seg_edges = np.array([0.0, *marks])
        seg_t = np.maximum(np.diff(seg_edges), 0.02 * k)
        seg_edges = np.concatenate([[0.0], np.cumsum(seg_t)])
        node_t = np.concatenate(
            [[0.0], *[np.linspace(seg_edges[j], seg_edges[j + 1], k + 1)[1:] for j in range(len(seg_t))]]
        )
        tt = np.asarray(ts)
        states = np.vstack([np.interp(node_t, tt, np.asarray(c)) for c in (xs, ys, vs, ths)])
        dts = np.diff(node_t)
        u = np.vstack([np.diff(states[2]) / dts, np.diff(states[3]) / dts])
        u[0] = np.clip(u[0], veh.accel_bounds_m_s2[0], veh.accel_bounds_m_s2[1])
        u[1] = np.clip(u[1], w_lo, w_hi)
        d = states[0:2, [(i + 1) * k for i in range(len(self.sequence))]] - self.sites_xy_m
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


def segment_time_bounds(segments: int, k: int, options: TrajectoryOptions) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on each segment's duration; a segment's K equal steps must not exceed the margin's step."""
    t_hi = np.full(segments, 1e5)
    if options.max_step_s is not None:
        t_hi = np.minimum(t_hi, k * options.max_step_s)
    return np.minimum(np.full(segments, 0.01 * k), t_hi), t_hi


def step_limit_finding(options: TrajectoryOptions, node_t_s: np.ndarray) -> str:
    """Why a grid breaks the margin model's step assumption ("" when it does not)."""
    limit = options.max_step_s
    if limit is None or len(node_t_s) < 2:
        return ""
    longest = float(np.max(np.diff(node_t_s)))
    if longest <= limit * (1.0 + 1e-6):
        return ""
    return (
        f"the longest step is {longest:.3f} s but the {options.margin_method} margin holds only for "
        f"steps of at most step_s = {limit:g} s"
    )


def _solve(
    route: _Route, radii_m: np.ndarray, guesses: Sequence[Callable[[], tuple[np.ndarray, Any, Any]]]
) -> _Solve:
    nb = _nlp.get_nlp(route.structure)
    p = route.params()
    theta0 = route.vehicle.start_heading_rad

    def start_from(make: Callable[[], tuple[np.ndarray, Any, Any]]) -> Callable[[], dict[str, Any]]:
        def args() -> dict[str, Any]:
            w0, lam_x, lam_g = make()
            # the terminal heading's winding is the one nearest the guess's final heading
            guess_end = float(w0[nb.layout.u0 - 1])
            end_heading = theta0 + 2 * math.pi * round((guess_end - theta0) / (2 * math.pi))
            lbx, ubx, lbg, ubg = route.bounds(radii_m, end_heading)
            return solver_args(w0, p, (lbx, ubx, lbg, ubg), lam_x, lam_g)

        return args

    return solve_from_starts(nb.solver, [start_from(g) for g in guesses])


def solver_args(
    w0: np.ndarray,
    p: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    lam_x: Any = None,
    lam_g: Any = None,
) -> dict[str, Any]:
    """IPOPT's arguments for one start: the guess clipped into the bounds, multipliers if warm."""
    lbx, ubx, lbg, ubg = bounds
    args: dict[str, Any] = {"x0": np.clip(w0, lbx, ubx), "p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    if lam_x is not None:
        args["lam_x0"], args["lam_g0"] = lam_x, lam_g
    return args


def solve_from_starts(solver: Any, starts: Sequence[Callable[[], dict[str, Any]]]) -> _Solve:
    """IPOPT from each start in turn until one converges; IPOPT's return codes mapped to our statuses."""
    statuses: list[str] = []
    iters = 0
    wall = 0.0
    for n, make_args in enumerate(starts, start=1):
        args = make_args()
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN) in the callbacks
            statuses.append(f"casadi error: {exc}")
            wall += time.perf_counter() - t0
            continue
        wall += time.perf_counter() - t0
        stats = solver.stats()
        iters += int(stats.get("iter_count", 0))
        status = str(stats.get("return_status", "unknown"))
        statuses.append(status)
        if status in _OK:
            return _Solve(
                RouteStatus.OPTIMAL,
                status,
                np.asarray(sol["x"]).ravel(),
                np.asarray(sol["lam_g"]).ravel(),
                np.asarray(sol["lam_x"]).ravel(),
                iters,
                wall,
                n,
            )
        if status in _TIME:
            return _Solve(RouteStatus.TIME_LIMIT, status, None, None, None, iters, wall, n)
    final = (
        RouteStatus.INFEASIBLE
        if statuses and all(s in _INFEASIBLE for s in statuses)
        else RouteStatus.SOLVER_FAILED
    )
    return _Solve(final, "; ".join(statuses), None, None, None, iters, wall, len(statuses))


def _cold_starts(route: _Route) -> list[Callable[[], tuple[np.ndarray, Any, Any]]]:
    vmin, vmax = route.vehicle.speed_bounds_m_s
    k = route.structure.k

    def pursuit(speed_m_s: float) -> Callable[[], tuple[np.ndarray, Any, Any]]:
        def make() -> tuple[np.ndarray, Any, Any]:
            w = route.pursuit_guess(speed_m_s)
            return (route.polygon_guess(speed_m_s) if w is None else w), None, None

        return make

    starts: list[Callable[[], tuple[np.ndarray, Any, Any]]] = [
        lambda: (route.polygon_guess(0.5 * (vmin + vmax)), None, None),
        pursuit(vmin + 0.25 * (vmax - vmin)),
        pursuit(vmin),
    ]
    if k > 6:

        def coarse() -> tuple[np.ndarray, Any, Any]:
            sub = _Route(
                route.problem,
                route.vehicle,
                route.sequence,
                route.sites_xy_m,
                _replace_k(route.options, max(4, k // 3)),
            )
            radii = np.full(len(route.sequence), route.eps_m)
            res = _solve(
                sub,
                radii,
                [
                    lambda: (sub.polygon_guess(0.5 * (vmin + vmax)), None, None),
                    lambda: (sub.polygon_guess(vmin), None, None),
                ],
            )
            if res.w is None:
                return route.polygon_guess(vmax), None, None
            return route.interpolate(res.w, sub.structure.k), None, None

        starts.append(coarse)
    return starts


def _replace_k(options: TrajectoryOptions, k: int) -> TrajectoryOptions:

    return replace(options, K=k)


def _arrival_times(route: _Route, w: np.ndarray) -> np.ndarray:
    t, *_ = _nlp.Layout(route.structure).split(w)
    return np.cumsum(t)[: len(route.sequence)]


def _margins(route: _Route, times_s: np.ndarray) -> np.ndarray:
    from gcs_planner.margins import margin

    opts = dict(route.options.margin_options)
    return np.array(
        [
            margin(
                float(T), route.problem.delta, route.problem.disturbance, route.options.margin_method, **opts
            )
            for T in times_s
        ]
    )


class RoutePlanner:
    """Plans routes of one problem under one set of options.

    The compiled NLPs are cached per process (module level), so planners are cheap to make; each
    solve starts from its own straight-polygon guesses and warm-starts its later stages.
    """

    def __init__(self, problem: Problem, options: TrajectoryOptions = TrajectoryOptions()):
        if not 1 <= options.k <= MAX_K:
            # past a few hundred steps per segment the NLP takes minutes to build and solve, and the
            # K study shows no gain beyond K ≈ 40
            raise InputError(f"K must be between 1 and {MAX_K} steps per segment, got {options.K}")
        if not 0.0 < options.kappa < 1.0:
            raise InputError(f"the damping κ must lie in (0, 1), got {options.kappa}")
        if not all(0.0 < c < 1.0 for c in options.caps):
            raise InputError(f"the margin caps must be fractions of ε in (0, 1), got {options.caps}")
        if isinstance(options.refine_max_iterations, bool) or not (
            isinstance(options.refine_max_iterations, int) and options.refine_max_iterations >= 1
        ):
            # with no iteration the refined margins would be reported on the unmargined nominal path
            raise InputError(
                f"refine_max_iterations must be a whole number of at least 1, got {options.refine_max_iterations!r}"
            )
        if not (options.refine_tol_margin_m > 0.0 and options.refine_tol_time_s > 0.0):
            raise InputError(
                "the refinement tolerances must be positive, got "
                f"{options.refine_tol_margin_m} m and {options.refine_tol_time_s} s"
            )
        if options.sample_dt_s <= 0.0:
            raise InputError(f"sample_dt_s must be positive, got {options.sample_dt_s}")
        if options.transcription not in TRANSCRIPTIONS:
            raise InputError(
                f"unknown transcription {options.transcription!r}; choose one of {', '.join(TRANSCRIPTIONS)}"
            )
        self.problem = problem
        self.options = options

    def _route(self, vehicle_id: str, sequence: Sequence[str]) -> _Route:
        veh = self.problem.vehicle(vehicle_id)
        if isinstance(sequence, str):
            raise InputError(f"the sequence must be a list of site ids, got the string {sequence!r}")
        seq = tuple(str(s) for s in sequence)
        seen: set[str] = set()
        for s in seq:
            site = self.problem.site(s)
            if s in seen:
                raise InputError(f"site {s} appears twice in the sequence {','.join(seq)}")
            seen.add(s)
            if not veh.can_serve(site):
                raise InputError(
                    f"UAV {veh.id} cannot serve site {s}: it carries no {site.demand_type!r} "
                    f"(capacity {dict(veh.capacity)})"
                )
        xy = np.array([self.problem.site(s).xy_m for s in seq], dtype=float).T.reshape(2, len(seq))
        return _Route(self.problem, veh, seq, xy, self.options)

    def plan(self, vehicle_id: str, sequence: Sequence[str]) -> RouteResult:
        route: Any = self._route(vehicle_id, sequence)
        opts = self.options
        # The two-stage method below is shared; the transcription supplies the NLP, its cold starts
        # and the sampling of a solution.
        solve: Callable[..., _Solve] = _solve
        cold_starts: Callable[[Any], list[Callable[[], tuple[np.ndarray, Any, Any]]]] = _cold_starts
        arrival_times: Callable[[Any, np.ndarray], np.ndarray] = _arrival_times
        build: Callable[..., RouteResult] = self._result
        if opts.transcription == "paper-flat":
            from gcs_planner.trajectory import flat

            route = flat.FlatRoute(route)
            solve, cold_starts, arrival_times = flat.solve, flat.cold_starts, flat.arrival_times
            build = functools.partial(flat.result, self)
        robust = not opts.deterministic
        base: dict[str, Any] = {
            "vehicle_id": route.vehicle.id,
            "sequence": route.sequence,
            "robust": robust,
            "delta": self.problem.delta,
            "margin_method": opts.margin_method if robust else "none",
            "transcription": opts.transcription,
        }
        if not route.sequence:
            return RouteResult(
                RouteStatus.OPTIMAL,
                "no sites: the UAV stays at its start",
                total_time_s=0.0,
                solver=SolverStats(segments_k=opts.k),
                **base,
            )
        n = len(route.sequence)
        eps = route.eps_m
        stages: list[str] = []
        iters: list[int] = []
        walls: list[float] = []
        starts = 0

        def failed(res: _Solve, stage: str) -> RouteResult:
            reason = {
                RouteStatus.INFEASIBLE: f"{stage}: IPOPT found the route locally infeasible from every start ({res.ipopt_status})",
                RouteStatus.TIME_LIMIT: f"{stage}: stopped by the solver time limit of {opts.max_wall_time_s} s",
            }.get(res.status, f"{stage}: IPOPT failed from every start ({res.ipopt_status})")
            if opts.max_step_s is not None and res.status != RouteStatus.TIME_LIMIT:
                reason += (
                    f"; the {opts.margin_method} margin caps every step at step_s = {opts.max_step_s:g} s, "
                    f"so no segment may last longer than K × step_s = {opts.k * opts.max_step_s:g} s "
                    "(raise K or step_s)"
                )
            return RouteResult(
                res.status,
                reason,
                total_time_s=math.inf,
                solver=SolverStats(tuple(stages), tuple(iters), tuple(walls), starts, opts.k),
                **base,
            )

        def record(stage: str, res: _Solve) -> None:
            nonlocal starts
            stages.append(stage)
            iters.append(res.iterations)
            walls.append(res.wall_time_s)
            starts += res.starts

        def warm(res: _Solve) -> list[Callable[[], tuple[np.ndarray, Any, Any]]]:
            assert res.w is not None
            w = res.w
            return [lambda: (w, None, None), *cold_starts(route)]

        nominal = solve(route, np.full(n, eps), cold_starts(route))
        record("nominal", nominal)
        if nominal.w is None:
            return failed(nominal, "nominal stage")
        gammas = np.zeros(n)
        fallback = np.zeros(n, dtype=bool)
        notes = [""] * n
        final = nominal
        if robust:
            t_hat = arrival_times(route, nominal.w)
            g_hat = _margins(route, t_hat)
            if not opts.refine:
                for i, g in enumerate(g_hat):
                    if eps - g <= 0.0:
                        fallback[i] = True
                        notes[i] = (
                            f"γ(T̂ = {t_hat[i]:.1f} s) = {g:.1f} m ≥ ε = {eps:g} m: margin set to ε, "
                            "the nominal path passes through the site (§4.2)"
                        )
                gammas = np.where(fallback, eps, g_hat)
                final = solve(route, eps - gammas, warm(nominal))
                record("robust", final)
                if final.w is None:
                    return failed(final, "robust stage")
            else:
                cap0, cap1 = opts.caps
                gammas = np.minimum(g_hat, cap0 * eps)
                prev_t = None
                for it in range(1, opts.refine_max_iterations + 1):
                    res = solve(route, eps - gammas, warm(final))
                    record(f"refine-{it}", res)
                    if res.w is None:
                        return failed(res, f"refinement iteration {it}")
                    final = res
                    t_k = arrival_times(route, res.w)
                    g_tilde = _margins(route, t_k)
                    g_next = np.minimum(opts.kappa * gammas + (1.0 - opts.kappa) * g_tilde, cap1 * eps)
                    converged = np.max(np.abs(g_next - gammas)) < opts.refine_tol_margin_m and (
                        prev_t is not None and np.max(np.abs(t_k - prev_t)) < opts.refine_tol_time_s
                    )
                    if converged or it == opts.refine_max_iterations:
                        for i in range(n):
                            if (
                                g_tilde[i] > gammas[i] + opts.refine_tol_margin_m
                                and gammas[i] >= min(cap0, cap1) * eps - 1e-9
                            ):
                                fallback[i] = True
                                notes[i] = (
                                    f"γ(T = {t_k[i]:.1f} s) = {g_tilde[i]:.1f} m exceeds the cap; "
                                    f"margin held at {gammas[i]:.1f} m (§4.3)"
                                )
                        break
                    gammas, prev_t = g_next, t_k
        assert final.w is not None
        result = build(
            route,
            final.w,
            gammas,
            fallback,
            notes,
            base,
            SolverStats(tuple(stages), tuple(iters), tuple(walls), starts, opts.k),
        )
        broken = step_limit_finding(opts, result.steps.node_t_s) if result.ok and result.steps is not None else ""
        if broken:
            # the margins were computed under an assumption this grid does not meet: not a valid plan
            return replace(result, status=RouteStatus.SOLVER_FAILED, reason=broken, total_time_s=math.inf)
        return result

    def _result(
        self,
        route: _Route,
        w: np.ndarray,
        gammas: np.ndarray,
        fallback: np.ndarray,
        notes: list[str],
        base: dict[str, Any],
        stats: SolverStats,
    ) -> RouteResult:
        st = route.structure
        seg_t, xs, us, _ = _nlp.Layout(st).split(w)
        node_t = np.concatenate([[0.0], np.cumsum(np.repeat(seg_t / st.k, st.k))])
        veh = route.vehicle
        traj, node_idx = sample_trajectory(
            node_t,
            veh.start_speed_m_s,
            veh.start_heading_rad,
            veh.start_xy_m,
            us[0],
            us[1],
            route.mu,
            self.options.sample_dt_s,
        )
        result = assemble_result(route, node_t, traj, node_idx, gammas, fallback, notes, base, stats)
        findings = check_route(self.problem, veh.id, result, rel_tol=self.options.check_rel_tol)
        if findings:
            return replace(
                result,
                status=RouteStatus.SOLVER_FAILED,
                reason="solution failed the independent check: " + "; ".join(findings),
                total_time_s=math.inf,
            )
        return result


def assemble_result(
    route: Any,
    node_t: np.ndarray,
    traj: Trajectory,
    node_idx: np.ndarray,
    gammas: np.ndarray,
    fallback: np.ndarray,
    notes: list[str],
    base: dict[str, Any],
    stats: SolverStats,
) -> RouteResult:
    """A solved grid as a RouteResult (arrivals, status, reason); shared by every transcription.

    ``route`` gives ``sequence``, ``sites_xy_m`` (2 × N), ``eps_m`` and ``structure.k``; ``node_idx[k]``
    is the sample index of node k in ``traj``. The caller runs the independent check.
    """
    k = route.structure.k
    eps = route.eps_m
    arrival_node = tuple((i + 1) * k for i in range(len(route.sequence)))
    arrivals = []
    for i, site_id in enumerate(route.sequence):
        j = node_idx[arrival_node[i]]
        xy = (float(traj.x_m[j]), float(traj.y_m[j]))
        site = route.sites_xy_m[:, i]
        arrivals.append(
            Arrival(
                site=site_id,
                time_s=float(node_t[arrival_node[i]]),
                margin_m=float(gammas[i]),
                distance_m=float(math.hypot(xy[0] - site[0], xy[1] - site[1])),
                radius_m=float(max(eps - gammas[i], 0.0)),
                nominal_xy_m=xy,
                fallback=bool(fallback[i]),
                fallback_reason=notes[i],
            )
        )
    if fallback.any():
        status = RouteStatus.FALLBACK_USED
        reason = "margin fell back at site(s) " + ", ".join(
            s for s, f in zip(route.sequence, fallback, strict=True) if f
        )
    else:
        status, reason = RouteStatus.OPTIMAL, "locally optimal"
    return RouteResult(
        status,
        reason,
        total_time_s=float(node_t[-1]),
        arrivals=tuple(arrivals),
        trajectory=traj,
        steps=StepGrid(node_t, arrival_node),
        solver=stats,
        **base,
    )


def plan_route(
    problem: Problem,
    vehicle_id: str,
    sequence: Sequence[str],
    options: TrajectoryOptions = TrajectoryOptions(),
) -> RouteResult:
    """Minimum-time route of ``vehicle_id`` through ``sequence`` and back (see the module docstring).

    Raises :class:`InputError` for an unknown UAV or site, a repeated site, or a site the UAV cannot
    serve; every solver outcome, including failure, is a status in the returned result.
    """
    return RoutePlanner(problem, options).plan(vehicle_id, sequence)
