"""Agent-agnostic frames (issue 10, item 3): the manipulator is gone, the scene and the simulation are not."""

from __future__ import annotations

import numpy as np
import pytest

from dataset_builders.human_videos.generate import ClipRequest, generate_clip
from dataset_builders.human_videos.splits import Job
from dataset_builders.human_videos.workspace import generate_workspace_clip
from lerobot_vip.agent_agnostic import HIDDEN_GROUP, hidden_bodies, robot_bodies
from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv


def _frame_motion(frames: np.ndarray) -> float:
    """Mean absolute change between consecutive frames of a (T, H, W, 3) clip."""
    f = frames.astype(np.int32)
    return float(np.abs(f[1:] - f[:-1]).mean())


def test_robot_left_out_of_the_frame_while_the_env_is_unchanged():
    env = TableTopEnv(variant=1, image_size=(48, 48))
    try:
        env.reset(seed=0)
        with_arm, without_arm = env.render(), env.render_agent_agnostic()
        assert np.abs(with_arm.astype(int) - without_arm).mean() > 0.5  # the arm was in the picture
        np.testing.assert_array_equal(env.render(), with_arm)  # the policy's view is restored
        state = env.environment_state().copy()
        for _ in range(5):  # lift the arm: it moves, no object does
            env.step(np.array([0.0, 0.0, 1.0, 0.0], dtype=np.float32))
        np.testing.assert_allclose(env.environment_state(), state, atol=1e-4)
        assert np.abs(env.render().astype(int) - with_arm).mean() > 0.3
        # without the arm, the frame shows the objects only, and they did not move
        np.testing.assert_array_equal(env.render_agent_agnostic(), without_arm)
    finally:
        env.close()


def test_hidden_bodies_restores_groups_and_refuses_a_scene_without_the_robot():
    env = TableTopEnv(variant=2, image_size=(32, 32))
    try:
        model = env.model
        bodies = robot_bodies(model)
        geoms = np.isin(model.geom_bodyid, bodies)
        before = model.geom_group.copy(), model.site_group.copy()
        with hidden_bodies(model, bodies):
            assert (model.geom_group[geoms] == HIDDEN_GROUP).all()
            assert (model.geom_group[~geoms] != HIDDEN_GROUP).all()  # the scene stays visible
        np.testing.assert_array_equal(model.geom_group, before[0])
        np.testing.assert_array_equal(model.site_group, before[1])
    finally:
        env.close()
    import mujoco

    with pytest.raises(ValueError, match="no body named vx300s"):
        robot_bodies(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"))


@pytest.mark.parametrize("class_name", ["Pretending to poke something", "Closing something"])
def test_human_clip_without_the_hand_is_the_same_simulation(class_name):
    request = ClipRequest(class_name, seed=11, num_frames=6, size=48)
    normal = generate_clip(request)
    agnostic = generate_clip(ClipRequest(class_name, seed=11, num_frames=6, size=48, agent_agnostic=True))
    assert (agnostic.attempt, agnostic.outcome, agnostic.params) == (
        normal.attempt,
        normal.outcome,
        normal.params,
    )
    assert not np.array_equal(agnostic.frames, normal.frames)
    if class_name.startswith("Pretending"):  # the hand only moved: without it almost nothing changes
        assert _frame_motion(agnostic.frames) < 0.1 < _frame_motion(normal.frames)
    else:  # the drawer still closes
        assert np.abs(agnostic.frames[-1].astype(int) - agnostic.frames[0]).max() > 50


def test_workspace_clip_without_the_hand():
    job = Job(
        key="prompts_workspace-close_drawer-0",
        split="prompts_workspace",
        class_name="Closing something",
        index=0,
        seed=700000,
        robot_task="close_drawer",
        tier="workspace",
        extra={"tabletop_variant": 1},
    )
    normal = generate_workspace_clip(job, 6, 48)
    agnostic = generate_workspace_clip(job, 6, 48, agent_agnostic=True)
    assert agnostic.outcome == normal.outcome
    assert _frame_motion(agnostic.frames) < _frame_motion(normal.frames)
    assert np.abs(agnostic.frames[-1].astype(int) - agnostic.frames[0]).max() > 50  # the drawer moved
