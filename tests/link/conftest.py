"""Link tests fly against the real emulator over real UDP sockets."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

# Imported rather than listed in pytest_plugins: pytest refuses that outside the top-level conftest.
from sim.pytest_plugin import emulator_factory  # noqa: E402,F401


@pytest.fixture
def connect():
    def url(emu, vid: str = "uav1") -> str:
        host, port = emu.endpoints[vid]
        return f"udpout:{host}:{port}"

    return url
