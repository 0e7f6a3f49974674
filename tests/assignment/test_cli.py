import json

import yaml
from typer.testing import CliRunner

from gcs_planner.cli import app
from gcs_planner.plan import Plan

from .conftest import scenario_dict, vehicle

runner = CliRunner()


def _file(tmp_path):
    d = scenario_dict(
        [("a1", 600.0, 0.0), ("a2", 1200.0, 0.0)], [vehicle("u1", 1, 0.0, 0.0), vehicle("u2", 2, 0.0, 3000.0)]
    )
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_plan_json_and_out_file(tmp_path):
    out = tmp_path / "plan.json"
    res = runner.invoke(app, ["plan", str(_file(tmp_path)), "--deterministic", "--executor", "inline", "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["status"] == "OPTIMAL" and [v["id"] for v in d["vehicles"]] == ["u1", "u2"]
    assert {"makespan_s", "demand_fulfilled", "demand_required", "scenario", "search"} <= d.keys()
    assert d["vehicles"][0]["trajectory"]["t_s"] and d["vehicles"][0]["arrivals"]
    assert Plan.load(out).vehicle("u1").sequence == tuple(d["vehicles"][0]["sequence"])


def test_bad_sequence_option_exits_2(tmp_path):
    res = runner.invoke(app, ["plan", str(_file(tmp_path)), "--sequence", "u1:a1"])
    assert res.exit_code == 2 and "UAV=SITE" in res.output
    res = runner.invoke(app, ["plan", str(_file(tmp_path)), "--method", "annealing"])
    assert res.exit_code == 2


def test_infeasible_exits_1_with_the_reason():
    # The paper's §5.2.1 integrated split fulfils 858.00 < V_min 862.74 of the §5.2.2 demand rule
    res = runner.invoke(
        app, ["plan", "paper-two-uav-12-sites", "--deterministic", "--executor", "inline", "--sequence", "uav1=1,2,9,10,11,6"]
    )
    assert res.exit_code == 1
    assert "858.00, below V_min = 862.74" in res.output


def test_out_into_a_missing_folder_is_refused_before_the_search(tmp_path):
    res = runner.invoke(app, ["plan", str(_file(tmp_path)), "--out", str(tmp_path / "nowhere" / "p.json")])
    assert res.exit_code == 2 and "folder does not exist" in res.output
    assert "planning" not in res.output  # no search was run
