"""LeRobot ``EnvConfig`` of the TableTop benchmark, registered as env type ``vip_tabletop``.

``lerobot-eval --policy.path=... --env.type=vip_tabletop --env.task=close_drawer --env.variant=3``
evaluates a policy on the paper's TableTop (Sec. IV-A). ``create_envs`` builds the vector env from
``TableTopEnv`` directly, so no ``gym_vip_tabletop`` package or Gymnasium registry entry is needed.

Env observation -> LeRobot key (``features_map``):
    pixels -> observation.image, agent_pos -> observation.state,
    environment_state -> observation.environment_state, action -> action.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_vip.envs.tabletop.tasks import ENV_STATE_DIM, TASKS

# Duplicated from the scene and env modules (checked equal by the tests) so that registering the
# config does not import MuJoCo.
_VARIANTS = (1, 2, 3, 4)
_OBS_TYPES = ("pixels_agent_pos", "state")
_IMAGE_SIZE_RANGE = (16, 512)
_IMAGE_ASPECT_RANGE = (1.0, 1.5)  # width / height the cameras serve


@EnvConfig.register_subclass("vip_tabletop")
@dataclass
class TableTopEnvConfig(EnvConfig):
    """The TableTop env for LeRobot.

    Args:
        task: one of ``TASKS`` (close_drawer, push_cup_forward, turn_faucet_right, open_drawer,
            push_cup_left, turn_faucet_left).
        variant: 1 original, 2 other colours, 3 other camera viewpoint, 4 other object arrangement.
        fps: control rate; 80 Hz is DVD's (5 physics steps of 2.5 ms). Informational: the env's rate
            is fixed by its physics.
        episode_length: steps per episode (DVD and the paper: 60).
        obs_type: ``pixels_agent_pos`` (features: image + end-effector state) or ``state`` (features:
            end-effector state + object state, no rendering). The env always also returns
            ``environment_state``, so any policy may be evaluated on either.
        observation_height: image height in pixels.
        observation_width: image width in pixels.
        terminate_on_success: end an episode at its first success (default: fixed 60 steps).
        success_at_end: report ``is_success`` on the last step only, as the episode's outcome, so that
            ``lerobot-eval``'s "any step succeeded" rule judges close_drawer on the final state as the
            paper does (default). Must be false with terminate_on_success.
    """

    task: str = "close_drawer"
    variant: int = 1
    fps: int = 80
    episode_length: int = 60
    obs_type: str = "pixels_agent_pos"
    observation_height: int = 96
    observation_width: int = 96
    terminate_on_success: bool = False
    success_at_end: bool = True
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(4,)),
        }
    )
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
            "pixels": OBS_IMAGE,
        }
    )

    def __post_init__(self):
        if self.task not in TASKS:
            raise ValueError(f"env.task={self.task!r} is not a TableTop task: use one of {sorted(TASKS)}.")
        if self.variant not in _VARIANTS:
            raise ValueError(
                f"env.variant={self.variant!r} is not a TableTop variant: use one of {list(_VARIANTS)} "
                "(1 original, 2 other colours, 3 other camera viewpoint, 4 other object arrangement)."
            )
        if self.obs_type not in _OBS_TYPES:
            raise ValueError(f"env.obs_type={self.obs_type!r}: use one of {_OBS_TYPES}.")
        lo, hi = _IMAGE_SIZE_RANGE
        for name in ("observation_height", "observation_width"):
            value = getattr(self, name)
            if not isinstance(value, int) or not lo <= value <= hi:
                raise ValueError(f"env.{name}={value!r}: use an integer in [{lo}, {hi}] (default 96).")
        a_lo, a_hi = _IMAGE_ASPECT_RANGE
        aspect = self.observation_width / self.observation_height
        if not a_lo <= aspect <= a_hi:
            raise ValueError(
                f"env.observation_width / env.observation_height = {aspect:.2f}: the TableTop cameras serve "
                f"{a_lo:g} to {a_hi:g} (square frames every object; up to DVD's 180x120). "
                "Use e.g. 96x96 or width 180, height 120."
            )
        if self.episode_length < 1:
            raise ValueError(f"env.episode_length={self.episode_length!r}: use a positive number of steps.")
        if self.obs_type == "pixels_agent_pos":
            self.features["pixels"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3)
            )
        else:
            self.features["environment_state"] = PolicyFeature(type=FeatureType.ENV, shape=(ENV_STATE_DIM,))

    @property
    def gym_kwargs(self) -> dict:
        return {
            "task": self.task,
            "variant": self.variant,
            "image_size": (self.observation_height, self.observation_width),
            "episode_length": self.episode_length,
            "obs_type": self.obs_type,
            "render_mode": "rgb_array",
            "terminate_on_success": self.terminate_on_success,
            "success_at_end": self.success_at_end,
        }

    def create_envs(
        self, n_envs: int, use_async_envs: bool = False
    ) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """``{"vip_tabletop": {0: VectorEnv}}`` of ``n_envs`` TableTop envs (Async for n_envs > 1 if asked)."""
        from gymnasium.vector import AutoresetMode

        from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

        make_one = partial(TableTopEnv, **self.gym_kwargs)
        if use_async_envs and n_envs > 1:
            vec = gym.vector.AsyncVectorEnv(
                [make_one] * n_envs, autoreset_mode=AutoresetMode.SAME_STEP, context="forkserver"
            )
        else:
            vec = gym.vector.SyncVectorEnv([make_one] * n_envs, autoreset_mode=AutoresetMode.SAME_STEP)
        return {self.type: {0: vec}}
