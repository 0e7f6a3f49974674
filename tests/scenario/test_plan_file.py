"""The plan file: round trip, and hand-edited files that disagree with their own scenario are refused."""

from __future__ import annotations

import copy
import json

import pytest
from typer.testing import CliRunner

from gcs_planner.cli import app
from gcs_planner.errors import InputError
from gcs_planner.plan import Plan

runner = CliRunner()


@pytest.fixture(scope="module")
def plan_dict(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("plan") / "p.json"
    res = runner.invoke(
        app,
        ["plan", "paper-single-uav-5-sites", "--sequence", "uav1=1,2,3,4,5", "--executor", "inline", "--out", str(out)],
    )
    assert res.exit_code == 0, res.output
    return json.loads(out.read_text())


def test_round_trip(plan_dict) -> None:
    plan = Plan.from_dict(plan_dict)
    assert plan.ok and plan.vehicle("uav1").sequence == ("1", "2", "3", "4", "5")
    assert Plan.from_dict(json.loads(json.dumps(plan.to_dict()))).to_dict() == plan.to_dict()


def _edited(plan_dict: dict, edit) -> dict:
    d = copy.deepcopy(plan_dict)
    edit(d)
    return d


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (lambda d: d["vehicles"][0].update(id="uav9"), "UAV 'uav9' is not in the plan's scenario"),
        (lambda d: d["vehicles"][0]["sequence"].__setitem__(2, "77"), "unknown site '77'"),
        (lambda d: d["vehicles"].append(copy.deepcopy(d["vehicles"][0])), "served by both"),
        (lambda d: d["vehicles"][0]["trajectory"]["x_m"].__setitem__(5, None), "non-finite"),
        (lambda d: d["vehicles"][0]["trajectory"]["y_m"].pop(), "differ in length"),
        (lambda d: d["scenario"].update(delivery_radius_m=-1), "delivery_radius_m"),
        (lambda d: d.update(format="something-else"), "not a gcs-planner plan"),
        (lambda d: d.update(status="GREAT"), "malformed plan file"),
    ],
)
def test_inconsistent_files_are_refused(plan_dict, edit, says) -> None:
    with pytest.raises(InputError, match=says):
        Plan.from_dict(_edited(plan_dict, edit))


def test_commands_refuse_an_edited_plan_with_exit_2(plan_dict, tmp_path) -> None:
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(_edited(plan_dict, lambda d: d["vehicles"][0]["trajectory"]["x_m"].__setitem__(5, None))))
    for args in (["validate", str(path)], ["export", str(path), "--vehicle", "uav1", "--format", "wpl"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and "non-finite" in res.output, (args, res.output)
