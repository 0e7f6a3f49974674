"""The exact margin against the paper's Tables 2 and 11 (Table 4 parameter set 3, δ = 0.1)."""

from __future__ import annotations

import math

import pytest

from gcs_planner.margins import box_binds, chebyshev_margin, margin

# T (s) → γ (m) for N_dis = 100, 200, 300 (Table 2).
TABLE2_M: dict[int, tuple[float, float, float]] = {
    10: (10.918, 10.950, 10.952), 20: (15.435, 15.487, 15.483), 30: (18.974, 18.974, 18.974),
    40: (21.526, 21.836, 21.886), 50: (24.419, 24.419, 24.470), 60: (26.318, 26.759, 26.833),
    70: (28.726, 28.966, 28.874), 80: (30.735, 30.871, 30.934), 90: (32.512, 32.777, 32.754),
    100: (34.000, 34.384, 34.590), 110: (35.542, 36.187, 36.313), 120: (37.662, 37.947, 37.931),
    130: (39.000, 39.345, 39.298), 140: (40.600, 40.775, 40.940), 150: (40.943, 42.274, 42.427),
    160: (43.052, 43.052, 43.773), 170: (44.881, 45.115, 44.993), 180: (45.001, 45.900, 46.306),
    190: (47.501, 47.501, 47.614), 200: (48.374, 48.837, 48.899), 210: (48.980, 49.916, 50.093),
    220: (49.439, 51.230, 51.360), 230: (50.443, 52.448, 52.319), 240: (52.636, 52.636, 53.475),
    250: (54.083, 54.601, 54.474), 260: (54.290, 54.801, 55.277), 270: (54.000, 56.524, 56.922),
    280: (56.000, 57.451, 57.724), 290: (58.000, 58.362, 58.800), 300: (59.094, 59.719, 60.000),
}

# T (s) → moment-DRO γ (m) of Table 11.
TABLE11_MOMENT_M: dict[int, float] = {
    10: 10.95, 20: 15.48, 30: 18.97, 40: 21.90, 50: 24.48, 60: 26.83, 70: 28.97, 80: 30.93, 90: 32.85,
    100: 34.59, 110: 36.31, 120: 37.93, 130: 39.35, 140: 40.94, 150: 42.43, 160: 43.77, 170: 45.12,
    180: 46.35, 190: 47.61, 200: 48.90, 210: 50.09, 220: 51.36, 230: 52.32, 240: 53.67, 250: 54.47,
    260: 55.58, 270: 56.92, 280: 57.72, 290: 58.80, 300: 60.00,
}

QUOTED_M = {10: 10.95, 100: 34.59, 300: 60.00}


def test_template_preset_is_the_hand_built_set3(set3, set3_from_template):
    assert set3_from_template == set3


@pytest.mark.parametrize("time_s", sorted(QUOTED_M))
def test_quoted_table11_figures_within_half_a_percent(set3_from_template, time_s):
    got = margin(time_s, 0.1, set3_from_template)
    assert got == pytest.approx(QUOTED_M[time_s], rel=0.005)


def test_whole_moment_column_of_table11(set3):
    # The paper's column is its grid SDP, which sits a little below the true value (up to 0.55 % at
    # 250 s); it must never be *above* the exact margin by more than its 0.1 m bisection tolerance.
    for time_s, paper_m in TABLE11_MOMENT_M.items():
        got = margin(time_s, 0.1, set3)
        assert got == pytest.approx(paper_m, rel=0.006), time_s
        assert paper_m <= got + 0.1, time_s


def test_every_table2_value_is_at_most_the_exact_margin(set3):
    # A grid can only under-estimate the worst case (the paper's Remark 3), so every entry of Table 2
    # must lie at or below the exact margin, up to the paper's 0.1 m bisection tolerance.
    for time_s, row in TABLE2_M.items():
        exact = margin(time_s, 0.1, set3)
        assert max(row) <= exact + 0.1, (time_s, row, exact)


def test_box_does_not_bind_for_set3_from_10_s(set3):
    # So the exact margin is the Chebyshev value √(12·T) there, as the paper's tables suggest.
    for time_s in TABLE11_MOMENT_M:
        assert not box_binds(time_s, 0.1, set3)
        assert margin(time_s, 0.1, set3) == pytest.approx(chebyshev_margin(time_s, 0.1, set3), rel=1e-14)
        assert margin(time_s, 0.1, set3) == pytest.approx(math.sqrt(12 * time_s), rel=1e-14)


def test_box_binds_for_set3_at_short_times_and_small_delta(set3):
    # 1 s: the box corner is at 2.5 m and at least 14.9 % of the mass can sit beyond any γ < 2.5 m,
    # so for δ = 0.1 the margin is the corner distance, well below Chebyshev's 3.46 m.
    assert box_binds(1.0, 0.1, set3)
    assert margin(1.0, 0.1, set3) == pytest.approx(2.5, rel=1e-8)
    assert chebyshev_margin(1.0, 0.1, set3) == pytest.approx(math.sqrt(1.2 / 0.1))
    # δ = 0.01 at 10 s: Chebyshev says 34.6 m but the deviation cannot leave the 20 m × 15 m box.
    assert margin(10.0, 0.01, set3) == pytest.approx(25.0, rel=1e-8)
