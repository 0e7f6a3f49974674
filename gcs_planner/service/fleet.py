"""Registered vehicles: one telemetry monitor per vehicle, and delivery detection from its telemetry."""

from __future__ import annotations

import threading
from typing import Any

from sqlalchemy.engine import Engine

from gcs_planner.service.settings import Settings


class Fleet:
    def __init__(self, engine: Engine, settings: Settings):
        self._engine = engine
        self._settings = settings
        self._lock = threading.Lock()
        self._monitors: dict[str, Any] = {}

    def link_state(self, vehicle_id: str) -> dict[str, Any]:
        return {}

    def close(self) -> None:
        with self._lock:
            self._monitors.clear()
