"""Margin lookup table over accumulated time and several δ, as the lower level uses it (paper §3.2.5)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.margins._registry import check_margin_inputs, margin, method_info
from gcs_planner.model import Disturbance

_DEFAULT_TIMES_S = np.arange(0, 3601, 10, dtype=float)


@dataclass(frozen=True)
class MarginTable:
    """γ (m) tabulated at ``times_s`` for each of ``deltas``; ``margins_m[i, j]`` is for δ_i at T_j.

    Calling the table interpolates linearly in time. Outside the tabulated times it computes the margin
    directly instead of extrapolating: γ grows without bound in T, so holding the last value would be
    optimistic.
    """

    disturbance: Disturbance
    deltas: tuple[float, ...]
    times_s: np.ndarray
    margins_m: np.ndarray
    method: str = "exact"
    options: tuple[tuple[str, Any], ...] = field(default=())

    @classmethod
    def build(
        cls,
        disturbance: Disturbance,
        deltas: Iterable[float] = (0.01, 0.05, 0.1),
        times_s: Iterable[float] | np.ndarray = _DEFAULT_TIMES_S,
        method: str = "exact",
        **options: Any,
    ) -> MarginTable:
        deltas_t = tuple(float(d) for d in deltas)
        if not deltas_t:
            raise InputError("a margin table needs at least one δ")
        if len(set(deltas_t)) != len(deltas_t):
            raise InputError(f"a margin table's δ values must be distinct, got {deltas_t}")
        times = np.array(list(times_s) if not isinstance(times_s, np.ndarray) else times_s, dtype=float)
        if times.ndim != 1 or times.size == 0:
            raise InputError("a margin table needs a non-empty one-dimensional list of times")
        if not np.all(np.isfinite(times)):
            raise InputError("a margin table's times must be finite numbers of seconds")
        if np.any(np.diff(times) <= 0):
            raise InputError("a margin table's times must be strictly increasing")
        method_info(method)
        for d in deltas_t:
            check_margin_inputs(float(times[0]), d, disturbance)
        values = np.array(
            [[margin(float(t), d, disturbance, method, **options) for t in times] for d in deltas_t], dtype=float
        )
        times.setflags(write=False)
        values.setflags(write=False)
        return cls(disturbance, deltas_t, times, values, method, tuple(sorted(options.items())))

    def _row(self, delta: float) -> int:
        for i, d in enumerate(self.deltas):
            if math.isclose(d, delta, rel_tol=1e-12, abs_tol=0.0):
                return i
        raise InputError(
            f"δ = {delta!r} is not in this margin table; tabulated δ: {', '.join(f'{d:g}' for d in self.deltas)}"
        )

    def __call__(self, time_s: float, delta: float) -> float:
        row = self._row(delta)
        if not math.isfinite(time_s):
            raise InputError(f"time_s must be a finite number of seconds, got {time_s!r}")
        if time_s <= 0.0:
            return 0.0
        if time_s < self.times_s[0] or time_s > self.times_s[-1]:
            return margin(time_s, self.deltas[row], self.disturbance, self.method, **dict(self.options))
        return float(np.interp(time_s, self.times_s, self.margins_m[row]))

    def upper(self, time_s: float, delta: float) -> float:
        """The value at the next tabulated time at or after ``time_s``: never below the true margin.

        Linear interpolation of a concave γ(T) (√T where the box does not bind) falls slightly below
        it between nodes; this is the guaranteed-safe alternative.
        """
        row = self._row(delta)
        if not math.isfinite(time_s):
            raise InputError(f"time_s must be a finite number of seconds, got {time_s!r}")
        if time_s <= 0.0:
            return 0.0
        if time_s < self.times_s[0] or time_s > self.times_s[-1]:
            return margin(time_s, self.deltas[row], self.disturbance, self.method, **dict(self.options))
        j = int(np.searchsorted(self.times_s, time_s, side="left"))
        return float(self.margins_m[row, j])

    def rows(self) -> list[dict[str, Any]]:
        return [
            {"time_s": float(t), "delta": d, "margin_m": float(self.margins_m[i, j]), "method": self.method}
            for i, d in enumerate(self.deltas)
            for j, t in enumerate(self.times_s)
        ]
