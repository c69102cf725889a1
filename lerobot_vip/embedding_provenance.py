"""Which encoder made a dataset's ``observation.video_embedding``: recorded with the data, checked on use.

A LeRobotDataset embedded by this project carries ``meta/vip_embedding.json``::

    {"feature": "observation.video_embedding", "embedding_dim": D,
     "encoder": {"source": <path or Hub id it was loaded from>, "encoder_type": ..., "fingerprint": <16 hex>},
     "camera_key": ...}

``VideoEncoder.fingerprint()`` hashes the encoder's config and weights, so a copy of the same encoder (a
Hub download, a checkpoint's bundled copy) matches and any other encoder does not. ``lerobot-train
--policy.type=vip`` refuses an ``encoder_path`` whose fingerprint differs from the dataset's (prompts would
be embedded in another space than the library), and the fingerprint travels in the checkpoint's
preprocessor state, so prompt encoding at inference is checked the same way. The file sits in ``meta/``, so
``LeRobotDataset.push_to_hub`` publishes it with the data.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

EMBEDDING_RECORD = "meta/vip_embedding.json"


class EncoderMismatchError(ValueError):
    """An encoder other than the one that embedded the library."""


def encoder_record(encoder: Any, source: str | Path, camera_key: str | None = None) -> dict:
    """The record of ``encoder`` (a VideoEncoder) as loaded from ``source``."""
    return {
        "feature": "observation.video_embedding",
        "embedding_dim": int(encoder.embedding_dim),
        "encoder": {
            "source": str(source),
            "encoder_type": encoder.encoder_type,
            "fingerprint": encoder.fingerprint(),
        },
        "camera_key": camera_key,
    }


def write_embedding_record(root: str | Path, record: dict) -> Path:
    path = Path(root) / EMBEDDING_RECORD
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1))
    return path


def read_embedding_record(root: str | Path | None) -> dict | None:
    """The dataset's record, or None (a dataset embedded elsewhere, or without one)."""
    if root is None:
        return None
    path = Path(root) / EMBEDDING_RECORD
    return json.loads(path.read_text()) if path.is_file() else None


def check_encoder(fingerprint: str | None, encoder: Any, encoder_source: str, library_source: str) -> None:
    """Refuse ``encoder`` when ``fingerprint`` (the library's encoder) is known and differs."""
    if fingerprint and encoder.fingerprint() != fingerprint:
        raise EncoderMismatchError(
            f"The encoder '{encoder_source}' (fingerprint {encoder.fingerprint()}) is not the one that embedded "
            f"{library_source} (fingerprint {fingerprint}): prompts would be embedded in another space than the "
            "library. Pass the encoder the dataset was embedded with (see its meta/vip_embedding.json), or "
            "re-embed the dataset with this one (python -m dataset_builders.embed_dataset)."
        )
