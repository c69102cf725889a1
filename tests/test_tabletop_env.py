"""Tests of the TableTop benchmark env (issue 3): scene, success tests, env API, behaviours, LeRobot glue.

The default set (including a ``lerobot-eval`` run of a tiny untrained ACT) runs in under a minute on
two CPU cores; ``-m slow`` adds the full expert sweep (20 seeded episodes per task and variant) and
random play in every variant.
"""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import lerobot_vip.envs  # noqa: F401  (registers vip_tabletop)
from lerobot_vip.envs import configuration_tabletop
from lerobot_vip.envs.tabletop import GYM_ID, scene, tabletop_env
from lerobot_vip.envs.tabletop.behaviours import (
    ObjectCentricPlay,
    RandomKeypointPlay,
    contact_sites,
    random_play_actions,
    rollout,
    scripted_expert,
)
from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
from lerobot_vip.envs.tabletop.tasks import (
    ENV_STATE_DIM,
    PAPER_TASKS,
    TASKS,
    achieved_tasks,
    env_state_to_dict,
    task_success,
)

VARIANTS = sorted(scene.VARIANTS)


@pytest.fixture
def seed() -> int:
    return 7


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    return {
        mujoco.mjtWarning(i).name: int(data.warning[i].number)
        for i in range(len(data.warning))
        if data.warning[i].number
    }


def _state_env(task: str = "close_drawer", variant: int = 1) -> TableTopEnv:
    return TableTopEnv(task=task, variant=variant, obs_type="state")


# ---------------------------------------------------------------- scene


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("include_robot", [True, False])
def test_every_variant_compiles_and_steps_without_warnings(variant, include_robot):
    model = scene.load_tabletop_model(variant, include_robot=include_robot)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=200)
    assert _warnings(data) == {}
    assert model.camera(scene.CAMERA_NAME) is not None
    assert (model.nmocap == 1) == include_robot


def test_scene_builder_inserts_extra_snippets():
    xml = scene.build_tabletop_xml(
        2,
        include_robot=False,
        extra_assets='<material name="skin" rgba="0.8 0.6 0.5 1"/>',
        extra_worldbody='<body name="hand" mocap="true" pos="0 0.3 0.2"><geom name="palm" size="0.03" material="skin"/></body>',
    )
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.body("hand").mocapid[0] == 0
    assert "vx300s" not in xml
    assert model.geom("palm").matid[0] == model.material("skin").id


def test_variants_look_different():
    frames = {}
    for variant in VARIANTS:
        env = TableTopEnv(variant=variant, image_size=(48, 48))
        frames[variant] = env.reset(seed=0)[0]["pixels"].astype(float)
        env.close()
    for variant in (2, 3, 4):
        assert np.abs(frames[variant] - frames[1]).mean() > 5.0, variant


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_object_is_in_full_view_at_the_start_pose(variant):
    """The camera issue (8): no object hidden by the arm or cut by the frame, each large enough to see."""
    from eval.camera_visibility import start_pose_visibility

    view = start_pose_visibility(variant, (96, 96), seed=1)
    for name, obj in view.items():
        assert obj["visible"] >= 0.98, (variant, name, obj)
        assert obj["border"] == 0, (variant, name, obj)
        assert obj["pixels"] >= 100, (variant, name, obj)  # the mug: >= ~10 px across, DVD's size at 180x120


def test_dvd_sized_observations_render():
    env = TableTopEnv(variant=3, image_size=(120, 180))
    assert env.reset(seed=0)[0]["pixels"].shape == (120, 180, 3)
    env.close()


def test_arm_tracks_the_target_after_reset(seed):
    env = _state_env()
    for s in range(seed, seed + 5):
        env.reset(seed=s)
        assert np.linalg.norm(env.ee_pos() - env.target_pos) < 0.005


# ---------------------------------------------------------------- success tests


def _traj(**changes) -> np.ndarray:
    """(T, 9) trajectory from the DVD start state, with per-step values for named fields."""
    start = np.array([0.0, 0.29, 0.0, 1, 0, 0, 0, -0.07, 0.0])
    length = max(len(v) for v in changes.values())
    traj = np.repeat(start[None], length, axis=0)
    for name, values in changes.items():
        col = {"x": 0, "y": 1, "drawer": 7, "faucet": 8}[name]
        traj[:, col] = values
    return traj


@pytest.mark.parametrize(
    ("traj", "expected"),
    [
        (_traj(drawer=[-0.07, -0.04, -0.01]), {"close_drawer"}),
        (_traj(drawer=[-0.07, -0.11]), {"open_drawer"}),
        (_traj(y=[0.29, 0.33, 0.325]), {"push_cup_forward"}),
        (_traj(y=[0.29, 0.33], x=[0.0, 0.06]), set()),  # pushed diagonally: neither forward nor left
        (_traj(x=[0.0, -0.035]), {"push_cup_left"}),
        (_traj(faucet=[0.0, -0.02, 0.0]), {"turn_faucet_right"}),
        (_traj(faucet=[0.0, 0.02]), {"turn_faucet_left"}),
        (_traj(faucet=[0.0, 0.005], y=[0.29, 0.31], drawer=[-0.07, -0.06]), set()),  # below the thresholds
    ],
)
def test_success_tests_follow_dvd_thresholds(traj, expected):
    achieved = achieved_tasks(traj)
    assert {t for t, ok in achieved.items() if ok} == expected
    for task in TASKS:
        assert task_success(task, traj[0], traj) == (task in expected)


def test_task_success_accepts_dicts_and_single_states():
    traj = _traj(drawer=[-0.07, -0.02])
    assert task_success("close_drawer", env_state_to_dict(traj[0]), env_state_to_dict(traj[-1]))
    assert task_success("close_drawer", traj[0], [env_state_to_dict(s) for s in traj])
    assert task_success("close_drawer", {"environment_state": traj[0]}, {"environment_state": traj})
    with pytest.raises(ValueError, match="environment_state"):
        task_success("close_drawer", traj[0], np.zeros((3, 5)))


def test_task_registry_names_the_papers_tasks():
    assert set(PAPER_TASKS) <= set(TASKS)
    assert {"open_drawer", "push_cup_left", "turn_faucet_left"} <= set(TASKS)
    assert all(spec.description and spec.definition for spec in TASKS.values())


# ---------------------------------------------------------------- env API


# the observation bounds are deliberately infinite (object poses and end-effector state are unbounded)
@pytest.mark.filterwarnings("ignore:.*Box observation space m.*:UserWarning")
@pytest.mark.filterwarnings("ignore:.*alternative render modes.*:UserWarning")
def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    env = TableTopEnv(task="push_cup_forward", variant=1, image_size=(32, 32))
    check_env(env, skip_render_check=False)
    env.close()


def test_observations_match_spaces_and_share_no_memory(seed):
    env = TableTopEnv(image_size=(40, 56))
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    assert obs["pixels"].shape == (40, 56, 3) and obs["pixels"].dtype == np.uint8
    assert obs["agent_pos"].shape == (4,) and obs["environment_state"].shape == (ENV_STATE_DIM,)
    obs2, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs2)
    for key in obs:
        assert not np.shares_memory(obs[key], obs2[key])
    assert not np.shares_memory(env.render(), env.render())
    assert set(info) == {"is_success", "task_success"} and set(info["task_success"]) == set(TASKS)
    assert env.task_description == TASKS["close_drawer"].description
    env.close()


def test_same_seed_same_trajectory_and_resets_are_randomised(seed):
    actions = np.random.default_rng(0).uniform(-1, 1, size=(20, 4))
    runs = []
    for _ in range(2):
        env = TableTopEnv(variant=4, image_size=(32, 32))
        obs, _ = env.reset(seed=seed)
        frames = [obs["pixels"]]
        states = [obs["environment_state"]]
        for a in actions:
            obs, *_ = env.step(a)
            frames.append(obs["pixels"])
            states.append(np.append(obs["environment_state"], obs["agent_pos"]))
        runs.append((np.stack(frames), np.concatenate(states)))
        env.close()
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])

    env = _state_env()
    starts = np.stack([np.append(env.reset(seed=s)[0]["environment_state"], env.ee_pos()) for s in range(5)])
    assert np.all(starts.std(axis=0)[[0, 1, 7, 8, 9, 10, 11]] > 1e-3)  # mug xy, drawer, faucet, hand


def test_episode_is_truncated_at_episode_length():
    env = TableTopEnv(obs_type="state", episode_length=5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(4))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    assert env._max_episode_steps == 5


def test_actions_outside_the_box_are_clipped(seed):
    a, b = _state_env(), _state_env()
    a.reset(seed=seed)
    b.reset(seed=seed)
    for _ in range(5):
        a.step(np.array([3.0, -7.0, 0.5, 9.0]))
        b.step(np.array([1.0, -1.0, 0.5, 1.0]))
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)


def test_workspace_bounds_hold_the_target():
    env = _state_env()
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([1.0, 1.0, 1.0, 0.0]))
    assert np.all(env.target_pos <= tabletop_env.WORKSPACE_HIGH + 1e-9)
    assert _warnings(env.data) == {}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"task": "make_coffee"}, "Unknown TableTop task 'make_coffee'"),
        ({"variant": 5}, "Unknown TableTop variant 5"),
        ({"variant": "1"}, "Unknown TableTop variant '1'"),
        ({"image_size": (8, 96)}, "image_size"),
        ({"image_size": (96.5, 96)}, "image_size"),
        ({"image_size": 96}, "image_size"),
        ({"image_size": (96, 64)}, r"cameras serve 1 to 1.5"),
        ({"image_size": (60, 180)}, r"cameras serve 1 to 1.5"),
        ({"obs_type": "rgbd"}, "obs_type"),
        ({"episode_length": 0}, "episode_length"),
    ],
)
def test_bad_constructor_arguments_say_what_to_use(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TableTopEnv(**kwargs)


def test_bad_actions_raise_clear_errors():
    env = _state_env()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(4))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


def test_gym_make_registry_id():
    env = gym.make(GYM_ID, task="open_drawer", variant=2, obs_type="state")
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.task == "open_drawer" and obs["environment_state"].shape == (ENV_STATE_DIM,)
    env.close()


# ---------------------------------------------------------------- behaviours


def test_rollout_returns_dataset_ready_arrays(seed):
    env = TableTopEnv(task="push_cup_forward", image_size=(32, 32))
    ep = rollout(env, scripted_expert("push_cup_forward"), seed)
    env.close()
    t = env.episode_length
    assert ep["frames"].shape == (t, 32, 32, 3) and ep["frames"].dtype == np.uint8
    assert ep["agent_pos"].shape == (t, 4) and ep["environment_state"].shape == (t, ENV_STATE_DIM)
    assert ep["actions"].shape == (t, 4) and np.all(np.abs(ep["actions"]) <= 1)
    assert ep["final_frame"].shape == (32, 32, 3)
    assert set(ep["success"]) == set(TASKS) and ep["is_success"] == ep["success"]["push_cup_forward"]
    assert (ep["seed"], ep["task"], ep["variant"]) == (seed, "push_cup_forward", 1)


def test_rollouts_are_reproducible_from_their_seed(seed):
    env = _state_env()
    a, b = (rollout(env, RandomKeypointPlay(action_noise=0.2), seed) for _ in range(2))
    np.testing.assert_array_equal(a["actions"], b["actions"])
    np.testing.assert_array_equal(a["environment_state"], b["environment_state"])
    assert a["success"] == b["success"]


def test_random_play_goes_through_its_keypoints(seed):
    env = _state_env()
    env.reset(seed=seed)
    play = RandomKeypointPlay()
    play.reset(env, np.random.default_rng(seed))
    reached = []
    obs = None
    for t in range(60):
        env.step(play(obs))
        if t % 20 == 19:
            reached.append(env.target_pos)
    np.testing.assert_allclose(np.stack(reached), play.keypoints, atol=1e-6)


@pytest.mark.parametrize("variant", VARIANTS)
def test_object_centric_play_aims_every_keypoint_near_an_object(variant):
    env = TableTopEnv(variant=variant, obs_type="state", render_mode=None)
    env.reset(seed=3)
    sites = np.stack([xy for xy, _ in contact_sites(env)])  # (3, 2): drawer front, mug, faucet lever tip
    assert np.linalg.norm(sites[1] - env.environment_state()[:2]) < 1e-9  # the mug's site is the mug
    play = ObjectCentricPlay(radius=0.05)
    chosen = set()
    for s in range(20):
        play.reset(env, np.random.default_rng(s))
        gap = np.abs(play.keypoints[:, None, :2] - sites[None]).max(axis=-1)  # (3 keypoints, 3 sites), L-inf
        assert np.all(gap.min(axis=1) <= 0.05 + 1e-9)
        chosen |= set(gap.argmin(axis=1).tolist())
        assert np.all((play.keypoints[:, 2] >= play.low[2]) & (play.keypoints[:, 2] <= play.high[2]))
    assert chosen == {0, 1, 2}  # every object is sought, none preferred by a task
    play = ObjectCentricPlay(p_object=0.0)  # p = 0 is DVD's uniform play, draw for draw
    play.reset(env, np.random.default_rng(7))
    uniform = RandomKeypointPlay()
    uniform.reset(env, np.random.default_rng(7))
    np.testing.assert_array_equal(play.keypoints, uniform.keypoints)


def test_open_loop_random_play_actions(seed):
    rng = np.random.default_rng(seed)
    actions = random_play_actions(rng, tabletop_env.HOME_EE_POS, action_noise=0.1)
    assert actions.shape == (60, 4) and np.all(np.abs(actions) <= 1)
    assert set(np.unique(actions[:, 3])) <= {-1.0, 1.0}


@pytest.mark.parametrize("variant", VARIANTS)
def test_experts_succeed_cheap_subset(variant):
    for task in TASKS:
        env = _state_env(task, variant)
        for s in range(2):
            ep = rollout(env, scripted_expert(task), seed=100 + s)
            assert ep["is_success"], (task, variant, s)


def test_random_play_reaches_the_papers_tasks_variant1():
    env = _state_env()
    successes = []
    for s in range(120):
        successes.append(rollout(env, RandomKeypointPlay(action_noise=0.1 * (s % 2)), seed=s)["success"])
        assert _warnings(env.data) == {}, s
    for task in PAPER_TASKS:
        assert sum(s[task] for s in successes) > 0, task


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("task", sorted(TASKS))
def test_experts_succeed_in_95_percent_of_20_seeded_episodes(task, variant):
    env = _state_env(task, variant)
    rate = np.mean([rollout(env, scripted_expert(task), seed=s)["is_success"] for s in range(20)])
    assert rate >= 0.95


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
def test_mean_play_behaviour_does_no_task_above_its_base_rate(variant):
    """Issue 8: the per-step mean action of random play, replayed open loop, is not a task by itself."""
    from eval.bench_tabletop import mean_play_behaviour

    check = mean_play_behaviour(variant, n_play=200, n_replay=20)
    for task in TASKS:
        assert check["mean_replay"][task] <= max(check["base_rate"][task], 0.05), (task, check)


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
def test_random_play_reaches_the_papers_tasks(variant):
    env = _state_env(variant=variant)
    successes = [rollout(env, RandomKeypointPlay(), seed=s)["success"] for s in range(300)]
    for task in PAPER_TASKS:
        assert sum(s[task] for s in successes) > 0, (task, variant)


# ---------------------------------------------------------------- LeRobot glue


def test_config_constants_match_the_env():
    assert configuration_tabletop._VARIANTS == tuple(VARIANTS)
    assert configuration_tabletop._OBS_TYPES == tabletop_env.OBS_TYPES
    assert configuration_tabletop._IMAGE_SIZE_RANGE == tabletop_env.IMAGE_SIZE_RANGE
    assert configuration_tabletop._IMAGE_ASPECT_RANGE == tabletop_env.IMAGE_ASPECT_RANGE


def test_lerobot_env_config_builds_vector_envs():
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.envs.utils import env_to_policy_features, preprocess_observation

    cfg = make_env_config("vip_tabletop", task="turn_faucet_right", variant=3, observation_height=64)
    assert cfg.type == "vip_tabletop"
    policy_features = env_to_policy_features(cfg)
    assert policy_features["observation.image"].shape == (3, 64, 96)
    assert policy_features["observation.state"].shape == (4,)
    vec = make_env(cfg, n_envs=2)["vip_tabletop"][0]
    obs, _ = vec.reset(seed=[0, 1])
    batch = preprocess_observation(obs)
    assert batch["observation.image"].shape == (2, 3, 64, 96)
    assert batch["observation.environment_state"].shape == (2, ENV_STATE_DIM)
    assert list(vec.call("task_description")) == [TASKS["turn_faucet_right"].description] * 2
    assert vec.call("_max_episode_steps") == (60, 60)
    _, _, _, _, info = vec.step(np.zeros((2, 4)))
    assert info["is_success"].shape == (2,)
    vec.close()

    state_cfg = make_env_config("vip_tabletop", obs_type="state")
    assert env_to_policy_features(state_cfg)["observation.environment_state"].shape == (ENV_STATE_DIM,)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"task": "fly"}, "env.task='fly'"),
        ({"variant": 0}, "env.variant=0"),
        ({"observation_width": 4}, "env.observation_width=4"),
        ({"observation_height": 96, "observation_width": 192}, "cameras serve 1 to 1.5"),
        ({"observation_height": 120, "observation_width": 96}, "cameras serve 1 to 1.5"),
        ({"obs_type": "depth"}, "env.obs_type='depth'"),
    ],
)
def test_lerobot_env_config_rejects_bad_values(kwargs, match):
    from lerobot.envs.factory import make_env_config

    with pytest.raises(ValueError, match=match):
        make_env_config("vip_tabletop", **kwargs)


def test_lerobot_eval_runs_a_tiny_act_policy(tmp_path):
    """``lerobot-eval`` of an untrained, tiny ACT on vip_tabletop for one episode."""
    from lerobot.configs import FeatureType
    from lerobot.envs.factory import make_env_config
    from lerobot.envs.utils import env_to_policy_features
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    env_cfg = make_env_config(
        "vip_tabletop", task="close_drawer", variant=1, observation_height=64, observation_width=64
    )
    features = env_to_policy_features(env_cfg)
    cfg = ACTConfig(
        input_features={k: f for k, f in features.items() if f.type is not FeatureType.ACTION},
        output_features={k: f for k, f in features.items() if f.type is FeatureType.ACTION},
        chunk_size=10,
        n_action_steps=10,
        dim_model=32,
        n_heads=2,
        dim_feedforward=64,
        n_encoder_layers=1,
        n_decoder_layers=1,
        use_vae=False,
        pretrained_backbone_weights=None,
        replace_final_stride_with_dilation=False,
        device="cpu",
    )
    policy_dir = tmp_path / "tiny_act"
    ACTPolicy(cfg).save_pretrained(policy_dir)
    pre, post = make_pre_post_processors(cfg, dataset_stats=None)
    pre.save_pretrained(policy_dir)
    post.save_pretrained(policy_dir)

    out_dir = tmp_path / "eval"
    code = "import lerobot_vip.envs; from lerobot.scripts.lerobot_eval import main; main()"
    args = [
        f"--policy.path={policy_dir}",
        "--policy.device=cpu",
        "--env.type=vip_tabletop",
        "--env.task=close_drawer",
        "--env.variant=1",
        "--env.observation_height=64",
        "--env.observation_width=64",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        f"--output_dir={out_dir}",
    ]
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads((out_dir / "eval_info.json").read_text())
    assert "overall" in info


def test_success_is_reported_on_the_last_step_only():
    """lerobot-eval counts any step's is_success; the paper judges the episode's final state."""
    env = TableTopEnv(task="close_drawer", variant=1, image_size=(32, 32), obs_type="state")
    expert = scripted_expert("close_drawer")
    obs, _ = env.reset(seed=0)
    expert.reset(env, np.random.default_rng(0))
    flags, so_far = [], []
    truncated = False
    while not truncated:
        obs, _, _, truncated, info = env.step(expert(obs))
        flags.append(info["is_success"])
        so_far.append(info["task_success"]["close_drawer"])
    assert not any(flags[:-1]) and flags[-1]
    assert any(so_far[:-1])  # the drawer was closed before the end: reported in task_success only
    with pytest.raises(ValueError, match="success_at_end=False"):
        TableTopEnv(terminate_on_success=True)
