import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gcs_planner.assignment import RouteEstimator, dubins_length
from gcs_planner.assignment.executor import solve_route
from gcs_planner.assignment.surrogate import SurrogateOptions, leg_lower_bound_s
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import TrajectoryOptions

coord = st.floats(-500, 500, allow_nan=False)
angle = st.floats(0, 2 * math.pi, allow_nan=False)


def test_known_dubins_lengths():
    assert dubins_length(0, 0, 0, 100, 0, 0, 10) == pytest.approx(100.0)
    assert dubins_length(0, 0, 0, 10, 10, math.pi / 2, 10) == pytest.approx(math.pi * 5)  # quarter circle
    assert dubins_length(0, 0, 0, 0, 20, math.pi, 10) == pytest.approx(math.pi * 10)  # U-turn


@settings(max_examples=200, deadline=None)
@given(coord, coord, angle, coord, coord, angle, st.floats(1, 300))
@example(0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 300.0)  # a straight part of 3e-7 r was dropped as round-off
def test_dubins_is_at_least_the_chord_and_symmetric_under_reversal(x0, y0, h0, x1, y1, h1, r):
    d = float(dubins_length(x0, y0, h0, x1, y1, h1, r))
    chord = math.hypot(x1 - x0, y1 - y0)
    assert math.isfinite(d)
    assert d >= chord - 1e-6
    # a path flown backwards with both headings reversed is a path of the same length
    back = float(dubins_length(x1, y1, h1 + math.pi, x0, y0, h0 + math.pi, r))
    assert back == pytest.approx(d, rel=1e-6, abs=1e-6)
    # never worse than: turn on the spot-circle, fly the chord, turn again (two full circles bound it)
    assert d <= chord + 4 * math.pi * r + 1e-6


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coord, coord, angle, coord, coord, angle, st.floats(1, 300)), min_size=1, max_size=40))
@example([(0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 300.0), (0.0, 0.0, 0.0, 4000.0, 0.0, 1.0, 50.0), (0.0, 0.0, 0.0, 30.0, 0.0, math.pi, 10.0)])
def test_dubins_on_an_array_is_each_point_alone(points):
    # The three-arc words are evaluated only on the points where they exist: a point's length must
    # not depend on which others share its array.
    cols = [np.array(c) for c in zip(*points, strict=True)]
    together = dubins_length(*cols)
    alone = [float(dubins_length(*p)) for p in points]
    assert together.tolist() == alone


def test_surrogate_ranks_the_papers_integrated_split_above_the_euclidean_one():
    pb = problem_from_scenario(load_scenario("paper-two-uav-12-sites-deterministic"))
    est = RouteEstimator(pb)
    euclid = max(est.estimate("uav1", ["1", "2", "3", "4", "5", "6"]), est.estimate("uav2", ["7", "8", "9", "10", "11", "12"]))
    integrated = max(est.estimate("uav1", ["1", "2", "9", "10", "11", "6"]), est.estimate("uav2", ["7", "8", "3", "4", "5", "12"]))
    assert integrated < euclid
    # and the lower bound is below the estimate
    assert est.lower_bound("uav1", ["1", "2", "3"]) < est.estimate("uav1", ["1", "2", "3"])


def test_leg_cache_makes_repeats_free():
    pb = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    est = RouteEstimator(pb)
    a = est.estimate("uav1", ("1", "2"))
    n = est.evaluations
    assert est.estimate("uav1", ("1", "2")) == a and est.evaluations == n
    assert np.isfinite(a) and a > 0


speed = st.floats(5, 60, allow_nan=False)
wind = st.floats(-0.95, 0.95, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(coord, coord, speed, wind, wind, st.floats(0, 100, allow_nan=False))
def test_leg_bound_is_the_least_time_between_the_discs_with_the_wind(cx, cy, v, wx, wy, radii):
    mu = v * np.array([wx, wy]) / max(1.0, math.hypot(wx, wy) / 0.95)  # slower than the airspeed
    c = np.array([cx, cy])
    t = float(leg_lower_bound_s(c, np.array(radii), v, mu))
    norm = math.hypot(cx, cy)
    # never below the isotropic bound it replaces (top ground speed v + |μ| in every direction)
    assert t >= max(0.0, norm - radii) / (v + math.hypot(*mu)) - 1e-9
    if norm <= radii:
        assert t == 0.0
        return
    # the discs reachable in time T from one disc: centre + μT, radius R + vT; they first touch at t
    assert float(np.hypot(*(c - mu * t))) == pytest.approx(radii + v * t, rel=1e-7, abs=1e-6)
    if radii == 0.0:
        # point to point, heading held so the ground track is the chord: the classical wind triangle
        u = c / norm
        along = float(mu @ u)
        ground = along + math.sqrt(v * v - float(mu @ mu) + along * along)
        assert t == pytest.approx(norm / ground, rel=1e-9)


def test_route_bound_is_below_the_lower_levels_time():
    pb = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    est = RouteEstimator(pb)
    res = solve_route(pb, "uav1", ("1", "2", "9"), TrajectoryOptions())
    assert res.ok, res.reason
    bound = est.lower_bound("uav1", ("1", "2", "9"))
    assert 0.5 * res.total_time_s < bound <= res.total_time_s


_PB12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
_PREFIX_ESTIMATORS = (RouteEstimator(_PB12), RouteEstimator(_PB12))


@settings(max_examples=25, deadline=None)
@given(st.lists(st.permutations([str(i) for i in range(1, 13)]), min_size=2, max_size=5), st.integers(1, 6))
def test_a_route_resumed_from_a_seen_prefix_costs_what_it_costs_alone(orders, cut):
    # the estimator resumes the DP from the longest prefix it has seen: the value must not depend
    # on what was estimated before (bit for bit: the same operations in the same order)
    shared, alone = _PREFIX_ESTIMATORS  # kept across examples: their history must not matter either
    for order in orders:
        # routes sharing the first `cut` sites, as a local search's tail moves make them
        seq = tuple(orders[0][:cut]) + tuple(s for s in order if s not in orders[0][:cut])
        seq = seq[:7]
        alone._prefixes.clear()  # its leg tensors are kept: only the DP starts from nothing
        assert shared.estimate("uav1", seq) == alone.estimate("uav1", seq)


_PB48 = problem_from_scenario(load_scenario("relief-8-uav-48-sites"))  # a "position" terminal; the 12-site one is "state"


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([_PB12, _PB48]), st.data())
def test_the_compiled_dp_gives_the_numpy_dps_value_bit_for_bit(pb, data):
    # the compiled DP is a speed-up only: the search must see the same numbers whichever runs
    vid = data.draw(st.sampled_from([v.id for v in pb.vehicles]))
    seq = tuple(data.draw(st.lists(st.sampled_from([s.id for s in pb.sites]), min_size=1, max_size=8, unique=True)))
    compiled = RouteEstimator(pb, SurrogateOptions(compiled=True))
    numpy_dp = RouteEstimator(pb, SurrogateOptions(compiled=False))
    assert compiled.compiled and not numpy_dp.compiled
    assert compiled.estimate(vid, seq) == numpy_dp.estimate(vid, seq)


def test_the_dp_is_compiled_above_the_size_where_it_pays_and_at_any_size_once_loaded():
    # in a fresh process: this one may have loaded the compiled DP already (then every size uses it)
    script = (
        "from gcs_planner.assignment.surrogate import RouteEstimator, SurrogateOptions, warm_compiled_dp\n"
        "from gcs_planner.model import problem_from_scenario\n"
        "from gcs_planner.scenario import load_scenario\n"
        "pb = problem_from_scenario(load_scenario('paper-two-uav-12-sites'))\n"
        "print(RouteEstimator(pb).compiled, RouteEstimator(pb, SurrogateOptions(compiled_above=8)).compiled)\n"
        "warm_compiled_dp()\n"
        "print(RouteEstimator(pb).compiled, RouteEstimator(pb, SurrogateOptions(compiled=False)).compiled)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True).stdout.split()
    # numba's one-off cost exceeds a 12-site search's DP, so not before it is paid; after, yes
    assert out == ["False", "True", "True", "False"]


def _routes(pb, n: int, seed: int) -> list[tuple[str, tuple[str, ...]]]:
    rng = np.random.default_rng(seed)
    ids = [s.id for s in pb.sites]
    return [(str(rng.choice([v.id for v in pb.vehicles])), tuple(rng.permutation(ids)[: rng.integers(1, 9)])) for _ in range(n)]


def test_every_leg_filled_at_once_in_threads_is_the_leg_filled_when_first_read():
    eager, lazy = RouteEstimator(_PB48, SurrogateOptions(compiled=True)), RouteEstimator(_PB48, SurrogateOptions(compiled=True))
    assert eager.fill_site_legs(threads=2)
    for kind, (_legs, filled) in eager._kind_legs.items():
        assert filled == set(range(len(_PB48.sites))), kind
    for vid, seq in _routes(_PB48, 60, 1):
        assert eager.estimate(vid, seq) == lazy.estimate(vid, seq)
    for kind, (legs, filled) in lazy._kind_legs.items():  # bit for bit, row by row
        assert filled and all(np.array_equal(legs[a], eager._kind_legs[kind][0][a]) for a in filled)
    # past the size limit nothing is filled ahead; the legs come when read, as before
    small = RouteEstimator(_PB48, SurrogateOptions(compiled=True, fill_all_max_mb=1.0))
    assert not small.fill_site_legs() and not small._kind_legs


def _adopt_and_estimate(pb, shared, routes):
    """In another process: a fresh estimator takes the shared rows, then estimates ``routes``."""
    est = RouteEstimator(pb, SurrogateOptions(compiled=True))
    taken = est.adopt_site_legs(shared)
    return taken, [est.estimate(vid, seq) for vid, seq in routes]


def test_leg_rows_shared_with_another_process_give_it_the_estimates_it_would_compute():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    owner = RouteEstimator(_PB48, SurrogateOptions(compiled=True))
    first = _routes(_PB48, 30, 2)
    for vid, seq in first:
        owner.estimate(vid, seq)  # fills some rows only, as a search's start does
    rows = sum(len(filled) for _, filled in owner._kind_legs.values())
    assert 0 < rows < len(owner._kind_legs) * len(_PB48.sites)
    later = first + _routes(_PB48, 30, 3)  # rows it did not fill too: those are computed there
    fresh = RouteEstimator(_PB48, SurrogateOptions(compiled=True))
    expected = [fresh.estimate(vid, seq) for vid, seq in later]
    shared = owner.share_site_legs()
    assert shared is not None
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert pool.submit(_adopt_and_estimate, _PB48, shared, later).result(timeout=120) == (rows, expected)
        shared.close()
        # once the owner let go of the file, a worker finds nothing (or another file: the tag tells)
        # and computes every row itself, with the same values
        assert pool.submit(_adopt_and_estimate, _PB48, shared, later).result(timeout=120) == (0, expected)


def test_a_shared_file_number_that_now_names_a_pipe_or_another_file_is_neither_waited_on_nor_taken():
    import os
    import tempfile

    owner = RouteEstimator(_PB48, SurrogateOptions(compiled=True))
    for vid, seq in _routes(_PB48, 5, 4):
        owner.estimate(vid, seq)
    shared = owner.share_site_legs()
    assert shared is not None
    shared.close()
    r, w = os.pipe()  # the owner's closed number reused by a pipe with data waiting in it
    with tempfile.TemporaryFile() as other:
        other.write(b"\0" * 4096)
        other.flush()
        try:
            os.write(w, b"the owner's own bytes")
            for fd in (r, w, other.fileno()):
                moved = type(shared)(shared.owner_pid, fd, shared.tag, shared.kinds)
                assert RouteEstimator(_PB48, SurrogateOptions(compiled=True)).adopt_site_legs(moved) == 0
            assert os.read(r, 100) == b"the owner's own bytes"  # nothing read from it
        finally:
            os.close(r)
            os.close(w)
