"""eval.policy_ceiling: oracle / random / sweep conditions, through LeRobot's rollout on a tiny checkpoint."""

import numpy as np
import pytest
import torch
from conftest import train_tiny_vip

from eval.policy_ceiling import ConditionError, condition_embeddings, evaluate_checkpoint, library_outcomes
from eval.translation_precision import library_separability


@pytest.fixture
def library():
    """8 episodes, D = 2: positives (0, 1, 2) sit at (1, 0), negatives at (0, 1)."""
    positives = np.array([1, 1, 1, 0, 0, 0, 0, 0], dtype=bool)
    embeddings = torch.tensor([[1.0, 0.0] if p else [0.0, 1.0] for p in positives])
    return embeddings, positives


def test_oracle_conditions_use_only_positive_episodes(library):
    embeddings, positives = library
    rng = np.random.default_rng(0)
    for vector in condition_embeddings("oracle_k", "t", embeddings, positives, 3, 4, rng):
        torch.testing.assert_close(vector, torch.tensor([1.0, 0.0]))
    (one,) = condition_embeddings("oracle_1", "t", embeddings, positives, 3, 1, rng)
    torch.testing.assert_close(one, torch.tensor([1.0, 0.0]))
    (mean,) = condition_embeddings("library_mean", "t", embeddings, positives, 3, 4, rng)
    torch.testing.assert_close(mean, embeddings.mean(0))


@pytest.mark.parametrize(("p", "expected"), [(0.0, [0.0, 1.0]), (0.5, [0.5, 0.5]), (1.0, [1.0, 0.0])])
def test_sweep_mixes_positives_at_the_given_precision(library, p, expected):
    embeddings, positives = library
    for vector in condition_embeddings(
        f"sweep_p{p:g}", "t", embeddings, positives, 2, 3, np.random.default_rng(1)
    ):
        torch.testing.assert_close(vector, torch.tensor(expected))


def test_too_few_positives_names_task_library_and_counts(library):
    embeddings, positives = library
    with pytest.raises(ConditionError, match=r"close_drawer.*'lib'.*3 positives and 5 negatives out of 8"):
        condition_embeddings(
            "oracle_k", "close_drawer", embeddings, positives, 4, 1, np.random.default_rng(0), "lib"
        )
    with pytest.raises(ConditionError, match="negative"):
        condition_embeddings("sweep_p0", "t", embeddings, positives, 6, 1, np.random.default_rng(0))


def test_library_separability_counts_same_task_neighbours(library):
    embeddings, positives = library
    sep = library_separability(embeddings.numpy(), {"t": positives}, k=2, tasks=("t",))
    assert sep["t"]["precision"] == 1.0 and sep["t"]["base_rate"] == 3 / 8
    assert 0.0 < sep["mean_pairwise_cosine"] < 1.0


@pytest.fixture(scope="module")
def tabletop_checkpoint(tmp_path_factory, encoder_dir):
    """8 TableTop play episodes at 32 px, embedded, trained for 2 steps with lerobot-train."""
    from dataset_builders.build_play_dataset import main as build

    root = tmp_path_factory.mktemp("ceiling")
    play = root / "play"
    build(
        [
            "--out",
            str(play),
            "--episodes",
            "8",
            "--workers",
            "1",
            "--image-size",
            "32",
            "--encoder",
            str(encoder_dir),
        ]
    )
    return train_tiny_vip("local/play", play, encoder_dir, root / "train", steps=2), play


def test_conditions_run_through_lerobot_rollout(tabletop_checkpoint):
    checkpoint, play = tabletop_checkpoint
    result = evaluate_checkpoint(
        checkpoint, play, 1, ("close_drawer",), ["library_mean", "random"], episodes=2, draws=2
    )
    assert [c["condition"] for c in result["cells"]] == ["library_mean", "random"]
    for cell in result["cells"]:
        assert cell["episodes"] == 2 and 0.0 <= cell["success"] <= 1.0 and cell["k"] == 2
    assert result["separability"]["library_size"] == 8


def test_a_folder_that_is_no_checkpoint_is_named(tmp_path, tabletop_checkpoint):
    _, play = tabletop_checkpoint
    with pytest.raises(FileNotFoundError, match="not a ViP checkpoint folder"):
        evaluate_checkpoint(tmp_path, play, 1, ("close_drawer",), ["random"], episodes=1, draws=1)


def test_a_dataset_other_than_the_checkpoints_is_refused(tabletop_checkpoint, tmp_path):
    from dataset_builders.build_play_dataset import main as build

    _, play = tabletop_checkpoint
    other = tmp_path / "other"
    build(["--out", str(other), "--episodes", "3", "--workers", "1", "--image-size", "32"])
    with pytest.raises(ValueError, match="holds 8 episodes .* labels 3"):
        library_outcomes(other, torch.arange(8))
    assert library_outcomes(play, torch.arange(8))["close_drawer"].shape == (8,)
