"""Structured logs: one JSON object a line, carrying the request, job, plan and vehicle ids in scope.

Ids travel in context variables, so a line logged deep inside a job thread or a telemetry listener
names the job or vehicle it belongs to without every call passing them along.
"""

from __future__ import annotations

import contextvars
import json
import logging
import math
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import Any

LOGGER_NAME = "gcs_planner.service"
_ID_FIELDS = ("request_id", "job_id", "plan_id", "vehicle_id", "upload_id")
_ids: contextvars.ContextVar[dict[str, str] | None] = contextvars.ContextVar("gcs_log_ids", default=None)

log = logging.getLogger(LOGGER_NAME)


@contextmanager
def log_ids(**ids: str | None) -> Iterator[None]:
    """Attach ids to every log line written inside the block (in this thread or task)."""
    token = _ids.set({**(_ids.get() or {}), **{k: v for k, v in ids.items() if v is not None}})
    try:
        yield
    finally:
        _ids.reset(token)


def current_ids() -> dict[str, str]:
    return dict(_ids.get() or {})


class _IdFilter(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        for k, v in (_ids.get() or {}).items():
            if not hasattr(record, k):
                setattr(record, k, v)
        return True


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, object] = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        for k in _ID_FIELDS:
            v = getattr(record, k, None)
            if v is not None:
                out[k] = v
        extra = getattr(record, "fields", None)
        if isinstance(extra, dict):
            out.update(extra)
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        # strict JSON: a makespan of inf would otherwise print as Infinity, which no JSON parser reads
        return json.dumps(_strict(out), default=str, allow_nan=False)


def _strict(value: Any) -> Any:
    """``value`` with every non-finite float replaced by its name as a string ("inf", "nan")."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    return value


class TextFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        ids = " ".join(f"{k}={getattr(record, k)}" for k in _ID_FIELDS if getattr(record, k, None) is not None)
        extra = getattr(record, "fields", None)
        more = " ".join(f"{k}={v}" for k, v in extra.items()) if isinstance(extra, dict) else ""
        return " ".join(p for p in (f"{record.levelname:<7} {record.getMessage()}", ids, more) if p)


class _StderrHandler(logging.StreamHandler):  # type: ignore[type-arg]
    """Writes to whatever ``sys.stderr`` is at the time (test runners swap it per test)."""

    @property  # type: ignore[override]
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, _value: Any) -> None:
        pass


def configure_logging(level: str = "INFO", *, json_lines: bool = True) -> None:
    """Install one handler on the service's logger (idempotent, so several apps in one process are fine)."""
    log.setLevel(level.upper())
    log.propagate = False
    for h in list(log.handlers):
        if getattr(h, "_gcs", False):
            log.removeHandler(h)
    handler = _StderrHandler()
    handler._gcs = True  # type: ignore[attr-defined]
    handler.addFilter(_IdFilter())
    handler.setFormatter(JsonFormatter() if json_lines else TextFormatter())
    log.addHandler(handler)


def info(msg: str, **fields: object) -> None:
    log.info(msg, extra={"fields": fields} if fields else None)


def warning(msg: str, **fields: object) -> None:
    log.warning(msg, extra={"fields": fields} if fields else None)


def error(msg: str, **fields: object) -> None:
    log.error(msg, extra={"fields": fields} if fields else None)
