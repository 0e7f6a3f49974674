"""The operator page in Debian's headless Chromium: load, plan, see trajectories, upload, watch them fly."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from gcs_planner.scenario import load_scenario
from sim import setup_from_scenario

from .conftest import API_KEY, CHROMIUM, launch_chromium, start_service

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium at /usr/bin/chromium"),
]


def test_plan_upload_and_watch_the_fleet(tmp_path, emulator_factory):
    from playwright.sync_api import expect, sync_playwright

    from gcs_planner.service import Settings

    scenario = load_scenario("paper-two-uav-12-sites").model_dump(mode="json")
    setup = setup_from_scenario(scenario)
    emu = emulator_factory(list(setup.vehicles), wind=setup.wind, origin=setup.origin, speedup=6.0,
                           navigation="dead-reckoning", seed=2)
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'page.db'}", api_keys=(API_KEY,), executor="inline")
    svc = start_service(settings)
    try:
        with svc.client() as c:
            for vid, (host, port) in emu.endpoints.items():
                sysid = emu.vehicle(vid).config.system_id
                assert c.post("/api/vehicles", json={"name": vid, "connection": f"udpout:{host}:{port}",
                                                     "system_id": sysid}).status_code == 201
        with sync_playwright() as p:
            browser = launch_chromium(p)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: None if r.url.startswith(svc.base_url) else errors.append(f"offsite {r.url}"))
            # a 409 from a vehicle's wind estimate is its "no estimate yet" (the wind inset shows the reason)
            page.on("response", lambda r: errors.append(f"{r.status} {r.url}")
                    if r.status >= 400 and not (r.status == 409 and r.url.endswith("/wind")) else None)
            page.goto(f"{svc.base_url}/#key={API_KEY}")
            expect(page.locator("#scenario-status")).to_contain_text("paper-two-uav-12-sites")
            assert "key=" not in page.url  # the key is taken out of the address bar
            expect(page.locator("circle.site")).to_have_count(12)
            expect(page.locator("#vehicles tbody tr")).to_have_count(2)
            expect(page.locator("#vehicles tbody .alive")).to_have_count(2, timeout=20_000)

            page.fill("#opt-budget", "20")
            page.click("#plan")
            expect(page.locator("#job-status")).to_contain_text("succeeded", timeout=180_000)
            expect(page.locator("polyline.trajectory")).to_have_count(2)
            expect(page.locator("circle.margin-circle")).to_have_count(12)
            expect(page.locator("#uavs tbody tr")).to_have_count(2)
            expect(page.locator("#plan-summary")).to_contain_text("makespan")
            # export links point at real missions
            href = page.locator("#uavs tbody tr").first.locator("a", has_text="wpl").get_attribute("href")
            assert href is not None
            with svc.client() as c:
                assert c.get(href).text.startswith("QGC WPL 110")

            page.click("#upload")
            expect(page.locator("#upload-status")).to_contain_text("verified", timeout=60_000)
            expect(page.locator("#upload-status")).not_to_contain_text("NOT verified")
            markers = page.locator("circle.vehicle-marker")
            expect(markers).to_have_count(2, timeout=20_000)
            first = [markers.nth(i).get_attribute("cx") for i in range(2)]
            # both move on: waited for, not slept on (2 s were not always enough on a loaded machine)
            page.wait_for_function(
                """(first) => { const m = document.querySelectorAll('circle.vehicle-marker');
                     return m.length === 2 && [0, 1].every((i) => m[i].getAttribute('cx') !== first[i]); }""",
                arg=first, timeout=30_000,
            )
            moved = [markers.nth(i).get_attribute("cx") for i in range(2)]
            assert all(a != b for a, b in zip(first, moved, strict=True)), (first, moved)
            expect(page.locator("#deliveries tbody tr").first).to_be_visible(timeout=60_000)
            ARTIFACTS.mkdir(exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "service-page.png"), full_page=True)
            # the API docs, too, render with nothing from the internet
            docs = browser.new_page()
            docs.on("request", lambda r: None if r.url.startswith(svc.base_url) else errors.append(f"offsite {r.url}"))
            docs.goto(f"{svc.base_url}/docs")
            expect(docs.locator('.opblock-summary-path[data-path="/api/scenarios"]').first).to_be_visible(timeout=20_000)
            browser.close()
        assert not errors, errors
    finally:
        svc.stop()


def _browser_page(p, svc, width: int):
    browser = launch_chromium(p)
    page = browser.new_page(viewport={"width": width, "height": 1000})
    return browser, page


def test_at_900_px_symbols_scale_history_cancel_and_template_switch(tmp_path, two_uav_plan):
    from playwright.sync_api import expect, sync_playwright

    from gcs_planner.service import Settings

    settings = Settings(database_url=f"sqlite:///{tmp_path / 'page900.db'}", api_keys=(API_KEY,), executor="inline")
    svc = start_service(settings)
    try:
        with svc.client() as c:
            pid = c.post("/api/plans", json=two_uav_plan).json()["id"]
        with sync_playwright() as p:
            browser, page = _browser_page(p, svc, 900)
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(f"{svc.base_url}/#key={API_KEY}&plan={pid}")
            expect(page.locator("polyline.trajectory")).to_have_count(2)
            # the 12-site area is taller than wide: labels and dots are sized to the drawn scale
            label = page.locator("#layer-base text").nth(1).bounding_box()
            dot = page.locator("circle.site").first.bounding_box()
            assert label is not None and dot is not None
            assert label["height"] >= 9, label
            assert dot["width"] >= 6, dot
            expect(page.locator("path.scale-bar")).to_have_count(1)
            expect(page.locator("path.north-arrow")).to_have_count(1)
            # the history lists the plan; loading another template clears it from the screen
            expect(page.locator(f"#plan-list li[data-plan='{pid}']")).to_have_count(1)
            page.select_option("#template", "paper-single-uav-5-sites")
            page.click("#load-template")
            expect(page.locator("#scenario-status")).to_contain_text("paper-single-uav-5-sites")
            expect(page.locator("polyline.trajectory")).to_have_count(0)
            expect(page.locator("#uavs tbody tr")).to_have_count(0)
            expect(page.locator("#plan-summary")).to_have_text("")
            expect(page.locator("#exports a")).to_have_count(0)
            # a job cancelled once it has a best makespan is shown as cancelled where it stopped (no
            # full bar) with its best plan so far, flyable, and its exports
            page.select_option("#template", "relief-8-uav-48-sites")
            page.click("#load-template")
            page.fill("#opt-budget", "600")
            page.click("#plan")
            expect(page.locator("#job-status")).to_contain_text("best makespan", timeout=120_000)
            page.click("#cancel")
            expect(page.locator("#job-status")).to_contain_text("cancelled at", timeout=120_000)
            assert float(page.locator("#progress").get_attribute("value") or "1") < 1.0
            expect(page.locator("#plan-summary")).to_contain_text("best plan found so far", timeout=30_000)
            expect(page.locator("#plan-summary")).to_contain_text("FEASIBLE")
            expect(page.locator("#exports a").first).to_be_visible()
            expect(page.locator("polyline.trajectory").first).to_be_visible()
            expect(page.locator("#job-list li")).to_have_count(1)
            ARTIFACTS.mkdir(exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "service-page-900.png"), full_page=True)
            browser.close()
        assert not errors, errors
    finally:
        svc.stop()


def test_a_stalled_api_shows_an_error_not_an_ellipsis(tmp_path):
    from playwright.sync_api import expect, sync_playwright

    from gcs_planner.service import Settings

    settings = Settings(database_url=f"sqlite:///{tmp_path / 'stall.db'}", api_keys=(API_KEY,), executor="inline")
    svc = start_service(settings)
    try:
        with svc.client() as c:
            c.post("/api/vehicles", json={"name": "quiet", "connection": "udpout:127.0.0.1:24911", "system_id": 3})
        with sync_playwright() as p:
            browser, page = _browser_page(p, svc, 1400)
            page.route("**/api/templates/*", lambda route: None)  # never answered: the API is stalled
            page.route("**/api/vehicles/*/telemetry", lambda route: None)
            # The page's own clock, moved past its answer timeout once the stalled request is out, in
            # place of 15 s of waiting (the timer is set before the request is sent)
            page.clock.install()
            with page.expect_request("**/api/templates/*", timeout=20_000):
                page.goto(f"{svc.base_url}/#key={API_KEY}")
            timeout_ms = page.evaluate("API_TIMEOUT_MS")
            expect(page.locator("#api-status")).not_to_contain_text("did not answer")
            page.clock.run_for(timeout_ms + 1000)
            expect(page.locator("#api-status")).to_contain_text("did not answer GET /api/templates/", timeout=20_000)
            expect(page.locator("#vehicles tbody")).not_to_contain_text("…")
            browser.close()
    finally:
        svc.stop()
