"""Roll out a saved LeRobot policy (ViP, ACT, Diffusion, ...) in the TableTop env through LeRobot's own loop.

One checkpoint is loaded once (policy, its saved pre/post-processors) and evaluated on many (task, variant,
seeds) cells with ``lerobot.scripts.lerobot_eval.eval_policy``, the function ``lerobot-eval`` calls, so a
number here is what ``lerobot-eval --policy.path=... --env.type=vip_tabletop`` prints for the same seeds
(episode i of a cell resets the env with ``seed + i``).

For a ViP checkpoint the conditioning is set per cell: :class:`FixedConditioningStep` is inserted before
the retrieval step and writes what the cell hands the policy (a prompt's translation, computed by that
step's own ``translate_video``, or the oracle's chosen library rows through ``conditioning_for_rows``); the
retrieval step then passes it through, exactly as after a retrieval inside ``lerobot-eval``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import ProcessorStep


@dataclass
class FixedConditioningStep(ProcessorStep):
    """Writes one fixed conditioning into every observation of the batch, before ViP's retrieval step (which
    then passes it through) and normalisation (which treats it like a training embedding): e^r (D,) and, for
    the key/value design, the value (V,). In-memory only: it is inserted into a loaded pipeline for an
    evaluation and never saved with a checkpoint."""

    conditioning: dict[str, torch.Tensor] | None = None

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        if not self.conditioning:
            raise ValueError(
                "FixedConditioningStep.conditioning is not set: assign {observation key: (D,) vector} first."
            )
        observation = dict(transition[TransitionKey.OBSERVATION])
        # the batch size from any batched tensor (states (B, S), images (B, C, H, W)); they are batched here
        state = next(v for v in observation.values() if isinstance(v, torch.Tensor) and v.ndim >= 2)
        for key, vector in self.conditioning.items():
            observation[key] = vector.to(state.device).expand(state.shape[0], -1).clone()
        return {**transition, TransitionKey.OBSERVATION: observation}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


class SavedPolicy:
    """A saved policy folder (``.../checkpoints/last/pretrained_model``) loaded once for many rollouts.

    Attributes:
        config: the checkpoint's PreTrainedConfig (``config.type`` is "vip", "act", "diffusion", ...).
        retrieval: ViP's ``ViPPromptRetrievalStep`` (its library, encoder and settings), None for other types.
    """

    def __init__(self, checkpoint: str | Path, config_overrides: dict[str, Any] | None = None):
        from lerobot.configs import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        from lerobot_vip.processor_vip import ViPPromptRetrievalStep

        checkpoint = Path(checkpoint)
        if not (checkpoint / "config.json").is_file():
            raise FileNotFoundError(
                f"'{checkpoint}' is not a saved policy folder (no config.json): pass "
                "<train output>/checkpoints/last/pretrained_model."
            )
        self.checkpoint = checkpoint
        config = PreTrainedConfig.from_pretrained(checkpoint)
        config.pretrained_path = checkpoint
        config.device = "cpu"
        for name, value in (
            config_overrides or {}
        ).items():  # reach the saved preprocessor like CLI overrides
            setattr(config, name, value)
        self.config = config
        self.policy = get_policy_class(config.type).from_pretrained(checkpoint, config=config)
        self.pre, self.post = make_pre_post_processors(config, pretrained_path=str(checkpoint))
        self.retrieval = None
        self.fixed = None
        for i, step in enumerate(self.pre.steps):
            if isinstance(step, ViPPromptRetrievalStep):
                self.retrieval, self.fixed = step, FixedConditioningStep()
                self.pre.steps.insert(i, self.fixed)
                break
        self._envs: dict[tuple[str, int], tuple] = {}

    def image_size(self) -> tuple[int, int]:
        feature = self.config.input_features.get("observation.image")
        return (feature.shape[1], feature.shape[2]) if feature is not None else (96, 96)

    def _env(self, task: str, variant: int):
        from lerobot.envs.factory import make_env, make_env_config, make_env_pre_post_processors

        if (task, variant) not in self._envs:
            height, width = self.image_size()
            env_cfg = make_env_config(
                "vip_tabletop", task=task, variant=variant, observation_height=height, observation_width=width
            )
            env = make_env(env_cfg, n_envs=1)["vip_tabletop"][0]
            env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=self.config)
            self._envs[(task, variant)] = (env, env_pre, env_post)
        return self._envs[(task, variant)]

    def rollout(
        self,
        task: str,
        variant: int,
        episodes: int,
        seed: int,
        conditioning: dict[str, torch.Tensor] | None = None,
        videos_dir: Path | None = None,
    ) -> dict[str, Any]:
        """Episodes ``seed .. seed + episodes - 1``: {"successes": [bool], "seconds": wall time, "video_paths"}.

        ``conditioning`` is what a ViP policy is handed for the whole cell (required for ViP, refused for
        other policy types, which take no prompt); with ``videos_dir`` the first episode is also saved as an
        MP4 of the env's render there (LeRobot's own episode video)."""
        from lerobot.scripts.lerobot_eval import eval_policy

        if self.retrieval is not None:
            if conditioning is None:
                raise ValueError(
                    f"'{self.checkpoint}' is a ViP policy: pass its conditioning (a prompt's translation or "
                    "library rows, see SavedPolicy.retrieval)."
                )
            self.fixed.conditioning = conditioning
        elif conditioning is not None:
            raise ValueError(
                f"'{self.checkpoint}' is a {self.config.type} policy, which takes no conditioning."
            )
        env, env_pre, env_post = self._env(task, variant)
        start = time.perf_counter()
        info = eval_policy(
            env, self.policy, env_pre, env_post, self.pre, self.post, n_episodes=episodes, start_seed=seed,
            max_episodes_rendered=1 if videos_dir else 0, videos_dir=videos_dir,
        )  # fmt: skip
        return {
            "successes": [bool(e["success"]) for e in info["per_episode"]],
            "seconds": time.perf_counter() - start,
            "video_paths": info.get("video_paths", []),
        }

    def close(self) -> None:
        for env, _, _ in self._envs.values():
            env.close()
        self._envs.clear()
