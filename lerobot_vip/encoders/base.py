"""The video-encoder interface f_theta shared by every caller (paper III-C, III-D).

Every component that turns a video into an embedding -- the dataset builder that embeds robot
episodes (e^r_i = f_theta(x^r_i)), the prompt-video retrieval step (e^h = f_theta(x^h)) and the
benchmark -- goes through :class:`VideoEncoder`, so the same video always gives the same embedding.
Frame sampling, resizing and normalisation belong to the encoder, never to the caller.

Contract: ``encode(frames)`` takes uint8 frames of shape (T, H, W, 3) and returns a float32 numpy
embedding of shape (D,), D = ``embedding_dim``. Encoders are saved as a directory holding
``config.json`` (with ``encoder_type`` and ``embedding_dim``) and ``model.safetensors``, loadable by
local path or Hugging Face Hub id with :func:`load_video_encoder`.
"""

from __future__ import annotations

import dataclasses
import json
import os
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from torch import nn

CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"


def make_type_registry(kind: str, attribute: str):
    """(registry dict, class decorator): ``@register("name")`` stores the class under ``name`` and sets
    ``cls.<attribute> = name``, so a saved config's type string finds its class again."""
    registry: dict[str, type] = {}

    def register(type_name: str):
        def wrap(cls: type) -> type:
            if type_name in registry and registry[type_name] is not cls:
                raise ValueError(f"{kind} type '{type_name}' is already registered by {registry[type_name]}")
            setattr(cls, attribute, type_name)
            registry[type_name] = cls
            return cls

        return wrap

    return registry, register


class VideoInputError(ValueError):
    """A prompt or episode video does not match what the encoder accepts."""


_ENCODER_REGISTRY, register_encoder = make_type_registry("Encoder", "encoder_type")
register_encoder.__doc__ = (
    "Class decorator: make an encoder loadable by the ``encoder_type`` stored in its config.json."
)


def available_encoder_types() -> list[str]:
    return sorted(_ENCODER_REGISTRY)


def validate_frames(frames: np.ndarray | torch.Tensor, min_frames: int, source: str = "video") -> np.ndarray:
    """Check that ``frames`` is uint8 (T, H, W, 3) with T >= min_frames; return it as a numpy array.

    Raises VideoInputError naming ``source`` and the fix for grayscale/RGBA frames, a wrong dtype,
    a wrong rank or a clip that is too short.
    """
    if isinstance(frames, torch.Tensor):
        frames = frames.detach().cpu().numpy()
    if not isinstance(frames, np.ndarray):
        raise VideoInputError(f"{source}: expected a numpy array of frames, got {type(frames).__name__}.")
    if frames.ndim == 3:
        raise VideoInputError(
            f"{source}: frames have shape {frames.shape}, which looks grayscale (T, H, W); "
            "convert to RGB (T, H, W, 3), e.g. np.repeat(frames[..., None], 3, axis=-1)."
        )
    if frames.ndim != 4:
        raise VideoInputError(f"{source}: expected frames of shape (T, H, W, 3), got shape {frames.shape}.")
    if frames.shape[-1] != 3:
        hint = "drop the alpha channel (frames[..., :3])" if frames.shape[-1] == 4 else "convert to RGB"
        raise VideoInputError(
            f"{source}: expected 3 colour channels (T, H, W, 3), got {frames.shape[-1]} "
            f"(shape {frames.shape}); {hint}."
        )
    if frames.dtype != np.uint8:
        raise VideoInputError(
            f"{source}: expected uint8 frames in [0, 255], got dtype {frames.dtype}; "
            "convert with (frames * 255).clip(0, 255).astype(np.uint8) if they are floats in [0, 1]."
        )
    if frames.shape[0] < min_frames:
        raise VideoInputError(
            f"{source}: the clip has {frames.shape[0]} frame(s) but the encoder needs at least {min_frames}; "
            "record a longer video."
        )
    return frames


def sample_frame_indices(num_available: int, num_frames: int) -> np.ndarray:
    """Indices of ``num_frames`` frames spread uniformly over a clip of ``num_available`` frames.

    The first and last frames are always included (the state change between them is what tasks are
    about). A clip shorter than ``num_frames`` repeats frames (nearest-index sampling) rather than
    failing; encoders reject clips below their ``min_frames``.
    """
    return np.round(np.linspace(0, num_available - 1, num_frames)).astype(np.int64)


def sample_and_resize(frames: np.ndarray, num_frames: int, image_size: int) -> torch.Tensor:
    """uint8 (T, H, W, 3) -> float (num_frames, 3, S, S) in [0, 1]: uniform frame sampling, then a
    bilinear, antialiased resize to S = image_size (skipped when the frames already have that size)."""
    import torch.nn.functional as F

    idx = sample_frame_indices(len(frames), num_frames)
    clip = (
        torch.from_numpy(np.ascontiguousarray(frames[idx])).permute(0, 3, 1, 2).float() / 255.0
    )  # (T, 3, H, W)
    if clip.shape[-2:] != (image_size, image_size):
        clip = F.interpolate(
            clip, size=(image_size, image_size), mode="bilinear", align_corners=False, antialias=True
        )
    return clip


@dataclasses.dataclass
class VideoEncoderConfig:
    """Fields every encoder has. Subclasses add their own (all JSON-serialisable)."""

    embedding_dim: int = 128  # D: size of the embedding e
    num_frames: int = 16  # frames sampled per clip
    image_size: int = 64  # frames are resized to (image_size, image_size)
    min_frames: int = 2  # shorter clips are rejected

    def __post_init__(self) -> None:
        for name in ("embedding_dim", "num_frames", "image_size", "min_frames"):
            value = getattr(self, name)
            if not isinstance(value, int) or value <= 0:
                raise ValueError(f"{type(self).__name__}.{name} must be a positive integer, got {value!r}.")


class VideoEncoder(nn.Module, ABC):
    """f_theta: uint8 video (T, H, W, 3) -> embedding e (D,).

    Subclasses implement :meth:`preprocess` (frames -> model input tensor) and :meth:`embed`
    (batched model input -> (B, D) embeddings). ``encode``/``encode_batch`` add validation, batching
    and ``torch.no_grad``.
    """

    encoder_type: ClassVar[str] = ""
    config_class: ClassVar[type[VideoEncoderConfig]] = VideoEncoderConfig

    def __init__(self, config: VideoEncoderConfig):
        super().__init__()
        if not isinstance(config, self.config_class):
            raise TypeError(
                f"{type(self).__name__} expects a {self.config_class.__name__}, got {type(config).__name__}"
            )
        self.config = config

    @property
    def embedding_dim(self) -> int:
        return self.config.embedding_dim

    @abstractmethod
    def preprocess(self, frames: np.ndarray) -> torch.Tensor:
        """Validated uint8 frames (T, H, W, 3) -> one model input tensor (no batch axis)."""

    @abstractmethod
    def embed(self, clips: torch.Tensor) -> torch.Tensor:
        """Batched model inputs (B, ...) -> embeddings (B, D). Differentiable (used in training)."""

    def encode(self, frames: np.ndarray | torch.Tensor, source: str = "video") -> np.ndarray:
        """One clip (T, H, W, 3) uint8 -> embedding (D,) float32."""
        return self.encode_batch([frames], sources=[source])[0]

    @torch.no_grad()
    def encode_batch(
        self, clips: list[np.ndarray], sources: list[str] | None = None, batch_size: int = 32
    ) -> np.ndarray:
        """N clips of uint8 frames (T_i, H_i, W_i, 3) -> embeddings (N, D) float32."""
        sources = sources or [f"clip {i}" for i in range(len(clips))]
        was_training = self.training
        self.eval()
        device = next(self.parameters(), torch.empty(0)).device
        out = []
        for start in range(0, len(clips), batch_size):
            chunk = [
                self.preprocess(validate_frames(c, self.config.min_frames, s))
                for c, s in zip(
                    clips[start : start + batch_size], sources[start : start + batch_size], strict=True
                )
            ]
            out.append(self.embed(torch.stack(chunk).to(device)).float().cpu())
        self.train(was_training)
        if not out:
            return np.zeros((0, self.embedding_dim), dtype=np.float32)
        return torch.cat(out).numpy().astype(np.float32)

    def fingerprint(self) -> str:
        """A hash of the encoder's config and weights (16 hex digits): what it embedded can be checked later."""
        import hashlib

        digest = hashlib.sha256(repr(sorted(self.config.__dict__.items())).encode())
        for name, tensor in sorted(self.state_dict().items()):
            digest.update(name.encode())
            digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
        return digest.hexdigest()[:16]

    # --- persistence -------------------------------------------------------------------------------------
    def save_pretrained(self, directory: str | Path) -> Path:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        config = {"encoder_type": self.encoder_type, **dataclasses.asdict(self.config)}
        (directory / CONFIG_NAME).write_text(json.dumps(config, indent=2))
        state = {k: v.detach().contiguous().cpu() for k, v in self.state_dict().items()}
        save_file(state, str(directory / WEIGHTS_NAME))
        return directory

    @classmethod
    def from_config_dict(cls, config: dict[str, Any]) -> VideoEncoder:
        fields = {f.name for f in dataclasses.fields(cls.config_class)}
        unknown = set(config) - fields - {"encoder_type"}
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown config fields {sorted(unknown)} in encoder config.")
        return cls(cls.config_class(**{k: v for k, v in config.items() if k in fields}))

    def push_to_hub(self, repo_id: str, private: bool = False, token: str | None = None) -> str:
        """Upload ``save_pretrained``'s directory to the Hub as a model repo; returns the commit URL."""
        import tempfile

        from huggingface_hub import HfApi

        api = HfApi(token=token)
        api.create_repo(repo_id, repo_type="model", private=private, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            self.save_pretrained(tmp)
            return str(api.upload_folder(repo_id=repo_id, folder_path=tmp, repo_type="model"))


def resolve_pretrained_dir(path_or_repo_id: str | Path, revision: str | None = None) -> Path:
    """A local directory as is; anything else is treated as a Hub model id and snapshot-downloaded."""
    path = Path(os.path.expanduser(str(path_or_repo_id)))
    if path.is_dir():
        return path
    if path.exists():
        raise FileNotFoundError(f"Encoder path '{path}' is a file; pass the directory holding {CONFIG_NAME}.")
    from huggingface_hub import snapshot_download

    try:
        return Path(snapshot_download(str(path_or_repo_id), revision=revision))
    except Exception as err:  # noqa: BLE001 - re-raised with the path and the fix
        raise FileNotFoundError(
            f"Could not find encoder '{path_or_repo_id}': not a local directory, and the Hub download failed "
            f"({type(err).__name__}: {err}). Pass a directory made by VideoEncoder.save_pretrained, or a Hub id "
            "that is reachable (or already in the local Hub cache when HF_HUB_OFFLINE=1)."
        ) from err


def load_video_encoder(
    path_or_repo_id: str | Path, revision: str | None = None, expected_dim: int | None = None
) -> VideoEncoder:
    """Load any registered encoder from a ``save_pretrained`` directory or a Hub id.

    Args:
        path_or_repo_id: local directory or Hub model id.
        expected_dim: if given, the embedding dimension D the caller needs (the dataset's or the
            policy's); a different D raises with both numbers.
    """
    # Importing the package registers every built-in encoder type.
    import lerobot_vip.encoders  # noqa: F401

    directory = resolve_pretrained_dir(path_or_repo_id, revision)
    config_file = directory / CONFIG_NAME
    if not config_file.is_file():
        raise FileNotFoundError(f"'{directory}' has no {CONFIG_NAME}: it is not a saved video encoder.")
    config = json.loads(config_file.read_text())
    encoder_type = config.get("encoder_type")
    if encoder_type not in _ENCODER_REGISTRY:
        raise ValueError(
            f"'{directory}' holds an encoder of type {encoder_type!r}, which is not registered. "
            f"Known types: {available_encoder_types()}."
        )
    encoder = _ENCODER_REGISTRY[encoder_type].from_config_dict(config)
    weights = directory / WEIGHTS_NAME
    if weights.is_file():
        state = load_file(str(weights))
        try:
            encoder.load_state_dict(state, strict=True)
        except RuntimeError as err:
            raise ValueError(
                f"Encoder weights in '{weights}' do not fit a {encoder_type} encoder with the config beside them: "
                f"the directory is from another backbone or dimension.\n{err}"
            ) from err
    elif any(True for _ in encoder.parameters()):
        raise FileNotFoundError(
            f"'{directory}' has no {WEIGHTS_NAME} for a {encoder_type} encoder with weights."
        )
    if expected_dim is not None and encoder.embedding_dim != expected_dim:
        raise ValueError(
            f"Encoder '{path_or_repo_id}' produces {encoder.embedding_dim}-dimensional embeddings but "
            f"{expected_dim} are needed; use the encoder the dataset was embedded with, or re-embed the dataset."
        )
    return encoder.eval()
