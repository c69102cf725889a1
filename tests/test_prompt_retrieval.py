"""The prompt-video preprocessor: x^h -> f_theta -> k-NN mean over D^e -> observation.video_embedding."""

import json

import numpy as np
import pytest
import torch
from lerobot.processor import PolicyProcessorPipeline

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig
from lerobot_vip.embedding_library import EmbeddingLibrary
from lerobot_vip.processor_vip import ViPPromptRetrievalStep, make_vip_pre_post_processors
from lerobot_vip.prompts import PromptSetError
from lerobot_vip.video_io import PromptVideoError, write_video


@pytest.fixture
def library(tiny_dataset):
    return EmbeddingLibrary.from_dataset_root(tiny_dataset.root, OBS_VIDEO_EMBEDDING)


def observation(batch=1):
    return {"observation.state": torch.zeros(batch, 4)}


def make_step(library, encoder_dir, **kwargs):
    return ViPPromptRetrievalStep(
        embedding_dim=library.dim,
        knn_k="2",
        encoder_path=str(encoder_dir),
        library=library,
        use_policy_settings=False,
        **kwargs,
    )


def run(step, obs, task=None):
    from lerobot.lerobot_types import TransitionKey

    transition = {TransitionKey.OBSERVATION: obs, TransitionKey.COMPLEMENTARY_DATA: {"task": task}}
    return step(transition)[TransitionKey.OBSERVATION]


def test_prompt_video_gives_the_knn_mean(library, encoder_dir, prompt_dir, pixel_encoder):
    step = make_step(library, encoder_dir, prompt_video=str(prompt_dir / "right.npy"))
    out = run(step, observation(batch=3))
    prompt_embedding = torch.from_numpy(pixel_encoder.encode(np.load(prompt_dir / "right.npy")))
    expected = library.translate(prompt_embedding, 2)
    assert out[OBS_VIDEO_EMBEDDING].shape == (3, library.dim)
    for row in out[OBS_VIDEO_EMBEDDING]:
        torch.testing.assert_close(row, expected)


def test_similarity_none_hands_the_prompts_own_embedding(library, encoder_dir, prompt_dir, pixel_encoder):
    """The paper's "Human video as input" baseline: e^h itself, not a library translation."""
    step = make_step(library, encoder_dir, prompt_video=str(prompt_dir / "right.npy"), similarity="none")
    out = run(step, observation(batch=2))
    prompt_embedding = torch.from_numpy(pixel_encoder.encode(np.load(prompt_dir / "right.npy")))
    for row in out[OBS_VIDEO_EMBEDDING]:
        torch.testing.assert_close(row, prompt_embedding)
    assert not torch.allclose(prompt_embedding, library.translate(prompt_embedding, 2))
    with pytest.raises(ValueError, match="paper design only|works with the paper design"):
        make_step(
            library,
            encoder_dir,
            prompt_video=str(prompt_dir / "right.npy"),
            similarity="none",
            design="key_value",
        ).translate_video(prompt_dir / "right.npy")


def test_retrieval_finds_episodes_of_the_prompted_kind(library, encoder_dir, prompt_dir):
    """The tiny dataset alternates two kinds of motion (even episodes right, odd down)."""
    step = make_step(library, encoder_dir, prompt_set=str(prompt_dir / "prompts.json"))
    for task, kind in (("move_right", 0), ("move_down", 1)):
        e_h = torch.from_numpy(
            step._get_encoder(str(encoder_dir)).encode(np.load(prompt_dir / f"{['right', 'down'][kind]}.npy"))
        )
        idx, _ = library.topk(e_h, 2)
        assert all(int(library.episode_index[i]) % 2 == kind for i in idx), (task, idx)
        torch.testing.assert_close(
            run(step, observation(), task)[OBS_VIDEO_EMBEDDING][0], library.embeddings[idx].mean(0)
        )


def test_existing_embedding_passes_through(library, encoder_dir):
    step = make_step(library, encoder_dir)  # no prompt configured: must not be needed
    oracle = torch.randn(2, library.dim)
    out = run(step, {**observation(2), OBS_VIDEO_EMBEDDING: oracle})
    assert out[OBS_VIDEO_EMBEDDING] is oracle


def test_prompt_set_matches_aliases_and_batches_tasks(library, encoder_dir, prompt_dir):
    step = make_step(library, encoder_dir, prompt_set=str(prompt_dir / "prompts.json"))
    out = run(step, observation(2), ["Move the square to the right.", "move down"])
    torch.testing.assert_close(out[OBS_VIDEO_EMBEDDING][0], step.embedding_for_task("move_right"))
    torch.testing.assert_close(out[OBS_VIDEO_EMBEDDING][1], step.embedding_for_task("move_down"))
    assert not torch.allclose(out[OBS_VIDEO_EMBEDDING][0], out[OBS_VIDEO_EMBEDDING][1])


def test_unknown_task_names_the_prompt_set(library, encoder_dir, prompt_dir):
    step = make_step(library, encoder_dir, prompt_set=str(prompt_dir / "prompts.json"))
    with pytest.raises(PromptSetError, match="No prompt video for task 'open_drawer'.*move_down"):
        run(step, observation(), "open_drawer")


def test_no_prompt_configured_says_which_flag(library, encoder_dir):
    with pytest.raises(ValueError, match="--policy.prompt_video"):
        run(make_step(library, encoder_dir), observation(), "anything")


@pytest.mark.parametrize(
    ("make_file", "match"),
    [
        (lambda d: d / "missing.mp4", "does not exist"),
        (lambda d: (d / "bad.mp4").write_bytes(b"not a video") and d / "bad.mp4", "could not be read"),
        (
            lambda d: np.save(d / "empty.npy", np.zeros((0, 8, 8, 3), np.uint8)) or d / "empty.npy",
            "no frames",
        ),
        (lambda d: np.save(d / "gray.npy", np.zeros((5, 8, 8), np.uint8)) or d / "gray.npy", "grayscale"),
        (lambda d: np.save(d / "rgba.npy", np.zeros((5, 8, 8, 4), np.uint8)) or d / "rgba.npy", "RGBA"),
        (
            lambda d: np.save(d / "short.npy", np.zeros((1, 8, 8, 3), np.uint8)) or d / "short.npy",
            "at least 2",
        ),
        (lambda d: (d / "x.txt").write_text("hi") and d / "x.txt", "unsupported extension"),
    ],
)
def test_bad_prompt_files(tmp_path, library, encoder_dir, make_file, match):
    path = make_file(tmp_path)
    step = make_step(library, encoder_dir, prompt_video=str(path))
    with pytest.raises((PromptVideoError, ValueError), match=match):
        run(step, observation())


def test_mp4_prompt_round_trip(tmp_path, library, encoder_dir, prompt_dir):
    frames = np.load(prompt_dir / "right.npy")
    path = write_video(tmp_path / "right.mp4", np.repeat(np.repeat(frames, 4, axis=1), 4, axis=2))
    out = run(make_step(library, encoder_dir, prompt_video=str(path)), observation())
    assert out[OBS_VIDEO_EMBEDDING].shape == (1, library.dim)


def test_encoder_library_dimension_mismatch(tmp_path, library, prompt_dir):
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    other = PixelStatsEncoder(PixelStatsEncoderConfig(embedding_dim=library.dim + 4)).save_pretrained(
        tmp_path / "enc16"
    )
    step = make_step(library, other, prompt_video=str(prompt_dir / "right.npy"))
    with pytest.raises(ValueError, match="re-embed"):
        run(step, observation())


def test_library_policy_dimension_mismatch(library):
    with pytest.raises(ValueError, match="same dataset"):
        ViPPromptRetrievalStep(embedding_dim=library.dim + 1, library=library)


def test_malformed_prompt_set(tmp_path, library, encoder_dir):
    (tmp_path / "p.json").write_text(json.dumps({"close_drawer": 3}))
    step = make_step(library, encoder_dir, prompt_set=str(tmp_path / "p.json"))
    with pytest.raises(PromptSetError, match="close_drawer"):
        run(step, observation(), "close_drawer")


def tiny_dataset_config(tiny_dataset, encoder_dir, prompt_dir, **kwargs) -> ViPConfig:
    """The shipped defaults on the tiny dataset's features, its prompts and k = 2; ``kwargs`` override."""
    from lerobot.utils.feature_utils import dataset_to_policy_features

    features = dataset_to_policy_features(tiny_dataset.meta.features)
    config = ViPConfig(
        device="cpu",
        input_features={k: v for k, v in features.items() if k != "action"},
        output_features={"action": features["action"]},
        encoder_path=str(encoder_dir),
        prompt_set=str(prompt_dir / "prompts.json"),
        knn_k="2",
        **kwargs,
    )
    config.validate_features()
    return config


def test_an_occupancy_library_is_built_from_the_datasets_own_frames(tiny_dataset, encoder_dir, prompt_dir):
    from lerobot_vip.episode_values import episode_values_from_dataset_root, standardise

    config = tiny_dataset_config(
        tiny_dataset, encoder_dir, prompt_dir, value_representation="occupancy", occupancy_grid=(3, 3)
    )
    pre, _ = make_vip_pre_post_processors(config, tiny_dataset.meta.stats, dataset_meta=tiny_dataset.meta)
    step = next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))
    _, raw = episode_values_from_dataset_root(tiny_dataset.root, "occupancy", 13, grid=(3, 3))
    torch.testing.assert_close(step.library.values, standardise(raw)[0])
    assert step.library.values.shape == (tiny_dataset.meta.total_episodes, config.value_input_dim())


def test_pipeline_built_from_dataset_saves_and_reloads_the_library(
    tmp_path, tiny_dataset, encoder_dir, prompt_dir
):
    config = tiny_dataset_config(tiny_dataset, encoder_dir, prompt_dir)
    pre, _ = make_vip_pre_post_processors(config, tiny_dataset.meta.stats, dataset_meta=tiny_dataset.meta)
    pre.save_pretrained(tmp_path / "proc")
    loaded = PolicyProcessorPipeline.from_pretrained(
        tmp_path / "proc", config_filename="policy_preprocessor.json"
    )
    step = next(s for s in loaded.steps if isinstance(s, ViPPromptRetrievalStep))
    original = next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))
    assert torch.equal(step.library.embeddings, original.library.embeddings)
    assert len(step.library) == tiny_dataset.meta.total_episodes
    obs = {
        "observation.state": torch.zeros(4),
        "observation.environment_state": torch.zeros(3),
        "observation.image": torch.zeros(3, 24, 24),
        "task": "move_down",
    }
    out = loaded(obs)
    assert out[OBS_VIDEO_EMBEDDING].shape == (1, config.embedding_dim)
    # normalised like the training data: (e - mean) / std with the dataset's stats
    stats = tiny_dataset.meta.stats[OBS_VIDEO_EMBEDDING]
    raw = step.embedding_for_task("move_down")
    expected = (raw - torch.as_tensor(stats["mean"]).float()) / (torch.as_tensor(stats["std"]).float() + 1e-8)
    torch.testing.assert_close(out[OBS_VIDEO_EMBEDDING][0], expected, atol=1e-4, rtol=1e-4)


def _dataset_config(tiny_dataset, **kwargs) -> ViPConfig:
    """A small image policy's config for the tiny dataset (conftest.vip_config_for_dataset)."""
    from conftest import vip_config_for_dataset

    return vip_config_for_dataset(tiny_dataset, **kwargs)


def test_a_single_sample_with_its_own_embedding_is_batched_and_acted_on(tiny_dataset, encoder_dir):
    """Issue 9, defect 1: the oracle path with one unbatched sample used to crash select_action."""
    from lerobot_vip.modeling_vip import ViPPolicy

    # the paper's design: the policy acts on the embedding it is handed
    config = _dataset_config(tiny_dataset, encoder_path=str(encoder_dir), design="paper")
    pre, post = make_vip_pre_post_processors(config, tiny_dataset.meta.stats, dataset_meta=tiny_dataset.meta)
    policy = ViPPolicy(config)
    oracle = pre.steps[2].library.embeddings[:2].mean(0).numpy()  # (D,) numpy, as a script would pass it
    obs = {
        "observation.state": torch.zeros(4),
        "observation.environment_state": torch.zeros(3),
        "observation.image": torch.zeros(3, 24, 24),
        OBS_VIDEO_EMBEDDING: oracle,
    }
    batch = pre(obs)
    assert batch[OBS_VIDEO_EMBEDDING].shape == (1, config.embedding_dim)
    action = post(policy.select_action(batch))
    assert action.shape == (1, 4) and torch.isfinite(action).all()


def test_each_loaded_checkpoint_keeps_its_own_retrieval_settings(
    tmp_path, tiny_dataset, encoder_dir, prompt_dir
):
    """Issue 9, defect 2: loading a second checkpoint must not change the first one's preprocessor."""
    from lerobot_vip.modeling_vip import ViPPolicy

    def save_checkpoint(name: str, knn_k: str) -> ViPConfig:
        config = _dataset_config(tiny_dataset, encoder_path=str(encoder_dir), knn_k=knn_k)
        pre, _ = make_vip_pre_post_processors(config, tiny_dataset.meta.stats, dataset_meta=tiny_dataset.meta)
        pre.save_pretrained(tmp_path / name)
        return config

    def load(name: str, config: ViPConfig, prompt: str) -> ViPPromptRetrievalStep:
        config.pretrained_path = tmp_path / name
        config.prompt_video = str(prompt_dir / prompt)  # a CLI override: --policy.prompt_video=...
        ViPPolicy(config)  # publishes its settings, as make_policy does before the processors are loaded
        loaded = PolicyProcessorPipeline.from_pretrained(
            tmp_path / name, config_filename="policy_preprocessor.json"
        )
        return next(s for s in loaded.steps if isinstance(s, ViPPromptRetrievalStep))

    first = load("a", save_checkpoint("a", "1"), "right.npy")
    first_before = first.embedding_for_task(None).clone()
    first._cache.clear()
    second = load("b", save_checkpoint("b", "3"), "down.npy")
    assert first.settings()["knn_k"] == "1" and first.settings()["prompt_video"].endswith("right.npy")
    assert second.settings()["knn_k"] == "3" and second.settings()["prompt_video"].endswith("down.npy")
    torch.testing.assert_close(first.embedding_for_task(None), first_before)
    # processors built from a config take that config's settings, never a loaded checkpoint's
    fresh, _ = make_vip_pre_post_processors(
        _dataset_config(tiny_dataset, encoder_path=str(encoder_dir), knn_k="2"),
        tiny_dataset.meta.stats,
        dataset_meta=tiny_dataset.meta,
    )
    assert fresh.steps[2].settings()["knn_k"] == "2" and fresh.steps[2].settings()["prompt_video"] is None
    # a pipeline loaded later without its policy keeps its saved settings: the last policy's went to its own step
    alone = PolicyProcessorPipeline.from_pretrained(
        tmp_path / "a", config_filename="policy_preprocessor.json"
    )
    step = next(s for s in alone.steps if isinstance(s, ViPPromptRetrievalStep))
    assert step.settings()["knn_k"] == "1" and step.settings()["prompt_video"] is None


def _training_batch(library, episodes):
    from lerobot.lerobot_types import TransitionKey

    rows = library.rows_of_episodes(torch.tensor(episodes))
    return {
        TransitionKey.OBSERVATION: {
            **observation(len(episodes)),
            OBS_VIDEO_EMBEDDING: library.embeddings[rows],
        },
        TransitionKey.COMPLEMENTARY_DATA: {"episode_index": torch.tensor(episodes)},
    }


def test_knn_smoothing_trains_on_what_retrieval_hands_over(library, encoder_dir):
    from lerobot.lerobot_types import TransitionKey

    episodes = [int(e) for e in library.episode_index[:3]]
    batch = _training_batch(library, episodes)
    own = batch[TransitionKey.OBSERVATION][OBS_VIDEO_EMBEDDING]
    smoothed = make_step(library, encoder_dir, knn_smoothing=1.0)(batch)[TransitionKey.OBSERVATION]
    for row, episode_embedding in zip(smoothed[OBS_VIDEO_EMBEDDING], own, strict=True):
        torch.testing.assert_close(
            row, library.translate(episode_embedding, 2)
        )  # its 2 nearest, itself included
    kept = make_step(library, encoder_dir, knn_smoothing=0.0)(batch)[TransitionKey.OBSERVATION]
    assert kept[OBS_VIDEO_EMBEDDING] is own
    oracle = run(
        make_step(library, encoder_dir, knn_smoothing=1.0), {**observation(3), OBS_VIDEO_EMBEDDING: own}
    )
    assert oracle[OBS_VIDEO_EMBEDDING] is own  # no episode_index: an evaluation batch, never smoothed
    with pytest.raises(ValueError, match="knn_smoothing must be a probability"):
        make_step(library, encoder_dir, knn_smoothing=1.5)


def test_key_value_training_batches_get_their_own_episode_value(library, encoder_dir):
    from lerobot.lerobot_types import TransitionKey

    from lerobot_vip.episode_values import OBS_EPISODE_VALUE

    values = torch.arange(len(library) * 2, dtype=torch.float32).reshape(len(library), 2)
    kv_library = EmbeddingLibrary(library.embeddings, library.episode_index, values=values)
    step = make_step(kv_library, encoder_dir, design="key_value")
    episodes = [int(library.episode_index[2]), int(library.episode_index[0])]
    out = step(_training_batch(kv_library, episodes))[TransitionKey.OBSERVATION]
    torch.testing.assert_close(out[OBS_EPISODE_VALUE], values[[2, 0]])
    with pytest.raises(KeyError, match="episode_index"):
        run(step, {**observation(1), OBS_VIDEO_EMBEDDING: library.embeddings[:1]})
    with pytest.raises(ValueError, match="holds no values"):
        make_step(library, encoder_dir, design="key_value").conditioning_for_rows(torch.tensor([0]))


def test_value_smoothing_trains_on_means_of_values_of_episodes_that_moved_alike(library, encoder_dir):
    from lerobot.lerobot_types import TransitionKey

    from lerobot_vip.episode_values import OBS_EPISODE_VALUE

    # values on a line: episode row i's 2 nearest values are itself and its neighbour on the line
    position = torch.tensor([0.0, 1.0, 10.0, 12.0, 30.0] + [100.0 * i for i in range(1, len(library) - 4)])
    values = torch.stack([position, torch.zeros_like(position)], dim=1)[: len(library)]  # (N, 2)
    kv_library = EmbeddingLibrary(library.embeddings, library.episode_index, values=values)
    episodes = [int(library.episode_index[r]) for r in (0, 2, 4)]
    batch = _training_batch(kv_library, episodes)
    smoothed = make_step(kv_library, encoder_dir, design="key_value", value_smoothing=1.0)(batch)
    torch.testing.assert_close(
        smoothed[TransitionKey.OBSERVATION][OBS_EPISODE_VALUE][:, 0], torch.tensor([0.5, 11.0, 21.0])
    )  # (0 + 1) / 2, (10 + 12) / 2, (30 + 12) / 2: k = 2 nearest in value space, itself included
    kept = make_step(kv_library, encoder_dir, design="key_value", value_smoothing=0.0)(batch)
    torch.testing.assert_close(kept[TransitionKey.OBSERVATION][OBS_EPISODE_VALUE], values[[0, 2, 4]])
    with pytest.raises(ValueError, match="value_smoothing must be a probability"):
        make_step(kv_library, encoder_dir, design="key_value", value_smoothing=-0.1)
    # scene_change: the neighbours by what the episodes did to the scene, the values still averaged
    scene = torch.tensor([0.0, 50.0, 20.0, 21.0, 0.5] + [1000.0 * i for i in range(1, len(library) - 4)])
    by_scene = make_step(kv_library, encoder_dir, design="key_value", value_smoothing=1.0,
                         value_smoothing_space="scene_change", scene_changes=scene[: len(library), None])  # fmt: skip
    torch.testing.assert_close(
        by_scene(batch)[TransitionKey.OBSERVATION][OBS_EPISODE_VALUE][:, 0], torch.tensor([15.0, 11.0, 15.0])
    )  # rows 0 and 4 changed the scene alike: (0 + 30) / 2; rows 2 and 3: (10 + 12) / 2
    with pytest.raises(ValueError, match="needs the training dataset's scene changes"):
        make_step(kv_library, encoder_dir, design="key_value", value_smoothing=1.0,
                  value_smoothing_space="scene_change")(batch)  # fmt: skip
    with pytest.raises(ValueError, match="value_smoothing_space='outcome'"):
        make_step(kv_library, encoder_dir, design="key_value", value_smoothing_space="outcome")


def test_the_median_reaches_the_policy_for_the_named_state_dimensions_only(library, encoder_dir):
    """value_aggregate='median' through the step: the numbers of value_median_dims take the median of the k, the
    rest the mean; a step saved without these settings (before session 44) takes every number's median. And
    'geometric_median', whose distances are measured over the same numbers."""
    from lerobot_vip.episode_values import OBS_EPISODE_VALUE, geometric_median_weights

    values = torch.tensor([[0.0, -1.0], [1.0, 1.0], [5.0, 1.0]])  # one point x (x, gripper) per episode
    n = min(len(library), 3)
    kv_library = EmbeddingLibrary(library.embeddings[:n], library.episode_index[:n], values=values[:n])
    rows = torch.arange(n)
    step = make_step(kv_library, encoder_dir, design="key_value", value_aggregate="median",
                     value_median_dims=(0,), value_frame_dim=2)  # fmt: skip
    got = step.conditioning_for_rows(rows)[OBS_EPISODE_VALUE]
    torch.testing.assert_close(got, torch.stack([values[:n, 0].median(), values[:n, 1].mean()]))
    saved = step.get_config()
    assert saved["value_median_dims"] == [0] and saved["value_frame_dim"] == 2
    del saved["value_median_dims"], saved["value_frame_dim"]
    old = ViPPromptRetrievalStep(**{**saved, "use_policy_settings": False}, library=kv_library)
    torch.testing.assert_close(
        old.conditioning_for_rows(rows)[OBS_EPISODE_VALUE], values[:n].median(0).values
    )
    # the geometric median over the same dimension: a weighted mean of the k whole values, weights 1 / distance
    geometric = make_step(kv_library, encoder_dir, design="key_value", value_aggregate="geometric_median",
                          value_median_dims=(0,), value_frame_dim=2)  # fmt: skip
    weights = geometric_median_weights(values[:n, :1])
    torch.testing.assert_close(geometric.conditioning_for_rows(rows)[OBS_EPISODE_VALUE], weights @ values[:n])


def test_the_run_up_reaches_a_saved_and_reloaded_step_with_the_librarys_statistics(
    tmp_path, tiny_dataset, encoder_dir, prompt_dir
):
    """--policy.value_runup: the pipeline keeps the library's value statistics in the step's saved state, and the
    reloaded step hands the policy the aggregated plan with its start moved back (episode_values.run_up_plan);
    bad settings are refused with the setting named."""
    from lerobot_vip.episode_values import OBS_EPISODE_VALUE, run_up_plan

    config = tiny_dataset_config(tiny_dataset, encoder_dir, prompt_dir, value_runup=0.05)
    pre, _ = make_vip_pre_post_processors(config, tiny_dataset.meta.stats, dataset_meta=tiny_dataset.meta)
    pre.save_pretrained(tmp_path / "proc")
    loaded = PolicyProcessorPipeline.from_pretrained(
        tmp_path / "proc", config_filename="policy_preprocessor.json"
    )
    step = next(s for s in loaded.steps if isinstance(s, ViPPromptRetrievalStep))
    library = step.library
    assert library.value_mean is not None and step.value_runup == 0.05
    rows = torch.arange(2)
    plain = library.conditioning(rows, "mean", frame_dim=config.value_frame_dim)[1]
    raw = (plain * library.value_std + library.value_mean).reshape(config.value_points, -1)
    expected = (run_up_plan(raw, 0.05).reshape(-1) - library.value_mean) / library.value_std
    torch.testing.assert_close(
        step.conditioning_for_rows(rows)[OBS_EPISODE_VALUE], expected, atol=1e-4, rtol=0
    )
    for bad, match in (
        (dict(value_runup=-0.01), "value_runup must be >= 0"),
        (dict(value_runup=0.05, design="paper"), "needs design='key_value'"),
        (dict(value_runup=0.05, value_aggregate="code_mean"), "an aggregate other than 'code_mean'"),
        (dict(value_runup=0.05, value_runup_progress="speed"), "value_runup_progress='speed': choose one of"),
    ):
        with pytest.raises(ValueError, match=match):
            ViPConfig(**bad)
    with pytest.raises(ValueError, match=r"value_runup_dims=\[7\] names dimensions outside"):
        tiny_dataset_config(tiny_dataset, encoder_dir, prompt_dir, value_runup=0.05, value_runup_dims=(7,))
    with pytest.raises(ValueError, match=r"value_median_dims=\[7\] names dimensions outside the 4 numbers"):
        tiny_dataset_config(
            tiny_dataset, encoder_dir, prompt_dir, value_aggregate="median", value_median_dims=(7,)
        )
    with pytest.raises(ValueError, match="value_runup must be >= 0"):
        make_step(library, encoder_dir, design="key_value", value_runup=-1.0)
    with pytest.raises(ValueError, match="value_runup_progress='speed'"):
        make_step(library, encoder_dir, design="key_value", value_runup=0.05, value_runup_progress="speed")
    # the rule travels with the saved step; "projection" hands over that rule's plan
    assert step.value_runup_progress == "time"
    by_projection = make_step(library, encoder_dir, design="key_value", value_runup=0.05,
                              value_runup_progress="projection", value_aggregate="mean",
                              value_frame_dim=config.value_frame_dim)  # fmt: skip
    expected = (
        run_up_plan(raw, 0.05, progress="projection").reshape(-1) - library.value_mean
    ) / library.value_std
    torch.testing.assert_close(
        by_projection.conditioning_for_rows(rows)[OBS_EPISODE_VALUE], expected, atol=1e-4, rtol=0
    )


@pytest.mark.parametrize(("aggregate", "guidance"), [("mean", 1.0), ("medoid", 1.0), ("mean", 2.5)])
def test_key_value_prompt_retrieves_by_key_and_hands_over_the_values(
    library, encoder_dir, prompt_dir, pixel_encoder, aggregate, guidance
):
    from lerobot_vip.episode_values import OBS_EPISODE_VALUE

    values = torch.randn(len(library), 3, generator=torch.Generator().manual_seed(0))
    kv_library = EmbeddingLibrary(library.embeddings, library.episode_index, values=values)
    step = make_step(
        kv_library, encoder_dir, design="key_value", value_aggregate=aggregate, value_guidance=guidance,
        prompt_video=str(prompt_dir / "right.npy"),
    )  # fmt: skip
    out = run(step, observation(batch=2))
    prompt = torch.from_numpy(pixel_encoder.encode(np.load(prompt_dir / "right.npy")))
    rows = library.topk_set(prompt, 2)
    torch.testing.assert_close(out[OBS_VIDEO_EMBEDDING][0], library.embeddings[rows].mean(0))
    value = out[OBS_EPISODE_VALUE]
    assert value.shape == (2, 3)
    if aggregate == "mean":  # guided: the mean moved away from the library's mean value by the factor g
        mu = values.mean(0)
        torch.testing.assert_close(value[0], mu + guidance * (values[rows].mean(0) - mu))
    else:
        assert any(torch.equal(value[0], values[r]) for r in rows)
