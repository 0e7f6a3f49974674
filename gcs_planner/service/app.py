"""The FastAPI application factory: settings → engine → job manager → routes, error handler, page."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from pathlib import Path
from typing import Any

import anyio
import anyio.to_thread
from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.engine import Engine
from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from gcs_planner.scenario import Scenario
from gcs_planner.service import logs
from gcs_planner.service.db import DatabaseProbe, init_db, make_engine, new_id
from gcs_planner.service.errors import error_response, install_error_handlers
from gcs_planner.service.jobs import JobManager
from gcs_planner.service.loopwatch import LoopWatch
from gcs_planner.service.security import Guard
from gcs_planner.service.settings import Settings, get_settings

STATIC_DIR = Path(__file__).with_name("static")


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the service: database engine, job, fleet and operation managers, routes, page and docs.

    Parameters
    ----------
    settings : Settings, optional
        The service's settings (timeouts in s, sizes in bytes); ``None`` reads them from the
        environment (``GCS_…``) through :func:`get_settings`.

    Returns
    -------
    FastAPI
        The application; its managers start with its lifespan and stop with it.
    """
    settings = settings or get_settings()
    logs.configure_logging(settings.log_level, json_lines=settings.log_json)
    # one connection for every thread that can hold one at once: the request threads, the plan jobs,
    # the health probe, and a few for the fleet's watchers and the streams' last reads
    engine = make_engine(
        settings.database_url,
        pool_size=settings.worker_threads + settings.max_concurrent_jobs + 6,
        pool_timeout_s=settings.db_pool_timeout_s,
    )
    app = FastAPI(
        title="gcs-planner",
        version="0.1.0",
        summary="Robust multi-UAV relief delivery plans, put on the vehicles over MAVLink.",
        lifespan=_lifespan(engine, settings),
        docs_url=None,  # served below from packaged assets: FastAPI's default pulls Swagger UI from a CDN
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.engine = engine
    install_error_handlers(app)
    # added before the request-id layer, so inside it: a 401 or 413 still names its request id
    app.add_middleware(Guard, settings=settings)
    app.add_middleware(RequestIds)
    # the routes pull in the link, the operations and the solver: not on `import gcs_planner.service`
    from gcs_planner.service.routes import api_router

    app.include_router(api_router)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.get("/", include_in_schema=False, name="page")(_page)
    _add_docs(app)
    app.openapi = _openapi_builder(app)  # type: ignore[method-assign]
    return app


def _lifespan(engine: Engine, settings: Settings) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """The start-up and shut-down of the service's parts around the engine: probe, jobs, fleet, operations."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        interrupted = init_db(engine)
        if interrupted:
            logs.warning("plan jobs interrupted by the last stop", count=interrupted)
        # sync routes run in AnyIO's thread pool: bound it to the threads the pool has connections for
        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.worker_threads
        app.state.db_sessions = anyio.CapacityLimiter(settings.worker_threads)
        app.state.db_closers = anyio.CapacityLimiter(8)
        app.state.db_probe = DatabaseProbe(engine)
        app.state.db_probe.probe()  # the first answer before the first request
        probe_task = asyncio.create_task(app.state.db_probe.run())
        app.state.loop_watch = LoopWatch(settings.loop_stall_ms) if settings.loop_stall_ms else None
        watch_task = asyncio.create_task(app.state.loop_watch.run()) if app.state.loop_watch else None
        app.state.jobs = JobManager(engine, settings)
        # the fleet and the operations pull in the link and the solver: only when the service starts
        from gcs_planner.service.fleet import Fleet

        app.state.fleet = Fleet(engine, settings)
        from gcs_planner.service.operations import OperationManager  # as Fleet above

        app.state.operations = OperationManager(engine, settings)
        # the surrogate's compiled DP loaded in the background: small plan jobs then use it too
        from gcs_planner.assignment.surrogate import warm_compiled_dp  # as Fleet above

        threading.Thread(target=warm_compiled_dp, name="warm-route-dp", daemon=True).start()
        resumed = app.state.operations.resume()
        if resumed:
            logs.warning("operations left running by the last stop: reattaching", count=resumed)
        logs.info("service started", database=engine.url.render_as_string(hide_password=True))
        try:
            yield
        finally:
            probe_task.cancel()
            if watch_task is not None:
                watch_task.cancel()
            app.state.operations.shutdown()
            app.state.fleet.close()
            app.state.jobs.shutdown()
            engine.dispose()
            logs.info("service stopped")

    return lifespan


class RequestIds:
    """Give each request an id for its log lines and its ``X-Request-Id`` header, and log it with its time.

    A plain ASGI layer, not ``@app.middleware("http")``: Starlette's ``BaseHTTPMiddleware`` runs
    every request in a task group of its own and passes every body chunk through a memory stream,
    all on the event loop — for 100 open event streams, a hop per event, which the loop (which
    also answers ``/api/health``) paid for.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        rid = new_id()[:8]
        path: str = scope["path"]
        started = False

        async def send_with_id(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                MutableHeaders(scope=message)["X-Request-Id"] = rid
                if not path.startswith("/static"):
                    logs.info(f"{scope['method']} {path}", status=message["status"], ms=round(1000 * (time.perf_counter() - t0), 1))
            await send(message)

        with logs.log_ids(request_id=rid):
            t0 = time.perf_counter()
            try:
                await self.app(scope, receive, send_with_id)
            except Exception as exc:
                if started:  # the answer is under way: nothing can replace it
                    raise
                # answered here, inside the ids context, so the 500 and its log line carry the request id
                await error_response(exc, path)(scope, receive, send_with_id)


def _page() -> FileResponse:
    """The operator's page."""
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html")


def _add_docs(app: FastAPI) -> None:
    """Serve Swagger UI at ``/docs`` from the packaged assets."""
    import swagger_ui_bundle

    app.mount("/docs-assets", StaticFiles(directory=swagger_ui_bundle.swagger_ui_path), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    def docs() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url="/openapi.json",
            title="gcs-planner API",
            swagger_js_url="/docs-assets/swagger-ui-bundle.js",
            swagger_css_url="/docs-assets/swagger-ui.css",
            swagger_favicon_url="/docs-assets/favicon-32x32.png",
        )


def _openapi_builder(app: FastAPI) -> Callable[[], dict[str, Any]]:
    """The app's ``openapi``: FastAPI's schema plus the scenario model, built once and kept."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(title=app.title, version=app.version, summary=app.summary, routes=app.routes)
        # The scenario endpoints read their body themselves (JSON or YAML), so FastAPI does not see the
        # model: put the scenario schema into the components for their request bodies to refer to.
        scen = Scenario.model_json_schema(ref_template="#/components/schemas/{model}")
        comps = schema.setdefault("components", {}).setdefault("schemas", {})
        for name, sub in scen.pop("$defs", {}).items():
            comps.setdefault(name, sub)
        comps["Scenario"] = scen
        app.openapi_schema = schema
        return schema

    return openapi
