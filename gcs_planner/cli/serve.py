"""`gcs-plan serve`: the REST service and the operator page."""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Annotated

import typer
from pydantic import SecretStr

from gcs_planner.cli._app import app, cli_errors, console
from gcs_planner.errors import InputError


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


@app.command()
def serve(
    host: Annotated[str | None, typer.Option(help="address to listen on (default GCS_HOST or 127.0.0.1)")] = None,
    port: Annotated[int | None, typer.Option(help="port (default GCS_PORT or 8000)")] = None,
    database_url: Annotated[str | None, typer.Option(help="SQLAlchemy URL (default GCS_DATABASE_URL)")] = None,
    executor: Annotated[str | None, typer.Option(help="planner executor: local or dask://HOST:PORT")] = None,
) -> None:
    """Run the REST service and the operator page (settings from GCS_* environment variables)."""
    import uvicorn

    from gcs_planner.service import Settings, create_app

    with cli_errors():
        overrides = {
            k: v for k, v in {"host": host, "port": port, "database_url": database_url, "executor": executor}.items()
            if v is not None
        }
        settings = Settings(**overrides)  # type: ignore[arg-type]
        if not settings.api_keys:
            key = write_key_file(Path(settings.key_file))
            settings = settings.model_copy(update={"api_keys": (*settings.api_keys, SecretStr(key))})
            console.print(f"no GCS_API_KEYS set: made a key for this run in [bold]{settings.key_file}[/] (mode 600)")
    console.print(f"operator page: http://{settings.host}:{settings.port}/   API docs: /docs")
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="warning")
