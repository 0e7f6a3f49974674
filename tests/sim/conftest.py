from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

# sim.pytest_plugin is enabled suite-wide in tests/conftest.py

@pytest.fixture
def gcs_for():
    from gcs import Gcs

    made = []

    def make(emu, vehicle_id="uav1", **kw):
        host, port = emu.endpoints[vehicle_id]
        g = Gcs(host, port, **kw)
        made.append(g)
        return g

    yield make
    for g in made:
        g.close()
