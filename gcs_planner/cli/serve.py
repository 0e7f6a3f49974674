"""`gcs-plan serve`: the REST service and the operator page."""

from __future__ import annotations

import errno
import os
import secrets
import socket
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from pydantic import SecretStr, ValidationError
from rich.markup import escape

from gcs_planner.cli._app import app, cli_errors, say
from gcs_planner.errors import InputError

if TYPE_CHECKING:
    from gcs_planner.service import Settings


def write_key_file(path: Path) -> str:
    """Make a fresh API key and store it readable by the owner only (it is never printed or logged)."""
    key = secrets.token_urlsafe(24)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(key + "\n")
    except OSError as exc:
        raise InputError(f"cannot write the API key file {str(path)!r}: {exc.strerror}") from exc
    return key


def listening_socket(host: str, port: int) -> socket.socket:
    """Bind the service's socket here, so a taken port or an unknown host is one clear line."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(
            host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )[0]
        sock = socket.socket(family, kind, proto)
    except OSError as exc:
        raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from exc
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
    except OSError as exc:
        sock.close()
        hint = "; another process holds it (choose another --port)" if exc.errno == errno.EADDRINUSE else ""
        raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}{hint}") from exc
    return sock


def _settings(overrides: Mapping[str, object]) -> Settings:
    from gcs_planner.service import Settings

    try:
        return Settings(**overrides)  # type: ignore[arg-type]
    except ValidationError as exc:
        # locations and messages only: an input value here may be one of the API keys
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors(include_url=False)
        )
        raise InputError(f"service settings (options or GCS_* environment): {problems}") from None


@app.command()
def serve(
    host: Annotated[str | None, typer.Option(help="address to listen on (default GCS_HOST or 127.0.0.1)")] = None,
    port: Annotated[int | None, typer.Option(help="port (default GCS_PORT or 8000)")] = None,
    database_url: Annotated[str | None, typer.Option(help="SQLAlchemy URL (default GCS_DATABASE_URL)")] = None,
    executor: Annotated[str | None, typer.Option(help="planner executor: local or dask://HOST:PORT")] = None,
) -> None:
    """Run the REST service and the operator page (settings from GCS_* environment variables)."""
    import uvicorn

    from gcs_planner.service import create_app

    with cli_errors():
        overrides = {
            k: v for k, v in {"host": host, "port": port, "database_url": database_url, "executor": executor}.items()
            if v is not None
        }
        settings = _settings(overrides)
        if not settings.api_keys:
            key = write_key_file(Path(settings.key_file))
            settings = settings.model_copy(update={"api_keys": (*settings.api_keys, SecretStr(key))})
            say(f"no GCS_API_KEYS set: made a key for this run in [bold]{escape(str(settings.key_file))}[/] (mode 600)")
        sock = listening_socket(settings.host, settings.port)
    port_bound = sock.getsockname()[1]
    # The event loop gives up the GIL at every select and socket write and then queues for it behind
    # the request threads and the plan jobs' search threads, each of which may keep it for a whole
    # switch interval: with 30-odd runnable threads, 5 ms each made /api/health wait seconds.
    sys.setswitchinterval(settings.gil_switch_ms / 1000.0)
    say(escape(f"operator page: http://{settings.host}:{port_bound}/   API docs: /docs"))
    # open event streams never end by themselves: without a bound, a SIGTERM would wait for every
    # browser tab to close before the jobs (and their solver workers) are stopped
    server = uvicorn.Server(uvicorn.Config(create_app(settings), log_level="warning", timeout_graceful_shutdown=3))
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
