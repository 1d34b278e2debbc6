"""The labelling app's HTTP API and its static front end (FastAPI).

Routes (JSON unless noted; errors are ``{"detail": "what is wrong"}`` with a 4xx status):

- ``GET /``: the front end (``static/index.html``); ``GET /static/<name>``: its script and style sheet
- ``GET /api/status``: progress per task (answered / asked / budget), clips waiting, trajectory requests
- ``GET /api/preferences/next?limit=&task=``: open preference queries whose two clips exist,
  highest priority first
- ``GET /api/preferences/<id>``: one query's state; ``POST /api/preferences/<id>/answer``
  ``{"answer": "left" | "right" | "equal" | "cant_tell", "annotator": "name"}``
- ``GET /api/trajectories/next?limit=``: open trajectory requests whose clip exists;
  ``POST /api/trajectories/<id>/answer`` ``{"label": "structured" | "noisy", "annotator": "name"}``
- ``GET /api/clips/<clip id>``: a clip (``video/mp4``), named only by its id
- ``GET /api/export?kind=preferences|trajectories&format=csv|json``: the labels given so far
- ``POST /api/session``: sets the token cookie (for the video elements off loopback)

Every POST needs the access token in the ``X-Label-Token`` header; off loopback every ``/api``
request does (header or cookie), see :mod:`sb3_skip.labelling.auth`. Each answer is one SQLite
transaction, committed before the response; an answered query is never listed again and a second
answer to it is refused (409).
"""

from __future__ import annotations

import os
import time
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from fastapi import Depends, FastAPI, HTTPException, Query, Request
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from pydantic import BaseModel, ConfigDict, Field, field_validator

from sb3_skip import __version__
from sb3_skip.feedback.labels import AlreadyLabelled, RequestNotFound, TrajectoryLabelStore
from sb3_skip.feedback.preference_store import PreferenceStore, QueryClosed, QueryNotFound
from sb3_skip.labelling.auth import (
    LOOPBACK_NAMES,
    TOKEN_COOKIE,
    TOKEN_HEADER,
    check_annotator,
    host_name,
    new_token,
    token_matches,
)
from sb3_skip.labelling.clips import (
    ClipCache,
    ClipId,
    ClipSettings,
    clip_digest,
    parse_clip_id,
    preference_clip_ids,
    preference_identity,
    trajectory_identity,
)
from sb3_skip.labelling.export import render_export
from sb3_skip.labelling.instructions import Instructions

#: Answers to a preference query and the label each stores (segment 0 is left, segment 1 right).
ANSWERS: dict[str, float | None] = {"left": 0.0, "right": 1.0, "equal": 0.5, "cant_tell": None}
#: The largest id accepted (SQLite integers are 64-bit).
MAX_ID = 2**62
#: POST bodies larger than this are refused.
MAX_BODY_BYTES = 4096
#: The front end's files: name -> media type (nothing else is served from the package).
STATIC_FILES = {"app.js": "text/javascript; charset=utf-8", "app.css": "text/css; charset=utf-8"}


class BodyLimit:
    """ASGI middleware that reads at most ``max_bytes`` of a request body, whatever its transfer encoding.

    A ``Content-Length`` over the limit is refused before reading, but a chunked body has none: its
    chunks are read here until the limit is passed, then the request is refused (413) without
    reading the rest. A body within the limit is handed on to the app unchanged.

    :param app: the ASGI app
    :param max_bytes: the largest body accepted
    """

    def __init__(self, app: Any, max_bytes: int):
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http" or scope["method"] not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)
            return
        body, more = b"", True
        while more:
            message = await receive()
            if message["type"] != "http.request":  # the client went away
                return
            body += message.get("body", b"")
            if len(body) > self.max_bytes:
                refusal = JSONResponse({"detail": f"Request bodies are limited to {self.max_bytes} bytes."}, status_code=413)
                await refusal(scope, receive, send)
                return
            more = message.get("more_body", False)
        replayed = False

        async def replay() -> dict[str, Any]:
            nonlocal replayed
            if replayed:
                return await receive()
            replayed = True
            return {"type": "http.request", "body": body, "more_body": False}

        await self.app(scope, replay, send)


_SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; media-src 'self'; frame-ancestors 'none'",
}


class _Answer(BaseModel):
    model_config = ConfigDict(extra="forbid")

    annotator: str = Field(min_length=1, max_length=64, description="who answers")

    @field_validator("annotator")
    @classmethod
    def _annotator(cls, value: str) -> str:
        return check_annotator(value)


class PreferenceAnswer(_Answer):
    """The body of ``POST /api/preferences/<id>/answer``."""

    answer: Literal["left", "right", "equal", "cant_tell"]


class TrajectoryAnswer(_Answer):
    """The body of ``POST /api/trajectories/<id>/answer``."""

    label: Literal["structured", "noisy"]


def _static_text(name: str) -> str:
    return (resources.files("sb3_skip.labelling") / "static" / name).read_text(encoding="utf-8")


def _validation_message(error: RequestValidationError) -> str:
    parts = []
    for item in error.errors():
        where = ".".join(str(p) for p in item.get("loc", ()) if p != "body") or "body"
        message = str(item.get("msg", "invalid"))
        if message.startswith("Value error, "):
            message = message[len("Value error, ") :]
        parts.append(f"{where}: {message}")
    return "; ".join(parts)


def create_app(
    store_path: str | os.PathLike,
    clip_dir: str | os.PathLike | None = None,
    settings: ClipSettings | None = None,
    token: str | None = None,
    loopback: bool = True,
    instructions: Instructions | None = None,
) -> FastAPI:
    """The labelling app for one SQLite store (preference queries and trajectory requests).

    :param store_path: the store file (created if missing)
    :param clip_dir: the clip cache (default: ``<store>.clips`` beside the store)
    :param settings: the render settings the clip worker uses (they name the clip files)
    :param token: the access token (default: a fresh random one, ``app.state.token``)
    :param loopback: whether the server listens on loopback only: then reads need no token and the
        page carries it; else every API request needs it
    :param instructions: per-task instruction texts
    """
    store_path = Path(store_path)
    preferences = PreferenceStore(store_path)
    trajectories = TrajectoryLabelStore(store_path)
    cache = ClipCache(clip_dir if clip_dir is not None else Path(f"{store_path}.clips"), settings)
    instructions = instructions or Instructions()
    token = token or new_token()

    app = FastAPI(title="sb3-skip labelling", version=__version__, docs_url=None, redoc_url=None, openapi_url=None)
    app.state.token, app.state.loopback, app.state.cache = token, loopback, cache
    # Inside the guard below (middleware added later wraps it): a chunked body's bytes are capped too.
    app.add_middleware(BodyLimit, max_bytes=MAX_BODY_BYTES)

    # ------------------------------------------------------------------ cross-cutting checks

    @app.middleware("http")
    async def guard(request: Request, call_next):
        if loopback and host_name(request.headers.get("host", "")) not in LOOPBACK_NAMES:
            return JSONResponse(
                {"detail": "This app listens on loopback: address it as 127.0.0.1, localhost or [::1]."}, status_code=421
            )
        if request.method == "POST":
            length = request.headers.get("content-length")
            if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
                return JSONResponse({"detail": f"Request bodies are limited to {MAX_BODY_BYTES} bytes."}, status_code=413)
        response = await call_next(request)
        for name, value in _SECURITY_HEADERS.items():
            response.headers.setdefault(name, value)
        if request.url.path.startswith("/api/") and not request.url.path.startswith("/api/clips/"):
            response.headers.setdefault("Cache-Control", "no-store")
        return response

    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, error: RequestValidationError):
        return JSONResponse({"detail": f"Invalid request: {_validation_message(error)}"}, status_code=422)

    def read_access(request: Request) -> None:
        if loopback:
            return
        given = request.headers.get(TOKEN_HEADER) or request.cookies.get(TOKEN_COOKIE)
        if given is None:
            raise HTTPException(
                401,
                f"This app needs its access token: send it in the {TOKEN_HEADER} header "
                "(sb3-skip label prints the link that carries it).",
            )
        if not token_matches(given, token):
            raise HTTPException(403, "Wrong access token.")

    def write_access(request: Request) -> None:
        given = request.headers.get(TOKEN_HEADER)
        if given is None:
            raise HTTPException(401, f"Answers need the access token in the {TOKEN_HEADER} header.")
        if not token_matches(given, token):
            raise HTTPException(403, "Wrong access token.")

    # ------------------------------------------------------------------ helpers

    def clip_url(clip: ClipId, identity: str) -> str:
        return f"/api/clips/{clip}?v={clip_digest(identity, cache.settings)}"

    def preference_clips(query_id: int, run: str, key: str) -> dict[str, Any]:
        clips = {}
        for clip in preference_clip_ids(query_id):
            identity = preference_identity(run, key, clip.side)
            clips[clip.side] = {
                "ready": cache.ready(clip, identity),
                "error": cache.failed(clip, identity),
                "url": clip_url(clip, identity),
            }
        return clips

    def trajectory_clip(request_id: int, episode_id: str, dataset: str) -> dict[str, Any]:
        clip, identity = ClipId("traj", request_id), trajectory_identity(episode_id, dataset)
        return {"ready": cache.ready(clip, identity), "error": cache.failed(clip, identity), "url": clip_url(clip, identity)}

    def task_progress() -> dict[str, dict[str, Any]]:
        tasks: dict[str, dict[str, Any]] = {}
        for run in preferences.progress():
            entry = tasks.setdefault(
                run["task"],
                {"task": run["task"], "runs": 0, "open": 0, "answered": 0, "skipped": 0, "asked": 0, "label_budget": 0},
            )
            entry["runs"] += 1
            for name in ("open", "answered", "skipped", "asked"):
                entry[name] += run[name]
            if entry["label_budget"] is not None:
                entry["label_budget"] = None if run["label_budget"] is None else entry["label_budget"] + run["label_budget"]
        return tasks

    # ------------------------------------------------------------------ pages

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index() -> HTMLResponse:
        page = _static_text("index.html").replace("{{TOKEN}}", token if loopback else "")
        return HTMLResponse(page, headers={"Cache-Control": "no-store"})

    @app.get("/static/{name}", include_in_schema=False)
    def static(name: str) -> Response:
        if name not in STATIC_FILES:
            raise HTTPException(404, "No such file.")
        return Response(_static_text(name), media_type=STATIC_FILES[name], headers={"Cache-Control": "no-cache"})

    # ------------------------------------------------------------------ status

    @app.post("/api/session", dependencies=[Depends(write_access)])
    def session() -> JSONResponse:
        response = JSONResponse({"ok": True})
        response.set_cookie(TOKEN_COOKIE, token, httponly=True, samesite="strict", path="/api/")
        return response

    @app.get("/api/status", dependencies=[Depends(read_access)])
    def status() -> dict[str, Any]:
        ready = waiting = failed = 0
        for query_id, run, _, _, key in preferences.open_query_ids():
            clips = preference_clips(query_id, run, key).values()
            if any(c["error"] for c in clips):
                failed += 1
            elif all(c["ready"] for c in clips):
                ready += 1
            else:
                waiting += 1
        traj_ready = traj_waiting = traj_failed = 0
        for request in trajectories.open_requests():
            clip = trajectory_clip(request.id, request.episode_id, request.dataset)
            if clip["error"]:
                traj_failed += 1
            elif clip["ready"]:
                traj_ready += 1
            else:
                traj_waiting += 1
        return {
            "version": __version__,
            "token_required_for_reads": not loopback,
            "preferences": {
                "tasks": list(task_progress().values()),
                "ready": ready,
                "rendering": waiting,
                "unrenderable": failed,
            },
            "trajectories": {
                **trajectories.request_counts(),
                "ready": traj_ready,
                "rendering": traj_waiting,
                "unrenderable": traj_failed,
                "instructions": instructions.trajectories(),
            },
        }

    # ------------------------------------------------------------------ preference queries

    @app.get("/api/preferences/next", dependencies=[Depends(read_access)])
    def next_preferences(limit: int = Query(1, ge=1, le=50), task: str | None = Query(None, max_length=500)) -> dict[str, Any]:
        items, rendering = [], 0
        progress = task_progress()
        for query_id, run, query_task, priority, key in preferences.open_query_ids(task=task):
            clips = preference_clips(query_id, run, key)
            if not all(c["ready"] for c in clips.values()):
                rendering += not any(c["error"] for c in clips.values())
                continue
            if len(items) < limit:
                items.append(
                    {
                        "id": query_id,
                        "task": query_task,
                        "run": run,
                        "priority": priority,
                        "clips": {side: c["url"] for side, c in clips.items()},
                        "instructions": instructions.preferences(query_task),
                        "progress": progress.get(query_task),
                    }
                )
        return {"items": items, "rendering": rendering}

    @app.get("/api/preferences/{query_id}", dependencies=[Depends(read_access)])
    def preference(query_id: int = PathParam(ge=1, le=MAX_ID)) -> dict[str, Any]:
        try:
            _, run, task, priority, key, state = preferences.query_summary(query_id)
        except QueryNotFound as error:
            raise HTTPException(404, str(error)) from None
        out = {
            "id": query_id,
            "task": task,
            "run": run,
            "priority": priority,
            "status": state,
            "clips": preference_clips(query_id, run, key),
        }
        answer = preferences.get_answer(query_id)
        if answer is not None:
            out["answer"] = {
                "answer": next(k for k, v in ANSWERS.items() if v == answer.label),
                "annotator": answer.annotator,
                "answered_at": answer.created_at,
            }
        return out

    @app.post("/api/preferences/{query_id}/answer", dependencies=[Depends(write_access)])
    def answer_preference(body: PreferenceAnswer, query_id: int = PathParam(ge=1, le=MAX_ID)) -> dict[str, Any]:
        start = time.perf_counter()
        try:
            preferences.answer(query_id, ANSWERS[body.answer], annotator=body.annotator)
        except QueryNotFound as error:
            raise HTTPException(404, str(error)) from None
        except QueryClosed as error:
            raise HTTPException(409, str(error)) from None
        return {
            "id": query_id,
            "answer": body.answer,
            "label": ANSWERS[body.answer],
            "annotator": body.annotator,
            "stored": True,
            "store_ms": round(1000 * (time.perf_counter() - start), 3),
        }

    # ------------------------------------------------------------------ trajectory labels

    @app.get("/api/trajectories/next", dependencies=[Depends(read_access)])
    def next_trajectories(limit: int = Query(1, ge=1, le=50)) -> dict[str, Any]:
        items, rendering = [], 0
        counts = trajectories.request_counts()
        for request in trajectories.open_requests():
            clip = trajectory_clip(request.id, request.episode_id, request.dataset)
            if not clip["ready"]:
                rendering += not clip["error"]
                continue
            if len(items) < limit:
                items.append(
                    {
                        "id": request.id,
                        "episode_id": request.episode_id,
                        "dataset": request.dataset,
                        "steps": request.meta.get("steps"),
                        "priority": request.priority,
                        "clip": clip["url"],
                        "instructions": instructions.trajectories(),
                        "progress": counts,
                    }
                )
        return {"items": items, "rendering": rendering}

    @app.post("/api/trajectories/{request_id}/answer", dependencies=[Depends(write_access)])
    def answer_trajectory(body: TrajectoryAnswer, request_id: int = PathParam(ge=1, le=MAX_ID)) -> dict[str, Any]:
        start = time.perf_counter()
        try:
            episode_id = trajectories.answer_request(request_id, body.label, annotator=body.annotator)
        except RequestNotFound as error:
            raise HTTPException(404, str(error)) from None
        except AlreadyLabelled as error:
            raise HTTPException(409, str(error)) from None
        return {
            "id": request_id,
            "episode_id": episode_id,
            "label": body.label,
            "annotator": body.annotator,
            "stored": True,
            "store_ms": round(1000 * (time.perf_counter() - start), 3),
        }

    # ------------------------------------------------------------------ clips and export

    @app.get("/api/clips/{clip_id}", dependencies=[Depends(read_access)])
    def clip(clip_id: str = PathParam(max_length=64)) -> FileResponse:
        try:
            parsed = parse_clip_id(clip_id)
        except ValueError as error:
            raise HTTPException(404, str(error)) from None
        try:
            if parsed.kind == "pref":
                _, run, _, _, key, _ = preferences.query_summary(parsed.number)
                identity = preference_identity(run, key, parsed.side)
            else:
                request = trajectories.get_request(parsed.number, with_states=False)
                identity = trajectory_identity(request.episode_id, request.dataset)
        except (QueryNotFound, RequestNotFound) as error:
            raise HTTPException(404, str(error)) from None
        path = cache.path(parsed, identity)
        if not path.is_file():
            reason = cache.failed(parsed, identity)
            raise HTTPException(
                404, f"Clip {parsed} could not be rendered: {reason}" if reason else f"Clip {parsed} is not rendered yet."
            )
        return FileResponse(path, media_type="video/mp4", headers={"Cache-Control": "private, max-age=86400"})

    @app.get("/api/export", dependencies=[Depends(read_access)])
    def export(
        kind: Literal["preferences", "trajectories"] = Query("preferences"), format: Literal["csv", "json"] = Query("csv")
    ) -> Response:
        media = "text/csv; charset=utf-8" if format == "csv" else "application/json"
        return Response(
            render_export(store_path, kind, format),
            media_type=media,
            headers={"Content-Disposition": f'attachment; filename="sb3-skip-{kind}.{format}"'},
        )

    return app
