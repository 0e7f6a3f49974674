import math
import re
import threading

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs_planner.assignment import (
    BilevelSettings,
    GASettings,
    PlannerOptions,
    assignment_problems,
    build_instance,
    plan_problem,
    small_enough_inline,
)
from gcs_planner.assignment.executor import INLINE_SITES
from gcs_planner.errors import InputError
from gcs_planner.plan import Plan, PlanStatus
from gcs_planner.trajectory import TrajectoryOptions, check_route, plan_route

from .conftest import build, scenario_dict, vehicle

INLINE = PlannerOptions(executor="inline", deterministic=True)


def test_hand_solvable_two_rows_each_uav_takes_its_own_row(two_rows):
    sc, pb = two_rows
    plan = plan_problem(pb, INLINE, scenario=sc)
    assert plan.status == PlanStatus.OPTIMAL and plan.search["stop_reason"] == "exhaustive"
    assert set(plan.vehicle("south").sequence) == {"a1", "a2"}
    assert set(plan.vehicle("north").sequence) == {"b1", "b2"}
    # the two rows are mirror images: both UAVs need the same time
    t_s, t_n = plan.vehicle("south").route.total_time_s, plan.vehicle("north").route.total_time_s
    assert t_s == pytest.approx(t_n, rel=0.01)
    assert plan.makespan_s == pytest.approx(max(t_s, t_n))
    # the reported routes are the lower level's at the default K
    again = plan_route(pb, "south", plan.vehicle("south").sequence, TrajectoryOptions(deterministic=True))
    assert again.total_time_s == pytest.approx(t_s, rel=1e-6)
    # any cross assignment is far slower: giving south one of the north sites
    cross = plan_route(pb, "south", ("a1", "b1"), TrajectoryOptions(deterministic=True))
    assert cross.total_time_s > 2 * plan.makespan_s
    # vehicles in fleet order, scenario embedded, plan file round-trips
    assert [v.vehicle_id for v in plan.vehicles] == ["north", "south"]
    assert Plan.from_dict(plan.to_dict()).vehicle("north").sequence == plan.vehicle("north").sequence
    assert plan.scenario == sc.model_dump(mode="json")


def test_idle_uav_is_in_the_plan_and_ties_go_to_the_smaller_sum():
    # One site right ahead of "near"; "far" is 4 km away: min-max alone would let far fly it too.
    sc, pb = build(scenario_dict([("1", 800.0, 0.0)], [vehicle("near", 1, 0, 0), vehicle("far", 2, 0, 4000.0)]))
    plan = plan_problem(pb, INLINE, scenario=sc)
    assert plan.vehicle("near").sequence == ("1",)
    assert plan.vehicle("far").sequence == () and plan.vehicle("far").route.total_time_s == 0.0


small_sites = st.lists(
    st.tuples(st.floats(-1500, 1500), st.floats(-1500, 1500)), min_size=2, max_size=3
)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_sites, st.integers(1, 2), st.sampled_from([0.0, 0.5]))
def test_every_plan_respects_every_constraint(xy, cap, demand_fraction):
    sites = [(str(i + 1), x, y) for i, (x, y) in enumerate(xy)]
    fleet = [
        vehicle("u1", 1, 0, 0, capacity={"relief": cap}, success_rate_default=0.7),
        vehicle("u2", 2, 300, -300, capacity={"relief": 2}, success_rate_default=0.9, max_duration_s=900.0),
    ]
    extra = {"min_demand": {"fraction": demand_fraction}} if demand_fraction else {}
    sc, pb = build(scenario_dict(sites, fleet, **extra))
    plan = plan_problem(pb, INLINE, scenario=sc)
    assert plan.status in (PlanStatus.OPTIMAL, PlanStatus.FEASIBLE, PlanStatus.INFEASIBLE)
    if not plan.ok:
        assert plan.reason
        return
    inst = build_instance(pb)
    routes = tuple(v.sequence for v in plan.vehicles)
    assert assignment_problems(inst, routes) == []
    assert plan.demand_fulfilled >= plan.demand_required - 1e-9
    for v, veh in zip(plan.vehicles, pb.vehicles, strict=True):
        assert v.route.ok
        assert v.route.total_time_s <= veh.max_duration_s
        assert check_route(pb, v.vehicle_id, v.route) == []
    assert plan.makespan_s == pytest.approx(max(v.route.total_time_s for v in plan.vehicles))


def test_endurance_no_route_can_meet_is_named():
    sc, pb = build(
        scenario_dict([("1", 2500.0, 0.0)], [vehicle("u", 1, 0, 0, max_duration_s=60.0)])
    )
    plan = plan_problem(pb, INLINE, scenario=sc)
    assert plan.status == PlanStatus.INFEASIBLE
    assert "u cannot meet its endurance of 60 s on any route found" in plan.reason


def test_fixed_sequence_is_kept_and_the_rest_assigned(two_rows):
    sc, pb = two_rows
    plan = plan_problem(pb, PlannerOptions(executor="inline", deterministic=True, fixed_sequences={"south": ("a2", "a1")}), scenario=sc)
    assert plan.ok
    assert plan.vehicle("south").sequence == ("a2", "a1")
    assert set(plan.vehicle("north").sequence) == {"b1", "b2"}


def test_every_sequence_fixed_says_so_and_is_not_called_optimal(two_rows):
    sc, pb = two_rows
    fixed = {"south": ("a2", "a1"), "north": ("b1", "b2")}
    plan = plan_problem(pb, PlannerOptions(executor="inline", deterministic=True, fixed_sequences=fixed), scenario=sc)
    assert plan.status == PlanStatus.FEASIBLE and plan.search["stop_reason"] == "fixed"
    assert "every UAV's sequence is fixed" in plan.reason and "exhaustive" not in plan.reason
    assert plan.vehicle("south").sequence == ("a2", "a1") and plan.vehicle("north").sequence == ("b1", "b2")
    assert plan.search["exact_solves"] == 2


def _five_sites():
    return build(
        scenario_dict(
            [("1", 700, 200), ("2", 1300, -300), ("3", 900, 900), ("4", 200, 1300), ("5", -600, 800)],
            [vehicle("u1", 1, 0, 0), vehicle("u2", 2, 0, 600, heading=math.pi / 2)],
        )
    )


HEURISTIC = BilevelSettings(exhaustive_limit=0, batch_size=4, restarts=2, pool=3)


def test_heuristic_search_converges_and_reports_its_work():
    sc, pb = _five_sites()
    events = []
    plan = plan_problem(pb, PlannerOptions(executor="inline", deterministic=True, bilevel=HEURISTIC), scenario=sc, progress=events.append)
    assert plan.status == PlanStatus.FEASIBLE
    s = plan.search
    assert s["stop_reason"] == "stalled" and "perturbations" in s["stop_detail"] and s["exact_solves"] >= 2 and s["coarse_solves"] > s["exact_solves"]
    assert s["surrogate_evaluations"] > 0 and s["history"]
    assert events and events[-1].fraction == 1.0


@pytest.mark.slow
def test_executor_choice_does_not_change_the_result():
    from distributed import LocalCluster

    sc, pb = _five_sites()
    base = PlannerOptions(deterministic=True, bilevel=HEURISTIC, seed=3)

    def run(executor):
        p = plan_problem(pb, PlannerOptions(**{**base.__dict__, "executor": executor}), scenario=sc)
        return [v.sequence for v in p.vehicles], p.makespan_s, p.search["exact_solves"], p.search["coarse_solves"]

    inline = run("inline")
    local = run("local")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask = run("dask://" + cluster.scheduler_address.removeprefix("tcp://"))
    assert inline[0] == local[0] == dask[0]
    assert inline[1] == pytest.approx(local[1], rel=1e-9) and inline[1] == pytest.approx(dask[1], rel=1e-9)
    assert inline[2:] == local[2:] == dask[2:]


def test_cancel_stops_the_search_with_its_best_so_far():
    sc, pb = _five_sites()
    cancel = threading.Event()

    def progress(ev):
        if ev.exact_solves > 0 or "round" in ev.message:
            cancel.set()

    plan = plan_problem(pb, PlannerOptions(executor="inline", deterministic=True, bilevel=HEURISTIC), scenario=sc, progress=progress, cancel=cancel)
    assert plan.search["stop_reason"] == "cancelled"


def test_ga_and_euclidean_baselines_give_admissible_plans():
    sc, pb = _five_sites()
    ga = plan_problem(pb, PlannerOptions(executor="inline", deterministic=True, method="ga", ga=GASettings(population=6, generations=3)), scenario=sc)
    eu = plan_problem(pb, PlannerOptions(executor="inline", deterministic=True, method="euclidean"), scenario=sc)
    inst = build_instance(pb)
    for plan in (ga, eu):
        assert plan.ok, plan.reason
        assert assignment_problems(inst, tuple(v.sequence for v in plan.vehicles)) == []
        assert plan.search["method"] in ("ga", "euclidean")


def test_bad_options_are_input_errors(two_rows):
    from gcs_planner.errors import InputError

    _, pb = two_rows
    with pytest.raises(InputError, match="unknown method"):
        plan_problem(pb, PlannerOptions(method="annealing"))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="dask://HOST:PORT"):
        plan_problem(pb, PlannerOptions(executor="dask://nohost"))
    with pytest.raises(InputError, match="unknown executor"):
        plan_problem(pb, PlannerOptions(executor="gpu"))


def test_an_idle_uav_is_justified_by_the_constraint_that_keeps_it_idle():
    d = scenario_dict(
        [("1", 800.0, 0.0), ("2", 1400.0, 300.0), ("3", 900.0, -500.0)],
        [vehicle("carrier", 1, 0, 0), vehicle("tanker", 2, 0, 300.0, capacity={"water": 2})],
    )
    d["demand_types"] = ["relief", "water"]
    sc, pb = build(d)
    options = PlannerOptions(executor="inline", deterministic=True, bilevel=BilevelSettings(exhaustive_limit=0, restarts=1, kicks=1))
    plan = plan_problem(pb, options, scenario=sc)
    assert plan.ok and plan.vehicle("tanker").sequence == ()
    why = plan.search["idle"]["tanker"]
    assert "needs 'relief', which tanker cannot carry" in why and "carrier flies the makespan" in why


def test_only_idle_uavs_are_named_idle():
    # "far" starts 6 km out: moving a makespan site to it is tried and gives no shorter plan; the two
    # UAVs that fly sites must not be reported idle beside it
    sites = [("1", 800.0, 0.0), ("2", 1400.0, 300.0), ("3", 800.0, 2000.0), ("4", 1400.0, 2300.0)]
    fleet = [vehicle("south", 1, 0, 0), vehicle("north", 2, 0, 2000.0), vehicle("far", 3, -6000.0, 1000.0)]
    sc, pb = build(scenario_dict(sites, fleet))
    options = PlannerOptions(executor="inline", deterministic=True, bilevel=BilevelSettings(exhaustive_limit=0, restarts=1, kicks=1))
    plan = plan_problem(pb, options, scenario=sc)
    assert plan.ok, plan.reason
    idle = {v.vehicle_id for v in plan.vehicles if not v.sequence}
    assert idle and set(plan.search["idle"]) == idle, plan.search["idle"]
    assert all("gives no shorter plan" in why for why in plan.search["idle"].values())


def test_ortools_baseline_plans_within_capability_and_capacity_and_honours_the_budget():
    d = scenario_dict(
        [("1", 800.0, 0.0), ("2", 1400.0, 300.0), ("3", 900.0, -500.0), ("4", 300.0, 900.0)],
        [vehicle("carrier", 1, 0, 0, capacity={"relief": 2}), vehicle("tanker", 2, 0, 300.0, capacity={"relief": 2, "water": 1})],
    )
    d["demand_types"] = ["relief", "water"]
    d["sites"][3]["type"] = "water"
    sc, pb = build(d)
    plan = plan_problem(pb, PlannerOptions(executor="inline", deterministic=True, method="ortools", budget_s=2.0), scenario=sc)
    assert plan.ok, plan.reason
    assert "4" in plan.vehicle("tanker").sequence  # only the tanker carries water
    assert len(plan.vehicle("carrier").sequence) <= 2 and len(plan.vehicle("tanker").sequence) <= 3
    assert not assignment_problems(build_instance(pb), tuple(v.sequence for v in plan.vehicles))
    # 60 % of the budget left when the routing starts (a loaded machine takes longer to get there)
    assert plan.search["stop_reason"] == "budget", plan.search
    limit = re.search(r"guided local search for ([0-9.]+) s", plan.search["stop_detail"])
    assert limit and 1.0 <= float(limit[1]) <= 1.2, plan.search["stop_detail"]


def test_small_enough_inline_counts_the_free_sites_against_the_executors_limit():
    def problem(n: int):
        sites = [(f"s{i}", 600.0 + 100.0 * i, 0.0) for i in range(n)]
        return build(scenario_dict(sites, [vehicle("u1", 1, 0.0, 0.0, capacity={"relief": n})]))[1]

    at, above = problem(INLINE_SITES), problem(INLINE_SITES + 1)
    assert small_enough_inline(at, PlannerOptions()) and not small_enough_inline(above, PlannerOptions())
    # a pinned route's sites are not the search's to place
    assert small_enough_inline(above, PlannerOptions(fixed_sequences={"u1": ("s0",)}))
    with pytest.raises(InputError, match="u9"):
        small_enough_inline(at, PlannerOptions(fixed_sequences={"u9": ("s0",)}))
