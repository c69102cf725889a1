"""The embedded default backbone f^b: a compact 3D CNN pretrained here for human action classification.

The paper starts from an SSv2-pretrained classifier (III-D); this project trains its own, small enough
to train in minutes on a CPU (``lerobot_vip.encoders.train_encoder``). Input streams, stacked as channels
for every frame t = 1..T-1 of a clip x (T, 3, S, S) in [0, 1]:
- ``rgb``:    x_t                     what the scene looks like
- ``diff``:   x_t - x_{t-1}           what moves (hand, arm, object)
- ``change``: x_t - x_0               what has changed since the start (the task's state change)
- ``persist``: x_s - x_0 for the s in t-3..t (per pixel) whose change is smallest: what has changed since the start
  and stayed changed over the last 4 frames. A hand or arm moving through a pixel leaves it within a few
  frames, a moved object does not, so the manipulator mostly drops out of it while the object's change stays,
  in human and robot videos alike, with no mask (the agent-agnostic variant needs segmentation masks)

Architecture: ``len(widths)`` blocks of Conv3d(3x3x3) + BatchNorm + ReLU, each halving space, the later ones
also halving time; then pooling over space (mean) and time (``temporal_pool``: mean, max -- the short
window where an object changes -- or both concatenated), giving the representation (B, R).
A linear classifier on the representation gives the pretraining logits.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from lerobot_vip.encoders.backbone import VideoBackbone, VideoBackboneConfig, register_backbone

INPUT_STREAMS = ("rgb", "diff", "change", "persist")
PERSIST_WINDOW = 4  # frames a change must hold to count in ``persist``
TEMPORAL_POOLS = ("mean", "max", "meanmax")


@dataclasses.dataclass
class Conv3dBackboneConfig(VideoBackboneConfig):
    inputs: list[str] = dataclasses.field(default_factory=lambda: ["rgb", "diff"])  # streams, see module doc
    widths: list[int] = dataclasses.field(default_factory=lambda: [16, 32, 64, 128])  # channels per block
    temporal_stride_from: int = 1  # blocks from this index on also halve time (block 0 keeps every frame)
    temporal_pool: str = "meanmax"
    dropout: float = 0.2  # before the classifier

    def __post_init__(self) -> None:
        self.inputs = list(self.inputs)
        self.widths = [int(w) for w in self.widths]
        bad = [s for s in self.inputs if s not in INPUT_STREAMS]
        if not self.inputs or bad:
            raise ValueError(
                f"Conv3dBackboneConfig.inputs must be a non-empty subset of {INPUT_STREAMS}, got {self.inputs}."
            )
        if not self.widths or min(self.widths) <= 0:
            raise ValueError(
                f"Conv3dBackboneConfig.widths must be positive channel counts, got {self.widths}."
            )
        if self.temporal_pool not in TEMPORAL_POOLS:
            raise ValueError(
                f"Conv3dBackboneConfig.temporal_pool must be one of {TEMPORAL_POOLS}, got {self.temporal_pool!r}."
            )
        if self.num_classes < 0:
            raise ValueError(f"Conv3dBackboneConfig.num_classes must be >= 0, got {self.num_classes}.")


def persistent_change(clips: torch.Tensor, window: int = PERSIST_WINDOW) -> torch.Tensor:
    """(B, T, 3, S, S) -> (B, T-1, 3, S, S): for each frame t >= 1 and pixel, the change x_s - x_0 of the frame s
    in max(1, t-window+1)..t whose change is smallest (L1 over the colour channels)."""
    change = clips[:, 1:] - clips[:, :1]  # (B, T-1, 3, S, S)
    steps = change.shape[1]
    index = torch.arange(steps, device=clips.device)
    candidates = torch.stack(
        [change[:, (index - o).clamp(min=0)] for o in range(window)], dim=1
    )  # (B, W, T-1, 3, S, S)
    best = candidates.abs().sum(dim=3, keepdim=True).argmin(dim=1, keepdim=True)  # (B, 1, T-1, 1, S, S)
    return candidates.gather(1, best.expand(-1, -1, -1, 3, -1, -1)).squeeze(1)


@register_backbone("conv3d")
class Conv3dBackbone(VideoBackbone):
    """Compact 3D CNN: (B, T, 3, S, S) -> (B, R), R = widths[-1] (x2 for ``meanmax`` pooling)."""

    config_class = Conv3dBackboneConfig

    def __init__(self, config: Conv3dBackboneConfig):
        super().__init__(config)
        layers: list[nn.Module] = []
        in_ch = 3 * len(config.inputs)
        for i, width in enumerate(config.widths):
            stride = (2 if i >= config.temporal_stride_from else 1, 2, 2)
            layers += [
                nn.Conv3d(in_ch, width, kernel_size=3, stride=stride, padding=1, bias=False),
                nn.BatchNorm3d(width),
                nn.ReLU(inplace=True),
            ]
            in_ch = width
        self.features = nn.Sequential(*layers)
        self.dropout = nn.Dropout(config.dropout)
        self.classifier = (
            nn.Linear(self.representation_dim, config.num_classes) if config.num_classes > 0 else None
        )

    @property
    def representation_dim(self) -> int:
        return self.config.widths[-1] * (2 if self.config.temporal_pool == "meanmax" else 1)

    def streams(self, clips: torch.Tensor) -> torch.Tensor:
        """(B, T, 3, S, S) in [0, 1] -> network input (B, C, T-1, S, S), C = 3 * len(inputs)."""
        parts = []
        for name in self.config.inputs:
            if name == "rgb":
                parts.append(clips[:, 1:] - 0.5)
            elif name == "diff":
                parts.append(4.0 * (clips[:, 1:] - clips[:, :-1]))  # x4: frame deltas are small
            elif name == "change":
                parts.append(2.0 * (clips[:, 1:] - clips[:, :1]))
            else:
                parts.append(2.0 * persistent_change(clips))
        return torch.cat(parts, dim=2).transpose(1, 2)  # (B, C, T-1, S, S)

    def forward(self, clips: torch.Tensor) -> torch.Tensor:
        if clips.ndim != 5 or clips.shape[2] != 3 or clips.shape[1] < 2:
            raise ValueError(f"Conv3dBackbone expects clips (B, T>=2, 3, S, S), got {tuple(clips.shape)}.")
        h = self.features(self.streams(clips))  # (B, W, T', S', S')
        h = h.mean(dim=(3, 4))  # (B, W, T')
        if self.config.temporal_pool == "mean":
            return h.mean(2)
        if self.config.temporal_pool == "max":
            return h.amax(2)
        return torch.cat([h.mean(2), h.amax(2)], dim=1)  # (B, 2W)

    def classify(self, representation: torch.Tensor) -> torch.Tensor:
        if self.classifier is None:
            return super().classify(representation)
        return self.classifier(self.dropout(representation))  # (B, C)
