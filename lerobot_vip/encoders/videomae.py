"""VideoMAE through ``transformers`` as the backbone f^b, for users with GPUs (paper III-D).

The paper's backbone is an SSv2-pretrained action classifier; ``MCG-NJU/videomae-base-finetuned-ssv2`` is
the closest public one. :meth:`VideoMAEBackbone.from_hf_pretrained` takes that id (or any Hub id, or a
local directory in the ``transformers`` format) and copies its full ``transformers`` config into ours, so a
ViP encoder saved with ``save_pretrained`` is self-contained: loading it builds the architecture from the
stored config and reads the weights from ``model.safetensors``, with no call to the Hub.

Representation f^b(x): the mean of the last hidden states over all tokens followed by ``fc_norm``
(VideoMAE's ``use_mean_pooling`` classifiers), else the first token, i.e. exactly what the checkpoint's
own classifier reads. ``classify`` applies that classifier.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from lerobot_vip.encoders.backbone import VideoBackbone, VideoBackboneConfig, register_backbone

if TYPE_CHECKING:
    from transformers import VideoMAEConfig

DEFAULT_VIDEOMAE_ID = "MCG-NJU/videomae-base-finetuned-ssv2"
# ImageNet statistics, what the MCG-NJU checkpoints' preprocessor_config.json specify.
IMAGENET_MEAN = [0.485, 0.456, 0.406]
IMAGENET_STD = [0.229, 0.224, 0.225]


@dataclasses.dataclass
class VideoMAEBackboneConfig(VideoBackboneConfig):
    # transformers' VideoMAEConfig.to_dict(): the architecture, rebuilt without the Hub on load
    hf_config: dict[str, Any] = dataclasses.field(default_factory=dict)
    image_mean: list[float] = dataclasses.field(default_factory=lambda: list(IMAGENET_MEAN))
    image_std: list[float] = dataclasses.field(default_factory=lambda: list(IMAGENET_STD))
    source: str = ""  # the Hub id or directory the weights came from (provenance only)


def _require_transformers():
    try:
        import transformers
    except ImportError as err:  # pragma: no cover - transformers is a declared dependency
        raise ImportError(
            "The VideoMAE backbone needs `transformers`: pip install 'transformers>=5.4'."
        ) from err
    return transformers


@register_backbone("videomae")
class VideoMAEBackbone(VideoBackbone):
    """(B, T, 3, S, S) in [0, 1] -> (B, hidden_size), T = hf num_frames, S = hf image_size."""

    config_class = VideoMAEBackboneConfig

    def __init__(self, config: VideoMAEBackboneConfig):
        transformers = _require_transformers()
        hf_config = transformers.VideoMAEConfig.from_dict(dict(config.hf_config))
        if hf_config.num_labels != config.num_classes:
            config = dataclasses.replace(config, num_classes=hf_config.num_labels)
        super().__init__(config)
        self.hf_config = hf_config
        self.model = transformers.VideoMAEForVideoClassification(hf_config)
        self.register_buffer("mean", torch.tensor(config.image_mean).view(1, 1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(config.image_std).view(1, 1, 3, 1, 1), persistent=False)

    @classmethod
    def from_hf_config(cls, hf_config: VideoMAEConfig | dict[str, Any], **kwargs: Any) -> VideoMAEBackbone:
        """A randomly initialised VideoMAE (tests, or training from scratch)."""
        hf_dict = hf_config if isinstance(hf_config, dict) else hf_config.to_dict()
        return cls(VideoMAEBackboneConfig(hf_config=_jsonable(hf_dict), **kwargs))

    @classmethod
    def from_hf_pretrained(
        cls, model_id_or_path: str = DEFAULT_VIDEOMAE_ID, revision: str | None = None
    ) -> VideoMAEBackbone:
        """Weights and config from a Hub id or a local ``transformers`` directory (downloads when not cached)."""
        transformers = _require_transformers()
        pretrained = transformers.VideoMAEForVideoClassification.from_pretrained(
            model_id_or_path, revision=revision
        )
        mean, std = _preprocessor_stats(model_id_or_path, revision)
        names = [pretrained.config.id2label[i] for i in range(pretrained.config.num_labels)]
        backbone = cls(
            VideoMAEBackboneConfig(
                num_classes=pretrained.config.num_labels,
                class_names=names,
                hf_config=_jsonable(pretrained.config.to_dict()),
                image_mean=mean,
                image_std=std,
                source=str(model_id_or_path),
            )
        )
        backbone.model.load_state_dict(pretrained.state_dict())
        return backbone

    @property
    def representation_dim(self) -> int:
        return self.hf_config.hidden_size

    @property
    def required_num_frames(self) -> int:
        return self.hf_config.num_frames

    @property
    def required_image_size(self) -> int:
        return self.hf_config.image_size

    def forward(self, clips: torch.Tensor) -> torch.Tensor:
        pixel_values = (clips - self.mean) / self.std  # (B, T, 3, S, S), the layout VideoMAE expects
        hidden = self.model.videomae(pixel_values).last_hidden_state  # (B, tokens, hidden)
        if self.model.fc_norm is not None:
            return self.model.fc_norm(hidden.mean(1))
        return hidden[:, 0]

    def classify(self, representation: torch.Tensor) -> torch.Tensor:
        if self.config.num_classes <= 0:
            return super().classify(representation)
        return self.model.classifier(representation)


def _jsonable(hf_dict: dict[str, Any]) -> dict[str, Any]:
    """A transformers config dict that survives a JSON round trip (no dtypes, string label keys)."""
    return json.loads(json.dumps(hf_dict, default=str))


def _preprocessor_stats(model_id_or_path: str, revision: str | None) -> tuple[list[float], list[float]]:
    """image_mean/image_std from the checkpoint's preprocessor_config.json, ImageNet's if it has none."""
    path = Path(model_id_or_path) / "preprocessor_config.json"
    if not path.is_file():
        try:
            from huggingface_hub import hf_hub_download

            path = Path(hf_hub_download(model_id_or_path, "preprocessor_config.json", revision=revision))
        except Exception:  # noqa: BLE001 - optional file; fall back to the documented defaults
            return list(IMAGENET_MEAN), list(IMAGENET_STD)
    stats = json.loads(path.read_text())
    return list(stats.get("image_mean", IMAGENET_MEAN)), list(stats.get("image_std", IMAGENET_STD))
