"""The margin table: interpolation in time, direct computation outside it, the δ it holds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.errors import InputError
from gcs_planner.margins import MarginTable, margin


@pytest.fixture(scope="module")
def table(set3) -> MarginTable:
    return MarginTable.build(set3, deltas=(0.01, 0.1), times_s=np.arange(0, 601, 10))


def test_default_build_covers_an_hour_at_three_deltas(set3):
    t = MarginTable.build(set3)
    assert t.deltas == (0.01, 0.05, 0.1)
    assert t.times_s[0] == 0 and t.times_s[-1] == 3600 and len(t.times_s) == 361
    assert t(3600, 0.05) == pytest.approx(margin(3600, 0.05, set3))


def test_nodes_hold_the_direct_margin(table, set3):
    for i, d in enumerate(table.deltas):
        for j, t in enumerate(table.times_s):
            assert table.margins_m[i, j] == margin(float(t), d, set3)
            assert table(float(t), d) == pytest.approx(margin(float(t), d, set3), rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 600.0))
def test_between_nodes_is_the_chord(table, time_s):
    for d in table.deltas:
        lo = math.floor(time_s / 10) * 10
        hi = min(lo + 10, 600)
        g_lo, g_hi = table(lo, d), table(hi, d)
        w = 0.0 if hi == lo else (time_s - lo) / (hi - lo)
        assert table(time_s, d) == pytest.approx(g_lo + w * (g_hi - g_lo), rel=1e-9, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 600.0))
def test_upper_is_never_below_the_true_margin(table, set3, time_s):
    for d in table.deltas:
        assert table.upper(time_s, d) >= margin(time_s, d, set3)


def test_linear_interpolation_of_a_concave_margin_is_slightly_low(table, set3):
    # √T is concave, so the chord sits under it; the gap is what `upper` exists for.
    assert table(15.0, 0.1) < margin(15.0, 0.1, set3)
    assert table(15.0, 0.1) > 0.98 * margin(15.0, 0.1, set3)


def test_beyond_the_last_time_is_computed_not_extrapolated(table, set3):
    assert table(5000.0, 0.1) == margin(5000.0, 0.1, set3)
    assert table(5000.0, 0.1) > table(600.0, 0.1)


def test_before_the_first_time_is_computed(set3):
    t = MarginTable.build(set3, deltas=(0.1,), times_s=[10, 20, 30])
    assert t(5.0, 0.1) == margin(5.0, 0.1, set3)
    assert t(0.0, 0.1) == 0.0


def test_absent_delta_names_the_tabulated_ones(table):
    with pytest.raises(InputError, match=r"δ = 0.05 is not in this margin table; tabulated δ: 0.01, 0.1"):
        table(100.0, 0.05)


def test_rows_are_plain_records(table):
    rows = table.rows()
    assert len(rows) == 2 * 61
    assert set(rows[0]) == {"time_s", "delta", "margin_m", "method"}
    assert all(r["method"] == "exact" for r in rows)
    assert {r["delta"] for r in rows} == {0.01, 0.1}


def test_other_methods_and_their_options_are_tabulated(set3):
    t = MarginTable.build(set3, deltas=(0.1,), times_s=[10, 100], method="grid-sdp", n_grid=100)
    assert t.method == "grid-sdp"
    assert t(100, 0.1) == margin(100, 0.1, set3, "grid-sdp", n_grid=100)
    assert t(200, 0.1) == margin(200, 0.1, set3, "grid-sdp", n_grid=100)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"deltas": ()}, "at least one δ"),
        ({"deltas": (0.1, 0.1)}, "distinct"),
        ({"deltas": (1.2,)}, "strictly between 0 and 1"),
        ({"times_s": [10, 5]}, "strictly increasing"),
        ({"times_s": []}, "non-empty"),
        ({"times_s": [0, math.nan]}, "finite"),
        ({"method": "nope"}, "unknown margin method 'nope'"),
    ],
)
def test_bad_table_requests_are_named(set3, kwargs, message):
    with pytest.raises(InputError, match=message):
        MarginTable.build(set3, **kwargs)
