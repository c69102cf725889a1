"""Labelled human clips in memory, preprocessed once by the encoder, for training and validation (III-D).

Training reads human videos through :func:`lerobot_vip.human_video_dataset.load_human_videos`; each item
carries uint8 frames (T, H, W, 3), a label id and a class name. :class:`HumanClips` stores them already
sampled and resized by the encoder's own ``preprocess`` (so training sees exactly what ``encode`` sees),
as uint8 (N, T, 3, S, S) to keep memory small (2000 clips of 16 x 64 x 64 take 400 MB as float32, 100 MB
as uint8).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from lerobot_vip.encoders.base import VideoEncoder, validate_frames


@dataclasses.dataclass
class HumanClips:
    clips: torch.Tensor  # (N, T, 3, S, S) uint8
    labels: np.ndarray  # (N,) int64 label ids
    class_names: dict[int, str]  # label id -> class name

    def __len__(self) -> int:
        return len(self.labels)

    def batch(self, index: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Clips at ``index`` as float (B, T, 3, S, S) in [0, 1]."""
        return self.clips[torch.as_tensor(index)].float() / 255.0

    def check_classes(self, name: str, min_classes: int = 2) -> None:
        found = np.unique(self.labels)
        if len(found) < min_classes:
            raise ValueError(
                f"{name}: found {len(found)} class(es) {[self.class_names.get(int(c), c) for c in found]}; "
                f"training a task similarity needs at least {min_classes} classes of human videos."
            )


def item_fields(item: Any) -> tuple[np.ndarray, int, str]:
    """(frames, label id, class name) from a human-video item (a mapping or an object with attributes)."""

    def get(*names: str) -> Any:
        for n in names:
            if isinstance(item, dict) and n in item:
                return item[n]
            if hasattr(item, n):
                return getattr(item, n)
        raise KeyError(f"human-video item has none of the fields {names}: {type(item).__name__}")

    frames = get("frames", "video")
    label = int(get("label", "label_id", "class_id"))
    try:
        name = str(get("class_name", "label_name", "template"))
    except KeyError:
        name = str(label)
    return np.asarray(frames), label, name


def preprocess_items(
    items: Iterable[Any], encoder: VideoEncoder, source: str = "human video", progress: bool = True
) -> HumanClips:
    """Human-video items -> HumanClips, validating and preprocessing each clip with ``encoder``."""
    clips, labels, names = [], [], {}
    for i, item in enumerate(tqdm(items, desc=f"preprocess {source}", disable=not progress, leave=False)):
        frames, label, name = item_fields(item)
        frames = validate_frames(frames, encoder.config.min_frames, f"{source} {i}")
        clip = encoder.preprocess(frames)  # (T, 3, S, S) float in [0, 1]
        clips.append((clip * 255.0).round().clamp(0, 255).to(torch.uint8))
        labels.append(label)
        names[label] = name
    if not clips:
        raise ValueError(f"{source}: no clips.")
    return HumanClips(torch.stack(clips), np.asarray(labels, dtype=np.int64), names)


def load_human_split(
    path_or_repo_id: str, split: str, encoder: VideoEncoder, progress: bool = True
) -> HumanClips:
    """One split of a human-video dataset, via lerobot_vip.human_video_dataset.load_human_videos."""
    from lerobot_vip.human_video_dataset import load_human_videos

    return preprocess_items(
        load_human_videos(path_or_repo_id, split=split), encoder, f"{split} clip", progress
    )


def merge_clips(base: HumanClips, extra: HumanClips) -> HumanClips:
    """``base`` + ``extra``, with ``extra``'s labels mapped onto ``base``'s ids by class name.

    Two splits of one dataset may number their classes differently (a split holding fewer classes);
    the class name is the shared key. A class unknown to ``base`` raises.
    """
    id_of = {name: label for label, name in base.class_names.items()}
    unknown = sorted({name for name in extra.class_names.values() if name not in id_of})
    if unknown:
        raise ValueError(f"classes {unknown} are not in the base split ({sorted(id_of)}).")
    labels = np.array([id_of[extra.class_names[int(label)]] for label in extra.labels], dtype=np.int64)
    return HumanClips(
        torch.cat([base.clips, extra.clips]), np.concatenate([base.labels, labels]), base.class_names
    )
