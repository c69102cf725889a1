"""The TableTop benchmark (paper Sec. IV-A, after DVD): scene, tasks, Gymnasium env and behaviours.

Importing this package registers the Gymnasium id ``lerobot_vip/TableTop-v0``
(``gym.make("lerobot_vip/TableTop-v0", task="close_drawer", variant=1)``). MuJoCo renders offscreen
with EGL unless ``MUJOCO_GL`` says otherwise (set before MuJoCo is first imported).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

from lerobot_vip.envs.tabletop.scene import CAMERA_NAME, VARIANTS, build_tabletop_xml, load_tabletop_model  # noqa: E402
from lerobot_vip.envs.tabletop.tasks import PAPER_TASKS, TASKS, achieved_tasks, task_success  # noqa: E402

GYM_ID = "lerobot_vip/TableTop-v0"

if GYM_ID not in gym.registry:
    gym.register(
        id=GYM_ID,
        entry_point="lerobot_vip.envs.tabletop.tabletop_env:TableTopEnv",
        max_episode_steps=None,  # the env truncates itself at episode_length
        disable_env_checker=True,
    )

__all__ = [
    "CAMERA_NAME",
    "GYM_ID",
    "PAPER_TASKS",
    "TASKS",
    "VARIANTS",
    "achieved_tasks",
    "build_tabletop_xml",
    "load_tabletop_model",
    "task_success",
]
