"""lerobot-vip: ViP (video-conditioned policy learning, Chane-Sane et al., ICRA 2023) for LeRobot.

Importing this package registers, with LeRobot:
- the policy type ``vip`` (:class:`ViPConfig`, :class:`ViPPolicy`, ``make_vip_pre_post_processors``),
- the processor step ``vip_prompt_retrieval``,
- the env type ``vip_tabletop`` (:class:`lerobot_vip.envs.TableTopEnvConfig`) and the Gymnasium id
  ``lerobot_vip/TableTop-v0``.
"""

import os

# MuJoCo picks its GL backend at first import: offscreen EGL unless the user chose another.
os.environ.setdefault("MUJOCO_GL", "egl")

import lerobot_vip.envs  # noqa: E402,F401  (registers vip_tabletop)
from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig  # noqa: E402
from lerobot_vip.processor_vip import ViPPromptRetrievalStep, make_vip_pre_post_processors  # noqa: E402

__all__ = ["OBS_VIDEO_EMBEDDING", "ViPConfig", "ViPPromptRetrievalStep", "make_vip_pre_post_processors"]
