"""A ViP checkpoint carries its video encoder f_theta, so it runs on a machine that never saw the training run.

``ViPPolicy.save_pretrained`` (every ``lerobot-train`` checkpoint and ``push_to_hub``) writes a copy of
``config.encoder_path`` into ``<checkpoint>/video_encoder/`` (config.json + model.safetensors, which
LeRobot's model upload patterns carry to the Hub). Loading a checkpoint prefers that copy over the
training machine's ``encoder_path``: from a local folder directly, from a Hub id by downloading only the
``video_encoder/`` files. The copy is the encoder that embedded the library (its fingerprint is checked
against the library's when prompts are encoded), so there is no reason to encode prompts with another.
"""

from __future__ import annotations

import logging
from pathlib import Path

logger = logging.getLogger(__name__)

BUNDLED_ENCODER_DIR = "video_encoder"


def bundle_encoder(encoder_path: str, save_directory: str | Path, encoder=None):
    """Save the encoder of ``encoder_path`` (or the already loaded ``encoder``) into the checkpoint folder;
    returns the encoder, so a caller saving many checkpoints loads it once."""
    from lerobot_vip.encoders import load_video_encoder

    encoder = encoder if encoder is not None else load_video_encoder(encoder_path)
    encoder.save_pretrained(Path(save_directory) / BUNDLED_ENCODER_DIR)
    return encoder


def bundled_encoder_dir(pretrained_path: str | Path, revision: str | None = None) -> str | None:
    """The checkpoint's own copy of f_theta: ``<pretrained_path>/video_encoder`` for a local folder, the
    downloaded ``video_encoder/`` of a Hub model id; None when the checkpoint has none (older checkpoints)."""
    local = Path(pretrained_path)
    if local.is_dir():
        bundled = local / BUNDLED_ENCODER_DIR
        return str(bundled) if (bundled / "config.json").is_file() else None
    from huggingface_hub import snapshot_download
    from huggingface_hub.errors import HfHubHTTPError, LocalEntryNotFoundError

    try:
        root = snapshot_download(
            str(pretrained_path), revision=revision, allow_patterns=[f"{BUNDLED_ENCODER_DIR}/*"]
        )
    except (HfHubHTTPError, LocalEntryNotFoundError, OSError, ValueError) as err:
        logger.warning(
            "ViP: no bundled video encoder for '%s' (%s); using config.encoder_path", pretrained_path, err
        )
        return None
    bundled = Path(root) / BUNDLED_ENCODER_DIR
    return str(bundled) if (bundled / "config.json").is_file() else None
