"""Upper level: which UAV serves which sites, in what order (paper §2.2.1, §5.2).

``plan_problem(problem, PlannerOptions(...))`` returns a :class:`~gcs_planner.plan.Plan` whose routes
were solved by the lower level at the default K and passed the constraint checker.
"""

from gcs_planner.assignment.bilevel import BilevelSettings
from gcs_planner.assignment.constraints import Instance, assignment_problems, build_instance, demand_bound
from gcs_planner.assignment.context import ProgressEvent
from gcs_planner.assignment.executor import local_pool, open_executor
from gcs_planner.assignment.ga import GASettings
from gcs_planner.assignment.planner import METHODS, PlannerOptions, plan_problem, small_enough_inline
from gcs_planner.assignment.surrogate import RouteEstimator, dubins_length

__all__ = [
    "METHODS",
    "BilevelSettings",
    "GASettings",
    "Instance",
    "PlannerOptions",
    "ProgressEvent",
    "RouteEstimator",
    "assignment_problems",
    "build_instance",
    "demand_bound",
    "dubins_length",
    "local_pool",
    "open_executor",
    "plan_problem",
    "small_enough_inline",
]
