"""--policy.similarity=dvd: the pair discriminator ranks the library by its saved backbone features (issue 10)."""

import numpy as np
import pytest
import torch
from lerobot.processor import PolicyProcessorPipeline

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig
from lerobot_vip.episode_video import compute_episode_embeddings
from lerobot_vip.processor_vip import ViPPromptRetrievalStep, make_vip_pre_post_processors
from lerobot_vip.similarity.dvd import DVDLibraryScorer, DVDSimilarity


def test_library_scorer_equals_the_discriminator_and_ranks_by_logit():
    torch.manual_seed(0)
    dvd = DVDSimilarity(feature_dim=12, hidden_dim=16).eval()
    library = torch.randn(300, 12)
    prompt = torch.randn(12)
    scorer = DVDLibraryScorer(dvd, library)
    reference = dvd.logits(prompt.expand_as(library), library).detach()
    torch.testing.assert_close(scorer.logits(prompt, chunk_size=64), reference, atol=1e-5, rtol=1e-5)
    top = scorer.top_k(prompt, 7)
    assert top.tolist() == np.argsort(-reference.numpy(), kind="stable")[:7].tolist()
    # Equal logits keep the library's row order (stable), not an arbitrary one.
    duplicated = DVDLibraryScorer(dvd, torch.cat([library[:1]] * 4))
    assert duplicated.top_k(prompt, 2).tolist() == [0, 1]
    with pytest.raises(ValueError, match=r"\(N, 12\)"):
        DVDLibraryScorer(dvd, torch.randn(5, 8))


@pytest.fixture(scope="module")
def dvd_dir(tmp_path_factory, pixel_encoder):
    """A train_encoder-like folder: backbone_cosine/ (the feature encoder) and dvd/ (random discriminator)."""
    root = tmp_path_factory.mktemp("encoders")
    pixel_encoder.save_pretrained(root / "backbone_cosine")
    torch.manual_seed(3)
    DVDSimilarity(feature_dim=pixel_encoder.embedding_dim, hidden_dim=16).save_pretrained(root / "dvd")
    return root


def _config(tiny_dataset, **kwargs) -> ViPConfig:
    from conftest import vip_config_for_dataset

    return vip_config_for_dataset(tiny_dataset, **{"knn_k": "3", **kwargs})


@pytest.fixture(scope="module")
def dvd_pipeline(tiny_dataset, encoder_dir, dvd_dir, prompt_dir):
    """(config, preprocessor, its retrieval step) of a similarity="dvd" policy built from the tiny dataset."""
    config = _config(
        tiny_dataset, similarity="dvd", dvd_path=str(dvd_dir), encoder_path=str(encoder_dir),
        prompt_video=str(prompt_dir / "down.npy"),
    )  # fmt: skip
    pre, _ = make_vip_pre_post_processors(config, tiny_dataset.meta.stats, dataset_meta=tiny_dataset.meta)
    return config, pre, next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))


def test_dvd_retrieval_hands_over_the_mean_of_the_top_k_by_discriminator(
    tmp_path, tiny_dataset, dvd_pipeline, dvd_dir, prompt_dir, pixel_encoder
):
    config, pre, step = dvd_pipeline
    # The library's backbone features are f^b of each episode, in library row order.
    expected_features = compute_episode_embeddings(tiny_dataset, pixel_encoder, "observation.image")
    np.testing.assert_allclose(step.dvd_features.numpy(), expected_features, atol=1e-6)

    dvd = DVDSimilarity.from_pretrained(dvd_dir / "dvd")
    prompt_features = torch.from_numpy(pixel_encoder.encode(np.load(prompt_dir / "down.npy")))
    logits = dvd.logits(prompt_features.expand_as(step.dvd_features), step.dvd_features).detach().numpy()
    rows = np.argsort(-logits, kind="stable")[:3]
    expected = step.library.embeddings[torch.from_numpy(rows)].mean(0)
    torch.testing.assert_close(step.embedding_for_task(None), expected)

    # Saved with the preprocessor and reloaded: the same translation without the dataset.
    pre.save_pretrained(tmp_path / "proc")
    loaded = PolicyProcessorPipeline.from_pretrained(
        tmp_path / "proc", config_filename="policy_preprocessor.json"
    )
    loaded_step = next(s for s in loaded.steps if isinstance(s, ViPPromptRetrievalStep))
    torch.testing.assert_close(loaded_step.dvd_features, step.dvd_features)
    torch.testing.assert_close(loaded_step.embedding_for_task(None), expected)
    out = loaded({"observation.state": torch.zeros(4), "observation.environment_state": torch.zeros(3),
                  "observation.image": torch.zeros(3, 24, 24)})  # fmt: skip
    assert out[OBS_VIDEO_EMBEDDING].shape == (1, config.embedding_dim)


def test_dvd_needs_its_discriminator_and_the_librarys_features(
    tiny_dataset, encoder_dir, prompt_dir, dvd_dir
):
    with pytest.raises(ValueError, match="--policy.dvd_path"):
        ViPConfig(similarity="dvd")
    config = _config(tiny_dataset, encoder_path=str(encoder_dir), prompt_video=str(prompt_dir / "down.npy"))
    pre, _ = make_vip_pre_post_processors(config, tiny_dataset.meta.stats, dataset_meta=tiny_dataset.meta)
    step = next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))
    assert step.dvd_features is None  # trained without --policy.dvd_path
    step.similarity, step.dvd_path = "dvd", str(dvd_dir)
    with pytest.raises(ValueError, match="train it with --policy.dvd_path"):
        step.embedding_for_task(None)


def test_features_from_another_feature_encoder_are_refused(tmp_path, dvd_pipeline, dvd_dir, prompt_dir):
    """The saved features carry the fingerprint of the encoder that computed them; another dvd_path's encoder of
    the same width is refused instead of ranking with mismatched features."""
    import shutil

    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    _, _, step = dvd_pipeline
    loaded = ViPPromptRetrievalStep(embedding_dim=step.embedding_dim, similarity="dvd", knn_k="3")
    loaded.load_state_dict(step.state_dict())
    assert loaded.dvd_features_encoder == step.dvd_features_encoder
    other = tmp_path / "other"
    shutil.copytree(dvd_dir / "dvd", other / "dvd")
    same_width = PixelStatsEncoderConfig(
        embedding_dim=step.dvd_features.shape[1], num_frames=4, image_size=16, grid_size=4
    )
    PixelStatsEncoder(same_width).save_pretrained(other / "backbone_cosine")
    loaded.dvd_path, loaded.prompt_video = str(other), str(prompt_dir / "down.npy")
    loaded.use_policy_settings, loaded._policy_settings = False, {}
    with pytest.raises(ValueError, match="another feature encoder"):
        loaded.embedding_for_task(None)
    loaded.dvd_path = str(dvd_dir)  # the one it was trained with works
    assert loaded.embedding_for_task(None).shape == (step.embedding_dim,)
