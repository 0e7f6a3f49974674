"""The unicycle NLP: multiple shooting of the unicycle model with piecewise-constant controls.

The paper's flat double integrator (eq. 39–41) is the same continuous problem written in (vx, vy, ax,
ay); with piecewise-constant (ax, ay) and its quadratic limits imposed at the nodes only, the speed can
dip and the turn rate (v × a)/|v|² can exceed its bound between nodes. Here the states are
(x, y, v, θ) and the controls are the tangential acceleration a and the turn rate ω, both constant over
an interval: |a| and |ω| then hold everywhere by construction, v is linear in time within an interval
so its node bounds hold everywhere, and θ is linear too, so only the position needs integrating:
in closed form by default (:func:`_exact_interval`), or by RK4 with substeps (the baseline; speed
and heading come out exact either way). Every segment i has K intervals of free length T_i/K.

Only the structure (number of segments, K, terminal kind, solver options) goes into the compiled
solver; sites, mean wind and start heading are parameters, and start state, radii and limits are
bounds, so one ``nlpsol`` serves every route of that shape in a process.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from gcs_planner.trajectory._casadi import SolverCache, build_nlpsol

NX = 4  # x, y, v, θ
NU = 2  # a, ω


class SegmentGrid:
    """K steps in each of ``segments`` segments (the sites, then the return leg): what every
    transcription's structure shares. Subclasses are frozen dataclasses that declare the fields."""

    segments: int
    k: int

    @property
    def sites(self) -> int:
        return self.segments - 1

    @property
    def intervals(self) -> int:
        return self.segments * self.k


@dataclass(frozen=True)
class Structure(SegmentGrid):
    """The unicycle NLP's shape: one compiled solver per distinct value (the cache key)."""

    segments: int  # sites + 1 (the return leg)
    k: int
    terminal: str  # "position" | "state"
    substeps: int  # RK4 substeps per interval (1 with the closed form, which needs none)
    solver_options: tuple[tuple[str, Any], ...]
    integration: str = "exact"  # "exact" (closed form) | "rk4"

    @property
    def n_w(self) -> int:
        return self.segments + NX * (self.intervals + 1) + NU * self.intervals + 2 * self.sites


@dataclass(frozen=True)
class Layout:
    """Where each block of the decision vector w lives (T | X column-major | U column-major | D)."""

    s: Structure

    @property
    def t0(self) -> int:
        return 0

    @property
    def x0(self) -> int:
        return self.s.segments

    @property
    def u0(self) -> int:
        return self.x0 + NX * (self.s.intervals + 1)

    @property
    def d0(self) -> int:
        return self.u0 + NU * self.s.intervals

    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        w = np.asarray(w, dtype=float).ravel()
        t = w[: self.x0]
        x = w[self.x0 : self.u0].reshape(self.s.intervals + 1, NX).T
        u = w[self.u0 : self.d0].reshape(self.s.intervals, NU).T
        d = w[self.d0 :].reshape(self.s.sites, 2).T
        return t, x, u, d

    def join(self, t: np.ndarray, x: np.ndarray, u: np.ndarray, d: np.ndarray) -> np.ndarray:
        return np.concatenate(
            [np.ravel(t), np.asarray(x).T.ravel(), np.asarray(u).T.ravel(), np.asarray(d).T.ravel()]
        )


@dataclass(frozen=True)
class BuiltNlp:
    structure: Structure
    layout: Layout
    solver: ca.Function
    n_g_dyn: int
    n_g_wp_offset: int
    n_g_wp_radius: int


def _interval_map(substeps: int) -> ca.Function:
    """One interval by RK4 with ``substeps`` substeps (the baseline integration)."""
    s = ca.SX.sym("s", NX)
    u = ca.SX.sym("u", NU)
    dt = ca.SX.sym("dt")
    mu = ca.SX.sym("mu", 2)

    def f(z: ca.SX) -> ca.SX:
        return ca.vertcat(z[2] * ca.cos(z[3]) + mu[0], z[2] * ca.sin(z[3]) + mu[1], u[0], u[1])

    h = dt / substeps
    z = s
    for _ in range(substeps):
        k1 = f(z)
        k2 = f(z + h / 2 * k1)
        k3 = f(z + h / 2 * k2)
        k4 = f(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("interval", [s, u, dt, mu], [z])


# Below this half-turn |ω·h/2| (rad) the two shape functions are taken from their Taylor series:
# the quotients lose digits to cancellation there, and the series' next terms are below 1e-16.
_SERIES_PHI = 1e-2


def _exact_interval() -> ca.Function:
    """One interval in closed form: v and θ are linear in time, so ∫ v·e^{iθ} dt has one.

    With h the interval, φ = ω·h/2, the mid-interval heading θm = θ0 + φ and speed vm = v0 + a·h/2,
    ∫₀ʰ v·e^{iθ} dt = h·e^{iθm}·(vm·sinc φ + i·(a·h/2)·g(φ)), g(φ) = (sin φ − φ·cos φ)/φ².
    Exact where RK4 only approximates (the dense samples of :mod:`.sampling` integrate the same
    motion to round-off, so nodes and samples now agree), and a handful of operations where six RK4
    substeps took 48 sines and cosines: the function and Hessian evaluations were about 40 % of
    IPOPT's time (perf, 12-site template).
    """
    s = ca.SX.sym("s", NX)
    u = ca.SX.sym("u", NU)
    dt = ca.SX.sym("dt")
    mu = ca.SX.sym("mu", 2)
    v0, th0, a, om = s[2], s[3], u[0], u[1]
    phi = om * dt / 2
    small = ca.fabs(phi) < _SERIES_PHI
    safe = ca.if_else(small, _SERIES_PHI, phi)  # the quotient branch is evaluated too: keep it finite
    p2 = phi * phi
    sinc = ca.if_else(small, 1 - p2 / 6 + p2 * p2 / 120, ca.sin(safe) / safe)
    g = ca.if_else(small, phi / 3 - phi * p2 / 30 + phi * p2 * p2 / 840, (ca.sin(safe) - safe * ca.cos(safe)) / (safe * safe))
    c, sn = ca.cos(th0 + phi), ca.sin(th0 + phi)
    vm = v0 + a * dt / 2
    ah = a * dt / 2
    z = ca.vertcat(
        s[0] + dt * (vm * sinc * c - ah * g * sn + mu[0]),
        s[1] + dt * (vm * sinc * sn + ah * g * c + mu[1]),
        v0 + a * dt,
        th0 + om * dt,
    )
    return ca.Function("interval", [s, u, dt, mu], [z])


def _build(st: Structure) -> BuiltNlp:
    lay = Layout(st)
    w = ca.SX.sym("w", st.n_w)
    n_sites = st.sites
    p = ca.SX.sym("p", 2 * n_sites + 2)  # site xy…, μx, μy
    mu = p[2 * n_sites : 2 * n_sites + 2]
    seg_t = w[: st.segments]
    xs = ca.reshape(w[lay.x0 : lay.u0], NX, st.intervals + 1)
    us = ca.reshape(w[lay.u0 : lay.d0], NU, st.intervals)
    ds = ca.reshape(w[lay.d0 :], 2, n_sites) if n_sites else ca.SX(2, 0)
    interval = _exact_interval() if st.integration == "exact" else _interval_map(st.substeps)
    step = interval.map(st.intervals)
    dt_row = ca.repmat(seg_t.T / st.k, st.k, 1)  # K × S, column-major = segment by segment
    dt_row = ca.reshape(dt_row, 1, st.intervals)
    nxt = step(xs[:, :-1], us, dt_row, ca.repmat(mu, 1, st.intervals))
    g_dyn = ca.reshape(xs[:, 1:] - nxt, -1, 1)
    g_off = []
    g_rad = []
    for i in range(n_sites):
        node = (i + 1) * st.k
        g_off.append(xs[0:2, node] - p[2 * i : 2 * i + 2] - ds[:, i])
        g_rad.append(ca.sumsqr(ds[:, i]))
    # The terminal state's heading is a bound θ0 + 2πn on the last node (n from the initial guess),
    # not cos/sin equalities: those two rows depend on one variable and break IPOPT's LICQ.
    g = ca.vertcat(g_dyn, *g_off, *g_rad)
    solver = build_nlpsol("route", {"x": w, "p": p, "f": ca.sum1(seg_t), "g": g}, st.solver_options)
    return BuiltNlp(st, lay, solver, int(g_dyn.shape[0]), 2 * n_sites, n_sites)


SOLVERS: SolverCache[Structure, BuiltNlp] = SolverCache(_build)


def get_nlp(st: Structure) -> BuiltNlp:
    """The compiled solver for this structure (see :class:`SolverCache`)."""
    return SOLVERS.get(st)


def cache_size() -> int:
    return len(SOLVERS)
