"""The focused descent of a repair at scale (search.local_search with ``active``): it skips the moves it
knows cannot improve, so where it stops no move of its scope may improve."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.assignment import build_instance
from gcs_planner.assignment.search import (
    Neighbourhood,
    RouteParts,
    _Totals,
    key_better,
    local_search,
    ranked_head,
    regret_insertion,
)
from gcs_planner.assignment.surrogate import RouteEstimator
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario, parse_scenario

# The 48-site template without its demand rule: with one, a move the descent knows to have failed can
# pass once another changed the total demand (the heuristic the descent accepts); without, never.
_SC = load_scenario("relief-8-uav-48-sites").model_dump(mode="json")
_SC.pop("min_demand")
_PB = problem_from_scenario(parse_scenario(_SC))
_INST = build_instance(_PB)
_EST = RouteEstimator(_PB)
_NB = Neighbourhood(_INST)


def _cost(m: int, seq: tuple[str, ...]) -> float:
    return _EST.estimate(_INST.vehicle_ids[m], seq)


_OPTIMUM = local_search(_INST, regret_insertion(_INST, _cost), _cost, neighbourhood=_NB).routes


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 8))
def test_where_a_focused_descent_stops_no_move_of_its_scope_improves(seed, k):
    assert _NB.granular
    rng = np.random.default_rng(seed)
    # a repair: k sites out of the local optimum, each put back on a random UAV able to take it
    out = set(rng.choice(np.array(_INST.free_sites, dtype=object), size=k, replace=False).tolist())
    partial = tuple(tuple(s for s in r if s not in out) for r in _OPTIMUM)
    routes = [list(r) for r in partial]
    for s in sorted(out):
        able = [m for m in _INST.free_vehicles if _INST.can_serve(m, s)]
        routes[able[int(rng.integers(len(able)))]].append(s)
    repaired = tuple(tuple(r) for r in routes)
    changed = frozenset(m for m, (a, b) in enumerate(zip(_OPTIMUM, repaired, strict=True)) if a != b)

    res = local_search(_INST, repaired, _cost, neighbourhood=_NB, active=changed)

    rp = RouteParts(_INST, _cost)
    state = _Totals(rp, [rp(m, r) for m, r in enumerate(res.routes)])
    assert not key_better(rp.key([rp(m, r) for m, r in enumerate(repaired)]), state.key)  # never worse than its start
    scope = changed | {state.critical}
    improving = [
        change
        for change in _NB.changes(res.routes, critical=state.critical, active=scope)
        if changed & change.keys() and key_better(state.key_after({m: rp(m, r) for m, r in change.items()}), state.key)
    ]
    assert not improving, f"{len(improving)} improving moves left, e.g. {improving[0]}"


_SITES = ("a", "b", "c", "d")


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 1), st.permutations(_SITES), st.integers(0, 4)), min_size=0, max_size=40
    ),
    st.integers(1, 12),
    st.sets(st.integers(0, 39), max_size=10),
)
def test_the_ranked_head_is_the_head_of_the_full_sort(moves, want, seen_idx):
    # neighbours of a two-UAV solution given as changes, with tied keys and duplicate neighbours
    routes = (("a", "b"), ("c", "d"))
    scored = []
    for m, order, cut in moves:
        change = {m: tuple(order[:cut])}
        flat = [s for r in apply_change_ref(routes, change) for s in r]
        # a key is a function of the neighbour (many tie): the makespan from its size, Σ t from its first site
        key = (0.0, float(len(flat) % 3), float(ord(flat[0]) % 2) if flat else 0.0)
        scored.append((key, change))
    full = sorted({apply_change_ref(routes, c): key for key, c in scored}.items(), key=lambda e: (e[1], e[0]))
    seen = {apply_change_ref(routes, scored[i][1]) for i in seen_idx if i < len(scored)}
    reference = [(key, r) for r, key in full if r not in seen]
    head = ranked_head(routes, scored, seen, want)
    assert head == reference[: len(head)]
    assert len(head) >= min(want, len(reference))


def apply_change_ref(routes, change):
    return tuple(change.get(m, r) for m, r in enumerate(routes))
