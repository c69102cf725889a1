"""ViP's video encoder f_theta = f^p_theta(f^b(.)) as a registered :class:`VideoEncoder` (paper III-C, III-D).

One encoder class serves every similarity the retrieval step can use with cosine distance, chosen by
``head`` in its config:
- ``projection`` (ViP, ours): e = f^p_theta(f^b(x)), the SupCon-trained projection head; d = <e^h, e^r>.
- ``none`` (ablation "cosine distance in representation space"): e = f^b(x) / |f^b(x)|.
- ``class_probs`` (a lever, not in the paper): e = softmax(classifier(f^b(x))) / |.|; the cosine then ranks
  robot episodes by how much of their class mass sits on the prompt's class.
The DVD-style similarity uses a ``none`` encoder for features plus :mod:`lerobot_vip.similarity.dvd`.

Preprocessing (the same for every caller): ``num_frames`` frames sampled uniformly over the clip, first and
last included (:func:`sample_frame_indices`; clips shorter than ``num_frames`` but at least ``min_frames``
long repeat frames, shorter ones are rejected), each resized to ``image_size`` x ``image_size`` (the frame is
squashed, not cropped, so a wide robot camera keeps its whole workspace), scaled to [0, 1].
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from lerobot_vip.encoders.backbone import VideoBackbone, make_backbone
from lerobot_vip.encoders.base import VideoEncoder, VideoEncoderConfig, register_encoder, sample_and_resize
from lerobot_vip.encoders.projection import ProjectionHead

HEADS = ("projection", "none", "class_probs")


@dataclasses.dataclass
class ViPEncoderConfig(VideoEncoderConfig):
    """Args:
    backbone_type: a registered backbone (``conv3d``, ``videomae``).
    backbone: that backbone's config dict.
    head: ``projection`` | ``none`` | ``class_probs``, see the module docstring. For ``none`` the embedding
        dimension D is the backbone's R; for ``class_probs`` it is the number of classes.
    projection_hidden_dim: hidden width of f^p_theta.
    """

    num_frames: int = 16
    image_size: int = 64
    backbone_type: str = "conv3d"
    backbone: dict[str, Any] = dataclasses.field(default_factory=dict)
    head: str = "projection"
    projection_hidden_dim: int = 256

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.head not in HEADS:
            raise ValueError(f"ViPEncoderConfig.head must be one of {HEADS}, got {self.head!r}.")


@register_encoder("vip")
class ViPVideoEncoder(VideoEncoder):
    """f_theta: uint8 (T, H, W, 3) -> e (D,); batched: (B, num_frames, 3, S, S) in [0, 1] -> (B, D)."""

    config_class = ViPEncoderConfig

    def __init__(self, config: ViPEncoderConfig, backbone: VideoBackbone | None = None):
        super().__init__(config)
        self.backbone = (
            backbone if backbone is not None else make_backbone(config.backbone_type, config.backbone)
        )
        # Keep the stored config in step with the backbone actually used (e.g. one built by from_hf_pretrained).
        config.backbone_type = self.backbone.backbone_type
        config.backbone = self.backbone.config_dict()
        for name, need in (
            ("num_frames", self.backbone.required_num_frames),
            ("image_size", self.backbone.required_image_size),
        ):
            if need is not None and getattr(config, name) != need:
                raise ValueError(
                    f"ViPEncoderConfig.{name}={getattr(config, name)} but the {config.backbone_type} backbone needs {need}."
                )
        r = self.backbone.representation_dim
        if config.head == "projection":
            self.projection = ProjectionHead(r, config.embedding_dim, config.projection_hidden_dim)
        else:
            expected = r if config.head == "none" else self.backbone.config.num_classes
            if expected <= 0:
                raise ValueError("head='class_probs' needs a backbone with a classifier (num_classes > 0).")
            if config.embedding_dim != expected:
                raise ValueError(
                    f"head={config.head!r} gives {expected}-dimensional embeddings but embedding_dim="
                    f"{config.embedding_dim}; set embedding_dim={expected}."
                )
            self.projection = None

    @classmethod
    def from_backbone(
        cls, backbone: VideoBackbone, head: str = "projection", embedding_dim: int = 128, **kwargs: Any
    ):
        """An encoder around an existing backbone; D is derived for heads ``none`` and ``class_probs``."""
        if head == "none":
            embedding_dim = backbone.representation_dim
        elif head == "class_probs":
            embedding_dim = backbone.config.num_classes
        for name, need in (
            ("num_frames", backbone.required_num_frames),
            ("image_size", backbone.required_image_size),
        ):
            if need is not None:
                kwargs.setdefault(name, need)
        config = ViPEncoderConfig(
            embedding_dim=embedding_dim,
            head=head,
            backbone_type=backbone.backbone_type,
            backbone=backbone.config_dict(),
            **kwargs,
        )
        return cls(config, backbone=backbone)

    def with_head(self, head: str, embedding_dim: int = 128) -> ViPVideoEncoder:
        """A new encoder sharing this one's backbone (same weights, not copied) with another head."""
        kwargs = {
            f: getattr(self.config, f)
            for f in ("num_frames", "image_size", "min_frames", "projection_hidden_dim")
        }
        return type(self).from_backbone(self.backbone, head=head, embedding_dim=embedding_dim, **kwargs)

    def preprocess(self, frames: np.ndarray) -> torch.Tensor:
        return sample_and_resize(frames, self.config.num_frames, self.config.image_size)  # (T, 3, S, S)

    def represent(self, clips: torch.Tensor) -> torch.Tensor:
        """f^b: (B, T, 3, S, S) -> (B, R)."""
        return self.backbone(clips)

    def head_forward(self, representation: torch.Tensor) -> torch.Tensor:
        """Representation (B, R) -> embedding (B, D), unit norm."""
        if self.config.head == "projection":
            return self.projection(representation)
        if self.config.head == "none":
            return F.normalize(representation, dim=-1)
        return F.normalize(self.backbone.classify(representation).softmax(-1), dim=-1)

    def embed(self, clips: torch.Tensor) -> torch.Tensor:
        return self.head_forward(self.represent(clips))
