"""The operator page's operation view and wind inset in Debian's headless Chromium, over a real service
and emulated vehicles: start an operation, watch it fly and deliver, add a site on the map, see the
replan drawn (old route faded, new one solid), reload, abort — all at 900 px wide. Then the wind
inset's geometry for any wind: the arrow ends at the mean, the ellipse is the 2σ contour of Σc (its
axes' ends satisfy (p − μ)ᵀ Σc⁻¹ (p − μ) = 4, whatever the correlation's sign: the SVG's y axis points
down), and the scale's outer ring holds the arrow, ellipse and support box."""

from __future__ import annotations

import contextlib
import math
import re
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim import setup_from_scenario

from .conftest import API_KEY, CHROMIUM, launch_chromium, start_service

sys.path.insert(0, str(Path(__file__).parents[1] / "operation"))
from ops_helpers import small_scenario  # noqa: E402

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
STATIC = Path(__file__).resolve().parents[2] / "gcs_planner" / "service" / "static"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium at /usr/bin/chromium"),
]


@pytest.fixture(scope="module")
def chromium() -> Iterator[Any]:
    """One headless Chromium for this module's tests (a launch costs seconds on a loaded machine)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = launch_chromium(p)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def small_plan() -> dict:
    """The two-UAV, four-site plan of the operation tests, its sequences fixed so that it takes a second."""
    from gcs_planner.assignment import PlannerOptions, plan_problem
    from gcs_planner.model import problem_from_scenario
    from gcs_planner.scenario import parse_scenario

    sc = parse_scenario(small_scenario())
    seqs = {"uav1": ("a", "b"), "uav2": ("c", "d")}
    plan = plan_problem(problem_from_scenario(sc), PlannerOptions(executor="inline", fixed_sequences=seqs), scenario=sc)
    assert plan.ok, plan.reason
    return plan.to_dict()


def _click_map_at(page: Any, x_m: float, y_m: float) -> None:
    """Click the map where the local point (x_m east, y_m north) is drawn."""
    box = page.evaluate(
        """([x, y]) => { const svg = document.getElementById('map'); const p = svg.createSVGPoint();
             p.x = x; p.y = -y; const s = p.matrixTransform(svg.getScreenCTM()); return [s.x, s.y]; }""",
        [x_m, y_m],
    )
    page.mouse.click(box[0], box[1])


@contextlib.contextmanager
def _log_on_failure(page: Any) -> Iterator[None]:
    """A failing step says what the operation's view showed then (a timing failure is otherwise blind)."""
    try:
        yield
    except Exception as exc:  # an expectation, or a click that timed out on a disabled button
        shown = {k: page.inner_text(k) for k in ("#op-title", "#op-summary", "#op-status", "#op-replans", "#op-log")}
        raise AssertionError(f"{exc}\n--- the view then: {shown}") from exc


def _drop_connections(svc: Any, page: Any, streams: list[str]) -> None:
    """Cut every open HTTP connection of the service, as a flaky network would, until the page has
    opened a new event stream: a cut can miss the stream (once in a CI run the page never saw it
    dropped, and the events kept coming on the old stream), which would leave nothing to check."""
    before = len(streams)
    for _ in range(5):
        for conn in list(svc.server.server_state.connections):
            conn.loop.call_soon_threadsafe(conn.transport.abort)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            page.wait_for_timeout(100)  # the page's request events are heard while it waits
            if len(streams) > before:
                return
    raise AssertionError(f"the page opened no new event stream after its connections were cut five times: {streams}")


def _no_horizontal_overflow(page: Any) -> None:
    """Nothing wider than the window, and the map, wind inset and operation view side by side or stacked."""
    found = page.evaluate(
        """() => {
          const W = document.documentElement.clientWidth, out = [];
          if (document.documentElement.scrollWidth > W) out.push(`page ${document.documentElement.scrollWidth} > ${W}`);
          for (const e of document.querySelectorAll('main *')) {
            const r = e.getBoundingClientRect();
            if (r.width && r.right > W + 0.5 && !e.closest('svg')) out.push(`${e.tagName}#${e.id}.${e.className} right ${r.right}`);
          }
          const box = (id) => document.getElementById(id).getBoundingClientRect();
          const hit = (a, b) => a.left < b.right && b.left < a.right && a.top < b.bottom && b.top < a.bottom;
          const ids = ['map-wrap', 'wind-panel', 'op-view', 'left'];
          for (let i = 0; i < ids.length; i++) for (let j = i + 1; j < ids.length; j++)
            if (hit(box(ids[i]), box(ids[j]))) out.push(`${ids[i]} overlaps ${ids[j]}`);
          return out; }"""
    )
    assert not found, found


def _wind_inset(page: Any, expect: Any) -> None:
    """The planned wind drawn, and each vehicle's estimate or the reason it has none yet."""
    # the wind inset: the planned arrow and ellipse, and each standing vehicle's reason for no estimate
    expect(page.locator("#wind-inset .wind-planned .wind-arrow")).to_have_count(1)
    expect(page.locator("#wind-inset .wind-planned ellipse.wind-ellipse")).to_have_count(1)
    expect(page.locator("#wind-inset .wind-scale").first).to_contain_text("m/s")
    notes = page.locator("#wind-notes .wind-note.no-estimate, #wind-notes .wind-note.estimate")
    expect(notes).to_have_count(2, timeout=15_000)
    first_note = notes.first.text_content() or ""
    assert "no estimate yet: " in first_note or "samples" in first_note, first_note


def _start(page: Any, expect: Any) -> str:
    """Start an operation from the plan shown; its UAVs move along their routes. Its id."""
    # start: the view follows it, and the address names it
    # uav1's vehicle chosen by name, uav2's left to its system id (the page completes the mapping)
    page.select_option("#op-assign select[data-uav='uav1']", label="uav1")
    page.fill("#op-lost", "2.5")
    page.fill("#op-budget", "3")
    page.click("#op-start")
    expect(page.locator("#op-view")).to_be_visible(timeout=20_000)
    assert re.search(r"#op=\w+", page.url), page.url
    op_id = page.url.split("#op=")[1].split("&")[0]
    expect(page.locator("#op-list li[data-op]")).to_have_count(1)
    markers = page.locator("g.op-vehicle")
    expect(markers).to_have_count(2, timeout=20_000)
    expect(page.locator("#op-uavs tbody tr")).to_have_count(2)
    expect(page.locator("#op-uavs tbody tr").first).to_contain_text("FLYING", timeout=20_000)
    before = [markers.nth(i).get_attribute("transform") for i in range(2)]
    time.sleep(1.0)
    after = [markers.nth(i).get_attribute("transform") for i in range(2)]
    assert all(a != b for a, b in zip(before, after, strict=True)), (before, after)
    # a site far out, early: its replan sends a UAV a long way while both are still on their first
    # routes, so the operation still flies when the later steps reach it on a loaded machine (where a
    # replan can take 10 s)
    _add_site(page, expect, "f", -2500, 2500)
    expect(page.locator("#op-uavs tbody tr").first).to_contain_text("relief")  # capacity left
    expect(page.locator("polyline.op-route.current")).to_have_count(2)
    expect(page.locator("polyline.op-route.old")).to_have_count(0)
    # the wind inset follows the operation's own check: its verdict, or what it still lacks
    expect(page.locator("#wind-notes .op-wind")).to_contain_text(re.compile(r"operation: (INSIDE|OUTSIDE|no estimate yet: \S)"),
                                                                  timeout=15_000)
    return op_id


def _add_site(page: Any, expect: Any, site_id: str, x_m: float, y_m: float) -> None:
    """A site typed in the form."""
    page.fill("#op-site-id", site_id)
    page.fill("#op-site-x", str(x_m))
    page.fill("#op-site-y", str(y_m))
    page.click("#op-site-add")
    # the answer took over 10 s once in CI, right after an operator replan: not the operation's lock, which the
    # replan does not hold (docs/operations.md, "Known open points", has what was measured and what is left)
    expect(page.locator("#op-status")).to_contain_text(f"site {site_id} added", timeout=30_000)


def _far_site_replanned(page: Any, expect: Any) -> None:
    """The replan the far site caused: drawn, listed."""
    # the replan it causes: drawn (the replaced route faded, the new one solid), listed, logged
    expect(page.locator("polyline.op-route.old").first).to_be_attached(timeout=40_000)
    expect(page.locator("polyline.op-route.current")).to_have_count(2)
    expect(page.locator("#op-replans tbody")).to_contain_text("SITE_ADDED: site f", timeout=10_000)
    expect(page.locator("#op-replans tbody")).to_contain_text("→")


def _delivery_marked(page: Any, expect: Any) -> None:
    """A delivery ringed on the map (within ε or missed, with its miss) and listed."""
    expect(page.locator("circle.delivered-site").first).to_be_attached(timeout=30_000)
    miss = float(page.locator("circle.delivered-site").first.get_attribute("data-miss-m") or "nan")
    assert math.isfinite(miss) and miss >= 0
    expect(page.locator("#op-deliveries tbody tr").first).to_be_visible()


def _pick_site(page: Any, expect: Any) -> None:
    """A site picked on the map (a taken id refused first); its replan listed, the log in order."""
    # picked on the map; a taken id is refused by its field name, then a new one is added
    page.click("#op-site-pick")
    _click_map_at(page, -600.0, 700.0)
    tol_m = 2 * float(page.get_attribute("#map", "data-px") or "inf")  # two screen pixels at the map's scale
    assert abs(float(page.input_value("#op-site-x")) + 600) <= tol_m, (page.input_value("#op-site-x"), tol_m)
    assert abs(float(page.input_value("#op-site-y")) - 700) <= tol_m, (page.input_value("#op-site-y"), tol_m)
    page.fill("#op-site-id", "a")
    page.click("#op-site-add")
    expect(page.locator("#op-status")).to_contain_text("body.id", timeout=10_000)
    page.fill("#op-site-id", "e")
    page.fill("#op-site-value", "2")
    page.click("#op-site-add")
    expect(page.locator("#op-status")).to_contain_text("site e added", timeout=10_000)
    expect(page.locator("circle.site.op-added")).to_have_count(2, timeout=10_000)
    expect(page.locator("#op-replans tbody")).to_contain_text("SITE_ADDED: site e", timeout=40_000)
    # read in one go: the list is redrawn whenever an event comes in
    entries = page.eval_on_selector_all("#op-log li", "els => els.map((e) => [Number(e.dataset.seq), e.dataset.kind])")
    seqs = [seq for seq, _ in entries]
    assert len(seqs) >= 4 and seqs == sorted(set(seqs), reverse=True) and seqs[-1] == 0, seqs  # newest first, from 0, once each
    assert "REPLAN" in [kind for _, kind in entries], entries
    _no_horizontal_overflow(page)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "service-page-operation.png"), full_page=True)


def _reload_and_abort(page: Any, expect: Any, op_id: str) -> None:
    """The view after a reload; replan and cancel (with the key only); an abort to the end of the operation."""
    # a reload brings the same view back: the replayed log redraws every replan
    old_routes = page.locator("polyline.op-route.old").count()
    page.reload()
    expect(page.locator("#op-view")).to_be_visible(timeout=20_000)
    assert op_id in page.url
    # (as many again at least: a replan may have come in meanwhile)
    expect(page.locator("polyline.op-route.old").nth(old_routes - 1)).to_be_attached(timeout=20_000)
    expect(page.locator("#op-log li[data-seq='0']")).to_have_count(1)
    # every change needs the key: said next to the key field before anything is sent
    page.fill("#api-key", "")
    page.click("#op-replan")
    expect(page.locator("#key-status")).to_contain_text("enter the API key to replan")
    page.fill("#api-key", API_KEY)
    page.click("#op-replan")
    expect(page.locator("#op-log li[data-kind='TRIGGER']", has_text="OPERATOR")).to_have_count(1, timeout=10_000)
    # a site added by mistake, cancelled at once (before the operation has even applied it)
    _add_site(page, expect, "g", -2500, -500)
    page.select_option("#op-cancel-site", "g", timeout=10_000)
    page.click("#op-site-cancel")
    expect(page.locator("#op-log li[data-kind='TRIGGER']", has_text="SITE_CANCELLED")).to_have_count(1, timeout=30_000)
    expect(page.locator("path.site-cancelled[data-site='g']")).to_have_count(1, timeout=10_000)
    # abort needs a second click; the view then shows the operation ended
    page.click("#op-abort")
    expect(page.locator("#op-abort")).to_contain_text("Confirm")
    page.click("#op-abort")
    expect(page.locator("#op-log li[data-kind='ABORTED']")).to_have_count(1, timeout=20_000)
    expect(page.locator("#op-title")).to_contain_text("finished", timeout=30_000)
    expect(page.locator("#op-abort")).to_be_disabled()


def test_operation_view_and_wind_inset(tmp_path, emulator_factory, small_plan, chromium):
    from playwright.sync_api import expect

    from gcs_planner.service import Settings

    setup = setup_from_scenario(small_plan["scenario"])
    emu = emulator_factory(list(setup.vehicles), wind=setup.wind, origin=setup.origin, speedup=6.0, seed=3)
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'op.db'}", api_keys=(API_KEY,), executor="inline")
    svc = start_service(settings)
    try:
        with svc.client() as c:
            for vid, (host, port) in emu.endpoints.items():
                r = c.post("/api/vehicles", json={"name": vid, "connection": f"udpout:{host}:{port}",
                                                  "system_id": emu.vehicle(vid).config.system_id})
                assert r.status_code == 201, r.text
            sid = c.post("/api/scenarios", json=small_plan["scenario"]).json()["id"]
            r = c.post("/api/plans", json=small_plan, params={"scenario_id": sid})
            assert r.status_code == 201, r.text
            pid = r.json()["id"]
        page = chromium.new_page(viewport={"width": 900, "height": 1000})
        errors: list[str] = []
        refused: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: None if r.url.startswith(svc.base_url) else errors.append(f"offsite {r.url}"))
        streams: list[str] = []
        page.on("request", lambda r: streams.append(r.url) if "/events?after=" in r.url else None)
        page.on("response", lambda r: refused.append(f"{r.status} {r.request.method} {r.url}") if r.status >= 400 else None)
        page.goto(f"{svc.base_url}/#key={API_KEY}&plan={pid}")
        expect(page.locator("polyline.trajectory")).to_have_count(2)
        expect(page.locator("#vehicles tbody .alive")).to_have_count(2, timeout=20_000)

        with _log_on_failure(page):
            _wind_inset(page, expect)
            op_id = _start(page, expect)
            _far_site_replanned(page, expect)
            _delivery_marked(page, expect)
            # the event stream dropped mid-flight resumes after the last event it had (no entry twice)
            resumed = len(streams)
            _drop_connections(svc, page, streams)
            _pick_site(page, expect)
            afters = [int(u.rsplit("after=", 1)[1]) for u in streams[resumed:]]
            assert afters and afters[0] >= 0, streams
            _reload_and_abort(page, expect, op_id)
        page.close()
        assert not errors, errors
        # the only refusals: the taken site id, and the wind estimates a vehicle cannot give yet
        unexpected = [r for r in refused if not (r.startswith("409 GET") and r.endswith("/wind"))
                      and not r.startswith("422 POST")]
        assert not unexpected, refused
        assert sum(r.startswith("422 POST") for r in refused) == 1, refused
    finally:
        svc.stop()


# The inset alone: app.js's helpers and state, then wind.js (app.js's start waits for a DOMContentLoaded
# that has already fired, so nothing asks a service).
DRAW = """(d) => {
  state.scenario = { disturbance: d, fleet: [] };
  renderWind();
  const svg = document.getElementById('wind-inset');
  const R = Number(svg.dataset.scaleMS), k = 82 / R, c = 100;
  const back = (x, y) => [(x - c) / k, (c - y) / k];  // inset pixels -> m/s east/north
  const e = svg.querySelector('.wind-planned ellipse');
  const m = e.transform.baseVal.consolidate().matrix;
  const at = (x, y) => back(m.a * x + m.c * y + m.e, m.b * x + m.d * y + m.f);
  const cx = +e.getAttribute('cx'), cy = +e.getAttribute('cy'), rx = +e.getAttribute('rx'), ry = +e.getAttribute('ry');
  const arrow = svg.querySelector('.wind-planned .wind-arrow');
  let tip = null;
  if (arrow.tagName === 'path') { const p = arrow.getAttribute('d').match(/L([-\\d.e]+),([-\\d.e]+)/); tip = back(+p[1], +p[2]); }
  else tip = back(+arrow.getAttribute('cx'), +arrow.getAttribute('cy'));
  const rect = svg.querySelector('.wind-planned .wind-support').getBBox();
  return { R, ends: [at(cx + rx, cy), at(cx - rx, cy), at(cx, cy + ry), at(cx, cy - ry)], tip,
           support: [back(rect.x, rect.y + rect.height), back(rect.x + rect.width, rect.y)],
           note: document.querySelector('#wind-notes .wind-note.planned').textContent };
}"""


@pytest.fixture(scope="module")
def inset_page(chromium: Any) -> Iterator[Any]:
    page = chromium.new_page()
    page.set_content('<svg id="wind-inset" viewBox="0 0 200 200"></svg><div id="wind-notes"></div>'
                     '<svg id="map"></svg><div id="legend"></div>')
    for name in ("app.js", "wind.js"):
        page.add_script_tag(content=(STATIC / name).read_text())
    yield page
    page.close()


@st.composite
def winds(draw: Any) -> dict[str, Any]:
    sx, sy = draw(st.floats(0.05, 3.0)), draw(st.floats(0.05, 3.0))
    rho = draw(st.floats(-0.95, 0.95))
    mx, my = draw(st.floats(-6, 6)), draw(st.floats(-6, 6))
    hx, hy = draw(st.floats(0.1, 4)), draw(st.floats(0.1, 4))
    cov = [[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]]
    return {"mean_m_s": [mx, my], "covariance_m2_s": cov,
            "support_m_s": {"x": {"min": mx - hx, "max": mx + hx}, "y": [my - hy, my + hy]}}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(d=winds())
def test_the_wind_inset_draws_the_mean_the_2_sigma_contour_and_a_scale_that_holds_them(inset_page, d):
    got = inset_page.evaluate(DRAW, d)
    mean = np.array(d["mean_m_s"])
    inv = np.linalg.inv(np.array(d["covariance_m2_s"]))
    for end in got["ends"]:
        v = np.array(end) - mean
        assert v @ inv @ v == pytest.approx(4.0, rel=1e-3, abs=1e-6), (end, d)
    if np.hypot(*mean) * 82 / got["R"] >= 1:  # a calm mean is drawn as a dot at the centre
        assert np.allclose(got["tip"], mean, atol=1e-3), (got["tip"], d)
    (x0, y0), (x1, y1) = got["support"]
    assert np.allclose([x0, x1, y0, y1], [d["support_m_s"]["x"]["min"], d["support_m_s"]["x"]["max"],
                                          d["support_m_s"]["y"][0], d["support_m_s"]["y"][1]], atol=1e-3)
    # the outer ring (R m/s) holds every support corner and every end of the ellipse's axes
    assert max(np.hypot(*p) for p in [*got["ends"], (x0, y0), (x1, y1), (x0, y1), (x1, y0)]) <= got["R"] * (1 + 1e-9)
    mantissa = got["R"] / 10 ** np.floor(np.log10(got["R"]))
    assert round(mantissa, 9) in (1.0, 2.0, 5.0), got["R"]
    said = re.search(r"mean \((-?[\d.]+), (-?[\d.]+)\) m/s", got["note"])
    assert said and "-0.0" not in got["note"], got["note"]
    assert np.allclose([float(said[1]), float(said[2])], mean, atol=0.05 + 1e-9), (got["note"], mean)
