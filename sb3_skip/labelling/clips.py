"""Clips: their ids, the cache of video files, and rendering them headless from simulator states.

A clip is an H.264 MP4 (yuv420p, ``+faststart``: every browser plays it) of a preference segment
(``pref-<query id>-left`` / ``-right``) or of a requested trajectory (``traj-<request id>``). The
client only ever names a clip by that id; :func:`parse_clip_id` accepts nothing else, and the file
name is built from the parsed number, the side and a digest of what the clip shows and how it is
rendered, so a store that was replaced (ids counted from 1 again) or other render settings never
serve a stale file. Files are written under a temporary name and renamed into place, so a clip
that exists is complete; a clip that cannot be rendered leaves a ``.error`` file with the reason.

Rendering follows :mod:`sb3_skip.zoo.evaluation`: MuJoCo offscreen with ``MUJOCO_GL=egl``, fast
settings (no multisampling, shadows or reflections), FrankaKitchen-v1's default camera; each frame
is the kitchen model posed at one stored ``qpos``. A preference segment is rendered from its atomic
observations (every env step; the 59-dim kitchen observation holds the full joint state, see
:func:`~sb3_skip.preferences.segments.kitchen_sim_state_from_obs`), else from its simulator states
at the skill boundaries; a trajectory from the dataset's per-step ``qpos``.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from sb3_skip.envs.kitchen import NQ, OBS_DIM
from sb3_skip.feedback.segment import Segment
from sb3_skip.preferences.segments import kitchen_sim_state_from_obs

#: Version of the rendering (part of every clip's digest: bump it when frames would look different).
RENDER_VERSION = 1
#: FrankaKitchen-v1's default camera (gymnasium_robotics.envs.franka_kitchen.franka_env).
KITCHEN_CAMERA = {"distance": 2.2, "azimuth": 70.0, "elevation": -35.0, "lookat": (-0.2, 0.5, 2.0)}
#: The two sides of a preference query: segment 0 is shown on the left, segment 1 on the right.
SIDES: tuple[str, str] = ("left", "right")

_CLIP_ID = re.compile(r"^(?:pref-([1-9][0-9]{0,17})-(left|right)|traj-([1-9][0-9]{0,17}))$")


@dataclass(frozen=True)
class ClipId:
    """A parsed clip id: ``kind`` ``pref`` (with ``side``) or ``traj``, and the query or request number."""

    kind: Literal["pref", "traj"]
    number: int
    side: str | None = None

    def __str__(self) -> str:
        return f"pref-{self.number}-{self.side}" if self.kind == "pref" else f"traj-{self.number}"


def parse_clip_id(text: str) -> ClipId:
    """The clip id in ``text``, or ValueError: only ``pref-<n>-left|right`` and ``traj-<n>`` exist."""
    match = _CLIP_ID.fullmatch(text) if isinstance(text, str) else None
    if match is None:
        raise ValueError("A clip id is pref-<query id>-left, pref-<query id>-right or traj-<request id>.")
    if match.group(1) is not None:
        return ClipId("pref", int(match.group(1)), match.group(2))
    return ClipId("traj", int(match.group(3)))


def preference_clip_ids(query_id: int) -> tuple[ClipId, ClipId]:
    """The left and right clips of a preference query."""
    return ClipId("pref", int(query_id), "left"), ClipId("pref", int(query_id), "right")


@dataclass(frozen=True)
class ClipSettings:
    """How clips are rendered.

    :param width: frame width in pixels (even)
    :param height: frame height in pixels (even)
    :param fps: frames per second of the video (the kitchen steps at 12.5 Hz)
    :param trajectory_stride: render every n-th state of a trajectory (a 2 plays it at twice real time)
    :param max_frames: frames per clip at most (longer state sequences are subsampled evenly)
    """

    width: int = 256
    height: int = 256
    fps: int = 12
    trajectory_stride: int = 2
    max_frames: int = 600

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not 16 <= value <= 1920 or value % 2:
                raise ValueError(f"The clip {name} must be an even number of pixels in [16, 1920], got {value}.")
        if not 1 <= self.fps <= 120:
            raise ValueError(f"The clip fps must be in [1, 120], got {self.fps}.")
        if self.trajectory_stride < 1 or self.max_frames < 2:
            raise ValueError("trajectory_stride must be >= 1 and max_frames >= 2.")

    def key(self) -> str:
        return f"v{RENDER_VERSION}-{self.width}x{self.height}-{self.fps}fps-s{self.trajectory_stride}-m{self.max_frames}"


def clip_digest(identity: str, settings: ClipSettings) -> str:
    """12 hex digits naming what a clip shows and how it is rendered."""
    return hashlib.sha256(f"{identity}\n{settings.key()}".encode()).hexdigest()[:12]


def preference_identity(run: str, pair_key: str, side: str) -> str:
    """What a preference clip shows: the run, the pair of segments and the side."""
    return f"pref\n{run}\n{pair_key}\n{side}"


def trajectory_identity(episode_id: str, dataset: str) -> str:
    """What a trajectory clip shows: the episode of a dataset."""
    return f"traj\n{dataset}\n{episode_id}"


class ClipCache:
    """The folder of rendered clips.

    :param folder: where the files live (created if missing)
    :param settings: the render settings (part of each file's name)
    """

    def __init__(self, folder: str | os.PathLike, settings: ClipSettings | None = None):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.settings = settings or ClipSettings()

    def path(self, clip: ClipId, identity: str) -> Path:
        """The video file of a clip (it may not exist yet): built from the parsed id only."""
        return self.folder / f"{clip}-{clip_digest(identity, self.settings)}.mp4"

    def error_path(self, clip: ClipId, identity: str) -> Path:
        """The file that records why a clip could not be rendered."""
        return self.path(clip, identity).with_suffix(".error")

    def ready(self, clip: ClipId, identity: str) -> bool:
        """Whether the clip's video exists (it is complete: files are renamed into place)."""
        return self.path(clip, identity).is_file()

    def failed(self, clip: ClipId, identity: str) -> str | None:
        """Why the clip could not be rendered, or None."""
        path = self.error_path(clip, identity)
        return path.read_text(encoding="utf-8") if path.is_file() else None

    def write(self, clip: ClipId, identity: str, frames: list[np.ndarray]) -> Path:
        """Encode frames into the clip's file atomically."""
        path = self.path(clip, identity)
        temporary = path.with_name(f".{path.stem}.{os.getpid()}.tmp.mp4")
        try:
            write_mp4(frames, temporary, self.settings.fps)
            os.replace(temporary, path)
        finally:
            temporary.unlink(missing_ok=True)
        return path

    def write_error(self, clip: ClipId, identity: str, message: str) -> None:
        path = self.error_path(clip, identity)
        temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        temporary.write_text(message, encoding="utf-8")
        os.replace(temporary, path)


def write_mp4(frames: list[np.ndarray], path: str | os.PathLike, fps: int) -> Path:
    """H.264 MP4 that browsers play: yuv420p, the index at the front (``+faststart``)."""
    import imageio.v2 as imageio

    if not frames:
        raise ValueError("A clip needs at least one frame.")
    path = Path(path)
    imageio.mimwrite(
        path,
        frames,
        format="FFMPEG",
        fps=fps,
        codec="libx264",
        pixelformat="yuv420p",
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=["-movflags", "+faststart", "-preset", "veryfast"],
    )
    return path


# -------------------------------------------------------------------------------------------- states


def segment_qpos(segment: Segment) -> np.ndarray:
    """The joint positions to render a segment from: every env step when it has atomic observations."""
    if segment.states is not None and np.asarray(segment.states).ndim == 2 and np.asarray(segment.states).shape[1] == OBS_DIM:
        return kitchen_sim_state_from_obs(np.asarray(segment.states, dtype=np.float64))[0]
    if segment.qpos is not None and np.asarray(segment.qpos).ndim == 2 and np.asarray(segment.qpos).shape[1] == NQ:
        return np.asarray(segment.qpos, dtype=np.float64)
    if segment.obs.shape[1] == OBS_DIM:
        return kitchen_sim_state_from_obs(segment.boundary_obs.astype(np.float64))[0]
    raise ValueError(f"Segment {segment.key} holds no kitchen states to render (observations of size {segment.obs.shape[1]}).")


def subsample(qpos: np.ndarray, stride: int, max_frames: int) -> np.ndarray:
    """Every ``stride``-th row (the last one always kept), then at most ``max_frames`` rows evenly."""
    qpos = np.asarray(qpos)
    keep = list(range(0, len(qpos), stride))
    if keep[-1] != len(qpos) - 1:
        keep.append(len(qpos) - 1)
    if len(keep) > max_frames:
        keep = [keep[i] for i in np.linspace(0, len(keep) - 1, max_frames).round().astype(int)]
    return qpos[keep]


def kitchen_model_path() -> Path:
    """The MuJoCo model of FrankaKitchen-v1 (kitchen and Franka arm)."""
    import gymnasium_robotics

    return Path(gymnasium_robotics.__file__).parent / "envs/assets/kitchen_franka/kitchen_assets/kitchen_env_model.xml"


def kitchen_camera():
    """A free MuJoCo camera placed as FrankaKitchen-v1's default view."""
    import mujoco

    camera = mujoco.MjvCamera()
    camera.distance = KITCHEN_CAMERA["distance"]
    camera.azimuth = KITCHEN_CAMERA["azimuth"]
    camera.elevation = KITCHEN_CAMERA["elevation"]
    camera.lookat[:] = KITCHEN_CAMERA["lookat"]
    return camera


class KitchenClipRenderer:
    """Renders kitchen frames from joint positions, offscreen with fast settings.

    Create and use it in one thread (its OpenGL context belongs to the thread that made it). Headless,
    ``MUJOCO_GL=egl`` must be set before mujoco is first imported (``sb3-skip`` and the worker
    process set it).

    :param width: frame width
    :param height: frame height
    """

    def __init__(self, width: int = 256, height: int = 256):
        import mujoco

        self._mujoco = mujoco
        model = mujoco.MjModel.from_xml_path(str(kitchen_model_path()))
        if model.nq != NQ:
            raise ValueError(f"The kitchen model has nq = {model.nq}, expected {NQ}.")
        # Before the offscreen context exists: no multisampling buffer, large enough.
        model.vis.quality.offsamples = 0
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self.model, self.data = model, mujoco.MjData(model)
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.camera = kitchen_camera()

    def frames(self, qpos: np.ndarray) -> list[np.ndarray]:
        """One RGB frame (H, W, 3) per row of ``qpos`` (N, 30)."""
        qpos = np.asarray(qpos, dtype=np.float64)
        if qpos.ndim != 2 or qpos.shape[1] != self.model.nq or not len(qpos):
            raise ValueError(f"Rendering needs qpos of shape (N, {self.model.nq}), got {qpos.shape}.")
        if not np.all(np.isfinite(qpos)):
            raise ValueError("The states to render hold NaN or infinite values.")
        out = []
        for row in qpos:
            self.data.qpos[:] = row
            self.data.qvel[:] = 0.0
            self._mujoco.mj_forward(self.model, self.data)
            self.renderer.update_scene(self.data, camera=self.camera)
            out.append(self.renderer.render().copy())
        return out

    def close(self) -> None:
        self.renderer.close()
