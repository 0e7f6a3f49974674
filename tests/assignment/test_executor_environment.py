"""The default process pool works whatever the machine's temp folder: a long TMPDIR must not break planning."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


def test_the_local_pool_plans_under_a_temp_folder_too_long_for_a_unix_socket(tmp_path: Path) -> None:
    deep = tmp_path / ("a-temporary-folder-with-a-long-name-" * 3)
    deep.mkdir()
    assert len(str(deep)) > 110  # the forkserver's listener would not fit in sun_path
    env = {**os.environ, "TMPDIR": str(deep)}
    done = subprocess.run(
        [sys.executable, "-m", "gcs_planner", "plan", "paper-single-uav-5-sites",
         "--sequence", "uav1=1,2,3,4,5", "--executor", "local", "--json"],
        capture_output=True, text=True, env=env, timeout=300, check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    plan = json.loads(done.stdout)
    # every sequence fixed: the plan flies it as given (FEASIBLE, nothing searched)
    assert plan["status"] == "FEASIBLE" and plan["search"]["stop_reason"] == "fixed" and plan["makespan_s"] > 0
