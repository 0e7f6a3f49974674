"""Random relief instances for the upper level: heterogeneous fleets, depots, capabilities, demand rules.

    python bench/instances.py --sites 96 --uavs 16 --seed 1 [--out relief-96.yaml]

Prints (or writes) a scenario file. The instances follow the 48-site template's make-up, scaled:

- sites over a square whose area grows with the number of sites (the template's density, one site per
  0.625 km²), three demand types (medical, food, water), urgency values 40–100;
- two UAV kinds: fast "courier" fixed-wings (20–45 m/s, turn rate 0.15 rad/s, medical and food) and
  slower "heavy" ones (12–30 m/s, 0.2 rad/s, food and water), so capability limits matter (medical
  only by couriers, water only by heavies);
- depots (one per four UAVs, at least one) spread around the area, each UAV at a depot heading for the
  centre, kinds mixed over the depots;
- capacities per type of 1.0–1.5× the share a UAV would take of its types (they bind on small cases),
  a demand rule (a fraction of ΣV, with per-site success rates below 1 so the owner matters), a
  random mean wind up to 4 m/s with gusts, either terminal condition.

Two layouts of the sites (``--layout``):

- ``spread`` (the default, the generator of the previous rounds): sites uniform over the square; a
  site whose out-and-back time from its nearest capable depot exceeds half of a makespan estimate
  (the fleet's work shared evenly, plus two crossings of the area at 45 m/s) is drawn again nearer the
  centre. That estimate is loose (524 s for 96 sites / 16 UAVs, whose plans take 237–244 s), so one
  far water site, reachable only by the slow kind, can still set every method's makespan: at 96 sites,
  seed 1, site s93's straight-line out-and-back alone is 219 s, and every method ended within ~3 %.
- ``reachable`` ("the assignment decides"): each site is drawn uniformly over the square *until* its
  out-and-back time from its nearest capable depot is at most half of an even share of the work
  (Σ out-and-back / (2 M), a route chaining its sites saving about half), a rejection sampling: the
  sites are uniform over the region within that reach. No single site then comes near the makespan,
  so it is the split and the orders — what the methods compare — that set it.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np
import yaml

TYPES = ("medical", "food", "water")
KINDS: dict[str, dict[str, Any]] = {
    "courier": {
        "airspeed_m_s": [20.0, 45.0],
        "tangential_accel_m_s2": [-3.0, 3.0],
        "turn_rate_rad_s": [-0.15, 0.15],
        "start_speed_m_s": 22.0,
        "types": ("medical", "food"),
        "success_rate_default": 0.95,
        "autopilot": "px4",
    },
    "heavy": {
        "airspeed_m_s": [12.0, 30.0],
        "tangential_accel_m_s2": [-2.0, 1.5],
        "turn_rate_rad_s": [-0.2, 0.2],
        "start_speed_m_s": 14.0,
        "types": ("food", "water"),
        "success_rate_default": 0.9,
        "autopilot": "ardupilot",
    },
}
KM2_PER_SITE = 0.625  # the 48-site template: 48 sites over about 6 km × 5 km


def generate(
    sites: int,
    uavs: int,
    seed: int,
    *,
    terminal: str | None = None,
    demand_fraction: float | None = None,
    endurance_s: float = 1800.0,
    layout: str = "spread",
) -> dict[str, Any]:
    """A scenario dict (the scenario file's schema) drawn from ``seed``; the same seed gives the same dict.

    ``terminal`` and ``demand_fraction`` default to random choices (position/state, 0.5–0.8 of ΣV);
    ``layout`` is ``spread`` or ``reachable`` (see the module's text).
    """
    if sites < 1 or uavs < 1:
        raise ValueError(f"need at least one site and one UAV, got sites={sites}, uavs={uavs}")
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    rng = np.random.default_rng(seed)
    side_m = math.sqrt(sites * KM2_PER_SITE) * 1000.0
    kinds = _kinds(uavs, rng)
    depots = _depots(uavs, side_m, rng)
    fleet_xy = [depots[i % len(depots)] for i in range(uavs)]
    types = _site_types(sites, kinds, rng)
    xy = LAYOUTS[layout](types, kinds, fleet_xy, side_m, rng)
    site_list = [
        {"id": f"s{i + 1:03d}" if sites > 99 else f"s{i + 1:02d}", "x_m": round(float(x), 1), "y_m": round(float(y), 1),
         "type": t, "value": round(float(rng.uniform(40.0, 100.0)), 1)}
        for i, ((x, y), t) in enumerate(zip(xy, types, strict=True))
    ]
    fleet = _fleet(kinds, fleet_xy, types, site_list, endurance_s, rng)
    mean = rng.uniform(0.0, 4.0) * np.array([math.cos(a := rng.uniform(0, 2 * math.pi)), math.sin(a)])
    frac = float(demand_fraction if demand_fraction is not None else round(rng.uniform(0.5, 0.8), 2))
    return {
        "name": f"generated-{sites}-sites-{uavs}-uavs-seed-{seed}" + ("" if layout == "spread" else f"-{layout}"),
        "origin": {"lat_deg": 47.38, "lon_deg": 8.54, "alt_m": 410.0},
        "delivery_radius_m": 60.0,
        "violation_probability": 0.05,
        "min_demand": {"fraction": frac},
        "demand_types": list(TYPES),
        "sites": site_list,
        "disturbance": {
            "mean_m_s": [round(float(mean[0]), 2), round(float(mean[1]), 2)],
            "covariance_m2_s": [[0.5, 0.2], [0.2, 0.4]],
            "support_m_s": {
                "x": [round(float(mean[0]) - 2.5, 2), round(float(mean[0]) + 2.5, 2)],
                "y": [round(float(mean[1]) - 2.3, 2), round(float(mean[1]) + 2.3, 2)],
            },
            "correlation_time_s": 5.0,
        },
        "terminal": terminal or str(rng.choice(["position", "state"])),
        "fleet": fleet,
    }


def _kinds(uavs: int, rng: np.random.Generator) -> list[str]:
    # Both kinds whenever there are two UAVs or more, so medical and water sites are both servable.
    if uavs == 1:
        return ["courier"]
    n_courier = uavs // 2 if uavs % 2 == 0 else uavs // 2 + int(rng.integers(2))
    return ["courier"] * n_courier + ["heavy"] * (uavs - n_courier)


def _depots(uavs: int, side_m: float, rng: np.random.Generator) -> list[np.ndarray]:
    n = max(1, uavs // 4)
    if n == 1:
        return [np.array([-0.45 * side_m, rng.uniform(-0.2, 0.2) * side_m])]
    phase = rng.uniform(0, 2 * math.pi)
    return [0.42 * side_m * np.array([math.cos(phase + 2 * math.pi * i / n), math.sin(phase + 2 * math.pi * i / n)]) for i in range(n)]


def _site_types(sites: int, kinds: list[str], rng: np.random.Generator) -> list[str]:
    allowed = sorted({t for k in kinds for t in KINDS[k]["types"]}, key=TYPES.index)
    return [str(t) for t in rng.choice(allowed, size=sites)]


def _out_and_back_s(p: np.ndarray, t: str, kinds: list[str], fleet_xy: list[np.ndarray]) -> float:
    return min(
        2 * float(np.hypot(*(p - q))) / KINDS[k]["airspeed_m_s"][1]
        for k, q in zip(kinds, fleet_xy, strict=True)
        if t in KINDS[k]["types"]
    )


def _site_positions(
    types: list[str], kinds: list[str], fleet_xy: list[np.ndarray], side_m: float, rng: np.random.Generator
) -> np.ndarray:
    xy = rng.uniform(-side_m / 2, side_m / 2, size=(len(types), 2))
    for _ in range(50):
        work = sum(_out_and_back_s(p, t, kinds, fleet_xy) for p, t in zip(xy, types, strict=True))
        # Even share of the out-and-back work, discounted because routes chain sites (≈ a third).
        estimate = work / len(kinds) / 3.0 + 2 * side_m / 45.0
        far = [i for i, (p, t) in enumerate(zip(xy, types, strict=True)) if _out_and_back_s(p, t, kinds, fleet_xy) > 0.5 * estimate]
        if not far:
            break
        for i in far:
            xy[i] = rng.uniform(-side_m / 3, side_m / 3, size=2)
    return xy


def _reachable_positions(
    types: list[str], kinds: list[str], fleet_xy: list[np.ndarray], side_m: float, rng: np.random.Generator
) -> np.ndarray:
    xy = rng.uniform(-side_m / 2, side_m / 2, size=(len(types), 2))
    work = sum(_out_and_back_s(p, t, kinds, fleet_xy) for p, t in zip(xy, types, strict=True))
    reach_s = 0.5 * work / (2 * len(kinds))
    for i, t in enumerate(types):
        for _ in range(10_000):
            if _out_and_back_s(xy[i], t, kinds, fleet_xy) <= reach_s:
                break
            xy[i] = rng.uniform(-side_m / 2, side_m / 2, size=2)
        else:
            raise ValueError(f"no place within {reach_s:.0f} s out and back for a {t!r} site: too few UAVs that carry it")
    return xy


LAYOUTS = {"spread": _site_positions, "reachable": _reachable_positions}


def _fleet(
    kinds: list[str],
    fleet_xy: list[np.ndarray],
    types: list[str],
    site_list: list[dict[str, Any]],
    endurance_s: float,
    rng: np.random.Generator,
) -> list[dict[str, Any]]:
    count = {t: types.count(t) for t in TYPES}
    able = {t: sum(1 for k in kinds if t in KINDS[k]["types"]) for t in TYPES}
    fleet = []
    serial = {"courier": 0, "heavy": 0}
    for i, (k, xy) in enumerate(zip(kinds, fleet_xy, strict=True)):
        spec = KINDS[k]
        serial[k] += 1
        cap = {}
        for t in spec["types"]:
            share = count[t] / max(able[t], 1)
            cap[t] = max(1, math.ceil(share * rng.uniform(1.0, 1.5)))
        heading = math.atan2(-xy[1], -xy[0])  # towards the centre of the area
        # A few sites this UAV serves less reliably (terrain, landing zone): the demand rule then cares who goes.
        poor = rng.choice(len(site_list), size=max(1, len(site_list) // 6), replace=False)
        fleet.append(
            {
                "id": f"{k}{serial[k]}",
                "system_id": i + 1,
                "start": {"x_m": round(float(xy[0]), 1), "y_m": round(float(xy[1]), 1), "speed_m_s": spec["start_speed_m_s"], "heading_rad": round(heading, 6)},
                "airspeed_m_s": spec["airspeed_m_s"],
                "tangential_accel_m_s2": spec["tangential_accel_m_s2"],
                "turn_rate_rad_s": spec["turn_rate_rad_s"],
                "capacity": cap,
                "max_duration_s": endurance_s,
                "success_rate_default": spec["success_rate_default"],
                "success_rate": {site_list[int(j)]["id"]: round(float(rng.uniform(0.5, 0.8)), 2) for j in sorted(poor)},
                "cruise_alt_m": 100.0 + 15.0 * i,
                "autopilot": spec["autopilot"],
            }
        )
    return _ensure_capacity(fleet, count)


def _ensure_capacity(fleet: list[dict[str, Any]], count: dict[str, int]) -> list[dict[str, Any]]:
    # Rounding can leave a type one slot short of its sites: top up the first able UAV.
    for t, n in count.items():
        have = sum(v["capacity"].get(t, 0) for v in fleet)
        if have < n:
            able = [v for v in fleet if t in v["capacity"]]
            able[0]["capacity"][t] += n - have
    return fleet


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sites", type=int, required=True)
    ap.add_argument("--uavs", type=int, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--terminal", choices=["position", "state"])
    ap.add_argument("--demand-fraction", type=float)
    ap.add_argument("--layout", choices=sorted(LAYOUTS), default="spread", help="spread: the previous generator; reachable: no site near the makespan alone")
    ap.add_argument("--out", help="write the scenario here (YAML); default: print it")
    args = ap.parse_args(argv)
    try:
        sc = generate(
            args.sites, args.uavs, args.seed, terminal=args.terminal, demand_fraction=args.demand_fraction, layout=args.layout
        )
    except ValueError as exc:
        sys.exit(f"error: {exc}")
    text = yaml.dump(sc, Dumper=_PlainDumper, sort_keys=False, width=200)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)


class _PlainDumper(yaml.SafeDumper):
    """No anchors: UAVs of one kind share their limits' objects, and a scenario may not use aliases."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


if __name__ == "__main__":
    main()
