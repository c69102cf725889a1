"""dataset_builders.embed_dataset: per-episode f_theta embeddings added to any LeRobotDataset."""

import numpy as np
import pytest

from dataset_builders.embed_dataset import embed_dataset, episode_frames
from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
from lerobot_vip.embedding_library import EmbeddingLibrary


@pytest.fixture(scope="module")
def plain_dataset(tmp_path_factory, pixel_encoder, dataset_builder):
    return dataset_builder(
        tmp_path_factory.mktemp("plain") / "ds", pixel_encoder, n_episodes=3, length=9, with_embedding=False
    )


def test_embeddings_equal_encoding_the_full_episode(tmp_path, plain_dataset, pixel_encoder):
    new = embed_dataset(plain_dataset, pixel_encoder, "observation.image", tmp_path / "embedded")
    assert OBS_VIDEO_EMBEDDING in new.meta.features
    library = EmbeddingLibrary.from_dataset_root(new.root, OBS_VIDEO_EMBEDDING)
    for episode in range(3):
        full = episode_frames(plain_dataset, episode, "observation.image", num_frames=9)  # every frame
        np.testing.assert_allclose(library.embeddings[episode].numpy(), pixel_encoder.encode(full), atol=1e-6)
    assert new.meta.total_frames == plain_dataset.meta.total_frames


def test_existing_output_is_never_overwritten(tmp_path, plain_dataset, pixel_encoder):
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError, match="already exists"):
        embed_dataset(plain_dataset, pixel_encoder, "observation.image", tmp_path / "taken")


def test_unknown_camera_lists_the_cameras(tmp_path, plain_dataset, pixel_encoder):
    with pytest.raises(KeyError, match="observation.image"):
        embed_dataset(plain_dataset, pixel_encoder, "observation.images.top", tmp_path / "out")


def test_appended_column_equals_lerobots_add_features(tmp_path, plain_dataset):
    """The fast writer (no frame re-encoded) gives what LeRobot's add_features gives: every frame's every
    column (images decoded), the features, the stats, and the HF schema LeRobot loads with."""
    import json

    import pyarrow.parquet as pq
    import torch
    from lerobot.datasets.dataset_tools import add_features
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dataset_builders.append_episode_feature import append_episode_feature

    per_episode = np.random.default_rng(0).normal(size=(3, 5)).astype(np.float32)
    per_frame = per_episode[np.asarray(plain_dataset.hf_dataset["episode_index"])]
    info = {"dtype": "float32", "shape": [5], "names": None}
    add_features(plain_dataset, {"z": (per_frame, info)}, output_dir=tmp_path / "lerobot", repo_id="t/x")
    append_episode_feature(plain_dataset, "z", per_episode, tmp_path / "ours")
    ref, ours = (
        LeRobotDataset("t/x", root=tmp_path / "lerobot"),
        LeRobotDataset("t/x", root=tmp_path / "ours"),
    )
    assert (
        ours.meta.features == ref.meta.features and len(ours) == len(ref) == plain_dataset.meta.total_frames
    )
    for i in range(len(ref)):
        a, b = ref[i], ours[i]
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], torch.Tensor):
                torch.testing.assert_close(b[key], a[key], rtol=0, atol=0)
            else:
                assert b[key] == a[key], key
    for name in ("stats.json", "info.json"):
        assert json.loads((tmp_path / "ours/meta" / name).read_text()) == json.loads(
            (tmp_path / "lerobot/meta" / name).read_text()
        )
    ref_file, our_file = (sorted((tmp_path / d / "data").glob("*/*.parquet")) for d in ("lerobot", "ours"))
    assert [p.relative_to(tmp_path / "lerobot") for p in ref_file] == [
        p.relative_to(tmp_path / "ours") for p in our_file
    ]
    assert pq.read_schema(our_file[0]) == pq.read_schema(ref_file[0])
    with pytest.raises(FileExistsError, match="already exists"):
        append_episode_feature(plain_dataset, "z", per_episode, tmp_path / "ours")
    with pytest.raises(ValueError, match="one \\(D,\\) row per episode"):
        append_episode_feature(plain_dataset, "z", per_episode[:2], tmp_path / "short")


# --- shards -------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def six_episodes(tmp_path_factory, pixel_encoder, dataset_builder):
    return dataset_builder(
        tmp_path_factory.mktemp("six") / "ds", pixel_encoder, n_episodes=6, length=7, with_embedding=False
    )


def test_shards_cover_every_episode_once_and_bad_indices_are_refused():
    from dataset_builders.embed_dataset import shard_episodes

    ranges = [shard_episodes(10, 4, i) for i in range(4)]
    assert [e for r in ranges for e in r] == list(range(10))
    with pytest.raises(ValueError, match="out of range for --num-shards 4: use 0..3"):
        shard_episodes(10, 4, 4)
    with pytest.raises(ValueError, match="more than the dataset's 3 episodes"):
        shard_episodes(3, 4, 0)


def test_datatrove_pipeline_with_two_workers_equals_one_piece(
    tmp_path, six_episodes, pixel_encoder, encoder_dir
):
    """4 shards on 2 datatrove workers, merged, give the dataset embedded in one piece, frame for frame."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dataset_builders.embed_dataset import main, shard_dir

    whole = embed_dataset(six_episodes, pixel_encoder, "observation.image", tmp_path / "whole")
    common = [
        "--repo-id",
        six_episodes.repo_id,
        "--root",
        str(six_episodes.root),
        "--encoder",
        str(encoder_dir),
    ]
    main([*common, "--output-dir", str(tmp_path / "sharded"), "--num-shards", "4", "--workers", "2"])
    assert sorted(p.name for p in shard_dir(tmp_path / "sharded").glob("*.npz")) == [
        f"shard-0000{i}-of-00004.npz" for i in range(4)
    ]
    sharded = LeRobotDataset(six_episodes.repo_id, root=tmp_path / "sharded")
    assert sharded.meta.total_episodes == whole.meta.total_episodes == 6
    for name in (OBS_VIDEO_EMBEDDING, "episode_index", "frame_index", "observation.state", "action"):
        np.testing.assert_array_equal(
            np.asarray(sharded.hf_dataset[name]), np.asarray(whole.hf_dataset[name]), err_msg=name
        )
    np.testing.assert_array_equal(
        sharded[20]["observation.image"].numpy(), whole[20]["observation.image"].numpy()
    )
    # ... and it trains: `lerobot-train --policy.type=vip` on the merged dataset (2 steps).
    from conftest import train_tiny_vip
    from safetensors.torch import load_file

    checkpoint = train_tiny_vip(
        six_episodes.repo_id, tmp_path / "sharded", encoder_dir, tmp_path / "train", steps=2
    )
    state = load_file(next(checkpoint.glob("policy_preprocessor_step_*_vip_prompt_retrieval.safetensors")))
    np.testing.assert_allclose(
        state["library_embeddings"].numpy(), np.asarray(whole.hf_dataset[OBS_VIDEO_EMBEDDING])[::7], atol=1e-6
    )  # one row per episode (7 frames each)


def test_a_merge_with_a_missing_or_foreign_shard_leaves_nothing_behind(tmp_path, six_episodes, pixel_encoder):
    from dataset_builders.embed_dataset import embed_shard, merge_shards, shard_path

    out = tmp_path / "out"
    for i in (0, 2):
        embed_shard(six_episodes, pixel_encoder, "observation.image", out, 3, i)
    with pytest.raises(FileNotFoundError, match=r"1 of 3 shards are missing .*\[1\]"):
        merge_shards(six_episodes, out, 3)
    assert not out.exists() and not out.with_name("out.partial").exists()
    # Shard 1 made by another encoder (its embeddings and hash differ): refused.
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    other = PixelStatsEncoder(
        PixelStatsEncoderConfig(
            embedding_dim=pixel_encoder.embedding_dim, num_frames=4, image_size=16, grid_size=4
        )
    )
    embed_shard(six_episodes, other, "observation.image", out, 3, 1)
    with pytest.raises(ValueError, match="different encoders"):
        merge_shards(six_episodes, out, 3)
    # Overlapping shards (a shard file rewritten with another shard's episodes): refused.
    shard_path(out, 3, 1).unlink()
    shard_path(out, 3, 0).rename(shard_path(out, 3, 1))
    embed_shard(six_episodes, pixel_encoder, "observation.image", out, 3, 0)
    with pytest.raises(ValueError, match="exactly once"):
        merge_shards(six_episodes, out, 3)
    assert not out.exists()


def test_replace_embedding_writes_a_copy_with_the_new_encoders(tmp_path, tiny_dataset, pixel_encoder):
    """A library embedded by one encoder, re-embedded by another of another dimension: refused without
    ``replace``; with it, a copy whose column, info, stats and record are the new encoder's, the source
    untouched."""
    import json

    from lerobot_vip.embedding_provenance import read_embedding_record
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    other = PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=5, num_frames=4, image_size=16, grid_size=2)
    )
    with pytest.raises(ValueError, match="--replace-embedding"):
        embed_dataset(tiny_dataset, other, "observation.image", tmp_path / "refused")
    assert not (tmp_path / "refused").exists()
    source_stats = (tiny_dataset.root / "meta" / "stats.json").read_text()

    new = embed_dataset(tiny_dataset, other, "observation.image", tmp_path / "rekeyed", replace=True)
    assert new.meta.features[OBS_VIDEO_EMBEDDING]["shape"] in ([5], (5,))
    library = EmbeddingLibrary.from_dataset_root(new.root, OBS_VIDEO_EMBEDDING)
    for episode in range(tiny_dataset.meta.total_episodes):
        frames = episode_frames(tiny_dataset, episode, "observation.image", num_frames=4)
        np.testing.assert_allclose(library.embeddings[episode].numpy(), other.encode(frames), atol=1e-6)
    assert read_embedding_record(new.root)["encoder"]["fingerprint"] == other.fingerprint()
    assert (tiny_dataset.root / "meta" / "stats.json").read_text() == source_stats  # the source untouched

    per_frame = np.stack(new.hf_dataset[OBS_VIDEO_EMBEDDING])  # (frames, 5)
    stats = json.loads((new.root / "meta" / "stats.json").read_text())[OBS_VIDEO_EMBEDDING]
    old = json.loads(source_stats)[OBS_VIDEO_EMBEDDING]
    assert set(stats) == set(old)  # the same statistics LeRobot wrote, now of the new values
    np.testing.assert_allclose(stats["mean"], per_frame.mean(0), atol=1e-5)
    np.testing.assert_allclose(stats["std"], per_frame.std(0), atol=1e-5)
    np.testing.assert_allclose(stats["min"], per_frame.min(0), atol=1e-6)
    np.testing.assert_allclose(stats["max"], per_frame.max(0), atol=1e-6)
    assert stats["count"] == [len(per_frame)]
