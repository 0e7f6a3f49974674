"""Validation: Monte Carlo replay of plans under sampled wind, the paper's tables, figures and report.

``monte_carlo(plan, options)`` is the entry point (a JSON-ready report); :func:`run_plan` keeps the
sampled distances for figures. Figures live in :mod:`gcs_planner.validation.figures`, the HTML report
in :mod:`gcs_planner.validation.report`, the risk–time trade-off in :mod:`gcs_planner.validation.tradeoff`.
"""

from gcs_planner.validation.montecarlo import (
    NOISES,
    MonteCarloOptions,
    MonteCarloResult,
    RouteSamples,
    monte_carlo,
    run_monte_carlo,
    run_plan,
    sample_arrival_deviations,
    simulate_route,
)

__all__ = [
    "NOISES",
    "MonteCarloOptions",
    "MonteCarloResult",
    "RouteSamples",
    "monte_carlo",
    "run_monte_carlo",
    "run_plan",
    "sample_arrival_deviations",
    "simulate_route",
]
