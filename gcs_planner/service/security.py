"""Who may do what, and what every answer carries: one ASGI layer in front of all routes.

In order, before any route runs (so before a body is read, parsed or a key compared):

1. the body-size limit: a declared ``Content-Length`` over ``max_body_bytes`` is answered 413 at
   once; a body sent without one is counted while it is read, and refused when it passes the limit;
2. the API key: every ``/api`` route but ``/api/health`` needs one; reads (GET, HEAD, the event
   streams, ``POST /api/scenarios/validate``) take a change key or a read key, or none when
   ``open_reads`` is set; every other method needs a change key;
3. security headers on every answer: a Content-Security-Policy that allows only this origin,
   ``X-Frame-Options: DENY``, ``nosniff``, no referrer, and ``Cache-Control: no-store`` on the API.
"""

from __future__ import annotations

from typing import Any

from starlette.datastructures import Headers, MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from gcs_planner.service.errors import PayloadTooLarge, Unauthorized, error_response
from gcs_planner.service.settings import Settings

API_KEY_HEADER = "X-API-Key"
READ_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
OPEN_API_PATHS = frozenset({"/api/health"})
READ_ONLY_POSTS = frozenset({"/api/scenarios/validate"})  # POST only to carry a body; stores nothing

_PAGE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
    "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
# Swagger UI's page starts itself with an inline script; nothing else is loosened for it
_DOCS_CSP = _PAGE_CSP.replace("script-src 'self'", "script-src 'self' 'unsafe-inline'")


def access_denial(settings: Settings, method: str, path: str, key: str | None) -> str | None:
    """Why a request may not proceed (the 401's sentence), or None when it may."""
    if not path.startswith("/api/") or path in OPEN_API_PATHS:
        return None
    write = method.upper() not in READ_METHODS and path not in READ_ONLY_POSTS
    if not write and settings.open_reads:
        return None
    if settings.key_accepted(key, write=write):
        return None
    if not settings.api_keys and not (settings.read_keys and not write):
        what = "changes" if write else "reads (GCS_OPEN_READS=true opens them)"
        return f"this service has no API key configured (set GCS_API_KEYS); {what} are refused"
    if write and settings.key_accepted(key, write=False):
        return "this key may only read; a change needs one of GCS_API_KEYS"
    return f"missing or unknown {API_KEY_HEADER} header"


def security_headers(path: str) -> dict[str, str]:
    """The headers every answer to ``path`` carries."""
    out = {
        "Content-Security-Policy": _DOCS_CSP if path == "/docs" else _PAGE_CSP,
        "X-Frame-Options": "DENY",
        "X-Content-Type-Options": "nosniff",
        "Referrer-Policy": "no-referrer",
    }
    if path.startswith("/api/") or path == "/openapi.json":
        out["Cache-Control"] = "no-store"
    return out


class Guard:
    """The ASGI middleware doing all of the above, outermost but for the request-id layer."""

    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app = app
        self.settings = settings

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path: str = scope["path"]
        extra = security_headers(path)

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                for k, v in extra.items():
                    headers[k] = v
            await send(message)

        headers = Headers(scope=scope)
        limit = self.settings.max_body_bytes
        refusal: Exception | None = None
        declared = headers.get("content-length")
        if declared is not None and declared.strip().isdigit() and int(declared) > limit:
            refusal = PayloadTooLarge(f"the request body is {int(declared)} bytes; at most {limit} are accepted")
        else:
            denial = access_denial(self.settings, scope["method"], path, headers.get(API_KEY_HEADER))
            if denial is not None:
                refusal = Unauthorized(denial)
        if refusal is not None:
            await error_response(refusal, path)(scope, receive, send_with_headers)
            return
        await self.app(scope, _counting(receive, limit), send_with_headers)


def _counting(receive: Receive, limit: int) -> Receive:
    seen = 0

    async def receive_counted() -> Message:
        nonlocal seen
        message: dict[str, Any] = dict(await receive())
        if message["type"] == "http.request":
            seen += len(message.get("body", b""))
            if seen > limit:
                raise PayloadTooLarge(f"the request body passed {limit} bytes, the most accepted")
        return message

    return receive_counted
