"""Add ``observation.video_embedding`` (e^r_i = f_theta(x^r_i), one per episode) to any LeRobotDataset.

x^r_i is the episode's camera stream; only the frames the encoder samples are decoded, and they are
the same frames the encoder would pick from the full video, so embedding a dataset and embedding a
prompt of the same frames agree exactly. The result is a new dataset (LeRobot's
``dataset_tools.add_features``); an existing output is never overwritten.

    python -m dataset_builders.embed_dataset --repo-id local/play --root data/play \
        --encoder artifacts/encoder --camera-key observation.image --output-dir data/play_embedded
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
from lerobot_vip.encoders import VideoEncoder, load_video_encoder, sample_frame_indices


def episode_frames(dataset, episode: int, camera_key: str, num_frames: int) -> np.ndarray:
    """uint8 (num_frames, H, W, 3) frames of one episode, sampled as the encoder samples a full clip."""
    start = int(dataset.meta.episodes[episode]["dataset_from_index"])
    stop = int(dataset.meta.episodes[episode]["dataset_to_index"])
    picks = start + sample_frame_indices(stop - start, num_frames)
    frames = [dataset[int(i)][camera_key] for i in picks]  # each (3, H, W) float in [0, 1]
    stacked = torch.stack(frames).permute(0, 2, 3, 1)  # (T, H, W, 3)
    return (stacked * 255).round().clamp(0, 255).to(torch.uint8).numpy()


def compute_episode_embeddings(dataset, encoder: VideoEncoder, camera_key: str) -> np.ndarray:
    """(num_episodes, D) embeddings, one per episode, in episode order."""
    if camera_key not in dataset.meta.camera_keys:
        raise KeyError(
            f"Camera '{camera_key}' is not in dataset '{dataset.repo_id}'; its cameras are {dataset.meta.camera_keys}. "
            "Pass --camera-key with one of them."
        )
    out = []
    for episode in tqdm(range(dataset.meta.total_episodes), desc="embedding episodes", unit="ep"):
        frames = episode_frames(dataset, episode, camera_key, encoder.config.num_frames)
        out.append(encoder.encode(frames, source=f"episode {episode}"))
    return np.stack(out).astype(np.float32)


def embed_dataset(
    dataset, encoder: VideoEncoder, camera_key: str, output_dir: str | Path, repo_id: str | None = None
):
    """A copy of ``dataset`` with ``observation.video_embedding`` on every frame; returns the new dataset."""
    from lerobot.datasets.dataset_tools import add_features

    output_dir = Path(output_dir)
    if output_dir.exists():
        raise FileExistsError(
            f"Output '{output_dir}' already exists; choose another --output-dir or remove it."
        )
    if OBS_VIDEO_EMBEDDING in dataset.meta.features:
        raise ValueError(f"Dataset '{dataset.repo_id}' already has '{OBS_VIDEO_EMBEDDING}'.")
    per_episode = compute_episode_embeddings(dataset, encoder, camera_key)  # (E, D)
    episode_of_frame = np.asarray(dataset.hf_dataset["episode_index"])  # (N,)
    per_frame = per_episode[episode_of_frame]  # (N, D): constant within each episode
    info = {"dtype": "float32", "shape": [encoder.embedding_dim], "names": None}
    return add_features(
        dataset,
        {OBS_VIDEO_EMBEDDING: (per_frame, info)},
        output_dir=output_dir,
        repo_id=repo_id or dataset.repo_id,
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repo-id", required=True)
    parser.add_argument("--root", default=None, help="local dataset root (default: the LeRobot cache / Hub)")
    parser.add_argument("--encoder", required=True, help="encoder directory or Hub id")
    parser.add_argument(
        "--camera-key", default=None, help="camera feature to embed (default: the first camera)"
    )
    parser.add_argument("--output-dir", required=True)
    parser.add_argument("--output-repo-id", default=None)
    parser.add_argument("--push-to-hub", action="store_true")
    args = parser.parse_args()

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(args.repo_id, root=args.root)
    camera_key = args.camera_key or dataset.meta.camera_keys[0]
    encoder = load_video_encoder(args.encoder)
    new = embed_dataset(dataset, encoder, camera_key, args.output_dir, args.output_repo_id)
    print(
        f"embedded {new.meta.total_episodes} episodes ({new.meta.total_frames} frames) with D={encoder.embedding_dim} "
        f"from '{camera_key}' -> {args.output_dir}"
    )
    if args.push_to_hub:
        new.push_to_hub()


if __name__ == "__main__":
    main()
