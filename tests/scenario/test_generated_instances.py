"""The benchmark generator's scenario files load as scenarios (the CLI plans them as they are)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gcs_planner.scenario import load_scenario

BENCH = Path(__file__).parents[2] / "bench" / "instances.py"


@pytest.mark.parametrize("layout", ["spread", "reachable"])
def test_a_generated_instance_written_to_a_file_loads(tmp_path, layout):
    out = tmp_path / "generated.yaml"
    subprocess.run([sys.executable, str(BENCH), "--sites", "24", "--uavs", "4", "--seed", "1", "--layout", layout,
                    "--out", str(out)], check=True, timeout=120)
    sc = load_scenario(out)
    assert len(sc.sites) == 24 and len(sc.fleet) == 4
