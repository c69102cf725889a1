"""lerobot-vip: ViP (video-conditioned policy learning, Chane-Sane et al., ICRA 2023) for LeRobot.

Importing this package registers, with LeRobot:
- the policy type ``vip`` (:class:`ViPConfig`, :class:`ViPPolicy`, ``make_vip_pre_post_processors``),
- the processor step ``vip_prompt_retrieval``,
- the env type ``vip_tabletop`` (when the TableTop env is present).
"""

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig
from lerobot_vip.processor_vip import ViPPromptRetrievalStep, make_vip_pre_post_processors

__all__ = ["OBS_VIDEO_EMBEDDING", "ViPConfig", "ViPPromptRetrievalStep", "make_vip_pre_post_processors"]
