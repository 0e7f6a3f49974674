"""Idle UAVs: a UAV with no site while another flies the makespan is either justified or put to work.

For each idle UAV and each site of the makespan UAV's route, the first constraint that keeps the site
from moving to the idle UAV is named: capability (it cannot carry the type), the demand rule (the
idle UAV's success rate there would take the fulfilled demand below V_min), endurance, or time (the
move, solved by the lower level at the default K, gives no shorter makespan). A move that passes
every check and shortens the makespan is taken, and the check runs again.
"""

from __future__ import annotations

from gcs_planner.assignment.constraints import Routes, assignment_problems, demand
from gcs_planner.assignment.context import Evaluated, SearchContext
from gcs_planner.assignment.search import key_better

_MAX_PASSES = 3


def settle_idle(ctx: SearchContext, best: Evaluated, *, repair: bool = True) -> tuple[Evaluated, dict[str, str]]:
    """The plan with idle UAVs put to work where that shortens it, and why each one left idle stays so."""
    for _ in range(_MAX_PASSES):
        reasons, moves = _idle_checks(ctx, best)
        if not moves or not repair:
            return best, reasons
        results = ctx.evaluate(moves, ctx.final_options)
        better = [e for e in results if e.ok and key_better(e.key, best.key, tol=1e-3)]
        if not better:
            return best, _time_reasons(ctx, best, reasons, results)
        best = min(better, key=lambda e: (e.key, e.routes))
    return best, _idle_checks(ctx, best)[0]


def _idle_checks(ctx: SearchContext, best: Evaluated) -> tuple[dict[str, str], list[Routes]]:
    inst = ctx.inst
    times = [r.total_time_s for r in best.results]
    if not times or max(times) <= 0:
        return {}, []
    critical = max(range(len(times)), key=lambda m: (times[m], -m))
    reasons: dict[str, str] = {}
    moves: list[Routes] = []
    for m in inst.free_vehicles:
        if best.routes[m] or m == critical:
            continue
        vid = inst.vehicle_ids[m]
        crit_id = inst.vehicle_ids[critical]
        if inst.fixed[critical] is not None:
            reasons[vid] = f"the makespan UAV {crit_id} flies a fixed sequence"
            continue
        blocked: list[str] = []
        for s in best.routes[critical]:
            typ = inst.site_types[inst.site_index(s)]
            if not inst.can_serve(m, s):
                blocked.append(f"{s} needs {typ!r}, which {vid} cannot carry")
                continue
            moved = list(best.routes)
            moved[critical] = tuple(x for x in best.routes[critical] if x != s)
            moved[m] = (s,)
            routes = tuple(moved)
            if assignment_problems(inst, routes):
                blocked.append(
                    f"{s} flown by {vid} leaves demand {demand(inst, routes):.2f} below V_min {inst.required_demand:.2f}"
                )
                continue
            moves.append(routes)
        if blocked and not any(r[m] for r in moves):
            reasons[vid] = f"idle while {crit_id} flies the makespan: " + "; ".join(blocked)
    return reasons, moves


def _time_reasons(ctx: SearchContext, best: Evaluated, reasons: dict[str, str], results: list[Evaluated]) -> dict[str, str]:
    """Name, per idle UAV, the best makespan any single move to it gave (all no shorter than the plan's)."""
    inst = ctx.inst
    out = dict(reasons)
    for m in inst.free_vehicles:
        if best.routes[m]:
            continue  # not idle: every tried move also holds its own sites
        tried = [e for e in results if e.routes[m]]
        if not tried:
            continue
        vid = inst.vehicle_ids[m]
        fine = [e for e in tried if e.ok]
        if fine:
            e = min(fine, key=lambda e: e.key)
            out[vid] = (
                f"idle: moving any makespan site to {vid} gives no shorter plan "
                f"(best: {e.routes[m][0]} → makespan {e.makespan_s:.2f} s vs {best.makespan_s:.2f} s)"
            )
        else:
            out[vid] = f"idle: every makespan site moved to {vid} breaks a constraint ({tried[0].problems[0]})"
    return out
