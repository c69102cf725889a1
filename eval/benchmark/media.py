"""A human prompt beside the robot's rollout it produced, as a GIF (the report's "look, don't read" part)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

HEIGHT = 144  # both panels are scaled to this height (1.5x the 96 px camera)
FRAME_STEP = 2  # every other control step: half the file, still smooth at 5 fps


def _panel(frame: np.ndarray, caption: str) -> Image.Image:
    image = Image.fromarray(frame).convert("RGB")
    image = image.resize((round(image.width * HEIGHT / image.height), HEIGHT), Image.NEAREST)
    ImageDraw.Draw(image).text((4, 4), caption, fill=(255, 255, 0))
    return image


def prompt_beside_rollout(
    prompt_frames: np.ndarray, rollout_frames: np.ndarray, path: Path, prompt_caption: str, rollout_caption: str,
    fps: float = 5.0,
) -> Path:  # fmt: skip
    """GIF of the prompt (T_p, H, W, 3), resampled to the rollout's length, left of the rollout (T_r, H, W, 3)."""
    rollout_frames = rollout_frames[::FRAME_STEP]
    idx = np.linspace(0, len(prompt_frames) - 1, len(rollout_frames)).round().astype(int)
    frames = []
    for p, r in zip(prompt_frames[idx], rollout_frames, strict=True):
        left, right = _panel(p, prompt_caption), _panel(r, rollout_caption)
        canvas = Image.new("RGB", (left.width + right.width + 8, HEIGHT), "white")
        canvas.paste(left, (0, 0))
        canvas.paste(right, (left.width + 8, 0))
        frames.append(canvas.convert("P", palette=Image.ADAPTIVE))
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path
