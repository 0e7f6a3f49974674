"""`gcs-plan demo` end to end: plan, upload over MAVLink, fly emulated vehicles, report true misses."""

from __future__ import annotations

import json

import httpx
from typer.testing import CliRunner

from gcs_planner.cli import app
from gcs_planner.demo import DemoOptions, DemoService, run_demo


def test_cli_demo_flies_twice_and_reports_every_site():
    r = CliRunner().invoke(app, ["demo", "--json", "--flights", "2", "--speedup", "40", "--budget-s", "15"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    plan = rep["plans"]["robust"]
    assert plan["status"] in ("OPTIMAL", "FEASIBLE") and plan["demand_fulfilled"] >= plan["demand_required"]
    sites = sorted(s for v in plan["vehicles"] for s in v["sequence"])
    assert sites == sorted(str(i) for i in range(1, 13))
    flights = rep["flights"]["robust"]
    assert [f["seed"] for f in flights] == [0, 1000]
    for f in flights:
        assert sorted(d["site"] for d in f["deliveries"]) == sites
        for d in f["deliveries"]:
            assert d["released"] and d["true_miss_m"] >= 0
            assert d["within_radius"] == (d["true_miss_m"] <= d["radius_m"])
    # fresh wind per flight: under dead reckoning the misses differ between the two flights
    misses = [[d["true_miss_m"] for d in f["deliveries"]] for f in flights]
    assert misses[0] != misses[1]
    per_site = rep["success"]["robust"]["per_site"]
    assert set(per_site) == set(sites) and all(v in (0.0, 0.5, 1.0) for v in per_site.values())
    assert rep["target_success_rate"] == 0.9


def test_demo_through_the_service_records_uploads_and_deliveries():
    svc = DemoService(port=0)
    try:
        opts = DemoOptions(template="paper-single-uav-5-sites", speedup=50.0, budget_s=15.0, compare_deterministic=True)
        rep = run_demo(opts, say=lambda _m: None, service=svc)
        with httpx.Client(base_url=svc.url, headers={"X-API-Key": svc.key}) as c:
            plans = c.get("/api/plans").json()
            assert len(plans) == 2
            uploads = c.get("/api/uploads").json()
            assert len(uploads) == 2 and all(u["verified"] and u["started"] for u in uploads)
            for up in uploads:
                got = c.get("/api/deliveries", params={"upload_id": up["id"]}).json()
                assert sorted(d["site_id"] for d in got) == sorted("12345")
        robust = {d["site"]: d for d in rep["flights"]["robust"][0]["deliveries"]}
        assert all(d["margin_m"] > 0 for d in robust.values())
        assert all(d["margin_m"] == 0 for d in rep["flights"]["deterministic"][0]["deliveries"])
        assert "#key=" in svc.page_url()
    finally:
        svc.stop()
