"""`gcs-plan`: the command line, a thin shell over the library.

Each stage registers its commands from its own module below (``from . import margins`` …), so the
command modules stay next to nothing but Typer and the library call they wrap.
Exit codes: 0 success, 1 the work ran and failed (infeasible, not verified), 2 bad input.
"""

from __future__ import annotations

from gcs_planner.cli._app import app, console, err_console

# Command modules register themselves on import; keep this list in data-flow order.
from gcs_planner.cli import scenario as _scenario
from gcs_planner.cli import margins as _margins
from gcs_planner.cli import trajectory as _trajectory
from gcs_planner.cli import plan as _plan
from gcs_planner.cli import mission as _mission
from gcs_planner.cli import vehicle as _vehicle
from gcs_planner.cli import validate as _validate
from gcs_planner.cli import wind as _wind
from gcs_planner.cli import emulate as _emulate
from gcs_planner.cli import operate as _operate
from gcs_planner.cli import serve as _serve
from gcs_planner.cli import demo as _demo

__all__ = ["app", "console", "err_console", "main"]


def main() -> None:
    """Run the ``gcs-plan`` command line (the console script and ``python -m gcs_planner``)."""
    app()
