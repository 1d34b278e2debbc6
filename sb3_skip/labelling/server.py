"""Running the labelling app: ``sb3-skip label --store labels.db [--host 127.0.0.1 --port 8000]``.

The web server (uvicorn, one process) answers the browser; the clip worker renders in a process of
its own (:func:`~sb3_skip.labelling.worker.start_worker_process`) and stops with the server. On
loopback the printed link opens the app directly; on any other address a token is required (given
with ``--token`` or ``SB3_SKIP_LABEL_TOKEN``, else generated) and the printed link carries it in
its fragment.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

from sb3_skip.labelling.auth import check_token_format, is_loopback, new_token
from sb3_skip.labelling.clips import ClipSettings
from sb3_skip.labelling.instructions import Instructions

#: Environment variable that may hold the token.
TOKEN_ENV = "SB3_SKIP_LABEL_TOKEN"


def app_url(host: str, port: int, token: str, loopback: bool) -> str:
    """The link to open: with the token in its fragment when the app is not on loopback."""
    shown = f"[{host}]" if ":" in host and not host.startswith("[") else host
    if host in ("0.0.0.0", "::"):
        shown = "<this machine's address>"
    return f"http://{shown}:{port}/" + ("" if loopback else f"#token={token}")


def serve(
    store: str | os.PathLike,
    host: str = "127.0.0.1",
    port: int = 8000,
    token: str | None = None,
    clip_dir: str | os.PathLike | None = None,
    settings: ClipSettings | None = None,
    instructions: str | os.PathLike | None = None,
    render: bool = True,
    log_level: str = "warning",
) -> None:
    """Run the app until interrupted.

    :param store: the SQLite store (the trainer's ``preferences.db``, an extraction ``labels.db``, or one file for both)
    :param host: the address to listen on (loopback by default; any other needs the token)
    :param port: the port
    :param token: the access token (default ``$SB3_SKIP_LABEL_TOKEN`` or a fresh one)
    :param clip_dir: the clip cache (default ``<store>.clips``)
    :param settings: clip render settings
    :param instructions: a JSON file of per-task instruction texts
    :param render: run the clip worker (False: serve clips rendered by a worker elsewhere)
    :param log_level: uvicorn's log level
    """
    import uvicorn

    from sb3_skip.labelling.app import create_app
    from sb3_skip.labelling.worker import start_worker_process

    if not 0 < int(port) < 65536:
        raise ValueError(f"The port must be in 1..65535, got {port}.")
    loopback = is_loopback(host)
    token = token or os.environ.get(TOKEN_ENV) or None
    token = check_token_format(token) if token else new_token()
    store = Path(store)
    settings = settings or ClipSettings()
    clip_dir = Path(clip_dir) if clip_dir is not None else Path(f"{store}.clips")
    app = create_app(store, clip_dir, settings, token=token, loopback=loopback, instructions=Instructions(instructions))
    worker = start_worker_process(store, clip_dir, settings) if render else None
    print(
        f"sb3-skip label: {store} on {app_url(host, port, token, loopback)}"
        + ("" if loopback else "  (not loopback: the link carries the access token; keep it private)"),
        flush=True,
    )
    if loopback:
        print(f"  token for API clients (X-Label-Token header): {token}", flush=True)
    if threading.current_thread() is threading.main_thread():
        # uvicorn shuts down gracefully on SIGTERM, then raises it again: exit through Python, so that
        # the worker is stopped and multiprocessing cleans up after it.
        signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        uvicorn.run(app, host=host, port=int(port), log_level=log_level, access_log=False)
    finally:
        if worker is not None:
            worker.stop()


def _exit_on_sigterm(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


class ServerThread:
    """The app served by uvicorn in a thread of this process (tests, benchmarks, scripted clients).

    ``with ServerThread(app) as server: httpx.get(server.url + "api/status")``; port 0 picks a free port.

    :param app: the ASGI app
    :param host: the address
    :param port: the port (0: any free one)
    """

    def __init__(self, app: Any, host: str = "127.0.0.1", port: int = 0):
        import uvicorn

        self.host = host
        self.server = uvicorn.Server(uvicorn.Config(app, host=host, port=port, log_level="warning", access_log=False))
        self.thread = threading.Thread(target=self.server.run, name="sb3-skip-label-server", daemon=True)
        self.port = port

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def __enter__(self) -> ServerThread:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("The labelling server did not start.")
            time.sleep(0.02)
        self.port = self.server.servers[0].sockets[0].getsockname()[1]
        return self

    def __exit__(self, *exc: Any) -> None:
        self.server.should_exit = True
        self.thread.join(10)
