"""Robust safety margins γ(T, δ) for the deviation accumulated over time T (paper §3.2.4–3.2.5).

``margin(time_s, delta, disturbance, method="exact", **options)`` is the one entry point; methods
live in an open registry (:data:`METHODS`, :func:`register_method`) so further models can be added as
modules of this package. :class:`MarginTable` tabulates γ over time and several δ for the lower level.
The paper's grid SDP (``grid-sdp``, :mod:`gcs_planner.margins.grid_sdp`) loads on first use, so code
that only needs the exact margin does not pay for importing cvxpy.
"""

from gcs_planner.margins._registry import (
    METHODS,
    MethodInfo,
    check_margin_inputs,
    margin,
    max_step_s,
    method_info,
    method_names,
    register_method,
)
from gcs_planner.margins.exact import box_binds, chebyshev_margin, exact_margin, worst_case_violation
from gcs_planner.margins.table import MarginTable

__all__ = [
    "METHODS",
    "MarginTable",
    "MethodInfo",
    "box_binds",
    "chebyshev_margin",
    "check_margin_inputs",
    "exact_margin",
    "margin",
    "max_step_s",
    "method_info",
    "method_names",
    "register_method",
    "worst_case_violation",
]
