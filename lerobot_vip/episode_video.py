"""An episode's camera stream in a LeRobotDataset, read as a video encoder samples it.

x^r_i is the episode's camera stream; only the frames the encoder samples are decoded, and they are the
same frames the encoder would pick from the full video, so embedding a dataset and embedding a prompt of
the same frames agree exactly. Used by ``dataset_builders.embed_dataset`` (e^r_i for the dataset) and by
the policy's preprocessor (backbone features of the library for the DVD similarity).
"""

from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

from lerobot_vip.encoders import VideoEncoder, sample_frame_indices


def episode_frames(dataset, episode: int, camera_key: str, num_frames: int) -> np.ndarray:
    """uint8 (num_frames, H, W, 3) frames of one episode, sampled as the encoder samples a full clip."""
    start = int(dataset.meta.episodes[episode]["dataset_from_index"])
    stop = int(dataset.meta.episodes[episode]["dataset_to_index"])
    picks = start + sample_frame_indices(stop - start, num_frames)
    frames = [dataset[int(i)][camera_key] for i in picks]  # each (3, H, W) float in [0, 1]
    stacked = torch.stack(frames).permute(0, 2, 3, 1)  # (T, H, W, 3)
    return (stacked * 255).round().clamp(0, 255).to(torch.uint8).numpy()


def compute_episode_embeddings(
    dataset, encoder: VideoEncoder, camera_key: str, episodes: range | None = None
) -> np.ndarray:
    """(len(episodes), D) embeddings, one per episode, in episode order (default: every episode)."""
    if camera_key not in dataset.meta.camera_keys:
        raise KeyError(
            f"Camera '{camera_key}' is not in dataset '{dataset.repo_id}'; its cameras are {dataset.meta.camera_keys}. "
            "Pass --camera-key with one of them."
        )
    episodes = range(dataset.meta.total_episodes) if episodes is None else episodes
    out = []
    for episode in tqdm(episodes, desc="embedding episodes", unit="ep"):
        frames = episode_frames(dataset, episode, camera_key, encoder.config.num_frames)
        out.append(encoder.encode(frames, source=f"episode {episode}"))
    return np.stack(out).astype(np.float32) if out else np.zeros((0, encoder.embedding_dim), np.float32)
