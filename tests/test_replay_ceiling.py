"""eval.replay_ceiling: replaying a recorded play episode under its own seed redoes exactly what it did."""

import pytest

from dataset_builders.build_play_dataset import load_episode_outcomes, main
from eval.replay_ceiling import load_episodes, replay


@pytest.fixture(scope="module")
def play(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "play"
    main(["--out", str(out), "--episodes", "3", "--workers", "1", "--image-size", "32", "--seed", "11"])
    return out


@pytest.mark.parametrize("task", ["close_drawer", "turn_faucet_left", "push_cup_left"])
def test_open_loop_replay_under_the_recorded_seed_reproduces_the_outcome(play, task):
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

    outcomes = load_episode_outcomes(play)["episodes"]
    recorded = load_episodes(play)
    assert sorted(recorded) == [0, 1, 2] and recorded[0]["actions"].shape == (60, 4)
    env = TableTopEnv(task=task, obs_type="state")
    for o in outcomes:
        assert replay(env, recorded[o["episode_index"]], o["seed"], "open_loop") == o["success"][task]
    assert isinstance(replay(env, recorded[0], 123, "keypoints"), bool)
    with pytest.raises(ValueError, match="open_loop"):
        replay(env, recorded[0], 0, "teleport")


def test_main_writes_the_cells_with_command_and_versions(play, tmp_path):
    import json

    from eval.replay_ceiling import main as replay_main

    out = tmp_path / "replay.json"
    replay_main(
        ["--dataset", str(play), "--tasks", "turn_faucet_left", "--episodes", "2", "--json", str(out)]
    )
    result = json.loads(out.read_text())
    assert result["command"].startswith("python -m eval.replay_ceiling --dataset")
    assert {"python", "torch", "lerobot", "mujoco"} <= set(result["versions"])
    assert [c["mode"] for c in result["cells"]] == ["open_loop", "keypoints"]


def test_tracking_an_episodes_own_plan_brings_the_hand_where_the_episode_went(play):
    import numpy as np

    from eval.replay_ceiling import track_plan
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
    from lerobot_vip.episode_values import resample_trajectory

    outcomes = load_episode_outcomes(play)["episodes"]
    recorded = load_episodes(play)
    env = TableTopEnv(task="close_drawer", obs_type="state")
    for o in outcomes:
        state = recorded[o["episode_index"]]["state"]  # (60, 4): end-effector xyz, gripper
        plan = resample_trajectory(state, 13)
        assert isinstance(track_plan(env, plan, o["seed"], steps=len(state)), bool)
        reached = np.linalg.norm(env.ee_pos() - state[-1, :3])
        travelled = np.linalg.norm(state[-1, :3] - state[0, :3])
        assert reached < 0.04 and travelled > 0.1, (
            reached,
            travelled,
        )  # play: 14-39 cm travelled, <= 3.3 cm off


def test_a_short_plan_is_held_to_the_episodes_end_and_aggregates_run_up_as_the_library_does(play):
    """A segment window's 40-frame plan against the env's 60 steps: tracked, then held still to the last step,
    where the env reports its test; aggregate_plan is the retrieval step's median (x, y, z; the gripper's mean)
    then run_up_plan, on raw plans."""
    import numpy as np
    import torch

    from eval.replay_ceiling import aggregate_plan, track_plan
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
    from lerobot_vip.episode_values import resample_trajectory, run_up_plan

    recorded = load_episodes(play)
    env = TableTopEnv(task="close_drawer", obs_type="state")
    plan = resample_trajectory(recorded[0]["state"][:40], 13)
    assert isinstance(track_plan(env, plan, 5, steps=40), bool)
    assert env._step_count == env.episode_length == 60
    held = env.ee_pos()
    np.testing.assert_allclose(held, plan[-1, :3], atol=0.04)  # the hand stayed about where the plan ended
    plans = np.stack([resample_trajectory(recorded[e]["state"], 13) for e in (0, 1, 2)])  # (3, 13, 4)
    median = aggregate_plan(plans, "median")
    np.testing.assert_allclose(median[:, :3], np.median(plans[:, :, :3], axis=0), atol=1e-5)
    np.testing.assert_allclose(median[:, 3], plans[:, :, 3].mean(0), atol=1e-5)
    moved = aggregate_plan(plans, "median", runup=0.03)
    np.testing.assert_allclose(moved, run_up_plan(torch.as_tensor(median), 0.03).numpy(), atol=1e-5)
