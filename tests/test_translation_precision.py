"""Translation precision (eval/translation_precision.py) on hand-made scores and a tiny in-memory library."""

from __future__ import annotations

import numpy as np
import pytest

from eval.translation_precision import (
    CentredCosineSimilarity,
    CosineSimilarity,
    DVDScore,
    PromptVideos,
    RobotLibrary,
    evaluate,
    format_table,
    resolve_k,
    translation_precision,
)
from lerobot_vip.encoders import (
    Conv3dBackbone,
    Conv3dBackboneConfig,
    PixelStatsEncoder,
    PixelStatsEncoderConfig,
    ViPVideoEncoder,
)
from lerobot_vip.similarity.dvd import DVDSimilarity


def test_precision_counts_top_k():
    successes = {"a": np.array([1, 0, 1, 0, 0, 0, 0, 0, 0, 0], bool), "b": np.array([0] * 9 + [1], bool)}
    scores = np.array(
        [
            [9, 8, 7, 0, 0, 0, 0, 0, 0, 0],  # task a: top-2 = episodes 0, 1 -> 1/2
            [1, 0, 9, 0, 0, 0, 0, 0, 0, 8],  # task a: top-2 = episodes 2, 9 -> 1/2
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 5],  # task b: episode 9 and the first tie (0) -> 1/2
        ],
        dtype=float,
    )
    r = translation_precision(scores, ["a", "a", "b"], successes, k=2)
    assert r["a"]["precision_per_prompt"] == [0.5, 0.5] and r["a"]["base_rate"] == pytest.approx(0.2)
    assert r["a"]["lift"] == pytest.approx(2.5) and r["a"]["num_prompts"] == 2
    assert r["b"]["precision"] == 0.5 and r["b"]["num_positives"] == 1 and r["b"]["library_size"] == 10
    with pytest.raises(KeyError, match="No success flags"):
        translation_precision(scores[:1], ["c"], successes, k=2)
    with pytest.raises(ValueError, match="k=11"):
        translation_precision(scores, ["a", "a", "b"], successes, k=11)


def test_k_is_one_percent_by_default():
    assert resolve_k(800) == 8 and resolve_k(50) == 1 and resolve_k(800, k=3) == 3


def moving_square(direction: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    video = rng.integers(0, 40, (8, 16, 16, 3), dtype=np.uint8)
    for t in range(8):
        x = 2 + t if direction == 0 else 12 - t
        video[t, 6:10, x : x + 3] = 250
    return video


def test_evaluate_end_to_end_with_encoders():
    library = RobotLibrary(
        [moving_square(i % 2, i) for i in range(20)],
        {"right": np.arange(20) % 2 == 0, "left": np.arange(20) % 2 == 1},
        "env1",
    )
    prompts = PromptVideos([moving_square(0, 100), moving_square(1, 101)], ["right", "left"], "wild")
    enc = PixelStatsEncoder(PixelStatsEncoderConfig())
    backbone = Conv3dBackbone(Conv3dBackboneConfig(widths=[4]))
    features = ViPVideoEncoder.from_backbone(backbone, head="none", num_frames=4, image_size=16)
    sims = [
        CosineSimilarity(enc, "pixel_stats"),
        DVDScore(features, DVDSimilarity(features.embedding_dim, 8)),
    ]
    result = evaluate(sims, [library], [prompts], k=4, progress=False)
    r = result["pixel_stats"]["env1"]["wild"]
    assert set(r) == {"right", "left"} and r["right"]["base_rate"] == 0.5 and r["right"]["k"] == 4
    assert r["right"]["precision"] == 1.0 and r["left"]["precision"] == 1.0  # pixel motion separates the two
    assert "dvd" in result and "pixel_stats" in format_table(result)
    with pytest.raises(ValueError, match="unique"):
        evaluate(sims[:1], [library, library], [prompts], k=4, progress=False)


def test_centred_cosine_centres_each_domain():
    enc = PixelStatsEncoder(PixelStatsEncoderConfig(embedding_dim=4))
    rng = np.random.default_rng(0)
    prompts, library = rng.normal(size=(2, 4)), rng.normal(size=(6, 4)) + 5.0
    sim = CentredCosineSimilarity(enc, "pixel_stats", human_mean=np.ones(4))
    got = sim.scores(prompts, library)
    p = (prompts - 1.0) / np.linalg.norm(prompts - 1.0, axis=1, keepdims=True)
    c = library - library.mean(0)
    np.testing.assert_allclose(got, p @ (c / np.linalg.norm(c, axis=1, keepdims=True)).T, rtol=1e-5)
    assert sim.name == "pixel_stats_libcentred"


def test_window_max_similarity_finds_the_episode_whose_window_shows_the_prompt():
    """Temporal focus: a library episode that shows the prompt's clip in one of its windows (and unrelated
    frames around it) scores as high as the clip itself; the whole-episode embedding does not."""
    from eval.translation_precision import WindowMaxSimilarity

    rng = np.random.default_rng(0)
    clip = rng.integers(0, 255, (20, 16, 16, 3), dtype=np.uint8)
    noise = [rng.integers(0, 255, (60, 16, 16, 3), dtype=np.uint8) for _ in range(4)]
    hidden = noise[0].copy()
    hidden[20:40] = clip  # the prompt's action in the episode's middle window
    library = [noise[1], hidden, noise[2], noise[3]]
    enc = PixelStatsEncoder(PixelStatsEncoderConfig(num_frames=6, image_size=16, grid_size=4))
    whole = CosineSimilarity(enc, "pixel_stats")
    windowed = WindowMaxSimilarity(whole, length=20, stride=10)
    assert windowed.name == "pixel_stats_window20s10"
    lib = windowed.embed_library(library)
    assert lib.shape[:2] == (4, 5)  # windows start at 0, 10, 20, 30, 40
    scores = windowed.scores(windowed.embed([clip]), lib)[0]
    assert scores.argmax() == 1 and scores[1] == pytest.approx(1.0, abs=1e-5)
    assert whole.scores(whole.embed([clip]), whole.embed(library))[0][1] < 0.999
    with pytest.raises(ValueError, match="--library-frames 60"):
        windowed.embed_library([clip[:10]])


def test_whitened_cosine_whitens_each_domain_by_its_own_statistics():
    """vip_libwhitened: after whitening, a library's embeddings have zero mean and (shrunk) identity
    covariance, so a library squeezed into one narrow cone is spread out before the cosine."""
    from eval.translation_precision import WhitenedCosineSimilarity, whitening

    rng = np.random.default_rng(0)
    narrow = np.array([5.0, 0, 0, 0]) + rng.normal(size=(400, 4)) * np.array([0.1, 0.05, 0.02, 0.01])
    mean, w = whitening(narrow, shrinkage=0.0)
    white = (narrow - mean) @ w
    np.testing.assert_allclose(np.cov(white, rowvar=False), np.eye(4), atol=1e-8)
    enc = PixelStatsEncoder(PixelStatsEncoderConfig())
    sim = WhitenedCosineSimilarity(
        enc, "pixel_stats", human_embeddings=rng.normal(size=(50, 4)), shrinkage=0.1
    )
    assert sim.name == "pixel_stats_libwhitened"
    scores = sim.scores(rng.normal(size=(3, 4)), narrow)
    assert scores.shape == (3, 400) and np.all(np.abs(scores) <= 1 + 1e-9)

    def unit(x):
        return x / np.linalg.norm(x, axis=1, keepdims=True)

    plain = CosineSimilarity(enc, "c").scores(unit(rng.normal(size=(3, 4))), unit(narrow))
    assert np.ptp(plain, axis=1).max() < 0.1 < np.ptp(scores, axis=1).min()  # the cone spread out


def test_a_window_spec_other_than_length_stride_is_refused_by_name():
    from eval.translation_precision import parse_window

    assert parse_window("20:10") == (20, 10)
    for bad in ("20-10", "20:0", "a:b"):
        with pytest.raises(ValueError, match="--windows"):
            parse_window(bad)


def test_a_research_encoder_records_the_clips_it_saw(tmp_path):
    """An encoder trained on cached clips (eval.bridge) says in metrics.json which caches, scenes and frames it
    saw, so a named variant is never mistaken for the paper setting."""
    import json

    from eval.bridge.camera_before_after import record_training_data

    (tmp_path / "metrics.json").write_text(json.dumps({"validation_top1": 0.5}))
    paper = record_training_data(tmp_path, ["c/train_n100_s0.npz"], "c/validation_n12_s300000.npz", "paper")
    assert (
        paper["training_scenes"] == "wild only"
        and not paper["agent_agnostic"]
        and not paper["family_distractors"]
    )
    both = record_training_data(
        tmp_path,
        ["c/train_n100_s0_aa.npz", "c/train_workspace_n120_s800000_scene2_aa.npz"],
        "c/v_aa.npz",
        "x",
    )
    assert both["training_scenes"] == "wild+workspace (named variant)" and both["agent_agnostic"]
    assert json.loads((tmp_path / "metrics.json").read_text())["training_caches"][1].startswith(
        "train_workspace"
    )
    assert json.loads((tmp_path / "metrics.json").read_text())["validation_top1"] == 0.5  # the rest kept
    fd = record_training_data(tmp_path, ["c/train_n100_s0_fd.npz"], "c/validation_n12_s300000_fd.npz")
    assert fd["family_distractors"] and fd["setting"] == "x"  # an untagged call keeps the recorded setting


def test_actor_offset_measure_counts_the_positives_in_each_prompts_top_k_and_the_first_hop():
    """eval.bridge.actor_offset.measure on a toy encoder: drawer prompts point where the drawer positives lie, cup
    prompts at a negative, so precision is 1 and 0; wild drawer prompts' nearest workspace prompts are drawer ones."""
    from eval.bridge.actor_offset import TASKS, measure

    class Toy:  # encode_batch: the clip's first pixel's RGB as its embedding
        def encode_batch(self, clips):
            return np.stack([np.asarray(c[0, 0, 0], float) for c in clips])

    def clip(rgb):
        return np.broadcast_to(np.asarray(rgb, np.uint8), (2, 4, 4, 3)).copy()

    n = 200
    frames = np.stack(
        [clip((200, 1, 1) if i < 20 else (1, 1 + i % 50, 200)) for i in range(n)]
    )  # 20 drawer positives
    outcomes = {t: np.zeros(n, bool) for t in TASKS}
    outcomes["close_drawer"][:20] = True
    outcomes["push_cup_forward"][100:104] = True  # far from where the cup prompts point
    clips = {tier: {"close_drawer": [clip((210, 2, 1))] * 2, "push_cup_forward": [clip((1, 220, 5))] * 2,
                    "turn_faucet_right": [clip((1, 1, 230))] * 2} for tier in ("wild", "workspace")}  # fmt: skip
    result = measure(Toy(), frames, outcomes, clips)
    cell = {(c["tier"], c["task"], c["knn_k"]): c for c in result["cells"]}
    assert (
        cell["wild", "close_drawer", "1%"]["k"] == 2
        and cell["wild", "close_drawer", "1%"]["precision"] == 1.0
    )
    assert (
        cell["wild", "close_drawer", "3%"]["precision"] == 1.0
        and cell["wild", "close_drawer", "3%"]["base_rate"] == 0.1
    )
    assert cell["workspace", "push_cup_forward", "1%"]["precision"] == 0.0
    assert result["first_hop"]["close_drawer"] == 0.4  # 2 of its 5 nearest workspace prompts are drawer ones
    assert result["self_knn"]["close_drawer"] == 1.0
