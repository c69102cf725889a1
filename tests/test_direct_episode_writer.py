"""dataset_builders.direct_episode_writer: whole episodes written as the LeRobotDataset LeRobot's own writer makes."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from lerobot.datasets.compute_stats import compute_episode_stats
from lerobot.datasets.image_writer import write_image
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from dataset_builders.direct_episode_writer import DirectEpisodeWriter, uint8_image_stats

FEATURES = {
    "observation.image": {"dtype": "image", "shape": (20, 24, 3), "names": ["height", "width", "channels"]},
    "observation.state": {"dtype": "float32", "shape": (4,), "names": None},
    "action": {"dtype": "float32", "shape": (2,), "names": None},
    "observation.video_embedding": {"dtype": "float32", "shape": (8,), "names": None},
}


def _episodes(count: int, seed: int = 0) -> list[dict]:
    """Episodes of different lengths: smooth frames with noise (PNG must do real work), random low-dim data, one
    embedding per episode repeated on its frames."""
    rng = np.random.default_rng(seed)
    episodes = []
    for e in range(count):
        length = int(rng.integers(5, 13))
        ramp = np.linspace(0, 200, 24)[None, None, :, None] * np.ones((length, 20, 1, 3))
        frames = np.clip(ramp + rng.integers(0, 40, (length, 20, 24, 3)) + 3 * e, 0, 255).astype(np.uint8)
        embedding = rng.normal(size=8).astype(np.float32)
        episodes.append(
            {
                "observation.image": frames,
                "observation.state": rng.normal(size=(length, 4)).astype(np.float32),
                "action": rng.normal(size=(length, 2)).astype(np.float32),
                "observation.video_embedding": np.repeat(embedding[None], length, axis=0),
            }
        )
    return episodes


def _write_with_lerobot(root, episodes):
    dataset = LeRobotDataset.create("local/recorded", fps=10, features=FEATURES, root=root, use_videos=False)
    for ep in episodes:
        for t in range(len(ep["action"])):
            dataset.add_frame({**{k: v[t] for k, v in ep.items()}, "task": "play"})
        dataset.save_episode()
    dataset.finalize()
    return LeRobotDataset("local/recorded", root=root)


def _write_direct(root, episodes, data_files_size_in_mb=None):
    writer = DirectEpisodeWriter("local/direct", root, fps=10, features=FEATURES)
    if data_files_size_in_mb is not None:
        writer.meta.info.data_files_size_in_mb = data_files_size_in_mb
    for ep in episodes:
        writer.add_episode(ep, "play")
    writer.finalize()
    return LeRobotDataset("local/direct", root=root)


def test_image_stats_are_lerobots_from_the_png_files(tmp_path):
    frames = _episodes(1, seed=3)[0]["observation.image"]
    paths = []
    for t, frame in enumerate(frames):
        paths.append(str(tmp_path / f"frame-{t:06d}.png"))
        write_image(frame, paths[-1], compress_level=6)
    expected = compute_episode_stats(
        {"observation.image": paths}, {"observation.image": FEATURES["observation.image"]}
    )
    got = uint8_image_stats(frames)
    assert got.keys() == expected["observation.image"].keys()
    for key, value in expected["observation.image"].items():
        assert got[key].shape == value.shape, key
        np.testing.assert_array_equal(got[key], value, err_msg=key)


def test_direct_dataset_equals_lerobots_recording_writer(tmp_path):
    episodes = _episodes(4)
    recorded = _write_with_lerobot(tmp_path / "recorded", episodes)
    direct = _write_direct(tmp_path / "direct", episodes)
    assert (direct.num_episodes, len(direct)) == (recorded.num_episodes, len(recorded)) == (4, len(recorded))
    for i in range(len(recorded)):
        x, y = recorded[i], direct[i]
        assert x.keys() == y.keys()
        for key, value in x.items():
            if isinstance(value, torch.Tensor):
                assert torch.equal(value, y[key]), (i, key)
            else:
                assert value == y[key], (i, key)
    for feature, stats in recorded.meta.stats.items():  # the dataset's statistics, aggregated over episodes
        for name, value in stats.items():
            np.testing.assert_array_equal(
                direct.meta.stats[feature][name], value, err_msg=f"{feature} {name}"
            )
    a, b = (
        json.loads((tmp_path / name / "meta" / "info.json").read_text()) for name in ("recorded", "direct")
    )
    assert a == b
    episodes_a, episodes_b = (
        pq.read_table(tmp_path / name / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
        for name in ("recorded", "direct")
    )
    assert episodes_a.equals(episodes_b)  # per-episode metadata and statistics, column by column


def test_data_files_roll_over_at_the_size_limit(tmp_path):
    episodes = _episodes(6, seed=1)
    direct = _write_direct(tmp_path / "direct", episodes, data_files_size_in_mb=0.02)
    files = sorted((tmp_path / "direct" / "data").rglob("*.parquet"))
    assert len(files) > 1
    whole = _write_direct(tmp_path / "one_file", episodes)
    assert len(direct) == len(whole)
    for i in range(len(whole)):
        assert torch.equal(direct[i]["observation.image"], whole[i]["observation.image"]), i
        assert direct[i]["index"] == whole[i]["index"]


def test_bad_input_is_refused_with_the_reason(tmp_path):
    with pytest.raises(ValueError, match="image features only"):
        DirectEpisodeWriter("local/v", tmp_path / "v", 10, {**FEATURES, "observation.image": {
            **FEATURES["observation.image"], "dtype": "video"}})  # fmt: skip
    writer = DirectEpisodeWriter("local/d", tmp_path / "d", 10, FEATURES)
    ep = _episodes(1)[0]
    with pytest.raises(ValueError, match="different lengths"):
        writer.add_episode({**ep, "action": ep["action"][:-1]}, "play")
    with pytest.raises(ValueError, match="'observation.velocity' is not a feature"):
        writer.add_episode({**ep, "observation.velocity": ep["action"]}, "play")
    with pytest.raises(ValueError, match="frames of shape"):
        writer.add_episode({**ep, "action": ep["observation.state"]}, "play")
    with pytest.raises(ValueError, match="must be uint8"):
        writer.add_episode({**ep, "observation.image": ep["observation.image"].astype(np.float32)}, "play")
    with pytest.raises(ValueError, match="lacks 'action'"):
        writer.add_episode({k: v for k, v in ep.items() if k != "action"}, "play")
    writer.add_episode(ep, "play")  # nothing was written by the refused calls
    writer.finalize()
    assert LeRobotDataset("local/d", root=tmp_path / "d").num_episodes == 1
