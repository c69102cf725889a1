"""lerobot_vip.rekey_library: a key/value checkpoint gets another encoder's keys; its policy is untouched."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch
from conftest import EMBED_DIM, train_tiny_vip

from dataset_builders.embed_dataset import embed_dataset
from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
from lerobot_vip.embedding_library import EmbeddingLibrary
from lerobot_vip.embedding_provenance import EncoderMismatchError
from lerobot_vip.rekey_library import REKEY_FILE, rekey_checkpoint


@pytest.fixture(scope="module")
def setup(tmp_path_factory, dataset_builder, pixel_encoder, encoder_dir):
    """A key/value checkpoint trained on 4 embedded episodes, and the same episodes embedded by another encoder."""
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    root = tmp_path_factory.mktemp("rekey")
    plain = dataset_builder(root / "plain", pixel_encoder, n_episodes=4, length=8, with_embedding=False)
    train_data = embed_dataset(
        plain, pixel_encoder, "observation.image", root / "train_data", encoder_source=str(encoder_dir)
    )
    checkpoint = train_tiny_vip(
        train_data.repo_id, train_data.root, encoder_dir, root / "train", steps=2,
        extra=("--policy.design=key_value",),
    )  # fmt: skip
    other = PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=EMBED_DIM, num_frames=4, image_size=16, grid_size=2)
    )
    other_dir = other.save_pretrained(root / "other_encoder")
    keys = embed_dataset(plain, other, "observation.image", root / "keys", encoder_source=str(other_dir))
    return {"root": root, "plain": plain, "checkpoint": checkpoint, "other": other, "other_dir": other_dir,
            "keys": keys}  # fmt: skip


def test_rekeyed_checkpoint_retrieves_by_the_new_keys_and_acts_as_before(setup, prompt_dir):
    from eval.rollouts import SavedPolicy

    old_dir = setup["checkpoint"]
    new_dir = rekey_checkpoint(old_dir, setup["keys"].root, setup["other_dir"], setup["root"] / "rekeyed")
    old, new = SavedPolicy(old_dir), SavedPolicy(new_dir)
    keys = EmbeddingLibrary.from_dataset_root(setup["keys"].root, OBS_VIDEO_EMBEDDING)
    torch.testing.assert_close(new.retrieval.library.embeddings, keys.embeddings)
    assert not torch.allclose(new.retrieval.library.embeddings, old.retrieval.library.embeddings)
    torch.testing.assert_close(new.retrieval.library.values, old.retrieval.library.values)
    assert (new_dir / "model.safetensors").read_bytes() == (old_dir / "model.safetensors").read_bytes()
    assert new.retrieval.library_encoder == setup["other"].fingerprint()
    # the prompt is encoded by the new encoder (the bundled copy) and matched against the new keys
    video = prompt_dir / "right.npy"
    rows = new.retrieval.retrieve_rows(video)
    expected = keys.topk_set(torch.from_numpy(setup["other"].encode(np.load(video))), len(rows))
    assert sorted(rows.tolist()) == sorted(expected.tolist())
    # the same rows hand the policy the same value as the old checkpoint would
    torch.testing.assert_close(
        new.retrieval.conditioning_for_rows(rows)["observation.episode_value"],
        old.retrieval.conditioning_for_rows(rows)["observation.episode_value"],
    )
    record = json.loads((new_dir / REKEY_FILE).read_text())
    assert record["keys_encoder"]["fingerprint"] == setup["other"].fingerprint()
    old.close()
    new.close()


def test_keys_of_another_dimension_are_taken_the_policy_never_reads_them(setup, prompt_dir):
    """The cosine row of the benchmark re-keys by the backbone's 256-d features: a key dimension other than the
    trained one changes the config and the retrieval step, not the weights."""
    from eval.rollouts import SavedPolicy
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    root = setup["root"]
    wide = PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=EMBED_DIM + 4, num_frames=4, image_size=16, grid_size=2)
    )
    wide_dir = wide.save_pretrained(root / "wide_encoder")
    keys = embed_dataset(
        setup["plain"], wide, "observation.image", root / "wide_keys", encoder_source=str(wide_dir)
    )
    new_dir = rekey_checkpoint(setup["checkpoint"], keys.root, wide_dir, root / "rekeyed_wide")
    config = json.loads((new_dir / "config.json").read_text())
    assert config["embedding_dim"] == EMBED_DIM + 4
    assert config["input_features"][OBS_VIDEO_EMBEDDING]["shape"] == [EMBED_DIM + 4]
    new = SavedPolicy(new_dir)
    assert new.retrieval.library.embeddings.shape[1] == EMBED_DIM + 4
    rows = new.retrieval.retrieve_rows(prompt_dir / "right.npy")
    assert len(rows) >= 1 and "observation.episode_value" in new.retrieval.conditioning_for_rows(rows)
    new.close()


def test_rekey_refuses_what_would_break_the_policy(setup, dataset_builder, pixel_encoder, encoder_dir):
    root, checkpoint = setup["root"], setup["checkpoint"]
    with pytest.raises(FileExistsError, match="already exists"):
        rekey_checkpoint(checkpoint, setup["keys"].root, setup["other_dir"], root)
    with pytest.raises(EncoderMismatchError, match="is not the one that embedded"):
        rekey_checkpoint(checkpoint, setup["keys"].root, encoder_dir, root / "wrong_encoder")
    more = dataset_builder(root / "plain6", pixel_encoder, n_episodes=6, length=8, with_embedding=False)
    more_keys = embed_dataset(
        more, setup["other"], "observation.image", root / "keys6", encoder_source=str(setup["other_dir"])
    )
    with pytest.raises(ValueError, match="same seeds and episodes"):
        rekey_checkpoint(checkpoint, more_keys.root, setup["other_dir"], root / "other_episodes")
    paper = root / "paper_design"
    shutil.copytree(checkpoint, paper)
    config = json.loads((paper / "config.json").read_text())
    (paper / "config.json").write_text(json.dumps({**config, "design": "paper"}))
    with pytest.raises(ValueError, match="conditioned on the keys"):
        rekey_checkpoint(paper, setup["keys"].root, setup["other_dir"], root / "rekeyed_paper")
    assert not any((root / name).exists() for name in ("wrong_encoder", "other_episodes", "rekeyed_paper"))
