"""`gcs-plan validate / tradeoff / report` end to end, and the figure files."""

from __future__ import annotations

import json
import re

import numpy as np
from typer.testing import CliRunner

from gcs_planner.cli import app
from gcs_planner.validation import MonteCarloOptions, figures, run_plan

runner = CliRunner()


def test_validate_json_has_the_documented_keys(tmp_path, robust_plan):
    path = tmp_path / "plan.json"
    robust_plan.save(path)
    res = runner.invoke(app, ["validate", str(path), "--samples", "5000", "--seed", "2", "--json"])
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)
    assert 0.99 <= rep["overall_success_rate"] <= 1.0
    assert [s["site"] for s in rep["sites"]] == ["1", "2", "3", "4", "5"]
    assert {"success_rate", "mean_m", "std_m", "max_m", "p95_m", "range_m"} <= set(rep["sites"][0])
    assert rep["vehicles"][0]["id"] == "uav1"


def test_validate_under_another_wind_and_with_plots(tmp_path, deterministic_plan):
    path = tmp_path / "plan.json"
    deterministic_plan.save(path)
    plots = tmp_path / "figs"
    res = runner.invoke(
        app,
        [
            "validate",
            str(path),
            "--samples",
            "3000",
            "--noise",
            "bounded",
            "--disturbance",
            "paper-table7/1",
            "--plots",
            str(plots),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)
    assert rep["disturbance"]["mean_m_s"] == [0.0, 0.0]
    # Planned for a (3, 4) m/s mean, flown in calm mean wind: a drift of several hundred metres.
    assert rep["overall_success_rate"] == 0.0
    for name in ("arrival_distances", "trajectories", "kinematics"):
        for ext in ("png", "svg"):
            assert (plots / f"{name}.{ext}").stat().st_size > 1000


def test_validate_bad_input_exits_2(tmp_path, robust_plan):
    missing = runner.invoke(app, ["validate", str(tmp_path / "nope.json")])
    assert missing.exit_code == 2 and "cannot read plan" in missing.output
    path = tmp_path / "plan.json"
    robust_plan.save(path)
    bad_noise = runner.invoke(app, ["validate", str(path), "--noise", "pink"])
    assert bad_noise.exit_code == 2 and "noise" in bad_noise.output
    bad_wind = runner.invoke(app, ["validate", str(path), "--disturbance", "paper-table99/1"])
    assert bad_wind.exit_code == 2 and "paper-table99/1" in bad_wind.output


def test_report_is_one_self_contained_page(tmp_path, robust_plan):
    path = tmp_path / "plan.json"
    robust_plan.save(path)
    res = runner.invoke(app, ["report", str(path), "--out", str(tmp_path / "rep"), "--samples", "4000"])
    assert res.exit_code == 0, res.output
    page = (tmp_path / "rep" / "report.html").read_text(encoding="utf-8")
    assert page.count("<svg") >= 4  # trajectories, kinematics, margins, box plots
    assert not re.search(r"(src|href)=['\"]https?:", page)  # nothing fetched from elsewhere
    assert "Monte Carlo" in page
    assert f"{robust_plan.makespan_s:.2f} s" in page


def test_tradeoff_makespan_grows_as_delta_shrinks(tmp_path):
    res = runner.invoke(
        app,
        [
            "tradeoff",
            "paper-single-uav-5-sites",
            "--deltas",
            "0.02,0.2",
            "--samples",
            "4000",
            "--plot",
            str(tmp_path),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["rows"]
    det, tight, loose = rows
    assert det["deterministic"] and tight["delta"] == 0.02 and loose["delta"] == 0.2
    assert det["makespan_s"] <= loose["makespan_s"] <= tight["makespan_s"]
    assert det["overall_success_rate"] < loose["overall_success_rate"] <= tight["overall_success_rate"] + 1e-3
    assert (tmp_path / "tradeoff.png").exists() and (tmp_path / "tradeoff.svg").exists()


def test_tradeoff_bad_input_exits_2():
    res = runner.invoke(app, ["tradeoff", "paper-single-uav-5-sites", "--deltas", "0.1,1.5"])
    assert res.exit_code == 2 and "1.5" in res.output
    res = runner.invoke(app, ["tradeoff", "paper-single-uav-5-sites", "--sequence", "uav9=1,2"])
    assert res.exit_code == 2 and "uav9" in res.output


def test_margin_and_tradeoff_figures_write_both_formats(tmp_path, robust_plan):
    problem = robust_plan.problem()
    curves = figures.margin_curves(
        problem.disturbance,
        0.1,
        [10.0, 50.0, 100.0],
        {"moment": {"method": "exact"}, "Wasserstein": {"method": "wasserstein"}},
    )
    assert np.all(np.diff(curves["moment"][1]) > 0)
    paths = figures.save_figure(figures.margins_figure(curves, delta=0.1), tmp_path, "margins")
    assert [p.suffix for p in paths] == [".png", ".svg"]
    result = run_plan(robust_plan, MonteCarloOptions(samples=1000))
    assert (
        "distance at arrival [m]"
        in (figures.save_figure(figures.distance_boxplots_figure(result), tmp_path, "box")[1]).read_text()
    )


def test_multi_uav_tradeoff_uses_the_upper_level():
    from gcs_planner.assignment import PlannerOptions
    from gcs_planner.scenario import load_scenario
    from gcs_planner.validation.tradeoff import risk_time_tradeoff

    out = risk_time_tradeoff(
        load_scenario("paper-two-uav-12-sites"),
        [0.1],
        # it stalls by itself in about 2 s quiet; the budget only guards a loaded machine
        planner_options=PlannerOptions(budget_s=120, executor="inline"),
        monte_carlo=MonteCarloOptions(samples=3000),
        include_deterministic=False,
    )
    (row,) = out["rows"]
    assert row["status"] in ("OPTIMAL", "FEASIBLE")
    assert set(row["routes"]) == {"uav1", "uav2"}
    assert sorted(s for seq in row["sequences"].values() for s in seq) == sorted(str(i) for i in range(1, 13))
    assert row["makespan_s"] == max(row["routes"].values())
    assert row["overall_success_rate"] >= 0.99


def test_tradeoff_k_reaches_the_lower_level() -> None:
    # The independent model holds only for steps ≤ step_s: at the default K the 5-site route's steps
    # are too long and the route is refused; more intervals per segment shorten them.
    args = ["tradeoff", "paper-single-uav-5-sites", "--deltas", "0.01", "--margin-model", "independent",
            "--margin-option", "step_s=3.5", "--samples", "2000", "--json"]
    coarse = json.loads(runner.invoke(app, [*args, "--K", "8"]).stdout)
    fine = json.loads(runner.invoke(app, [*args, "--K", "16"]).stdout)
    row = lambda out: next(r for r in out["rows"] if not r["deterministic"])  # noqa: E731
    assert row(coarse)["makespan_s"] is None and "step" in json.dumps(row(coarse))
    assert row(fine)["makespan_s"] is not None and row(fine)["overall_success_rate"] > 0.99
    assert runner.invoke(app, [*args, "--K", "1"]).exit_code == 2
