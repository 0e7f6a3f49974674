"""The method registry is open: a model registered under a new name is used everywhere by that name."""

from __future__ import annotations

import pytest

from gcs_planner.errors import ConflictError, InputError
from gcs_planner.margins import METHODS, MarginTable, margin, max_step_s, method_names, register_method
from gcs_planner.margins.exact import exact_margin


def _padded(time_s, delta, disturbance, *, pad_m: float = 1.0):
    """The exact margin plus a fixed pad."""
    return exact_margin(time_s, delta, disturbance) + pad_m


@pytest.fixture
def padded():
    register_method("padded-test", _padded)
    yield "padded-test"
    METHODS.pop("padded-test", None)


def test_a_registered_method_is_called_with_its_options(padded, set3):
    assert margin(100.0, 0.1, set3, padded) == pytest.approx(margin(100.0, 0.1, set3) + 1.0)
    assert margin(100.0, 0.1, set3, padded, pad_m=3.0) == pytest.approx(margin(100.0, 0.1, set3) + 3.0)
    assert MarginTable.build(set3, deltas=(0.1,), times_s=[50], method=padded)(50, 0.1) == pytest.approx(
        margin(50.0, 0.1, set3) + 1.0
    )
    assert METHODS[padded].options == ("pad_m",)
    assert METHODS[padded].summary == "The exact margin plus a fixed pad."


def test_registered_methods_get_the_shared_input_checks(padded, set3):
    with pytest.raises(InputError, match="strictly between 0 and 1"):
        margin(10.0, 2.0, set3, padded)
    with pytest.raises(InputError, match="no option 'n_grid'; it takes pad_m"):
        margin(10.0, 0.1, set3, padded, n_grid=3)


def test_a_taken_name_is_refused(padded):
    with pytest.raises(ConflictError, match="already registered"):
        register_method(padded, exact_margin)
    register_method(padded, _padded)  # the same function again (a re-import) is fine


def test_methods_are_found_by_module_name():
    names = method_names()
    assert {"exact", "chebyshev", "grid-sdp"} <= set(names)
    assert "table" not in names


def test_unknown_method_lists_the_known_ones(set3):
    with pytest.raises(InputError, match=r"unknown margin method 'bogus'; known methods: .*exact.*grid-sdp"):
        margin(10.0, 0.1, set3, "bogus")


def _stepped(time_s, delta, disturbance, *, step_s: float = 2.3):
    """The exact margin, declared valid only on grids of steps up to step_s."""
    return exact_margin(time_s, delta, disturbance)


@pytest.fixture
def stepped():
    # a model proved only for short steps: the lower level must obey its registry entry's bound
    register_method("stepped-test", _stepped, step_bound=lambda opts: float(opts.get("step_s", 2.3)))
    yield "stepped-test"
    METHODS.pop("stepped-test", None)


def test_the_step_bound_is_the_registry_entrys_own(stepped):
    from gcs_planner.trajectory import TrajectoryOptions

    assert max_step_s("exact") is None and max_step_s("independent") == 5.0
    assert max_step_s("independent", {"step_s": 3.5}) == 3.5
    assert max_step_s(stepped) == 2.3 and max_step_s(stepped, {"step_s": 2.0}) == 2.0
    assert TrajectoryOptions(margin_method=stepped).max_step_s == 2.3
    assert TrajectoryOptions(margin_method=stepped, deterministic=True).max_step_s is None
    with pytest.raises(InputError, match="unknown margin method 'bogus'"):
        max_step_s("bogus")


def test_a_registered_step_bound_shapes_the_planned_grid(stepped):
    import numpy as np

    from gcs_planner.model import problem_from_scenario
    from gcs_planner.scenario import load_scenario
    from gcs_planner.trajectory import TrajectoryOptions, plan_route

    five = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    # at K = 12 the unconstrained optimum has steps of about 4.1 s on this route; 4 s must bind
    limit_s = 4.0
    opts = TrajectoryOptions(K=12, margin_method=stepped, margin_options=(("step_s", limit_s),))
    r = plan_route(five, "uav1", ["1", "2", "3", "4", "5"], opts)
    assert r.ok, r.reason
    assert float(np.max(np.diff(r.steps.node_t_s))) <= limit_s * (1 + 1e-6)
