"""Random single-UAV route problems shared by the lower-level benchmarks.

2–6 sites in a square of half-width 600, 1500 or 3000 m, one fixed-wing UAV with the paper's limits
starting at the origin at a random heading, a delivery radius of 50 or 100 m, and — each with
probability ½ — the Table 4/3 wind or calm, a state or a position terminal condition. The draws are
made in this order from one ``numpy`` generator, so a seed names the same problems in every script.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.model import Disturbance, Problem, Site, Vehicle

TABLE_WIND = Disturbance((3.0, 4.0), ((0.6, 0.48), (0.48, 0.6)), (1.0, 2.5), (5.0, 5.5))


def random_route_problems(n: int, seed: int) -> list[Problem]:
    """``n`` random problems; each one's route is ``uav1`` over every site in id order."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        m = int(rng.integers(2, 7))
        half = float(rng.choice([600.0, 1500.0, 3000.0]))
        xy = rng.uniform(-half, half, size=(m, 2))
        sites = tuple(Site(str(j + 1), (float(a), float(b)), "relief", 1.0) for j, (a, b) in enumerate(xy))
        veh = Vehicle(
            "uav1",
            1,
            (0.0, 0.0),
            10.0,
            float(rng.uniform(-math.pi, math.pi)),
            (10.0, 50.0),
            (-3.0, 3.0),
            (-0.1, 0.1),
            (("relief", 10),),
            delivery_radius_m=float(rng.choice([50.0, 100.0])),
        )
        wind = TABLE_WIND if rng.random() < 0.5 else Disturbance.calm()
        terminal = "state" if rng.random() < 0.5 else "position"
        out.append(Problem(f"random-{i}", (0.0, 0.0, 0.0), sites, (veh,), wind, 0.1, terminal))
    return out


def route_of(pb: Problem) -> list[str]:
    """The route a random problem is planned over: every site, in id order."""
    return [s.id for s in pb.sites]
