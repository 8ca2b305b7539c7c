"""The studio's web app: one page, a JSON API over :class:`~host_sdk.studio.studio.Studio`, and a
websocket that streams every state and event.

Security (the hand moves): the server binds 127.0.0.1 unless told otherwise. With a ``token``
(required by the CLI for any other address) every request and websocket must carry it — header
``X-Studio-Token``, query ``?token=``, or the ``studio_token`` cookie the page gets when it is
opened with the token in its address. Always: the ``Host`` header must name this server (no DNS
rebinding) and a request from a browser page of another origin is refused (``Origin`` checked
on the websocket and on every POST), so a web site cannot drive the hand through a local studio.

Errors: a bad argument answers 400 with the SDK's message (``{"error": ...}``) and sends nothing;
a page that does not control the hand, or a lease held elsewhere, 409; a refusal by the hand 409
with its reason; no answer 504; a lost link 503.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import logging
import threading
from collections.abc import AsyncIterator, Awaitable, Callable
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field

from host_sdk.errors import (
    CommandRejected,
    CommandTimeout,
    ConnectionLost,
    DoraHandError,
    FingerNotPresent,
    InvalidUrl,
    LeaseError,
    StrategyError,
)
from host_sdk.studio import configs
from host_sdk.studio.serialize import state_json
from host_sdk.studio.studio import Studio

__all__ = ["PAGE_HEADER", "TOKEN_COOKIE", "TOKEN_HEADER", "create_app"]

log = logging.getLogger(__name__)

TOKEN_HEADER = "x-studio-token"
TOKEN_COOKIE = "studio_token"
PAGE_HEADER = "x-studio-page"

STATIC = Path(str(resources.files("host_sdk.studio") / "static"))
"""The page's files (shipped as package data)."""

BUS_UNAVAILABLE = (
    "not available for this target: the host link carries no CAN frames, and this target "
    "exposes no bus channel (the in-process emulator of `python -m tools.studio --in-process` "
    "does; dorahand-sim's control channel is to come)"
)


# --------------------------------------------------------------------------- request bodies


class CommandBody(BaseModel):
    mode: str | int
    targets: dict[str, Any]


class LeaseBody(BaseModel):
    take_over: bool = False


class StopBody(BaseModel):
    joint: str | None = None


class GestureBody(BaseModel):
    name: str


class RateBody(BaseModel):
    hz: Any


class StrategyBody(BaseModel):
    document: dict[str, Any]
    name: str = ""


class RunBody(BaseModel):
    repeat: Any = 1


class ConfigWriteBody(BaseModel):
    values: dict[str, Any]
    save: bool = True


class ConfigValuesBody(BaseModel):
    values: dict[str, Any]


class ConfigDocBody(BaseModel):
    document: Any


class CpaBody(BaseModel):
    joint: str
    loop: str = "position"
    target: float
    duration_s: float = 1.5
    band: float = Field(0.02, gt=0, lt=1)


class GainsBody(BaseModel):
    joint: str
    loop: str
    gains: dict[str, Any]


# --------------------------------------------------------------------------- the guard


def _host_of(value: str) -> str:
    return value.strip().lower()


class Guard:
    """An ASGI middleware: the token, the Host header and the Origin of browser requests."""

    def __init__(self, app: Any, *, token: str | None, allowed_hosts: frozenset[str] | None):
        self.app = app
        self.token = token
        self.allowed_hosts = allowed_hosts

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        host = _host_of(headers.get("host", ""))
        problem = self._problem(scope, headers, host)
        if problem is None:
            await self.app(scope, receive, send)
            return
        status, text = problem
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 4401 if status == 401 else 4403})
            return
        response = JSONResponse({"error": text}, status_code=status)
        await response(scope, receive, send)

    def _problem(self, scope: Any, headers: dict[str, str], host: str) -> tuple[int, str] | None:
        if self.allowed_hosts is not None and host not in self.allowed_hosts:
            return 403, f"host {host!r} is not this studio's address"
        origin = headers.get("origin")
        unsafe = scope["type"] == "websocket" or scope.get("method") not in ("GET", "HEAD")
        if origin and unsafe and _host_of(urlsplit(origin).netloc) != host:
            return 403, f"requests from {origin} are refused (another site's page)"
        if self.token is None:
            return None
        given = headers.get(TOKEN_HEADER)
        if given is None:
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            given = (query.get("token") or [None])[0]
        if given is None:
            for part in headers.get("cookie", "").split(";"):
                name, _, value = part.strip().partition("=")
                if name == TOKEN_COOKIE:
                    given = value
        if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
            return 401, (
                "this studio needs its token (printed when it started): open the page "
                "with ?token=… or send the X-Studio-Token header"
            )
        return None


# --------------------------------------------------------------------------- the app


def create_app(
    studio: Studio,
    *,
    token: str | None = None,
    allowed_hosts: set[str] | frozenset[str] | None = None,
) -> FastAPI:
    """The studio's ASGI app over ``studio``.

    ``token``: required on every request and websocket when given. ``allowed_hosts``: the
    ``Host`` header values accepted (``host:port`` and ``host``; None accepts any).
    """

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        studio.hub.attach(asyncio.get_running_loop())
        yield
        studio.hub.detach()

    app = FastAPI(title="DoraHand Studio", lifespan=lifespan, docs_url=None, redoc_url=None)
    hosts = None if allowed_hosts is None else frozenset(_host_of(h) for h in allowed_hosts)
    app.add_middleware(Guard, token=token, allowed_hosts=hosts)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    def error(status: int, exc: BaseException) -> JSONResponse:
        return JSONResponse({"error": str(exc), "kind": type(exc).__name__}, status_code=status)

    def handles(
        kind: type[Exception], status: int
    ) -> Callable[[Request, Exception], Awaitable[Response]]:
        async def handler(request: Request, exc: Exception) -> Response:
            return error(status, exc)

        app.add_exception_handler(kind, handler)
        return handler

    handles(ValueError, 400)
    for kind in (StrategyError, InvalidUrl, FingerNotPresent):  # SDK errors that are ValueErrors
        handles(kind, 400)
    handles(LeaseError, 409)
    handles(CommandRejected, 409)
    handles(CommandTimeout, 504)
    handles(ConnectionLost, 503)
    handles(DoraHandError, 502)

    @app.exception_handler(RequestValidationError)
    async def bad_body(request: Request, exc: RequestValidationError) -> Response:
        parts = [
            f"{'.'.join(str(x) for x in e.get('loc', ()) if x != 'body') or 'body'}: {e.get('msg')}"
            for e in exc.errors()
        ]
        return JSONResponse({"error": "; ".join(parts), "kind": "BadRequest"}, status_code=400)

    def page_of(request: Request) -> str | None:
        return request.headers.get(PAGE_HEADER)

    ok = {"ok": True}

    # ---- the page ----

    @app.get("/")
    def index(request: Request) -> Response:
        response = FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})
        given = request.query_params.get("token")
        if token is not None and given is not None:
            response.set_cookie(TOKEN_COOKIE, given, httponly=True, samesite="strict")
        return response

    # ---- live ----

    @app.get("/api/info")
    def info() -> dict[str, Any]:
        return studio.info()

    @app.get("/api/state")
    def state() -> dict[str, Any]:
        last = studio.hand.last_state
        return {"state": None if last is None else state_json(last, 0)}

    @app.get("/api/events")
    def events() -> dict[str, Any]:
        return {"events": list(studio.events)}

    @app.get("/api/lease")
    def lease() -> dict[str, Any]:
        return studio.lease_json()

    @app.post("/api/lease/acquire")
    def lease_acquire(body: LeaseBody, request: Request) -> dict[str, Any]:
        studio.acquire(page_of(request) or "", take_over=body.take_over)
        return studio.lease_json()

    @app.post("/api/lease/release")
    def lease_release(request: Request) -> dict[str, Any]:
        studio.release(page_of(request) or "")
        return studio.lease_json()

    # ---- control ----

    @app.post("/api/validate")
    def validate(body: CommandBody) -> dict[str, Any]:
        cmd = studio.check_command(body.mode, body.targets)
        return {"ok": True, "mode": cmd.mode.name.lower(), "targets": dict(cmd.targets)}

    @app.post("/api/command")
    def command(body: CommandBody, request: Request) -> dict[str, Any]:
        studio.command(page_of(request), body.mode, body.targets)
        return ok

    @app.post("/api/stop")
    def stop(body: StopBody) -> dict[str, Any]:
        studio.stop(body.joint)
        return ok

    @app.post("/api/reset")
    def reset(request: Request) -> dict[str, Any]:
        studio.reset(page_of(request))
        return ok

    @app.post("/api/release")
    def release(request: Request) -> dict[str, Any]:
        studio.release_hand(page_of(request))
        return ok

    @app.post("/api/gesture")
    def do_gesture(body: GestureBody, request: Request) -> dict[str, Any]:
        studio.gesture(page_of(request), body.name)
        return ok

    @app.post("/api/report-rate")
    def report_rate(body: RateBody, request: Request) -> dict[str, Any]:
        studio.set_report_rate(page_of(request), body.hz)
        return ok

    # ---- strategies ----

    @app.get("/api/strategy")
    def strategy_status() -> dict[str, Any]:
        return studio.strategy.status()

    @app.post("/api/strategy/load")
    def strategy_load(body: StrategyBody) -> dict[str, Any]:
        return studio.strategy.load(body.document, body.name)

    @app.post("/api/strategy/run")
    def strategy_run(body: RunBody, request: Request) -> dict[str, Any]:
        studio.strategy.run(page_of(request), body.repeat)
        return studio.strategy.status()

    @app.post("/api/strategy/pause")
    def strategy_pause(request: Request) -> dict[str, Any]:
        studio.strategy.pause(page_of(request))
        return studio.strategy.status()

    @app.post("/api/strategy/resume")
    def strategy_resume(request: Request) -> dict[str, Any]:
        studio.strategy.resume(page_of(request))
        return studio.strategy.status()

    @app.post("/api/strategy/stop")
    def strategy_stop() -> dict[str, Any]:
        studio.strategy.stop()
        return studio.strategy.status()

    # ---- config ----

    @app.get("/api/config/{finger}")
    def config_read(finger: str) -> dict[str, Any]:
        return configs.read(studio.hand, finger)

    @app.post("/api/config/{finger}/diff")
    def config_diff(finger: str, body: ConfigValuesBody) -> dict[str, Any]:
        return configs.diff_against(studio.hand, finger, body.values)

    @app.post("/api/config/{finger}/write")
    def config_write(finger: str, body: ConfigWriteBody, request: Request) -> dict[str, Any]:
        cfg = configs.parse_config_document({"values": body.values}, finger)
        studio.require_control(page_of(request))
        studio.hand.config_write(finger, cfg.values, save=body.save)
        return ok

    @app.post("/api/config/{finger}/document")
    def config_document(finger: str, body: ConfigValuesBody) -> dict[str, Any]:
        return configs.config_document(finger, body.values)

    @app.post("/api/config/parse")
    def config_parse(body: ConfigDocBody) -> dict[str, Any]:
        cfg = configs.parse_config_document(body.document)
        return {"finger": cfg.finger, "values": dict(cfg.values)}

    @app.get("/api/rtkp/{finger}")
    def rtkp(finger: str) -> dict[str, Any]:
        return {"finger": finger, "values": studio.hand.rtkp_get(finger)}

    # ---- CPA ----

    @app.post("/api/cpa/run")
    def cpa_run(body: CpaBody, request: Request) -> dict[str, Any]:
        run = studio.cpa.run(
            page_of(request),
            body.joint,
            body.loop,
            body.target,
            duration_s=body.duration_s,
            band=body.band,
        )
        return run.as_json()

    @app.get("/api/cpa/runs")
    def cpa_runs() -> dict[str, Any]:
        return {"runs": [r.as_json() for r in studio.cpa.runs]}

    @app.get("/api/cpa/runs/{run_id}.csv")
    def cpa_csv(run_id: int) -> Response:
        run = studio.cpa.run_by_id(run_id)
        name = f"step-{run.id}-{run.joint}-{run.loop}.csv"
        return PlainTextResponse(
            run.csv(),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )

    @app.get("/api/cpa/runs/{run_id}")
    def cpa_one(run_id: int) -> dict[str, Any]:
        return studio.cpa.run_by_id(run_id).as_json()

    @app.get("/api/cpa/gains")
    def cpa_gains(joint: str, loop: str) -> dict[str, Any]:
        return {"joint": joint, "loop": loop, "gains": studio.cpa.read_gains(joint, loop)}

    @app.post("/api/cpa/gains")
    def cpa_set_gains(body: GainsBody, request: Request) -> dict[str, Any]:
        studio.cpa.write_gains(page_of(request), body.joint, body.loop, body.gains)
        return {
            "joint": body.joint,
            "loop": body.loop,
            "gains": studio.cpa.read_gains(body.joint, body.loop),
        }

    # ---- bus and stability ----

    @app.get("/api/bus")
    def bus() -> dict[str, Any]:
        if studio.bus is None:
            return {"available": False, "reason": BUS_UNAVAILABLE}
        return studio.bus.snapshot()

    @app.get("/api/stability")
    def stability() -> dict[str, Any]:
        return {
            "available": False,
            "reason": "the stability service does not exist yet: this page lights up once it does",
        }

    # ---- the stream ----

    @app.websocket("/ws")
    async def stream(ws: WebSocket) -> None:
        await ws.accept()
        page = studio.open_page()
        sub = studio.hub.subscribe()
        try:
            hello = await run_in_threadpool(studio.info)
            await ws.send_json(
                {"type": "hello", "page": page, "info": hello, "events": list(studio.events)}
            )
            studio.publish_lease()

            async def pump() -> None:
                while True:
                    text = await sub.queue.get()
                    await ws.send_text(text)

            sender = asyncio.create_task(pump())
            try:
                while True:
                    msg = await ws.receive()
                    if msg["type"] == "websocket.disconnect":
                        break
            finally:
                sender.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await sender
        except WebSocketDisconnect:
            pass
        finally:
            studio.hub.unsubscribe(sub)
            # On its own thread, not awaited: a cancelled connection task (server shutdown)
            # must still stop the hand and free the lease if this page controlled it.
            threading.Thread(
                target=studio.close_page, args=(page,), name="studio-page-closed", daemon=True
            ).start()

    return app
