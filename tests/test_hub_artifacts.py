"""Artifacts that travel (issue 11, item 4): a dataset records which encoder embedded it, training and
retrieval refuse another encoder, and a checkpoint carries its encoder, so it runs where the training
machine's encoder path does not exist."""

import shutil

import pytest
import torch

from dataset_builders.embed_dataset import embed_dataset
from lerobot_vip.checkpoint_encoder import BUNDLED_ENCODER_DIR
from lerobot_vip.embedding_provenance import EncoderMismatchError, read_embedding_record


@pytest.fixture(scope="module")
def embedded(tmp_path_factory, pixel_encoder, dataset_builder, encoder_dir):
    """The tiny dataset, embedded by embed_dataset (so it carries meta/vip_embedding.json)."""
    root = tmp_path_factory.mktemp("hub")
    plain = dataset_builder(root / "plain", pixel_encoder, n_episodes=4, length=8, with_embedding=False)
    return embed_dataset(
        plain, pixel_encoder, "observation.image", root / "embedded", encoder_source=str(encoder_dir)
    )


@pytest.fixture(scope="module")
def other_encoder_dir(tmp_path_factory):
    from conftest import EMBED_DIM

    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    other = PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=EMBED_DIM, num_frames=6, image_size=16, grid_size=2)
    )
    return other.save_pretrained(tmp_path_factory.mktemp("other") / "encoder")


def test_an_embedded_dataset_records_its_encoder(embedded, pixel_encoder, encoder_dir):
    record = read_embedding_record(embedded.root)
    assert record["encoder"]["fingerprint"] == pixel_encoder.fingerprint()
    assert record["encoder"]["source"] == str(encoder_dir)
    assert (
        record["embedding_dim"] == pixel_encoder.embedding_dim and record["camera_key"] == "observation.image"
    )


def test_training_with_another_encoder_is_refused(embedded, other_encoder_dir, encoder_dir):
    from conftest import vip_config_for_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from lerobot_vip.processor_vip import ViPPromptRetrievalStep, make_vip_pre_post_processors

    meta = LeRobotDatasetMetadata(embedded.repo_id, root=embedded.root)
    with pytest.raises(EncoderMismatchError, match="is not the one that embedded the dataset"):
        make_vip_pre_post_processors(
            vip_config_for_dataset(embedded, encoder_path=str(other_encoder_dir)), dataset_meta=meta
        )
    pre, _ = make_vip_pre_post_processors(
        vip_config_for_dataset(embedded, encoder_path=str(encoder_dir)), dataset_meta=meta
    )
    step = next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))
    assert step.library_encoder == read_embedding_record(embedded.root)["encoder"]["fingerprint"]
    # The fingerprint travels with the processor state: prompts encoded by another encoder are refused too.
    reloaded = ViPPromptRetrievalStep(embedding_dim=step.embedding_dim, knn_k="2", use_policy_settings=False)
    reloaded.load_state_dict(step.state_dict())
    with pytest.raises(EncoderMismatchError, match="this policy's embedding library"):
        reloaded._get_encoder(str(other_encoder_dir))


def test_a_checkpoint_carries_its_encoder_and_runs_without_the_training_path(
    tmp_path, embedded, pixel_encoder, encoder_dir, prompt_dir
):
    from conftest import train_tiny_vip
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    encoder_copy = pixel_encoder.save_pretrained(tmp_path / "training_machine_encoder")
    checkpoint = train_tiny_vip(embedded.repo_id, embedded.root, encoder_copy, tmp_path / "train", steps=2)
    bundled = checkpoint / BUNDLED_ENCODER_DIR
    assert (bundled / "config.json").is_file()
    shutil.rmtree(encoder_copy)  # the training machine's path is gone, as on a fresh machine

    config = PreTrainedConfig.from_pretrained(checkpoint)
    config.pretrained_path = checkpoint
    config.prompt_video = str(prompt_dir / "right.npy")
    policy = get_policy_class("vip").from_pretrained(checkpoint, config=config)
    pre, _ = make_pre_post_processors(config, pretrained_path=str(checkpoint))
    obs = {
        "observation.image": torch.rand(1, 3, 24, 24),
        "observation.state": torch.zeros(1, 4),
        "observation.environment_state": torch.zeros(1, 3),
    }
    batch = pre(obs)  # encodes the prompt with the bundled copy: the original path no longer exists
    assert batch["observation.video_embedding"].shape == (1, pixel_encoder.embedding_dim)
    assert torch.isfinite(policy.select_action(batch)).all()
    assert policy.config.encoder_path == str(encoder_copy)  # the config still says where it came from
