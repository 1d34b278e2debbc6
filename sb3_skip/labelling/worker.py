"""The clip worker: renders the clips of open preference queries and trajectory requests, in the background.

It looks at the stores, renders what is missing (the highest-priority preference query first, both
of its clips, then trajectory requests) into the :class:`~sb3_skip.labelling.clips.ClipCache`, and
looks again; the app shows an item only once its clips exist. It runs in its own process next to
the web server (:func:`start_worker_process`), so rendering never slows an answer down, and exits
when the server's process is gone; tests and the benchmark call :meth:`ClipWorker.render_pending`.

Render in a process of its own, or in a thread that nothing else runs beside: creating the OpenGL
context (Mesa's llvmpipe when there is no GPU) while PyTorch computes in another thread of the same
process can abort the process (``__cxa_guard_acquire detected recursive initialization``).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_skip.feedback.labels import TrajectoryLabelStore
from sb3_skip.feedback.preference_store import PreferenceStore, pair_key
from sb3_skip.labelling.clips import (
    SIDES,
    ClipCache,
    ClipId,
    ClipSettings,
    KitchenClipRenderer,
    preference_clip_ids,
    preference_identity,
    segment_qpos,
    subsample,
    trajectory_identity,
)

log = logging.getLogger("sb3_skip.labelling")


class ClipWorker:
    """Renders missing clips for the items in a store.

    :param store_path: the SQLite file of the preference and trajectory-label stores
    :param clip_dir: the clip cache folder
    :param settings: render settings
    """

    def __init__(self, store_path: str | os.PathLike, clip_dir: str | os.PathLike, settings: ClipSettings | None = None):
        self.preferences = PreferenceStore(store_path)
        self.trajectories = TrajectoryLabelStore(store_path)
        self.cache = ClipCache(clip_dir, settings)
        self.settings = self.cache.settings
        self._renderer: KitchenClipRenderer | None = None
        #: Clips rendered and frames encoded so far, and seconds spent.
        self.clips_rendered = 0
        self.frames_rendered = 0
        self.seconds = 0.0

    @property
    def renderer(self) -> KitchenClipRenderer:
        if self._renderer is None:
            self._renderer = KitchenClipRenderer(self.settings.width, self.settings.height)
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ what is missing

    def _missing_preference(self) -> int | None:
        for query_id, run, _, _, key in self.preferences.open_query_ids():
            for clip in preference_clip_ids(query_id):
                identity = preference_identity(run, key, clip.side)
                if not self.cache.ready(clip, identity) and self.cache.failed(clip, identity) is None:
                    return query_id
        return None

    def _missing_trajectory(self) -> int | None:
        for request in self.trajectories.open_requests():
            clip, identity = ClipId("traj", request.id), trajectory_identity(request.episode_id, request.dataset)
            if not self.cache.ready(clip, identity) and self.cache.failed(clip, identity) is None:
                return request.id
        return None

    # ------------------------------------------------------------------ rendering

    def _render(self, clip: ClipId, identity: str, qpos: Callable[[], np.ndarray]) -> bool:
        if self.cache.ready(clip, identity) or self.cache.failed(clip, identity) is not None:
            return False
        start = time.perf_counter()
        renderer = self.renderer  # no OpenGL context is the machine's problem, not the clip's: it raises
        try:
            frames = renderer.frames(qpos())
        except ValueError as error:  # states that cannot be rendered: recorded, and the others go on
            log.warning("clip %s cannot be rendered: %s", clip, error)
            self.cache.write_error(clip, identity, str(error))
            return True
        self.cache.write(clip, identity, frames)
        self.seconds += time.perf_counter() - start
        self.clips_rendered += 1
        self.frames_rendered += len(frames)
        return True

    def render_preference(self, query_id: int) -> None:
        """Render both clips of a preference query (segment 0 left, segment 1 right)."""
        query = self.preferences.get(query_id)
        for side, segment in zip(SIDES, (query.seg0, query.seg1)):
            identity = preference_identity(query.run, pair_key(query.seg0, query.seg1), side)
            self._render(
                ClipId("pref", query_id, side),
                identity,
                lambda segment=segment: subsample(segment_qpos(segment), 1, self.settings.max_frames),
            )

    def render_trajectory(self, request_id: int) -> None:
        """Render the clip of a trajectory request."""
        request = self.trajectories.get_request(request_id)
        self._render(
            ClipId("traj", request_id),
            trajectory_identity(request.episode_id, request.dataset),
            lambda: subsample(request.qpos, self.settings.trajectory_stride, self.settings.max_frames),
        )

    def render_next(self) -> bool:
        """Render the most urgent missing item; False when nothing is missing."""
        query_id = self._missing_preference()
        if query_id is not None:
            self.render_preference(query_id)
            return True
        request_id = self._missing_trajectory()
        if request_id is not None:
            self.render_trajectory(request_id)
            return True
        return False

    def render_pending(self, limit: int | None = None) -> int:
        """Render missing items until none is left (or ``limit`` items); returns how many were rendered."""
        done = 0
        while (limit is None or done < limit) and self.render_next():
            done += 1
        return done

    def run(self, stop: Any, poll_s: float = 0.5, parent_pid: int | None = None) -> None:
        """Render until ``stop`` (an Event) is set, or the process ``parent_pid`` is gone."""
        failures = 0
        try:
            while not stop.is_set():
                if parent_pid is not None and os.getppid() != parent_pid:
                    return  # the server died (e.g. SIGKILL): do not outlive it
                try:
                    busy = self.render_next()
                    failures = 0
                except Exception:  # e.g. no OpenGL, or the database briefly locked: try again later
                    failures += 1
                    log.exception("clip worker (failure %d)", failures)
                    self.close()
                    stop.wait(min(60.0, poll_s * 2 ** min(failures, 10)))
                    continue
                if not busy:
                    stop.wait(poll_s)
        finally:
            self.close()


def _worker_main(store_path: str, clip_dir: str, settings: dict[str, Any], stop: Any, parent_pid: int, poll_s: float) -> None:
    # Ctrl-C reaches the whole process group: the server stops the worker itself, through ``stop``.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # clean up (temporary files, the GL context)
    logging.basicConfig(level=logging.INFO, format="clip worker: %(message)s")
    ClipWorker(store_path, clip_dir, ClipSettings(**settings)).run(stop, poll_s=poll_s, parent_pid=parent_pid)


class WorkerHandle:
    """A running worker process and the event that stops it."""

    def __init__(self, runner: multiprocessing.process.BaseProcess, stop: Any):
        self.runner, self.stop_event = runner, stop

    def stop(self, timeout: float = 10.0) -> None:
        self.stop_event.set()
        self.runner.join(timeout)
        if self.runner.is_alive():
            self.runner.terminate()
            self.runner.join(timeout)


def start_worker_process(
    store_path: str | os.PathLike, clip_dir: str | os.PathLike, settings: ClipSettings, poll_s: float = 0.5
) -> WorkerHandle:
    """Start the worker in a fresh process (spawned: its own OpenGL context, no inherited state)."""
    # The child imports mujoco before any of this module's code runs: choose headless EGL for it now.
    os.environ.setdefault("MUJOCO_GL", "egl")
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    process = context.Process(
        target=_worker_main,
        name="sb3-skip-clip-worker",
        daemon=True,
        args=(str(Path(store_path)), str(Path(clip_dir)), asdict(settings), stop, os.getpid(), poll_s),
    )
    process.start()
    return WorkerHandle(process, stop)
