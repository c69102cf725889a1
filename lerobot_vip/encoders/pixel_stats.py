"""A training-free encoder: a fixed random projection of coarse pixel and motion statistics.

It needs no data and no training, so it serves tests, smoke runs and the "no learned similarity"
lower bound of the benchmark. It is deterministic: the projection comes from ``seed``.

Features, for a clip resized to (num_frames, 3, s, s) with s = ``grid_size``:
- the mean frame                (3 * s * s)
- the mean absolute frame delta (3 * s * s)  -- where things move
- last frame minus first frame  (3 * s * s)  -- what changed
concatenated, projected to D = ``embedding_dim`` by a seeded Gaussian matrix, then L2-normalised.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
import torch.nn.functional as F

from lerobot_vip.encoders.base import VideoEncoder, VideoEncoderConfig, register_encoder, sample_and_resize


@dataclasses.dataclass
class PixelStatsEncoderConfig(VideoEncoderConfig):
    num_frames: int = 8
    image_size: int = 32
    grid_size: int = 8  # s: statistics are pooled on an s x s grid
    seed: int = 0  # seed of the fixed projection


@register_encoder("pixel_stats")
class PixelStatsEncoder(VideoEncoder):
    config_class = PixelStatsEncoderConfig

    def __init__(self, config: PixelStatsEncoderConfig):
        super().__init__(config)
        in_dim = 3 * 3 * config.grid_size**2
        generator = torch.Generator().manual_seed(config.seed)
        # Saved with the encoder so a checkpoint does not depend on torch's RNG staying the same.
        self.register_buffer(
            "projection", torch.randn(in_dim, config.embedding_dim, generator=generator) / in_dim**0.5
        )

    def preprocess(self, frames: np.ndarray) -> torch.Tensor:
        return sample_and_resize(frames, self.config.num_frames, self.config.image_size)  # (T, 3, S, S)

    def embed(self, clips: torch.Tensor) -> torch.Tensor:
        # clips: (B, T, 3, S, S)
        b, t = clips.shape[:2]
        grid = F.adaptive_avg_pool2d(clips.flatten(0, 1), self.config.grid_size).reshape(
            b, t, -1
        )  # (B, T, 3*s*s)
        mean = grid.mean(1)
        motion = (grid[:, 1:] - grid[:, :-1]).abs().mean(1) if t > 1 else torch.zeros_like(mean)
        change = grid[:, -1] - grid[:, 0]
        features = torch.cat([mean - 0.5, 4.0 * motion, 2.0 * change], dim=1)  # (B, 9*s*s)
        return F.normalize(features @ self.projection, dim=-1)  # (B, D)
