"""Margins: time per margin of exact vs grid-sdp, and how far grid-sdp falls below the exact value.

    python bench/margins.py            # both tables
    python bench/margins.py --quick    # fewer repeats and times

Both methods are timed in the same run on the paper's Table 4 parameter set 3; the ratio is
median(grid-sdp) / median(exact). The accuracy table puts the paper's Table 2 (N_dis = 300) beside it.
"""

from __future__ import annotations

import statistics
import time
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from gcs_planner.margins import chebyshev_margin, margin
from gcs_planner.margins.grid_sdp import _compiled, grid_side
from gcs_planner.model import Disturbance

SET3 = Disturbance((3.0, 4.0), ((0.6, 0.48), (0.48, 0.6)), (1.0, 2.5), (5.0, 5.5))
# Paper Table 2, N_dis = 300 column (m), δ = 0.1.
PAPER_N300_M = {10: 10.952, 20: 15.483, 30: 18.974, 50: 24.470, 100: 34.590, 150: 42.427, 200: 48.899,
                250: 54.474, 300: 60.000}

console = Console(width=150)


def _median_s(fn, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def speed(quick: bool) -> None:
    cases = [(2.0, 0.1), (10.0, 0.01), (10.0, 0.1), (100.0, 0.1), (300.0, 0.1), (1800.0, 0.1)]
    exact_reps, grid_reps = (200, 3) if quick else (2000, 7)
    _compiled.cache_clear()
    t0 = time.perf_counter()
    margin(50.0, 0.1, SET3, "grid-sdp")  # builds and compiles the N_dis = 300 problem
    compile_s = time.perf_counter() - t0
    table = Table("T s", "δ", "box binds", "exact µs", "grid-sdp ms", "ratio grid/exact", "exact m", "grid-sdp m",
                  title=f"time per margin, median of {exact_reps} (exact) and {grid_reps} (grid-sdp, N_dis=300) calls")
    ratios = []
    for t, d in cases:
        margin(t, d, SET3, "grid-sdp")  # warm this T's solver path
        ex = _median_s(lambda t=t, d=d: margin(t, d, SET3), exact_reps)
        gr = _median_s(lambda t=t, d=d: margin(t, d, SET3, "grid-sdp"), grid_reps)
        ratios.append(gr / ex)
        binds = margin(t, d, SET3) < chebyshev_margin(t, d, SET3) * (1 - 1e-12)
        table.add_row(f"{t:g}", f"{d:g}", "yes" if binds else "no", f"{ex * 1e6:.1f}", f"{gr * 1e3:.1f}",
                      f"{gr / ex:,.0f}", f"{margin(t, d, SET3):.3f}", f"{margin(t, d, SET3, 'grid-sdp'):.3f}")
    console.print(table)
    console.print(f"median ratio grid-sdp / exact: {statistics.median(ratios):,.0f}×; "
                  f"grid-sdp first call incl. DPP compile (N_dis=300): {compile_s * 1e3:.0f} ms")


def accuracy(quick: bool) -> None:
    times = (10, 30, 100, 300) if quick else (10, 20, 30, 50, 100, 150, 200, 250, 300)
    grids = (100, 200, 300, 1000)
    table = Table("T s", "exact m", "paper N=300", *(f"N={n} ({grid_side(n) ** 2 + (grid_side(n) + 1) % 2} pts)" for n in grids),
                  title="grid-sdp margin (m) and its shortfall below exact, δ = 0.1, parameter set 3")
    worst = dict.fromkeys(grids, 0.0)
    for t in times:
        exact = margin(t, 0.1, SET3)
        cells = []
        for n in grids:
            g = margin(t, 0.1, SET3, "grid-sdp", n_grid=n)
            short = (exact - g) / exact
            worst[n] = max(worst[n], short)
            cells.append(f"{g:7.3f} ({-100 * short:+.1f} %)")
        table.add_row(str(t), f"{exact:.3f}", f"{PAPER_N300_M[t]:.3f}", *cells)
    console.print(table)
    console.print("largest shortfall below exact: " + ", ".join(f"N={n}: {100 * w:.1f} %" for n, w in worst.items()))


def main(quick: Annotated[bool, typer.Option("--quick", help="fewer repeats and times")] = False,
         only: Annotated[str, typer.Option(help="speed | accuracy | both")] = "both") -> None:
    if only in ("speed", "both"):
        speed(quick)
    if only in ("accuracy", "both"):
        accuracy(quick)


if __name__ == "__main__":
    typer.run(main)
