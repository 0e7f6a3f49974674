"""One self-contained HTML page for a plan: summary, tables, figures (inline SVG), Monte Carlo results.

Nothing is fetched from elsewhere: the figures are embedded as inline SVG, the style is in the page,
so the file can be mailed or opened offline.
"""

from __future__ import annotations

import html
import io
import math
from pathlib import Path
from typing import Any

from gcs_planner.errors import InputError
from gcs_planner.model import Problem
from gcs_planner.plan import Plan
from gcs_planner.validation import figures
from gcs_planner.validation.montecarlo import MonteCarloOptions, MonteCarloResult, run_plan

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .8em 0; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: right; }
th { background: #f2f2f2; } td:first-child, th:first-child { text-align: left; }
.fig svg { max-width: 100%; height: auto; } .bad { color: #b00; font-weight: bold; }
"""


def _svg(fig: Any) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    text = buf.getvalue()
    start = text.find("<svg")
    return text[start:] if start >= 0 else text


def _table(header: list[str], rows: list[list[Any]]) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "—" if not math.isfinite(v) else f"{v:.3f}"
        return html.escape("—" if v is None else str(v))

    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.3f} %"


def render_report(plan: Plan, result: MonteCarloResult | None) -> str:
    """The HTML text of the report (``result`` None: plan only, no Monte Carlo section)."""
    problem = plan.problem()
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>Plan report — {html.escape(problem.name)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>Plan report — {html.escape(problem.name)}</h1>",
        *_plan_section(plan, problem),
        *_arrivals_section(plan),
        *_figures_section(plan, problem),
        *(_monte_carlo_section(result) if result is not None else []),
        "</body></html>",
    ]
    return "\n".join(parts)


def _plan_section(plan: Plan, problem: Problem) -> list[str]:
    parts = [
        "<h2>Plan</h2>",
        _table(
            ["status", "makespan", "demand fulfilled", "demand required", "δ", "UAVs", "sites"],
            [
                [
                    plan.status.value,
                    f"{plan.makespan_s:.2f} s" if math.isfinite(plan.makespan_s) else "—",
                    plan.demand_fulfilled,
                    plan.demand_required,
                    problem.delta,
                    len(plan.vehicles),
                    len(problem.sites),
                ]
            ],
        ),
    ]
    if plan.reason:
        parts.append(f"<p>{html.escape(plan.reason)}</p>")
    parts.append(
        _table(
            ["UAV", "status", "sequence", "total time [s]", "margin model", "robust"],
            [
                [
                    v.vehicle_id,
                    v.route.status.value,
                    " → ".join(v.sequence),
                    v.route.total_time_s,
                    v.route.margin_method,
                    v.route.robust,
                ]
                for v in plan.vehicles
            ],
        )
    )
    return parts


def _arrivals_section(plan: Plan) -> list[str]:
    rows = [
        [
            v.vehicle_id,
            a.site,
            a.time_s,
            a.margin_m,
            a.radius_m,
            a.distance_m,
            a.fallback_reason or ("yes" if a.fallback else ""),
        ]
        for v in plan.vehicles
        for a in v.route.arrivals
    ]
    header = ["UAV", "site", "arrival [s]", "margin γ [m]", "ε − γ [m]", "nominal distance [m]", "fallback"]
    return ["<h2>Arrivals</h2>", _table(header, rows)]


def _figures_section(plan: Plan, problem: Problem) -> list[str]:
    routes = [v.route for v in plan.vehicles]
    parts = ["<h2>Figures</h2>"]
    if any(r.ok for r in routes):
        parts.append(f"<div class='fig'>{_svg(figures.trajectories_figure(routes, problem))}</div>")
        parts.append(f"<div class='fig'>{_svg(figures.kinematics_figure(routes, problem))}</div>")
    if not problem.disturbance.is_calm:
        times = [float(t) for t in range(10, 301, 10)]
        curves = figures.margin_curves(
            problem.disturbance, problem.delta, times, {"exact (moment)": {"method": "exact"}}
        )
        parts.append(f"<div class='fig'>{_svg(figures.margins_figure(curves, delta=problem.delta))}</div>")
    return parts


_SITE_COLUMNS = (
    ("UAV", "vehicle"),
    ("site", "site"),
    ("success", "success_rate"),
    ("mean [m]", "mean_m"),
    ("std [m]", "std_m"),
    ("max [m]", "max_m"),
    ("margin [m]", "margin_m"),
    ("5 %", "p5_m"),
    ("50 %", "p50_m"),
    ("95 %", "p95_m"),
    ("99 %", "p99_m"),
    ("range 5–99 % [m]", "range_m"),
)


def _monte_carlo_section(result: MonteCarloResult) -> list[str]:
    rep = result.report()
    parts = [
        "<h2>Monte Carlo</h2>",
        f"<p>{rep['samples']} paths, {html.escape(rep['noise'])} wind, seed {rep['seed']}; "
        f"all sites served on <b>{_pct(rep['overall_success_rate'])}</b> of paths.</p>",
    ]
    site_rows = [
        [_pct(s[key]) if key == "success_rate" else s[key] for _, key in _SITE_COLUMNS] for s in rep["sites"]
    ]
    parts.append(_table([title for title, _ in _SITE_COLUMNS], site_rows))
    mx = rep["max_distance"]
    if mx is not None:
        header = ["per path", "all-sites success", "mean max distance [m]", "std [m]", "90 %", "95 %", "98 %"]
        row = ["plan", _pct(rep["overall_success_rate"]), mx["mean_m"], mx["std_m"], mx["p90_m"], mx["p95_m"], mx["p98_m"]]
        parts.append(_table(header, [row]))
    parts.append(f"<div class='fig'>{_svg(figures.distance_boxplots_figure(result))}</div>")
    return parts


def write_report(
    plan: Plan,
    out_dir: str | Path,
    *,
    monte_carlo: MonteCarloOptions | None = MonteCarloOptions(samples=20_000),
) -> Path:
    """Run the Monte Carlo (unless None) and write ``out_dir/report.html``; returns its path."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create report directory {str(out)!r}: {exc.strerror}") from exc
    has_flight = any(v.route.ok and v.route.arrivals for v in plan.vehicles)
    result = run_plan(plan, monte_carlo) if monte_carlo is not None and has_flight else None
    path = out / "report.html"
    path.write_text(render_report(plan, result), encoding="utf-8")
    return path
