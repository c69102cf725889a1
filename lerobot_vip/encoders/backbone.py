"""The backbone interface f^b: a video clip -> a representation vector (paper III-D).

ViP's encoder is f_theta(.) = f^p_theta(f^b(.)). Every backbone (the compact 3D CNN trained here, VideoMAE
through ``transformers``) implements :class:`VideoBackbone`, so the encoder, the SupCon head, the
cosine-in-representation-space ablation and the DVD-style discriminator work the same on any of them.

Input contract: ``forward(clips)`` takes float clips in [0, 1] of shape (B, T, 3, S, S), already sampled and
resized by the encoder (T = the encoder's ``num_frames``, S = its ``image_size``); any backbone-specific
normalisation (mean/std) happens inside the backbone. It returns representations (B, R),
R = ``representation_dim``. Backbones pretrained for action classification also expose ``classify``.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import torch
from torch import nn

from lerobot_vip.encoders.base import make_type_registry

_BACKBONE_REGISTRY, register_backbone = make_type_registry("Backbone", "backbone_type")
register_backbone.__doc__ = (
    "Class decorator: make a backbone constructible from the ``backbone_type`` in an encoder config."
)


def available_backbone_types() -> list[str]:
    return sorted(_BACKBONE_REGISTRY)


@dataclasses.dataclass
class VideoBackboneConfig:
    """Fields every backbone has (all JSON-serialisable)."""

    num_classes: int = 0  # size of the action-classification head; 0 = no classifier
    class_names: list[str] = dataclasses.field(default_factory=list)  # label id -> class name, if known


class VideoBackbone(nn.Module, ABC):
    """f^b: float clips (B, T, 3, S, S) in [0, 1] -> representations (B, R)."""

    backbone_type: ClassVar[str] = ""
    config_class: ClassVar[type[VideoBackboneConfig]] = VideoBackboneConfig

    def __init__(self, config: VideoBackboneConfig):
        super().__init__()
        if not isinstance(config, self.config_class):
            raise TypeError(
                f"{type(self).__name__} expects a {self.config_class.__name__}, got {type(config).__name__}"
            )
        self.config = config

    @property
    @abstractmethod
    def representation_dim(self) -> int:
        """R, the size of f^b's output."""

    @property
    def required_num_frames(self) -> int | None:
        """The clip length the backbone needs, or None if any length >= 2 works."""
        return None

    @property
    def required_image_size(self) -> int | None:
        """The square frame size the backbone needs, or None if any size works."""
        return None

    @abstractmethod
    def forward(self, clips: torch.Tensor) -> torch.Tensor:
        """(B, T, 3, S, S) float in [0, 1] -> (B, R)."""

    def classify(self, representation: torch.Tensor) -> torch.Tensor:
        """(B, R) -> action-class logits (B, C). Only for backbones with a classifier (num_classes > 0)."""
        raise NotImplementedError(f"{type(self).__name__} has no classification head (num_classes = 0).")

    def config_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self.config)


def make_backbone(backbone_type: str, config: dict[str, Any] | None = None) -> VideoBackbone:
    """Build a registered backbone from its type and config dict (as stored in an encoder's config.json)."""
    # Importing the package registers every built-in backbone type.
    import lerobot_vip.encoders  # noqa: F401

    if backbone_type not in _BACKBONE_REGISTRY:
        raise ValueError(
            f"Unknown backbone type {backbone_type!r}; known types: {available_backbone_types()}."
        )
    cls = _BACKBONE_REGISTRY[backbone_type]
    config = dict(config or {})
    fields = {f.name for f in dataclasses.fields(cls.config_class)}
    unknown = set(config) - fields
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown backbone config fields {sorted(unknown)}.")
    return cls(cls.config_class(**config))
