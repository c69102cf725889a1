"""The in-workspace prompt tier (issue 4, item 3): the human hand doing the robot tasks in the TableTop scene.

Each task's accepted clip, re-simulated, passes the TableTop success test of its robot task and no other;
the same job gives the same clip; the scene holds no robot; the tier's hands never overlap the training
hands. The end-to-end build with the tier is marked slow.
"""

from __future__ import annotations

import numpy as np
import pytest

from dataset_builders.human_videos import styles
from dataset_builders.human_videos import workspace as ws_mod
from dataset_builders.human_videos.hand import sample_hand_look
from dataset_builders.human_videos.splits import BuildConfig, Job, plan_jobs
from lerobot_vip.envs.tabletop import scene as tt
from lerobot_vip.envs.tabletop.tasks import PAPER_TASKS, TASKS, achieved_tasks, task_success
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES, SSV2_CLASS_IDS, load_human_videos

SMALL = {"num_frames": 6, "size": 32}
SEEDS = (3, 4)


def make_job(task: str, seed: int, index: int = 0, split: str = "prompts_workspace", **extra) -> Job:
    return Job(
        f"{split}/x_{task}_{index}", split, ROBOT_TASK_CLASSES[task], index, seed, task, "workspace", extra
    )


@pytest.fixture(scope="module")
def clips() -> dict[tuple[str, int], object]:
    """(task, seed) -> accepted clip, for every robot task and two seeds (a different variant each)."""
    return {
        (t, s): ws_mod.generate_workspace_clip(make_job(t, s, index=i), **SMALL)
        for t in ROBOT_TASK_CLASSES
        for i, s in enumerate(SEEDS)
    }


@pytest.mark.parametrize("task", list(ROBOT_TASK_CLASSES))
def test_accepted_clip_passes_the_tabletop_success_test(clips, task):
    """Re-simulating the accepted attempt gives states on which exactly the clip's task succeeds."""
    for i, seed in enumerate(SEEDS):
        clip = clips[(task, seed)]
        assert clip.frames.shape == (6, 32, 32, 3) and clip.frames.dtype == np.uint8
        assert clip.robot_task == task and clip.class_name == ROBOT_TASK_CLASSES[task]
        assert clip.ssv2_id == SSV2_CLASS_IDS[clip.class_name]
        assert clip.params["tier"] == clip.style["tier"] == "workspace"
        assert clip.params["camera"] == tt.CAMERA_NAME
        job = make_job(task, seed, index=i)
        scene, roll, _ = ws_mod.run_workspace_attempt(
            job,
            ws_mod.job_variant(job),
            SMALL["num_frames"],
            SMALL["size"],
            np.random.default_rng([seed, clip.attempt]),
        )
        states = ws_mod.env_state(scene, roll["dense"].qpos)  # (T, 9) environment_state
        assert task_success(task, states[0], states)
        achieved = achieved_tasks(states)
        assert [t for t, ok in achieved.items() if ok] == [task]
        assert clip.outcome["achieved"] == achieved and clip.outcome["reason"] == "ok"
        assert np.allclose(clip.outcome["env_state_end"], states[-1], atol=1e-4)


def test_paper_tasks_are_covered():
    assert set(PAPER_TASKS) <= set(ROBOT_TASK_CLASSES) <= set(TASKS)


def test_same_job_same_clip(clips):
    task, seed = "close_drawer", SEEDS[0]
    again = ws_mod.generate_workspace_clip(make_job(task, seed, index=0), **SMALL)
    first = clips[(task, seed)]
    assert np.array_equal(first.frames, again.frames)
    assert (first.attempt, first.params, first.style, first.outcome) == (
        again.attempt,
        again.params,
        again.style,
        again.outcome,
    )
    other = clips[(task, SEEDS[1])]
    assert not np.array_equal(first.frames, other.frames)


def test_scene_holds_no_robot_and_films_from_the_env_camera():
    look = sample_hand_look(np.random.default_rng(0), 0, 0)
    for variant in ws_mod.WORKSPACE_VARIANTS:
        scene = ws_mod.build_scene(variant, look, 32, grasp_body=tt.DRAWER_BODY)
        m = scene.model
        bodies = [m.body(i).name for i in range(m.nbody)]
        assert not [b for b in bodies if b.startswith("vx300s") or b == tt.MOCAP_BODY]
        assert m.nmesh == 0 and m.nu == 0 and m.nmocap == 2  # the hand's two mocap bodies only
        assert m.camera(tt.CAMERA_NAME).id >= 0
        assert (m.vis.global_.offwidth, m.vis.global_.offheight) == (32, 32)
        assert m.vis.quality.shadowsize == 0 and m.vis.quality.offsamples == 0
        for name in (tt.DRAWER_JOINT, tt.MUG_JOINT, tt.FAUCET_JOINT):
            assert m.joint(name).id >= 0


def test_variants_cycle_and_can_be_chosen():
    assert [ws_mod.job_variant(make_job("close_drawer", 0, index=i)) for i in range(5)] == [1, 2, 3, 4, 1]
    assert ws_mod.job_variant(make_job("close_drawer", 0, tabletop_variant=3)) == 3
    with pytest.raises(ValueError, match="variant"):
        ws_mod.job_variant(make_job("close_drawer", 0, tabletop_variant=7))


def test_clips_record_their_variant(clips):
    for (_task, seed), clip in clips.items():
        v = clip.params["tabletop_variant"]
        assert v == clip.style["tabletop_variant"] == ws_mod.WORKSPACE_VARIANTS[SEEDS.index(seed)]


def test_prompt_hands_are_held_out_from_training_hands():
    rng = np.random.default_rng(0)
    prompt = [ws_mod.workspace_style(rng, "prompts_workspace", "close_drawer", 1) for _ in range(200)]
    train = [ws_mod.workspace_style(rng, "train_workspace", "close_drawer", 1) for _ in range(200)]
    wild_train = styles.style_pool("train")
    for factor, pool in (("hand_look", wild_train.hand_looks), ("sleeve", wild_train.sleeves)):
        assert not {s[factor] for s in prompt} & set(pool)
        assert {s[factor] for s in train} <= set(pool)
    assert not {s["key"] for s in prompt} & {s["key"] for s in train}
    with pytest.raises(ValueError, match="split"):
        ws_mod.workspace_style(rng, "train", "close_drawer", 1)


def test_judge_rejects_a_second_task_and_a_missed_one():
    s0 = np.array([0.0, 0.29, 0.0, 1, 0, 0, 0, -0.07, 0.0])
    pushed = s0.copy()
    pushed[1] += 0.05
    both = pushed.copy()
    both[7] = -0.01  # the drawer was closed on the way
    assert ws_mod.judge("push_cup_forward", np.stack([s0, pushed]), True)[:2] == (True, "ok")
    assert ws_mod.judge("push_cup_forward", np.stack([s0, both]), True)[:2] == (False, "also_close_drawer")
    assert ws_mod.judge("turn_faucet_right", np.stack([s0, pushed]), True)[:2] == (False, "not_achieved")
    assert ws_mod.judge("push_cup_forward", np.stack([s0, pushed]), False)[:2] == (False, "unstable")


def test_job_with_a_mismatched_class_is_refused():
    job = Job(
        "prompts_workspace/x", "prompts_workspace", "Opening something", 0, 0, "close_drawer", "workspace"
    )
    with pytest.raises(ValueError, match="close_drawer"):
        ws_mod.generate_workspace_clip(job, **SMALL)


def test_plan_holds_workspace_prompts_for_every_task():
    config = BuildConfig(clips_per_class=1, val_clips_per_class=1, prompts_per_task=3)
    jobs = [j for j in plan_jobs(config) if j.split == "prompts_workspace"]
    assert all(j.tier == "workspace" for j in jobs)
    assert {t: sum(j.robot_task == t for j in jobs) for t in ROBOT_TASK_CLASSES} == dict.fromkeys(
        ROBOT_TASK_CLASSES, 3
    )


@pytest.mark.slow
def test_acceptance_rate_per_task():
    """Most attempts pass (a builder that rejects most attempts wastes its time and biases the clips)."""
    for task in ROBOT_TASK_CLASSES:
        attempts = 0
        for i in range(12):
            clip = ws_mod.generate_workspace_clip(make_job(task, 100 + i, index=i), **SMALL)
            attempts += clip.attempt + 1
        assert 12 / attempts > 0.5, task


@pytest.mark.slow
def test_build_with_workspace_prompts(tmp_path):
    """A small build holds >= 3 workspace prompts per robot task, flagged as the workspace tier."""
    from dataset_builders.build_human_videos import main

    out = tmp_path / "hv"
    classes = sorted(set(ROBOT_TASK_CLASSES.values()))
    args = ["--out", str(out), "--clips-per-class", "1", "--val-clips-per-class", "1"]
    args += [
        "--prompts-per-task",
        "3",
        "--num-frames",
        "4",
        "--size",
        "32",
        "--workers",
        "1",
        "--classes",
        *classes,
    ]
    assert main(args) == 0
    ds = load_human_videos(out, split="prompts_workspace")
    tasks = [ds[i]["robot_task"] for i in range(len(ds))]
    assert {t: tasks.count(t) for t in ROBOT_TASK_CLASSES} == dict.fromkeys(ROBOT_TASK_CLASSES, 3)
    assert all(ds[i]["tier"] == "workspace" for i in range(len(ds)))


def test_scene_factor_edits_change_only_the_static_look_and_only_inside_their_context():
    """eval.bridge.scene_factors: each edit compiles; no_machine drops the coffee machine, checker_table gives the
    table a textured material, backdrop adds a wall beyond the table; the task objects stay; outside the context
    (and for other variants) the scene is the env's own."""
    import mujoco

    from eval.bridge.scene_factors import _EDITS, scene_edits

    plain, other = (
        tt.build_tabletop_xml(1, include_robot=False),
        tt.build_tabletop_xml(2, include_robot=False),
    )
    with scene_edits(1, _EDITS["wild_like"]):
        edited = tt.build_tabletop_xml(1, include_robot=False)
        assert tt.build_tabletop_xml(2, include_robot=False) == other
    assert tt.build_tabletop_xml(1, include_robot=False) == plain
    model = mujoco.MjModel.from_xml_string(edited)
    names = {model.geom(i).name for i in range(model.ngeom)}
    assert "machine_column" not in names and "sf_backdrop" in names
    assert {"mug_body", "faucet_lever", "drawer_front", "table"} <= names
    assert model.geom_matid[model.geom("table").id] >= 0
    base = mujoco.MjModel.from_xml_string(plain)
    assert "machine_column" in {base.geom(i).name for i in range(base.ngeom)}
    assert base.geom_matid[base.geom("table").id] < 0
    for edits in _EDITS.values():  # one at a time compiles too
        with scene_edits(3, edits):
            mujoco.MjModel.from_xml_string(tt.build_tabletop_xml(3, include_robot=False))
