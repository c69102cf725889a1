"""The action ``ViPConfig.hold_after_plan`` commands once the policy's plan is over: zero motion.

The policy acts in LeRobot's normalised action space (the postprocessor's unnormaliser maps it back), so "move 0"
is the normalised value of 0 under the action's normalisation mode: (0 - mean) / std for MEAN_STD, 2 (0 - min) /
(max - min) - 1 for MIN_MAX (TableTop's default; its min and max are not symmetric, so it is not 0). The statistics
come from the training dataset when the policy is made for training, and from the checkpoint's saved
postprocessor (``policy_postprocessor.json`` and its unnormaliser's state file) when it is loaded, so that
``lerobot-eval --policy.path=CKPT --policy.hold_after_plan=true`` works on checkpoints trained before the option.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from lerobot.configs.types import NormalizationMode
from lerobot.utils.constants import ACTION

POSTPROCESSOR_CONFIG = "policy_postprocessor.json"  # LeRobot's name for a saved postprocessor pipeline
UNNORMALIZER = "unnormalizer_processor"  # the registry name of LeRobot's UnnormalizerProcessorStep
EPS = 1e-8  # LeRobot's normaliser's epsilon (NormalizerProcessorStep.eps)


def normalised_zero_action(stats: dict, mode: NormalizationMode) -> torch.Tensor:
    """The normalised value (A,) of the action 0, from the action's statistics ({"mean", "std", "min", "max"}:
    arrays (A,)) under ``mode``, as LeRobot's normaliser computes it."""
    get = lambda name: torch.as_tensor(np.asarray(stats[name]), dtype=torch.float32).reshape(-1)  # noqa: E731
    if mode == NormalizationMode.IDENTITY:
        return torch.zeros_like(get("mean") if "mean" in stats else get("min"))
    if mode == NormalizationMode.MEAN_STD:
        return -get("mean") / (get("std") + EPS)
    if mode == NormalizationMode.MIN_MAX:
        low, high = get("min"), get("max")
        span = torch.where(high - low == 0, torch.tensor(EPS), high - low)
        return 2 * (0 - low) / span - 1
    raise ValueError(
        f"ViPConfig.hold_after_plan reads zero motion through the action's normalisation; mode {mode} is not "
        "supported: use MEAN_STD, MIN_MAX or IDENTITY for ACTION in --policy.normalization_mapping."
    )


def saved_action_statistics(
    pretrained_path: str | Path, revision: str | None = None
) -> dict[str, np.ndarray]:
    """The action statistics a checkpoint's saved postprocessor unnormalises with ({"min": (A,), ...}): a local
    ``pretrained_model`` folder or a Hub model id."""
    from safetensors.numpy import load_file

    folder = Path(pretrained_path)
    if not folder.is_dir():
        from huggingface_hub import snapshot_download

        folder = Path(
            snapshot_download(
                str(pretrained_path), revision=revision, allow_patterns=["policy_postprocessor*"]
            )
        )
    config_path = folder / POSTPROCESSOR_CONFIG
    if not config_path.is_file():
        raise FileNotFoundError(
            f"ViPConfig.hold_after_plan needs the action statistics of '{pretrained_path}', which has no "
            f"{POSTPROCESSOR_CONFIG}: load a checkpoint saved by lerobot-train (its pretrained_model folder)."
        )
    steps = json.loads(config_path.read_text())["steps"]
    state_file = next((s.get("state_file") for s in steps if s.get("registry_name") == UNNORMALIZER), None)
    if not state_file:
        raise KeyError(f"{config_path} has no '{UNNORMALIZER}' step with a state file: no action statistics.")
    prefix = f"{ACTION}."
    state = load_file(str(folder / state_file))
    return {key.removeprefix(prefix): value for key, value in state.items() if key.startswith(prefix)}
