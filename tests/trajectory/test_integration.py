"""The unicycle's closed-form step against RK4 and against the dense samples; RK4 stays the baseline."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.errors import InputError
from gcs_planner.trajectory import TrajectoryOptions, _nlp, plan_route
from gcs_planner.trajectory._nlp import _SERIES_PHI, _exact_interval, _interval_map
from gcs_planner.trajectory.robust import nominal_stage
from gcs_planner.trajectory.route import route_spec
from gcs_planner.trajectory.unicycle import UnicycleTranscription

EXACT = _exact_interval()
_GL_X, _GL_W = np.polynomial.legendre.leggauss(40)  # exact to round-off for |ω·dt| up to a few turns


def _quadrature(state, control, dt, mu):
    """x, y after ``dt`` by 40-point Gauss–Legendre of v·(cos θ, sin θ), v and θ linear in time."""
    t = 0.5 * (_GL_X + 1.0) * dt
    v = state[2] + control[0] * t
    th = state[3] + control[1] * t
    w = 0.5 * dt * _GL_W
    return np.array([state[0] + w @ (v * np.cos(th)) + mu[0] * dt, state[1] + w @ (v * np.sin(th)) + mu[1] * dt])


def _step(f, state, control, dt, mu):
    return np.asarray(f(state, control, dt, mu)).ravel()


@settings(max_examples=60)
@given(
    v0=st.floats(5.0, 60.0),
    th0=st.floats(-7.0, 7.0),
    a=st.floats(-3.0, 3.0),
    # turn rates across the series threshold (|ω·dt/2| < 1e-2) and well past it, zero included
    om=st.one_of(st.just(0.0), st.floats(-0.3, 0.3), st.floats(-1e-3, 1e-3)),
    dt=st.floats(0.5, 20.0),
    mu=st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)),
)
def test_closed_form_step_is_the_integral_of_the_motion(v0, th0, a, om, dt, mu):
    state = [10.0, -20.0, v0, th0]
    exact = _step(EXACT, state, [a, om], dt, list(mu))
    assert exact[2:] == pytest.approx([v0 + a * dt, th0 + om * dt], abs=1e-12)  # v, θ linear in time
    scale = max(1.0, abs(v0) * dt + abs(a) * dt * dt)
    assert np.max(np.abs(exact[:2] - _quadrature(state, [a, om], dt, mu))) <= 1e-11 * scale


def test_rk4_baseline_step_converges_to_the_closed_form():
    state, control, dt, mu = [0.0, 0.0, 30.0, 0.3], [1.5, 0.1], 8.0, [2.0, -1.0]
    exact = _step(EXACT, state, control, dt, mu)
    errors = [np.max(np.abs(_step(_interval_map(n), state, control, dt, mu)[:2] - exact[:2])) for n in (1, 2, 4)]
    # fourth order: halving the substep cuts the error about 16-fold
    assert errors[0] > 1e-6 and errors[1] < errors[0] / 10 and errors[2] < errors[1] / 10


@pytest.mark.parametrize("phi", [_SERIES_PHI * (1 - 1e-9), _SERIES_PHI * (1 + 1e-9)])
def test_no_jump_at_the_series_threshold(phi):
    # both sides of |ω·dt/2| = threshold: the series and the quotient agree to round-off, values
    # and first derivatives (IPOPT sees both)
    import casadi as ca

    dt = 10.0
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    out = EXACT(x, u, dt, ca.DM([0.0, 0.0]))
    jac = ca.Function("j", [x, u], [out, ca.jacobian(out, ca.vertcat(x, u))])
    om = 2 * phi / dt
    below = [np.asarray(m) for m in jac([0.0, 0.0, 30.0, 0.4], [1.0, om * (1 - 1e-7)])]
    above = [np.asarray(m) for m in jac([0.0, 0.0, 30.0, 0.4], [1.0, om * (1 + 1e-7)])]
    # the two points differ by 2e-7 of ω, so values move by about that share of their ω-slope
    assert np.allclose(below[0], above[0], rtol=1e-7, atol=1e-9)
    assert np.allclose(below[1], above[1], rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize(("integration", "tol_m"), [("exact", 1e-6), ("rk4", None)])
def test_solver_nodes_are_the_flown_positions(fx, integration, tol_m):
    # The dense samples fly the solution's controls by quadrature. With the closed form the solver's
    # own node positions are those flown ones to round-off; RK4's differ by its integration error.
    pb = fx.make_problem([(1500.0, 0.0), (1500.0, 1500.0)], disturbance=fx.paper_wind())
    tr = UnicycleTranscription(route_spec(pb, "uav1", ["1", "2"], TrajectoryOptions(K=6, integration=integration)))
    w = nominal_stage(tr).w
    assert w is not None
    _, xs, _, _ = _nlp.Layout(tr.structure).split(w)
    _, traj, idx = tr.sample(w)
    gap = np.max(np.hypot(traj.x_m[idx] - xs[0], traj.y_m[idx] - xs[1]))
    if tol_m is not None:
        assert gap <= tol_m
    else:
        assert 1e-6 < gap < 1.0


def test_rk4_baseline_gives_the_same_route_within_its_error(fx):
    pb = fx.make_problem([(1500.0, 0.0), (1500.0, 1500.0), (0.0, 1500.0)], disturbance=fx.paper_wind())
    exact = plan_route(pb, "uav1", ["1", "2", "3"], TrajectoryOptions(K=6))
    rk4 = plan_route(pb, "uav1", ["1", "2", "3"], TrajectoryOptions(K=6, integration="rk4"))
    assert exact.ok and rk4.ok
    assert (exact.integration, rk4.integration) == ("exact", "rk4")
    assert exact.total_time_s == pytest.approx(rk4.total_time_s, rel=1e-3)


def test_an_unknown_integration_is_refused_by_name(fx):
    pb = fx.make_problem([(1500.0, 0.0)])
    with pytest.raises(InputError, match="unknown integration 'euler'"):
        plan_route(pb, "uav1", ["1"], TrajectoryOptions(integration="euler"))
