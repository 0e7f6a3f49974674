"""Dense sampling of a solved transcription: the trajectory the vehicle is asked to fly."""

from __future__ import annotations

import numpy as np

from gcs_planner.trajectory.result import Trajectory

# Gauss–Legendre on [0, 1]: with v and θ linear over a sample step, 6 points integrate v·cos θ to
# round-off for the heading changes a turn-rate limit allows.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def sample_trajectory(
    node_t_s: np.ndarray,
    speed0_m_s: float,
    heading0_rad: float,
    xy0_m: tuple[float, float],
    accel_m_s2: np.ndarray,
    turn_rate_rad_s: np.ndarray,
    mu_m_s: np.ndarray,
    sample_dt_s: float,
) -> tuple[Trajectory, np.ndarray]:
    """Fly the piecewise-constant controls from the start state; return the samples and node indices.

    Speed and heading are propagated in closed form from the start (v and θ are linear within an
    interval), positions by quadrature, so the samples are the exact response to the controls rather
    than the solver's node values.
    """
    dts = np.diff(node_t_s)
    n_sub = np.maximum(1, np.ceil(dts / sample_dt_s - 1e-9).astype(int))
    total = int(n_sub.sum())
    t = np.empty(total + 1)
    v = np.empty(total + 1)
    th = np.empty(total + 1)
    a = np.empty(total + 1)
    om = np.empty(total + 1)
    node_idx = np.empty(len(node_t_s), dtype=int)
    j = 0
    v_k, th_k = float(speed0_m_s), float(heading0_rad)
    for k, (dt, m) in enumerate(zip(dts, n_sub, strict=True)):
        node_idx[k] = j
        tau = np.arange(m) * (dt / m)
        t[j : j + m] = node_t_s[k] + tau
        v[j : j + m] = v_k + accel_m_s2[k] * tau
        th[j : j + m] = th_k + turn_rate_rad_s[k] * tau
        a[j : j + m] = accel_m_s2[k]
        om[j : j + m] = turn_rate_rad_s[k]
        v_k += accel_m_s2[k] * dt
        th_k += turn_rate_rad_s[k] * dt
        j += m
    node_idx[-1] = j
    t[j] = node_t_s[-1]
    v[j], th[j] = v_k, th_k
    a[j] = accel_m_s2[-1] if len(accel_m_s2) else 0.0
    om[j] = turn_rate_rad_s[-1] if len(turn_rate_rad_s) else 0.0

    h = np.diff(t)
    # the control of each sample step is the one of the interval it lies in (a[:-1], om[:-1])
    tq = _GL_X[None, :] * h[:, None]
    vq = v[:-1, None] + a[:-1, None] * tq
    thq = th[:-1, None] + om[:-1, None] * tq
    dx = (vq * np.cos(thq)) @ _GL_W * h + mu_m_s[0] * h
    dy = (vq * np.sin(thq)) @ _GL_W * h + mu_m_s[1] * h
    x = xy0_m[0] + np.concatenate([[0.0], np.cumsum(dx)])
    y = xy0_m[1] + np.concatenate([[0.0], np.cumsum(dy)])
    c, s = np.cos(th), np.sin(th)
    traj = Trajectory(
        t_s=t,
        x_m=x,
        y_m=y,
        vx_m_s=v * c,
        vy_m_s=v * s,
        ax_m_s2=a * c - v * om * s,
        ay_m_s2=a * s + v * om * c,
        speed_m_s=v,
        tangential_accel_m_s2=a,
        turn_rate_rad_s=om,
    )
    return traj, node_idx
