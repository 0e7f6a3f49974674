"""Reproduce the paper's validation numbers side by side with ours (docs/validation.md is made from this).

:func:`reproduce` computes them and :func:`markdown` writes the tables; ``python bench/paper_validation.py
[--samples 100000] [--seed 0] [--json out.json]`` runs both. The tables: Tables 5/6 (deterministic vs robust under Table 4's sets), Table 9 (robust plan
under the twelve Table 7 sets), Table 11 (moment vs Wasserstein margins), the independent-steps margin
against the moment margin, and the risk–time trade-off for both.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from gcs_planner.margins import margin
from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import RouteResult, TrajectoryOptions, plan_route
from gcs_planner.validation.montecarlo import MonteCarloOptions, run_monte_carlo

TEMPLATE = "paper-single-uav-5-sites"
ORDER = ("1", "2", "3", "4", "5")
PAPER_K = 16
# Paper, Table 5 / Table 6 overall success (%), Table 4 parameter sets 1–3.
PAPER_T5_OVERALL = (0.721, 0.702, 0.520)
PAPER_T6_OVERALL = (99.989, 99.988, 99.668)
# Paper, Table 9 overall success (%), Table 7 sets 1–12.
PAPER_T9_OVERALL = (
    99.978,
    99.983,
    99.984,
    99.988,
    99.988,
    99.908,
    99.903,
    99.668,
    99.742,
    99.850,
    99.873,
    99.460,
)
# Paper, Table 11: (T, moment, Wasserstein).
PAPER_T11 = (
    (10, 10.95, 16.22), (20, 15.48, 20.54), (30, 18.97, 18.93), (40, 21.90, 23.81), (50, 24.48, 25.61),
    (60, 26.83, 27.25), (70, 28.97, 28.78), (80, 30.93, 30.31), (90, 32.85, 31.72), (100, 34.59, 33.08),
    (110, 36.31, 33.98), (120, 37.93, 34.97), (130, 39.35, 35.98), (140, 40.94, 37.03), (150, 42.43, 37.11),
    (160, 43.77, 33.16), (170, 45.12, 41.53), (180, 46.35, 34.05), (190, 47.61, 35.69), (200, 48.90, 41.80),
    (210, 50.09, 36.02), (220, 51.36, 35.22), (230, 52.32, 48.67), (240, 53.67, 43.91), (250, 54.47, 43.56),
    (260, 55.58, 38.60), (270, 56.92, 40.79), (280, 57.72, 41.98), (290, 58.80, 49.17), (300, 60.00, 49.11),
)  # fmt: skip


def _problem(disturbance: str) -> Problem:
    return problem_from_scenario(load_scenario(TEMPLATE, disturbance=disturbance))


def _route(problem: Problem, **opts: Any) -> RouteResult:
    # The figures in docs/validation.md are for K = 16: there the longest step stays below the
    # independent margin's step_s = 3.5 s, which the default K's longer steps would break.
    return plan_route(problem, "uav1", ORDER, TrajectoryOptions(**{"K": PAPER_K, **opts}))


def _mc(
    route: RouteResult, problem: Problem, samples: int, seed: int, noise: str = "gaussian"
) -> dict[str, Any]:
    return run_monte_carlo(
        [route], problem, MonteCarloOptions(samples=samples, seed=seed, noise=noise)
    ).report()


def table_4(samples: int, seed: int) -> list[dict[str, Any]]:
    rows = []
    for k in (1, 2, 3):
        pb = _problem(f"paper-table4/{k}")
        for det in (True, False):
            r = _route(pb, deterministic=det)
            rep = _mc(r, pb, samples, seed)
            rows.append(
                {
                    "set": k,
                    "plan": "deterministic" if det else "robust",
                    "total_time_s": r.total_time_s,
                    "site_success": [s["success_rate"] for s in rep["sites"]],
                    "site_mean_m": [s["mean_m"] for s in rep["sites"]],
                    "overall": rep["overall_success_rate"],
                    "paper_overall_pct": (PAPER_T5_OVERALL if det else PAPER_T6_OVERALL)[k - 1],
                    "bounded_overall": _mc(r, pb, samples, seed, "bounded")["overall_success_rate"],
                    "correlated_overall": _mc(r, pb, samples, seed, "correlated")["overall_success_rate"],
                }
            )
    return rows


def table_7(samples: int, seed: int) -> list[dict[str, Any]]:
    rows = []
    for k in range(1, 13):
        pb = _problem(f"paper-table7/{k}")
        r = _route(pb)
        rep = _mc(r, pb, samples, seed)
        rows.append(
            {
                "set": k,
                "total_time_s": r.total_time_s,
                "overall": rep["overall_success_rate"],
                "paper_overall_pct": PAPER_T9_OVERALL[k - 1],
                "min_site": min(s["success_rate"] for s in rep["sites"]),
                "global_mean_m": rep["all_sites"]["mean_m"],
                "violations": rep["all_sites"]["violations"],
                "mean_max_m": rep["max_distance"]["mean_m"],
                "margins_m": [s["margin_m"] for s in rep["sites"]],
                "bounded_overall": _mc(r, pb, samples, seed, "bounded")["overall_success_rate"],
                "correlated_overall": _mc(r, pb, samples, seed, "correlated")["overall_success_rate"],
            }
        )
    return rows


def table_11(seed: int) -> list[dict[str, Any]]:
    d = _problem("paper-table4/3").disturbance
    return [
        {
            "time_s": t,
            "moment_m": margin(float(t), 0.1, d, "exact"),
            "wasserstein_m": margin(float(t), 0.1, d, "wasserstein", seed=seed),
            "paper_moment_m": pm,
            "paper_wasserstein_m": pw,
        }
        for t, pm, pw in PAPER_T11
    ]


def independent_vs_moment(step_s: float) -> list[dict[str, Any]]:
    d = _problem("paper-table4/3").disturbance
    rows = []
    for delta in (0.01, 0.02, 0.05, 0.1, 0.2):
        for t in (10.0, 30.0, 60.0, 120.0, 250.0):
            rows.append(
                {
                    "delta": delta,
                    "time_s": t,
                    "moment_m": margin(t, delta, d, "exact"),
                    "independent_raw_m": margin(t, delta, d, "independent", step_s=step_s, with_moment=False),
                }
            )
    return rows


def tradeoff(
    samples: int, seed: int, step_s: float, disturbance: str = "paper-table4/3"
) -> list[dict[str, Any]]:
    pb0 = _problem(disturbance)
    rows = []
    for delta in (0.01, 0.02, 0.05, 0.1, 0.2):
        pb = replace(pb0, delta=delta, _site_index={})
        row: dict[str, Any] = {"delta": delta}
        for label, opts in (
            ("moment", {}),
            ("independent", {"margin_method": "independent", "margin_options": (("step_s", step_s),)}),
        ):
            r = _route(pb, **opts)
            if not r.ok:
                row[label] = {"status": r.status.value}
                continue
            max_step = float(np.max(np.diff(r.steps.node_t_s))) if r.steps is not None else float("nan")
            row[label] = {
                "status": r.status.value,
                "total_time_s": r.total_time_s,
                "max_step_s": max_step,
                "fallbacks": sum(a.fallback for a in r.arrivals),
                "gaussian": _mc(r, pb, samples, seed)["overall_success_rate"],
                "bounded": _mc(r, pb, samples, seed, "bounded")["overall_success_rate"],
                "correlated": _mc(r, pb, samples, seed, "correlated")["overall_success_rate"],
                "worst_site_gaussian": min(s["success_rate"] for s in _mc(r, pb, samples, seed)["sites"]),
            }
        rows.append(row)
    return rows


def _pct(x: float) -> str:
    return f"{100 * x:.3f}"


def markdown(res: dict[str, Any]) -> str:
    out = ["### Tables 5 and 6 — 5-site plan under Table 4's sets (overall = all five sites)", ""]
    out.append(
        "| set | plan | time s | per-site success % | ours overall % | paper overall % | bounded % | correlated % |"
    )
    out.append("|---|---|---|---|---|---|---|---|")
    for r in res["table_4"]:
        sites = " / ".join(f"{100 * s:.1f}" for s in r["site_success"])
        out.append(
            f"| {r['set']} | {r['plan']} | {r['total_time_s']:.2f} | {sites} | {_pct(r['overall'])} | "
            f"{r['paper_overall_pct']:.3f} | {_pct(r['bounded_overall'])} | {_pct(r['correlated_overall'])} |"
        )
    out += ["", "### Table 9 — robust plan (δ = 0.1) under the twelve Table 7 sets", ""]
    out.append(
        "| set | time s | ours overall % | paper overall % | worst site % | violations | mean max m | bounded % | correlated % |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|")
    for r in res["table_7"]:
        out.append(
            f"| {r['set']} | {r['total_time_s']:.2f} | {_pct(r['overall'])} | {r['paper_overall_pct']:.3f} | "
            f"{_pct(r['min_site'])} | {r['violations']} | {r['mean_max_m']:.2f} | {_pct(r['bounded_overall'])} | "
            f"{_pct(r['correlated_overall'])} |"
        )
    out += ["", "### Table 11 — margins γ (m), δ = 0.1, Table 4 set 3", ""]
    out.append("| T s | moment (exact) | paper moment | Wasserstein (seed 0) | paper Wasserstein |")
    out.append("|---|---|---|---|---|")
    for r in res["table_11"]:
        out.append(
            f"| {r['time_s']} | {r['moment_m']:.2f} | {r['paper_moment_m']:.2f} | {r['wasserstein_m']:.2f} | "
            f"{r['paper_wasserstein_m']:.2f} |"
        )
    out += [
        "",
        f"### Independent-steps bound vs moment margin (m), step_s = {res['step_s']} s, Table 4 set 3",
        "",
    ]
    out.append("| δ | T s | moment | independent (raw) | smaller |")
    out.append("|---|---|---|---|---|")
    for r in res["independent"]:
        smaller = "independent" if r["independent_raw_m"] < r["moment_m"] else "moment"
        out.append(
            f"| {r['delta']:g} | {r['time_s']:g} | {r['moment_m']:.2f} | {r['independent_raw_m']:.2f} | {smaller} |"
        )
    out += ["", "### Risk–time trade-off, 5-site plan, Table 4 set 3 (all-sites Monte Carlo success %)", ""]
    out.append(
        "| δ | model | time s | max step s | fallbacks | gaussian | bounded | correlated | worst site (gaussian) |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|")
    for r in res["tradeoff"]:
        for label in ("moment", "independent"):
            x = r[label]
            if "total_time_s" not in x:
                out.append(f"| {r['delta']:g} | {label} | {x['status']} | | | | | | |")
                continue
            out.append(
                f"| {r['delta']:g} | {label} | {x['total_time_s']:.2f} | {x['max_step_s']:.2f} | {x['fallbacks']} | "
                f"{_pct(x['gaussian'])} | {_pct(x['bounded'])} | {_pct(x['correlated'])} | {_pct(x['worst_site_gaussian'])} |"
            )
    return "\n".join(out)


def reproduce(samples: int = 100_000, seed: int = 0, step_s: float = 3.5) -> dict[str, Any]:
    return {
        "samples": samples,
        "seed": seed,
        "step_s": step_s,
        "table_4": table_4(samples, seed),
        "table_7": table_7(samples, seed),
        "table_11": table_11(seed),
        "independent": independent_vs_moment(step_s),
        "tradeoff": tradeoff(samples, seed, step_s),
    }
