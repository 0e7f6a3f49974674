"""`gcs-plan margins` on the templates."""

from __future__ import annotations

import json
import math

import pytest
from typer.testing import CliRunner

from gcs_planner.cli import app

runner = CliRunner()


def _json(args: list[str]) -> list[dict]:
    result = runner.invoke(app, ["margins", *args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_json_rows_for_the_scenario_delta_by_default():
    rows = _json(["paper-single-uav-5-sites"])
    assert [set(r) for r in rows] == [{"time_s", "delta", "margin_m", "method"}] * 30
    assert [r["time_s"] for r in rows] == [float(t) for t in range(10, 301, 10)]
    assert {r["delta"] for r in rows} == {0.1}
    assert rows[0]["margin_m"] == pytest.approx(10.95, rel=0.005)
    assert rows[-1]["margin_m"] == pytest.approx(60.0, rel=0.005)


def test_repeated_delta_and_times():
    rows = _json(["paper-single-uav-5-sites", "--delta", "0.05", "--delta", "0.01", "--times", "10,20,30"])
    assert [(r["delta"], r["time_s"]) for r in rows] == [
        (d, t) for d in (0.05, 0.01) for t in (10.0, 20.0, 30.0)
    ]
    assert rows[0]["margin_m"] == pytest.approx(math.sqrt(10 * 1.2 / 0.05))


def test_disturbance_preset_changes_the_margins():
    base = _json(["paper-single-uav-5-sites", "--times", "100"])[0]["margin_m"]
    other = _json(["paper-single-uav-5-sites", "--times", "100", "--disturbance", "paper-table7/4"])[0][
        "margin_m"
    ]
    assert other == pytest.approx(math.sqrt(100 * 1.2 / 0.1))  # also tr Σc = 1.2, box not binding
    weaker = _json(["paper-single-uav-5-sites", "--times", "100", "--disturbance", "paper-table4/1"])[0][
        "margin_m"
    ]
    assert weaker == pytest.approx(math.sqrt(100 * 0.5 / 0.1)) and weaker < base


def test_grid_sdp_method_and_grid_size():
    rows = _json(["paper-single-uav-5-sites", "--times", "10,100", "--method", "grid-sdp", "--n-grid", "100"])
    assert {r["method"] for r in rows} == {"grid-sdp"}
    exact = _json(["paper-single-uav-5-sites", "--times", "10,100"])
    assert all(g["margin_m"] <= e["margin_m"] + 0.1 for g, e in zip(rows, exact, strict=True))


def test_calm_scenario_has_zero_margins():
    rows = _json(["paper-two-uav-12-sites-deterministic", "--times", "10,100"])
    assert [r["margin_m"] for r in rows] == [0.0, 0.0]


def test_table_output_names_the_method():
    result = runner.invoke(app, ["margins", "paper-single-uav-5-sites", "--times", "10,300"])
    assert result.exit_code == 0, result.output
    assert "method exact" in result.stdout and "60.000" in result.stdout and "10.954" in result.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--method", "bogus"], "unknown margin method 'bogus'"),
        (["--delta", "1.5"], "strictly between 0 and 1"),
        (["--delta", "0"], "strictly between 0 and 1"),
        (["--times", "10,x"], "--times must be comma-separated numbers"),
        (["--times", "-10"], "non-negative"),
        (["--n-grid", "100"], "--n-grid applies to grid-sdp"),
        (["--disturbance", "paper-table9/1"], "unknown disturbance preset"),
    ],
)
def test_bad_input_exits_2_with_a_message(args, message):
    result = runner.invoke(app, ["margins", "paper-single-uav-5-sites", *args])
    assert result.exit_code == 2
    assert message in result.stderr


def test_unknown_scenario_exits_2():
    result = runner.invoke(app, ["margins", "no-such-template"])
    assert result.exit_code == 2
    assert "no template of that name" in result.stderr


def test_method_options_reach_the_model() -> None:
    loose = _json(
        ["paper-single-uav-5-sites", "--method", "independent", "--times", "120", "--delta", "0.01"]
    )
    tight = _json(
        [
            "paper-single-uav-5-sites",
            "--method",
            "independent",
            "--times",
            "120",
            "--delta",
            "0.01",
            "--margin-option",
            "step_s=2.0",
        ]
    )
    # a shorter assumed step bounds each independent increment more tightly: never a larger margin
    assert tight[0]["margin_m"] <= loose[0]["margin_m"]
    res = runner.invoke(app, ["margins", "paper-single-uav-5-sites", "--margin-option", "bogus=1"])
    assert res.exit_code == 2 and "bogus" in res.output
    res = runner.invoke(app, ["margins", "paper-single-uav-5-sites", "--margin-option", "novalue"])
    assert res.exit_code == 2 and "KEY=VALUE" in res.output


@pytest.mark.parametrize("command", ["margins", "trajectory", "tradeoff"])
def test_one_flag_names_the_margin_method_on_every_command(command):
    help_text = runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).stdout
    assert "--margin-method" in help_text
    assert "--margin-model" not in help_text and " --method " not in help_text  # old spellings hidden


def test_old_margin_flags_still_work_and_a_disagreement_is_refused():
    args = ["paper-single-uav-5-sites", "--times", "10"]
    new = _json([*args, "--margin-method", "chebyshev"])
    assert (
        new
        == _json([*args, "--method", "chebyshev"])
        == _json([*args, "--method", "chebyshev", "--margin-method", "chebyshev"])
    )
    assert new[0]["method"] == "chebyshev" and new[0]["margin_m"] == pytest.approx(math.sqrt(10 * 1.2 / 0.1))
    clash = runner.invoke(app, ["margins", *args, "--method", "chebyshev", "--margin-method", "exact"])
    assert clash.exit_code == 2
    assert "--margin-method 'exact' and --method 'chebyshev' name different margin methods" in clash.output
