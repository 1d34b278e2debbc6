"""Forward kinematics of the kitchen scene: where the gripper and each subtask's handle are.

A scripted teacher that, like a person watching two clips, sees the arm reach for the next object
needs the gripper's distance to that object at each skill boundary. Segments carry the simulator's
joint positions (``Segment.qpos``), so the positions follow from the scene's MuJoCo model by forward
kinematics alone, without an env or a physics step.
"""

from __future__ import annotations

import functools
import os

import mujoco
import numpy as np

from sb3_skip.envs.kitchen import NQ, SUBTASKS

#: The site each subtask is done by: the handle or knob the experts grasp (sb3_skip/experts/recipes.py).
SUBTASK_SITES: dict[str, str] = {
    "microwave": "microhandle_site",
    "kettle": "kettle_site",
    "bottom burner": "knob2_site",
    "top burner": "knob4_site",
    "light switch": "light_site",
    "slide cabinet": "slide_site",
    "hinge cabinet": "hinge_site2",
}
#: The gripper's site, the point the experts' inverse kinematics steers (sb3_skip/experts/ik.py).
END_EFFECTOR_SITE = "end_effector"


@functools.lru_cache(maxsize=1)
def kitchen_model() -> mujoco.MjModel:
    """FrankaKitchen-v1's scene model, read once per process from gymnasium-robotics' assets."""
    import gymnasium_robotics

    path = os.path.join(
        os.path.dirname(gymnasium_robotics.__file__),
        "envs",
        "assets",
        "kitchen_franka",
        "kitchen_assets",
        "kitchen_env_model.xml",
    )
    return mujoco.MjModel.from_xml_path(path)


class KitchenKinematics:
    """Gripper-to-handle distances for simulator configurations (one :class:`mujoco.MjData` of its own)."""

    def __init__(self):
        self.model = kitchen_model()
        self.data = mujoco.MjData(self.model)
        self._gripper = self.model.site(END_EFFECTOR_SITE).id
        self._sites = {subtask: self.model.site(site).id for subtask, site in SUBTASK_SITES.items()}

    def handle_distances(self, qpos: np.ndarray, subtask: str) -> np.ndarray:
        """Distance (metres) from the gripper to ``subtask``'s handle at each configuration.

        :param qpos: simulator joint positions, ``(N, 30)``
        :param subtask: one of :data:`~sb3_skip.envs.kitchen.SUBTASKS`
        :return: ``(N,)`` distances
        """
        if subtask not in self._sites:
            raise ValueError(f"Unknown subtask {subtask!r}; valid subtasks are {list(SUBTASKS)}.")
        qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
        if qpos.shape[1] != NQ:
            raise ValueError(f"Forward kinematics needs the simulator's {NQ} joint positions per state, got {qpos.shape[1]}.")
        site = self._sites[subtask]
        distances = np.empty(len(qpos))
        for i, q in enumerate(qpos):
            self.data.qpos[:] = q
            mujoco.mj_kinematics(self.model, self.data)
            distances[i] = np.linalg.norm(self.data.site_xpos[site] - self.data.site_xpos[self._gripper])
        return distances
