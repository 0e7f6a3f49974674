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


def test_a_wind_outside_the_planned_set_replans_once_and_the_planned_wind_never(small_plan, flight):
    # both flown at once (two emulators, two operations): the test takes one flight's time
    planned = setup_from_scenario(small_plan.scenario).wind
    dx, dy = SHIFT_M_S
    shifted = replace(planned, mean_m_s=SHIFT_M_S,
                      support_lo_m_s=(planned.support_lo_m_s[0] + dx, planned.support_lo_m_s[1] + dy),
                      support_hi_m_s=(planned.support_hi_m_s[0] + dx, planned.support_hi_m_s[1] + dy))
    out = flight(small_plan, wind=shifted, rates=RATES, options=_options())
    calm = flight(small_plan, rates=RATES, options=_options(), seed=3)
    out.op.start()
    calm.op.start()
    assert out.op.wait(90) and calm.op.wait(90), (out.kinds(), calm.kinds())

    # a constant wind 3.6 m/s off the plan's: exactly one WIND_ESTIMATE, however many checks followed
    [trig] = _wind_triggers(out.op)
    verdict = trig.data["detail"]
    assert verdict["status"] == "OUTSIDE" and "mean wind" in verdict["reason"], verdict
    assert verdict["check"]["estimate"]["mean_m_s"] == pytest.approx(list(SHIFT_M_S), abs=0.6)
    assert verdict["planned"]["mean_m_s"] == [0.0, 0.0]  # held against the plan's own wind
    # the replan flew under the estimate's ambiguity set, and the checks after it compare against that
    wind = out.op.snapshot()["wind"]
    assert wind["planned"] == verdict["new"] and wind["wind_triggers"] == 1
    assert wind["checks"] >= 2 and wind["estimate"]["checked_against"] == verdict["new"], wind
    assert wind["estimate"]["verdict"]["status"] == "INSIDE", wind["estimate"]["verdict"]["reason"]
    assert any(e.kind.value in ("REPLAN", "INFEASIBLE") and "WIND_ESTIMATE" in e.data.get("reason", "")
               for e in out.op.events), out.kinds()

    # the planned wind: checked, inside every time, never a replan
    assert _wind_triggers(calm.op) == [], [e.message for e in _wind_triggers(calm.op)]
    wind = calm.op.snapshot()["wind"]
    est = wind["estimate"]
    assert wind["checks"] >= 3 and est["verdict"]["status"] == "INSIDE", est["verdict"]["reason"]
    assert est["samples"] >= 20 and est["confidence"] == 0.95 and abs(est["mean_m_s"][0]) < 1.0
    assert est["checked_against"] == wind["planned"] and est["vehicle_id"] in ("uav1", "uav2")
    assert set(wind["vehicles"]) <= {"uav1", "uav2"} and wind["status"] in ("INSIDE", "NO_ESTIMATE")


def test_estimation_off_checks_nothing(small_plan, flight):
    f = flight(small_plan, rates=RATES, options=_options(enabled=False))
    wind = f.op.wind_report()
    assert wind["status"] == "DISABLED" and wind["estimate"] is None and "off" in wind["reason"]
