"""`gcs-plan trajectory`: exit codes and the JSON it prints."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from gcs_planner.cli import app

runner = CliRunner()


def test_json_output_has_the_promised_fields():
    out = runner.invoke(
        app, ["trajectory", "paper-single-uav-5-sites", "--vehicle", "uav1", "--sequence", "1,2", "--json"]
    )
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    assert d["status"] == "OPTIMAL" and d["total_time_s"] > 0
    assert [a["site"] for a in d["arrivals"]] == ["1", "2"]
    assert {"time_s", "margin_m", "distance_m"} <= set(d["arrivals"][0])
    assert d["solver"]["stages"] == ["nominal", "robust"]
    assert "trajectory" not in d


def test_human_output_and_deterministic_flag():
    out = runner.invoke(
        app,
        ["trajectory", "paper-single-uav-5-sites", "--vehicle", "uav1", "--sequence", "3", "--deterministic"],
    )
    assert out.exit_code == 0, out.output
    assert "OPTIMAL" in out.stdout and "deterministic" in out.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--vehicle", "uav1", "--sequence", ""], "--sequence"),
        (["--vehicle", "uav1", "--sequence", "1,,2"], "--sequence"),
        (["--vehicle", "nope", "--sequence", "1"], "unknown UAV"),
        (["--vehicle", "uav1", "--sequence", "1,42"], "unknown site"),
    ],
)
def test_bad_input_exits_2_with_the_reason(args, words):
    out = runner.invoke(app, ["trajectory", "paper-single-uav-5-sites", *args])
    assert out.exit_code == 2
    assert words in out.output


def test_a_failed_route_exits_1_with_its_status():
    out = runner.invoke(
        app,
        [
            "trajectory",
            "paper-single-uav-5-sites",
            "--vehicle",
            "uav1",
            "--sequence",
            "1,2,3",
            "--time-limit",
            "0.000001",
            "--json",
        ],
    )
    assert out.exit_code == 1
    assert json.loads(out.stdout)["status"] == "TIME_LIMIT"
