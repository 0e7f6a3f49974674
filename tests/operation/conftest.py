"""Fixtures of the live-operation tests: the small plan (planned once) and emulated flights."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from ops_helpers import Flight, small_scenario  # noqa: E402

from gcs_planner.assignment import PlannerOptions, plan_problem  # noqa: E402
from gcs_planner.model import problem_from_scenario  # noqa: E402
from gcs_planner.plan import Plan  # noqa: E402
from gcs_planner.scenario import parse_scenario  # noqa: E402


@pytest.fixture(scope="session")
def small_plan() -> Plan:
    sc = parse_scenario(small_scenario())
    plan = plan_problem(problem_from_scenario(sc), PlannerOptions(budget_s=30, executor="inline"), scenario=sc)
    assert plan.ok, plan.reason
    return plan


@pytest.fixture
def flight() -> Any:
    made: list[Flight] = []

    def make(plan: Plan, **kw: Any) -> Flight:
        f = Flight(plan, **kw)
        made.append(f)
        return f

    yield make
    for f in made:
        f.close()
