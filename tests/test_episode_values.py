"""episode_values: the key/value library's values v^r and how k retrieved values combine."""

import numpy as np
import pytest
import torch

from lerobot_vip.embedding_library import EmbeddingLibrary
from lerobot_vip.episode_values import (
    aggregate_values,
    check_value_guidance,
    geometric_median_weights,
    medoid_row,
    mode_rows,
    occupancy_flow,
    resample_trajectory,
    run_up_plan,
    standardise,
)


def test_resampling_keeps_first_and_last_frame_and_interpolates():
    states = np.stack([np.arange(11, dtype=np.float32), np.zeros(11, dtype=np.float32)], axis=1)  # (11, 2)
    out = resample_trajectory(states, 3)
    np.testing.assert_allclose(out, [[0, 0], [5, 0], [10, 0]])
    np.testing.assert_allclose(resample_trajectory(states[:1], 2), [[0, 0], [0, 0]])  # one frame: repeated
    with pytest.raises(ValueError, match="value_points must be >= 2"):
        resample_trajectory(states, 1)


def test_medoid_is_the_retrieved_episode_nearest_the_mean_key():
    keys = torch.tensor([[1.0, 0.0], [0.8, 0.6], [0.6, 0.8], [0.0, 1.0]])  # unit norm
    assert medoid_row(keys, torch.tensor([0, 1, 2])) == 1
    assert medoid_row(keys, torch.tensor([3, 2])) in (2, 3)
    values = torch.arange(8.0).reshape(4, 2)
    torch.testing.assert_close(aggregate_values(values, keys, torch.tensor([0, 1, 2]), "medoid"), values[1])
    torch.testing.assert_close(
        aggregate_values(values, keys, torch.tensor([0, 2]), "mean"), values[[0, 2]].mean(0)
    )
    code_mean = aggregate_values(
        values, keys, torch.tensor([2, 0]), "code_mean"
    )  # the k values, in row order
    torch.testing.assert_close(code_mean, torch.cat([values[2], values[0]]))
    with pytest.raises(ValueError, match="value_aggregate='max'"):
        aggregate_values(values, keys, torch.tensor([0]), "max")


def test_guidance_moves_the_aggregate_away_from_the_library_mean():
    # 2 positives at (3, 3), 4 others at (0, 0): a retrieval of k = 2 at precision 0.5 averages to (1.5, 1.5)
    values = torch.tensor([[3.0, 3.0]] * 2 + [[0.0, 0.0]] * 4)
    keys = torch.nn.functional.normalize(torch.ones(6, 2), dim=1)
    mu = values.mean(0)  # (1, 1), the library's mean value
    rows = torch.tensor([0, 2])
    torch.testing.assert_close(aggregate_values(values, keys, rows, "mean", 1.0), torch.tensor([1.5, 1.5]))
    guided = aggregate_values(values, keys, rows, "mean", 3.0)
    torch.testing.assert_close(guided, mu + 3.0 * (torch.tensor([1.5, 1.5]) - mu))  # (2.5, 2.5)
    assert torch.dist(guided, values[0]) < torch.dist(aggregate_values(values, keys, rows, "mean"), values[0])
    torch.testing.assert_close(
        aggregate_values(values, keys, torch.tensor([0]), "medoid", 2.0), mu + 2.0 * (values[0] - mu)
    )
    with pytest.raises(ValueError, match="code_mean"):
        aggregate_values(values, keys, rows, "code_mean", 2.0)
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match="value_guidance must be > 0"):
            check_value_guidance(bad, "ViPConfig")


def test_the_mode_is_the_plan_of_the_larger_group_not_the_blur_between_two():
    # 5 plans that push early, 3 that push late (values: one 2-d plan per episode), and one unrelated episode
    early, late = torch.tensor([1.0, 0.0]), torch.tensor([0.0, 1.0])
    values = torch.stack(
        [early + 0.01 * i for i in range(5)] + [late + 0.01 * i for i in range(3)] + [late * 9]
    )
    keys = torch.nn.functional.normalize(torch.randn(9, 4, generator=torch.Generator().manual_seed(0)), dim=1)
    rows = torch.arange(8)  # the 8 retrieved; row 8 not among them
    chosen = mode_rows(values, rows)
    assert len(chosen) == 4 and set(chosen.tolist()) <= {
        0,
        1,
        2,
        3,
        4,
    }  # half of the 8, all from the larger group
    mode = aggregate_values(values, keys, rows, "mode")
    torch.testing.assert_close(mode, values[chosen].mean(0))
    assert torch.dist(mode, early) < 0.05 < torch.dist(aggregate_values(values, keys, rows, "mean"), early)
    assert mode_rows(values, torch.tensor([6])).tolist() == [6]  # one retrieved: itself


def test_the_median_is_not_dragged_off_by_a_few_far_plans():
    # 7 plans starting at the lever (x ~ -0.22) and 2 far to its right; the median start stays at the lever
    starts = torch.tensor([-0.25, -0.24, -0.23, -0.22, -0.22, -0.21, -0.20, 0.05, 0.10])
    values = torch.stack([starts, starts + 0.1], dim=1)  # (9, 2): a start and an end per plan
    keys = torch.nn.functional.normalize(
        torch.randn(10, 4, generator=torch.Generator().manual_seed(0)), dim=1
    )
    values = torch.cat([values, torch.tensor([[5.0, 5.0]])])  # row 9: not retrieved
    rows = torch.arange(9)
    median = aggregate_values(values, keys, rows, "median")
    torch.testing.assert_close(median, torch.tensor([-0.22, -0.12]))
    mean = aggregate_values(values, keys, rows, "mean")
    assert mean[0] > -0.16  # the mean start is dragged 6 cm to the right
    # per number: each dimension's own median, not one row's
    mixed = torch.tensor([[0.0, 9.0], [1.0, 0.0], [2.0, 1.0]])
    torch.testing.assert_close(
        aggregate_values(mixed, keys[:3], torch.arange(3), "median"), torch.tensor([1.0, 1.0])
    )
    # the interquartile mean: of the 9 starts, the lowest 2 and the highest 2 dropped, the middle 5 averaged
    trimmed = aggregate_values(values, keys, rows, "trimmed_mean")
    torch.testing.assert_close(trimmed[0], starts.sort().values[2:7].mean())
    assert mean[0] > trimmed[0] > median[0] - 0.01


def test_the_median_of_the_hands_position_and_the_mean_of_the_gripper():
    # 3 plans of P = 2 points x S = 2 numbers (x, gripper), row-major: (x0, g0, x1, g1)
    values = torch.tensor([[0.0, -1.0, 10.0, -1.0], [1.0, 1.0, 20.0, 1.0], [5.0, 1.0, 90.0, 1.0]])
    keys = torch.nn.functional.normalize(torch.randn(3, 4, generator=torch.Generator().manual_seed(0)), dim=1)
    rows = torch.arange(3)
    mixed = aggregate_values(values, keys, rows, "median", median_dims=(0,), frame_dim=2)
    torch.testing.assert_close(mixed, torch.tensor([1.0, 1 / 3, 20.0, 1 / 3]))  # x: median; gripper: mean
    every = aggregate_values(values, keys, rows, "median")  # no dims: every number's median, the gripper at 1
    torch.testing.assert_close(every, torch.tensor([1.0, 1.0, 20.0, 1.0]))
    torch.testing.assert_close(
        aggregate_values(values, keys, rows, "median", median_dims=(0, 1), frame_dim=2), every
    )
    with pytest.raises(ValueError, match=r"outside the 2 numbers per plan point"):
        aggregate_values(values, keys, rows, "median", median_dims=(2,), frame_dim=2)
    with pytest.raises(ValueError, match="not points x 3 state numbers"):
        aggregate_values(values, keys, rows, "median", median_dims=(0,), frame_dim=3)


def test_the_geometric_median_is_a_weighted_mean_of_whole_plans_robust_to_far_ones():
    # five straight pushes at x ~ 0 (2 points x (x, y)) and two far ones, crossing over: the per-number median
    # takes its start from one plan and its end from another; the geometric median stays a weighted mean of plans
    plans = torch.tensor(
        [
            [0.00, 0.0, 0.00, 1.0],
            [0.01, 0.0, 0.01, 1.0],
            [-0.01, 0.0, -0.01, 1.0],
            [0.02, 0.0, 0.02, 1.0],
            [-0.02, 0.0, -0.02, 1.0],
            [3.0, 0.0, -3.0, 1.0],
            [3.0, 0.0, -3.0, 1.0],
        ]
    )
    keys = torch.nn.functional.normalize(torch.randn(7, 4, generator=torch.Generator().manual_seed(0)), dim=1)
    rows = torch.arange(7)
    geometric = aggregate_values(plans, keys, rows, "geometric_median")
    mean = aggregate_values(plans, keys, rows, "mean")
    assert abs(mean[0]) > 0.8  # the two far plans drag the mean's start 86 cm off
    assert abs(geometric[0]) < 0.05 and abs(geometric[2]) < 0.05  # the geometric median: at the five
    assert abs(geometric[0] - geometric[2]) < 0.01  # and straight, like each of them
    # the point with the least summed distance: no small move of it lowers the sum
    summed = lambda m: torch.linalg.vector_norm(plans - m, dim=1).sum()  # noqa: E731
    for step in torch.eye(4) * 1e-3:
        assert summed(geometric) <= summed(geometric + step) + 1e-6
        assert summed(geometric) <= summed(geometric - step) + 1e-6
    weights = geometric_median_weights(plans)
    torch.testing.assert_close(weights.sum(), torch.tensor(1.0))
    assert weights[5] < weights[0]
    # over dims (0,) of S = 2 only, the distances ignore y; the same weights still average y (all 0 / 1 here)
    on_x = aggregate_values(plans, keys, rows, "geometric_median", median_dims=(0,), frame_dim=2)
    torch.testing.assert_close(on_x[[1, 3]], torch.tensor([0.0, 1.0]))
    assert abs(on_x[0]) < 0.05
    # a single retrieved plan is its own geometric median
    torch.testing.assert_close(aggregate_values(plans, keys, torch.tensor([3]), "geometric_median"), plans[3])


def test_library_hands_over_mean_key_and_aggregated_value():
    embeddings = torch.tensor([[2.0, 0.0], [1.6, 1.2], [0.0, 3.0]])
    values, _, _ = standardise(torch.tensor([[0.0], [1.0], [5.0]]))
    library = EmbeddingLibrary(embeddings, torch.tensor([10, 11, 12]), values=values)
    embedding, value = library.conditioning(torch.tensor([0, 1]), "medoid")
    torch.testing.assert_close(embedding, embeddings[:2].mean(0))
    assert value.item() in (values[0].item(), values[1].item())
    assert torch.equal(library.rows_of_episodes(torch.tensor([12, 10])), torch.tensor([2, 0]))
    with pytest.raises(KeyError, match=r"Episodes \[13\] are not in the embedding library"):
        library.rows_of_episodes(torch.tensor([13]))
    assert EmbeddingLibrary(embeddings).conditioning(torch.tensor([0]))[1] is None  # the paper's library
    with pytest.raises(ValueError, match="one row per embedding"):
        EmbeddingLibrary(embeddings, values=torch.zeros(2, 1))


def test_the_run_up_moves_the_plans_start_back_along_its_direction_and_keeps_its_end():
    """A window's plan: the start held over the reach (points 0-2), then a straight push of 0.2 m along x."""
    xs = [0.0, 0.0, 0.0, 0.05, 0.1, 0.15, 0.2]
    plan = torch.tensor([[x, 0.3, 0.05, -1.0] for x in xs])  # (7, 4): x, y, z, gripper
    moved = run_up_plan(plan, 0.05, dims=(0, 1))
    torch.testing.assert_close(moved[:3, 0], torch.full((3,), -0.05))  # the start (and the reach) 5 cm back
    torch.testing.assert_close(moved[-1], plan[-1])  # the end kept
    # the points between move in proportion to what is left of the plan: the push is now 0.25 m, uniform
    torch.testing.assert_close(moved[3:, 0], torch.tensor([0.0125, 0.075, 0.1375, 0.2]))
    torch.testing.assert_close(
        moved[:, 1:], plan[:, 1:]
    )  # y (no travel along it), z and the gripper untouched
    # along a diagonal the start moves back along the diagonal
    diagonal = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.3, 0.4, 0.0, 1.0]])
    torch.testing.assert_close(run_up_plan(diagonal, 0.1)[0, :2], torch.tensor([-0.06, -0.08]))
    # a plan that does not move has no direction: unchanged; bad dims are refused
    still = torch.zeros(5, 4)
    assert torch.equal(run_up_plan(still, 0.05), still)
    with pytest.raises(ValueError, match="dims inside its 4 state numbers"):
        run_up_plan(plan, 0.05, dims=(4,))
    # a straight plan at constant speed: both progress rules are the same stretch
    torch.testing.assert_close(run_up_plan(plan, 0.05, progress="projection"), moved)
    with pytest.raises(ValueError, match="progress='speed': choose one of"):
        run_up_plan(plan, 0.05, progress="speed")


def test_the_run_up_by_time_stretches_a_plan_that_doubles_back_evenly_and_by_projection_jumps():
    """A median of k plans can move back before it moves on: after the held start (points 0-1) x goes
    0 -> -0.02 -> 0.1. By time each point after the hold moves back by d (1 - its share of the time); by projection
    the point behind the start counts as progress 0 and moves back by the whole d."""
    xs = [0.0, 0.0, -0.02, 0.1]
    plan = torch.tensor([[x, 0.3] for x in xs])  # (4, 2)
    by_time = run_up_plan(plan, 0.04, progress="time")
    torch.testing.assert_close(
        by_time[:, 0], torch.tensor([-0.04, -0.04, -0.02 - 0.02, 0.1])
    )  # phi 0, 0, 1/2, 1
    by_projection = run_up_plan(plan, 0.04, progress="projection")
    torch.testing.assert_close(
        by_projection[:, 0], torch.tensor([-0.04, -0.04, -0.06, 0.1])
    )  # phi 0, 0, 0, 1
    # a plan with no held start (an episode's): progress counts from its first point
    moving = torch.tensor([[0.0, 0.0], [0.05, 0.0], [0.1, 0.0]])
    torch.testing.assert_close(run_up_plan(moving, 0.02)[:, 0], torch.tensor([-0.02, 0.04, 0.1]))


def test_the_library_runs_up_the_aggregated_plan_in_its_own_units():
    """value_runup through EmbeddingLibrary.conditioning: the standardised aggregate is un-standardised with the
    library's statistics, moved, standardised again; a library without the statistics refuses, and attaching
    them from other values is refused."""
    raw = torch.tensor(
        [[[0.0, 0.3], [0.0, 0.3], [0.2, 0.3]], [[0.02, 0.32], [0.02, 0.32], [0.22, 0.30]]]
    ).reshape(2, -1)  # two plans, 3 points x (x, y)
    values, mean, std = standardise(raw)
    library = EmbeddingLibrary(torch.eye(2), values=values, value_mean=mean, value_std=std)
    rows = torch.tensor([0, 1])
    _, plain = library.conditioning(rows, "mean", frame_dim=2)
    _, moved = library.conditioning(rows, "mean", frame_dim=2, value_runup=0.05)
    expected = run_up_plan((plain * std + mean).reshape(3, 2), 0.05).reshape(-1)
    torch.testing.assert_close(moved * std + mean, expected, atol=1e-5, rtol=0)
    assert float((moved * std + mean)[0]) < float((plain * std + mean)[0]) - 0.04  # the start went back in x
    bare = EmbeddingLibrary(torch.eye(2), values=values)
    with pytest.raises(ValueError, match="value statistics.*eval.policy_ceiling"):
        bare.conditioning(rows, "mean", frame_dim=2, value_runup=0.05)
    with pytest.raises(ValueError, match="are not the ones this library holds"):
        bare.attach_value_statistics(raw.flip(0))  # the rows of another order
    bare.attach_value_statistics(raw)
    torch.testing.assert_close(bare.conditioning(rows, "mean", frame_dim=2, value_runup=0.05)[1], moved)
    with pytest.raises(ValueError, match="points x 4 state numbers; this value has 6"):
        library.conditioning(rows, "mean", frame_dim=4, value_runup=0.05)


def test_standardise_gives_zero_mean_unit_std():
    values = torch.randn(50, 4) * 3 + 7
    z, mean, std = standardise(values)
    torch.testing.assert_close(z.mean(0), torch.zeros(4), atol=1e-5, rtol=0)
    torch.testing.assert_close(z.std(0), torch.ones(4), atol=1e-5, rtol=0)
    torch.testing.assert_close(z * std + mean, values)


def test_scene_changes_are_each_episodes_last_minus_first_object_state(tiny_dataset):
    import pyarrow.parquet as pq

    from lerobot_vip.episode_values import scene_changes_from_dataset_root

    root = tiny_dataset.root
    table = pq.read_table(sorted(root.glob("data/*/*.parquet"))[0]).to_pandas()
    episodes, changes = scene_changes_from_dataset_root(root)
    assert changes.shape == (len(episodes), 3)
    for row, episode in enumerate(episodes.tolist()):
        states = np.stack(
            table[table.episode_index == episode].sort_values("frame_index")["observation.environment_state"]
        )
        np.testing.assert_allclose(changes[row].numpy(), states[-1] - states[0], rtol=1e-5, atol=1e-6)
    _, chosen = scene_changes_from_dataset_root(root, dims=(2, 0))
    torch.testing.assert_close(chosen, changes[:, [2, 0]])
    with pytest.raises(ValueError, match=r"scene_change_dims \[5\] do not index the 3 values"):
        scene_changes_from_dataset_root(root, dims=(5,))


def test_occupancy_is_where_the_frames_were_and_flow_which_way_they_moved():
    low, high = np.zeros(2), np.ones(2)  # a 3 x 3 grid of centres 0, 0.5, 1 per axis, cell width 0.5
    still = np.tile([[0.5, 0.5, 9.0]], (10, 1))  # (L, S): x, y and a third feature the grid ignores
    value = occupancy_flow(still, (3, 3), low, high)
    occupancy, flow = value[:9], value[9:].reshape(9, 2)
    assert value.shape == (9 * 3,)
    assert occupancy.sum() == pytest.approx(1.0) and int(np.argmax(occupancy)) == 4  # the centre cell
    np.testing.assert_allclose(flow, 0.0)
    rightwards = np.stack([np.linspace(0.0, 1.0, 11), np.full(11, 0.5), np.zeros(11)], 1)
    flow = occupancy_flow(rightwards, (3, 3), low, high)[9:].reshape(9, 2)
    assert flow[:, 0].sum() > 0 and np.allclose(flow[:, 1], 0.0, atol=1e-7)  # +x, nothing along y
    # 10 steps of 0.1 = 0.2 cells each, spread over the cells: the flow sums to 10 * 0.2 / 11 frames
    assert flow[:, 0].sum() == pytest.approx(2.0 / 11, rel=1e-5)


def test_the_mean_of_occupancy_values_is_the_value_of_the_pooled_frames():
    """Why the representation exists: the mean of k values is again one value, of all their frames together,
    whichever episode made which move when (a mean of trajectories resampled in time is not)."""
    rng = np.random.default_rng(0)
    low, high = np.zeros(3), np.ones(3)
    first = rng.uniform(0, 1, size=(12, 3))
    second = np.concatenate([first[-1:], rng.uniform(0, 1, size=(11, 3))])  # starts where the first ends
    mean = (occupancy_flow(first, (4, 4, 2), low, high) + occupancy_flow(second, (4, 4, 2), low, high)) / 2
    pooled = occupancy_flow(np.concatenate([first, second]), (4, 4, 2), low, high)
    np.testing.assert_allclose(mean, pooled, rtol=1e-5, atol=1e-6)
    # the same move made early or late in an episode: one occupancy value, two different trajectories
    move = np.stack([np.full(6, 0.5), np.linspace(0.2, 0.8, 6), np.zeros(6)], 1)
    early = np.concatenate([move, np.tile(move[-1:], (6, 1))])
    late = np.concatenate([np.tile(move[:1], (6, 1)), move])
    a, b = occupancy_flow(early, (4, 4, 2), low, high), occupancy_flow(late, (4, 4, 2), low, high)
    occupancy_gap = np.abs(a[:32] - b[:32]).sum()  # only where the hand waited differs: the start or the end
    assert np.allclose(a[32:], b[32:], atol=1e-6)  # the same flow
    assert occupancy_gap < np.abs(resample_trajectory(early, 5) - resample_trajectory(late, 5)).sum()


def test_occupancy_values_of_a_dataset_and_their_bad_input(tiny_dataset):
    from lerobot_vip.episode_values import episode_values_from_dataset_root, occupancy_bounds

    root = tiny_dataset.root
    episodes, values = episode_values_from_dataset_root(root, "occupancy", 13, grid=(3, 3))
    assert values.shape == (len(episodes), 9 * 3)
    torch.testing.assert_close(values[:, :9].sum(1), torch.ones(len(episodes)))  # each a distribution
    _, trajectories = episode_values_from_dataset_root(root, "trajectory", 5)
    assert trajectories.shape == (len(episodes), 5 * 4)
    _, both = episode_values_from_dataset_root(root, "trajectory+occupancy", 5, grid=(3, 3))
    torch.testing.assert_close(both, torch.cat([trajectories, values], dim=1))  # side by side, plan first
    with pytest.raises(
        ValueError, match=r"occupancy_grid \[2, 2, 2, 2, 2\] must give >= 1 cells along each of 1..4"
    ):
        episode_values_from_dataset_root(root, "occupancy", 13, grid=(2, 2, 2, 2, 2))
    with pytest.raises(ValueError, match="value_representation='heatmap' is not supported"):
        episode_values_from_dataset_root(root, "heatmap", 13)
    with pytest.raises(ValueError, match="do not spread along every axis"):
        occupancy_bounds([np.zeros((5, 2))], 2)
