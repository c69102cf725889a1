"""Shared fixtures: a tiny LeRobotDataset with per-episode video embeddings, made on the fly."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
# Every dataset a test makes is new, and `datasets` would keep an Arrow copy of each in the user's
# ~/.cache/huggingface/datasets for good (~220 entries a `make test`): the session gets its own cache,
# removed at exit. Set before `datasets` is imported (it reads the variable once); subprocesses inherit it.
_DATASETS_CACHE = tempfile.mkdtemp(prefix="lerobot-vip-tests-hf-datasets-")
os.environ["HF_DATASETS_CACHE"] = _DATASETS_CACHE
atexit.register(shutil.rmtree, _DATASETS_CACHE, ignore_errors=True)

EMBED_DIM = 8
IMAGE_SIZE = 24


REPO_ROOT = Path(__file__).resolve().parents[1]
# Subprocesses import this checkout (not another clone that shares the cached venv).
SUBPROCESS_ENV = {
    **os.environ,
    "HF_HUB_OFFLINE": "1",
    "WANDB_MODE": "disabled",
    "PYTHONPATH": os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")]),
}


def train_tiny_vip(
    repo_id: str, root: Path, encoder_dir: Path, out_dir: Path, steps: int, extra: tuple[str, ...] = ()
) -> Path:
    """``lerobot-train --policy.type=vip`` of a tiny ViP (8-channel conv, 32 hidden, k = 2) on a local
    dataset, in a subprocess as a user runs it (``extra``: more CLI arguments); returns the last
    checkpoint's pretrained_model folder."""
    import subprocess
    import sys

    cmd = [
        str(Path(sys.executable).with_name("lerobot-train")),
        "--policy.type=vip",
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={root}",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--policy.image_channels=[8,8,8,8]",
        "--policy.hidden_dim=32",
        "--policy.knn_k=2",
        f"--policy.encoder_path={encoder_dir}",
        f"--steps={steps}",
        "--batch_size=4",
        "--num_workers=0",
        f"--save_freq={steps}",
        "--log_freq=1",
        "--wandb.enable=false",
        f"--output_dir={out_dir}",
        *extra,
    ]
    result = subprocess.run(cmd, capture_output=True, text=True, env=SUBPROCESS_ENV, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out_dir / "checkpoints" / "last" / "pretrained_model"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


def synthetic_episode_frames(
    rng: np.random.Generator, kind: int, length: int, size: int = IMAGE_SIZE
) -> np.ndarray:
    """(T, size, size, 3) uint8: a bright square moving right (kind 0) or down (kind 1) on noise."""
    frames = rng.integers(0, 40, size=(length, size, size, 3), dtype=np.uint8)
    for t in range(length):
        pos = int(2 + (size - 8) * t / max(1, length - 1))
        r, c = (size // 2 - 3, pos) if kind == 0 else (pos, size // 2 - 3)
        frames[t, r : r + 6, c : c + 6] = 230
    return frames


def build_tiny_dataset(
    root: Path, encoder, n_episodes: int = 6, length: int = 12, with_embedding: bool = True
):
    """A LeRobotDataset (images stored as PNG, not video, for speed) with ``n_episodes`` of two kinds.

    Features: observation.image (24x24x3), observation.state (4,), observation.environment_state (3,),
    action (4,), and observation.video_embedding (D,) = encoder(episode frames) when ``with_embedding``.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.image": {
            "dtype": "image",
            "shape": (IMAGE_SIZE, IMAGE_SIZE, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (4,), "names": None},
        "observation.environment_state": {"dtype": "float32", "shape": (3,), "names": None},
        "action": {"dtype": "float32", "shape": (4,), "names": None},
    }
    if with_embedding:
        features["observation.video_embedding"] = {
            "dtype": "float32",
            "shape": (encoder.embedding_dim,),
            "names": None,
        }
    dataset = LeRobotDataset.create("local/vip_tiny", fps=10, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(1)
    for episode in range(n_episodes):
        kind = episode % 2
        frames = synthetic_episode_frames(rng, kind, length)
        embedding = encoder.encode(frames) if with_embedding else None
        for t in range(length):
            direction = np.array([1.0, 0.0] if kind == 0 else [0.0, 1.0], dtype=np.float32)
            frame = {
                "observation.image": frames[t],
                "observation.state": np.concatenate([direction * t / length, rng.normal(size=2)]).astype(
                    np.float32
                ),
                "observation.environment_state": rng.normal(size=3).astype(np.float32),
                "action": np.concatenate([direction, rng.uniform(-0.1, 0.1, size=2)]).astype(np.float32),
                "task": "play",
            }
            if with_embedding:
                frame["observation.video_embedding"] = embedding
            dataset.add_frame(frame)
        dataset.save_episode()
    dataset.finalize()
    return LeRobotDataset("local/vip_tiny", root=root)  # reopened: loads the episodes table


@pytest.fixture(scope="session")
def dataset_builder():
    """The ``build_tiny_dataset`` function, for tests that need a variant of the tiny dataset."""
    return build_tiny_dataset


@pytest.fixture(scope="session")
def pixel_encoder():
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    return PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=EMBED_DIM, num_frames=6, image_size=16, grid_size=4)
    )


@pytest.fixture(scope="session")
def encoder_dir(tmp_path_factory, pixel_encoder) -> Path:
    return pixel_encoder.save_pretrained(tmp_path_factory.mktemp("encoder") / "pixel_stats")


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory, pixel_encoder):
    return build_tiny_dataset(tmp_path_factory.mktemp("data") / "vip_tiny", pixel_encoder)


@pytest.fixture(scope="session")
def prompt_dir(tmp_path_factory) -> Path:
    """Prompt videos of both kinds (.npy) and a prompt set JSON mapping task names to them."""
    import json

    root = tmp_path_factory.mktemp("prompts")
    rng = np.random.default_rng(7)
    np.save(root / "right.npy", synthetic_episode_frames(rng, 0, 10))
    np.save(root / "down.npy", synthetic_episode_frames(rng, 1, 10))
    (root / "prompts.json").write_text(
        json.dumps(
            {
                "move_right": {"videos": ["right.npy"], "aliases": ["Move the square to the right."]},
                "move_down": ["down.npy"],
            }
        )
    )
    return root


def vip_config_for_dataset(dataset, **kwargs):
    """A ViPConfig sized for the tiny dataset (small image encoder and trunk, k = 2 unless given)."""
    from lerobot.utils.feature_utils import dataset_to_policy_features

    from lerobot_vip.configuration_vip import ViPConfig

    features = dataset_to_policy_features(dataset.meta.features)
    config = ViPConfig(
        device="cpu",
        input_features={k: v for k, v in features.items() if k != "action"},
        output_features={"action": features["action"]},
        image_channels=(8, 8, 8, 8),
        hidden_dim=32,
        **{"knn_k": "2", **kwargs},
    )
    config.validate_features()
    config.read_clock_from_dataset(dataset.meta)  # the default clock (time_input), as lerobot-train does
    return config
