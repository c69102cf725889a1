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
