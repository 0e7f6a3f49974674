"""Refinement options that cannot run the §4.3 iteration are bad input, named, before any solve."""

from __future__ import annotations

import pytest

from gcs_planner.errors import InputError
from gcs_planner.trajectory import TrajectoryOptions, plan_route


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"refine_max_iterations": 0}, "refine_max_iterations"),
        ({"refine_max_iterations": -3}, "refine_max_iterations"),
        ({"refine_max_iterations": 2.5}, "refine_max_iterations"),
        ({"refine_tol_margin_m": 0.0}, "tolerances"),
        ({"refine_tol_time_s": -1.0}, "tolerances"),
    ],
)
def test_refinement_options_that_cannot_iterate_are_bad_input(five_sites, options, words):
    with pytest.raises(InputError, match=words):
        plan_route(five_sites, "uav1", ["1", "2"], TrajectoryOptions(refine=True, **options))


def test_a_plan_file_that_leaves_out_the_refinement_reads_as_the_options_default():
    from gcs_planner.trajectory.result import MarginBasis
    from gcs_planner.trajectory.robust import margin_basis

    written = margin_basis(TrajectoryOptions(refine=True))
    assert written is not None
    assert MarginBasis.from_dict({"scheme": "refine"}) == written
