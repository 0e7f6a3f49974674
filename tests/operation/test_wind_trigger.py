"""The operation learns the wind from its own vehicles: a wind outside the plan's set replans once, the planned one never."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs_planner.operation import OperationOptions, ReplanOptions
from gcs_planner.wind import WindWatchOptions
from sim import Rates, setup_from_scenario

# 2 Hz of vehicle time at speed-up 8 (a real autopilot streams its position at 2–10 Hz)
RATES = Rates(position_hz=16.0)
SHIFT_M_S = (3.0, -2.0)


def _options(**wind) -> OperationOptions:
    return OperationOptions(lost_after_s=2.5, replan=ReplanOptions(budget_s=3.0), improve=False, wind=WindWatchOptions(**wind))


def _wind_triggers(op):
    return [e for e in op.events if e.kind.value == "TRIGGER" and e.data["kind"] == "WIND_ESTIMATE"]


def test_a_constant_wind_outside_the_planned_set_replans_exactly_once(small_plan, flight):
    planned = setup_from_scenario(small_plan.scenario).wind
    dx, dy = SHIFT_M_S
    shifted = replace(planned, mean_m_s=SHIFT_M_S,
                      support_lo_m_s=(planned.support_lo_m_s[0] + dx, planned.support_lo_m_s[1] + dy),
                      support_hi_m_s=(planned.support_hi_m_s[0] + dx, planned.support_hi_m_s[1] + dy))
    f = flight(small_plan, wind=shifted, rates=RATES, options=_options())
    f.op.start()
    assert f.op.wait(90), f.kinds()
    [trig] = _wind_triggers(f.op)  # exactly one, however many checks followed
    verdict = trig.data["detail"]
    assert verdict["status"] == "OUTSIDE" and "mean wind" in verdict["reason"], verdict
    assert verdict["check"]["estimate"]["mean_m_s"] == pytest.approx(list(SHIFT_M_S), abs=0.6)
    assert verdict["planned"]["mean_m_s"] == [0.0, 0.0]  # held against the plan's own wind
    # the replan flew under the estimate's ambiguity set, and the checks after it compare against that
    wind = f.op.snapshot()["wind"]
    assert wind["planned"] == verdict["new"] and wind["wind_triggers"] == 1
    assert wind["checks"] >= 2 and wind["checked_against"] == verdict["new"], wind
    assert wind["status"] in ("INSIDE", "NO_ESTIMATE"), wind["reason"]
    [rec] = [r for r in f.op.replans if "WIND_ESTIMATE" in r["reason"]]
    [t] = [t for t in rec["triggers"] if t["kind"] == "WIND_ESTIMATE"]
    assert t["detail"]["status"] == "OUTSIDE" and t["detail"]["fired"]


def test_the_planned_wind_never_replans_and_says_inside(small_plan, flight):
    f = flight(small_plan, rates=RATES, options=_options())
    f.op.start()
    assert f.op.wait(90), f.kinds()
    assert _wind_triggers(f.op) == [], [e.message for e in _wind_triggers(f.op)]
    wind = f.op.snapshot()["wind"]
    assert wind["checks"] >= 3 and wind["status"] == "INSIDE", wind["reason"]
    est = wind["check"]["estimate"]
    assert est["samples"] >= 20 and est["confidence"] == 0.95 and abs(est["mean_m_s"][0]) < 1.0
    assert set(wind["vehicles"]) == {"uav1", "uav2"}

