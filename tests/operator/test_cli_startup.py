"""Every `gcs-plan` command, `--help` included, starts by importing the whole command line; what that
import pulls in is paid on each call. SciPy alone took about a second (its optimize and stats
packages, for a few functions deep in the assignment, wind and margin code), so it loads at first use;
the tests of those functions (demand bound, wind estimate, independent margins) run them.
"""

from __future__ import annotations

import subprocess
import sys


def test_the_command_line_starts_without_scipy() -> None:
    probe = "import sys, gcs_planner.cli; print(sorted(m for m in sys.modules if m == 'scipy' or m.startswith('scipy.')))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout[:500]

