"""The in-workspace prompt tier: the human hand doing a robot task in the TableTop scene itself (issue 4, item 3).

DESIGN.md ("Zero-shot integrity", "The hard part") reports two prompt tiers separately. In the wild,
scenes, objects and viewpoints differ from the robot's; here only the embodiment does. The clip is
filmed in TableTop variant 1-4 built without the robot (``build_tabletop_xml(v, include_robot=False)``),
from the env's own camera ``CAMERA_NAME``, on the env's own drawer, mug and faucet, starting from the
env's reset distribution (the same jitters). The hand and forearm are ``hand.py``'s model, driven by the
same planners as the wild clips (``plans.py``: wandering before, approach, action, retreat after) and
simulated by ``simulate.py``.

A clip is kept only if the TableTop success test of its robot task (``tasks.achieved_tasks``, the
robot's own rules, read on the simulated ``environment_state`` about every 12.5 ms, the env's control
period) holds and no other task's test does; the mug must also stay upright and the physics stable.

How the hand does each task (world frame of the scene: x to the right of the robot, y away from it;
the person reaches in from the robot's side, -y, whatever the variant's camera):

- close_drawer: the palm pushes the drawer front (or its handle) shut, or the hand grips the handle
  and slides it shut;
- open_drawer: the hand grips the handle and pulls it 4-5.5 cm further out;
- push_cup_forward / push_cup_left: the palm pushes the mug 5-8 cm along +y / -x;
- turn_faucet_right / turn_faucet_left: the hand grips the lever and turns it 0.6-1.1 rad so that its
  tip moves to the right (+x, a negative joint angle) / left.

Styles: the TableTop variant and the hand (skin or glove, sleeve). ``prompts_workspace`` uses the
held-out hands of the wild prompts; ``train_workspace`` (an optional encoder-training tier that
``--workspace-train-clips-per-class`` adds, flagged in the dataset's info) uses the training hands, so the
two never share a style. The variant cycles with the job index (1, 2, 3, 4, 1, ...) unless
``job.extra["tabletop_variant"]`` names one.

Contacts: the env's scene is left untouched as text; after compiling, the movable parts (drawer tray,
mug, faucet handle) get the contact bit of the hand's collision group (``hand.HAND_CONTACT``), so the
hand pushes them while it still passes the table and the static scenery, as in the wild scenes. A
gripped part is left out of it (its grasp constraint carries it instead) and gets the grasp constraint,
added to the text before ``</mujoco>``.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass

import mujoco
import numpy as np

from dataset_builders.human_videos import styles
from dataset_builders.human_videos.generate import Clip, default_renderer, render_states
from dataset_builders.human_videos.geometry import UP, min_jerk, rotate_about, unit
from dataset_builders.human_videos.hand import HAND_BODY, sample_hand_look
from dataset_builders.human_videos.hand import hand_xml as hand_mjcf
from dataset_builders.human_videos.plans import HandPlan, PlanContext, plan_articulate, plan_push
from dataset_builders.human_videos.render import ClipRenderer
from dataset_builders.human_videos.scene import GRASP_CONNECT
from dataset_builders.human_videos.simulate import hand_geoms, simulate
from dataset_builders.human_videos.splits import Job
from lerobot_vip.envs.tabletop import scene as tt
from lerobot_vip.envs.tabletop.tabletop_env import DRAWER_JITTER, FAUCET_JITTER, MUG_JITTER
from lerobot_vip.envs.tabletop.tasks import ENV_STATE_LAYOUT, TASKS, achieved_tasks
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES, SSV2_CLASS_IDS

TIER = "workspace"
WORKSPACE_VARIANTS = (1, 2, 3, 4)
MAX_ATTEMPTS = 40
STATE_PERIOD = tt.TIMESTEP * tt.FRAME_SKIP  # s between the states the success tests read (the env's step)
UPRIGHT_MIN_COS = np.cos(np.deg2rad(30))
HAND_CONTACT_BIT = 4  # the hand's conaffinity (hand.HAND_CONTACT): a geom with this contype bit touches it
MOVABLE_BODIES = (tt.DRAWER_BODY, tt.MUG_BODY, tt.FAUCET_HANDLE_BODY)
FINGER_INERTIAL = '<inertial pos="0.02 0 0" mass="0.01" diaginertia="2e-6 2e-6 5e-7"/>'
AWAY, RIGHT = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])  # the robot's (and tasks') directions
FAMILY = {
    "close_drawer": "drawer",
    "open_drawer": "drawer",
    "push_cup_forward": "movable",
    "push_cup_left": "movable",
    "turn_faucet_right": "tap",
    "turn_faucet_left": "tap",
}
# how a task may be done; one is drawn per attempt
METHODS = {
    "close_drawer": ("push", "handle"),
    "open_drawer": ("handle",),
    "push_cup_forward": ("push",),
    "push_cup_left": ("push",),
    "turn_faucet_right": ("handle",),
    "turn_faucet_left": ("handle",),
}
WORKSPACE_SPLITS = {"prompts_workspace": "prompts_wild", "train_workspace": "train"}  # -> hand pool


@dataclass
class WorkspaceScene:
    """One attempt's compiled scene and what the plan and the checks need."""

    model: mujoco.MjModel
    data: mujoco.MjData
    variant: int
    grasp_body: str | None
    state_adr: np.ndarray  # (9,) qpos addresses of environment_state (ENV_STATE_LAYOUT)


def workspace_style(rng: np.random.Generator, split: str, task: str, variant: int) -> dict:
    """The discrete look factors of a workspace clip: TableTop variant and hand (skin or glove, sleeve)."""
    if split not in WORKSPACE_SPLITS:
        raise ValueError(f"split={split!r}: workspace clips exist for {sorted(WORKSPACE_SPLITS)} only")
    pool = styles.style_pool(WORKSPACE_SPLITS[split])
    style = {
        "tier": TIER,
        "tabletop_variant": int(variant),
        "hand_look": int(rng.choice(pool.hand_looks)),
        "sleeve": int(rng.choice(pool.sleeves)),
        "family": FAMILY[task],
    }
    style["key"] = styles.style_key(style)
    return style


def job_variant(job: Job) -> int:
    """The TableTop variant of a job: ``job.extra["tabletop_variant"]`` or the job index's turn in 1-4."""
    v = job.extra.get("tabletop_variant") if job.extra else None
    v = WORKSPACE_VARIANTS[job.index % len(WORKSPACE_VARIANTS)] if v is None else v
    tt.check_variant(v)
    return int(v)


def env_state(ws: WorkspaceScene, qpos: np.ndarray) -> np.ndarray:
    """``environment_state`` (..., 9) of one qpos (nq,) or many (T, nq), laid out as ``ENV_STATE_LAYOUT``."""
    return np.asarray(qpos)[..., ws.state_adr]


def _state_adr(model: mujoco.MjModel) -> np.ndarray:
    """(9,) qpos addresses of ``environment_state``: the mug's free joint (7), drawer slide, faucet hinge."""
    mug = model.joint(tt.MUG_JOINT).qposadr[0]
    return np.r_[
        np.arange(mug, mug + 7),
        model.joint(tt.DRAWER_JOINT).qposadr[0],
        model.joint(tt.FAUCET_JOINT).qposadr[0],
    ]


def build_scene(variant: int, look, size: int, grasp_body: str | None) -> WorkspaceScene:
    """TableTop ``variant`` without the robot, with the hand, sized for ``size``-pixel frames."""
    assets, body = hand_mjcf(look)
    # the TableTop compiler infers inertia from geom groups 4-5 only (``inertiagrouprange``), so the
    # finger bodies, whose geoms are in group 0, get explicit ones (their joints are set kinematically)
    body = re.sub(r'(<body name="hand_[a-z]+_[12]"[^>]*>)', r"\1" + FINGER_INERTIAL, body)
    xml = tt.build_tabletop_xml(variant, include_robot=False, extra_assets=assets, extra_worldbody=body)
    if grasp_body is not None:
        eq = (
            f'<equality><connect name="{GRASP_CONNECT}" body1="{HAND_BODY}" body2="{grasp_body}" '
            'anchor="0 0 0" active="false" solref="0.01 1"/></equality>'
        )
        head, tail = xml.rsplit("</mujoco>", 1)
        xml = head + eq + "</mujoco>" + tail
    model = mujoco.MjModel.from_xml_string(xml)
    model.vis.global_.offwidth = model.vis.global_.offheight = int(size)
    touchable = [model.body(b).id for b in MOVABLE_BODIES if b != grasp_body]
    sel = np.isin(model.geom_bodyid, touchable) & (model.geom_contype > 0) & ~hand_geoms(model)
    model.geom_contype[sel] |= HAND_CONTACT_BIT
    model.body_contype[touchable] |= HAND_CONTACT_BIT  # the broad phase filters on the bodies' unions
    return WorkspaceScene(model, mujoco.MjData(model), variant, grasp_body, _state_adr(model))


def reset_objects(ws: WorkspaceScene, rng: np.random.Generator) -> dict:
    """The env's reset distribution (``TableTopEnv.reset``): jittered mug, drawer (open) and faucet."""
    m, d = ws.model, ws.data
    spec = tt.VARIANTS[ws.variant]
    mug_xy = np.asarray(spec.mug_xy) + rng.uniform(-MUG_JITTER, MUG_JITTER, 2)
    mug = m.joint(tt.MUG_JOINT).qposadr[0]
    d.qpos[mug : mug + 7] = (*mug_xy, 0.0, 1.0, 0.0, 0.0, 0.0)
    drawer = tt.DRAWER_START + rng.uniform(-DRAWER_JITTER, DRAWER_JITTER)
    faucet = rng.uniform(-FAUCET_JITTER, FAUCET_JITTER)
    d.qpos[m.joint(tt.DRAWER_JOINT).qposadr[0]] = drawer
    d.qpos[m.joint(tt.FAUCET_JOINT).qposadr[0]] = faucet
    mujoco.mj_forward(m, d)
    return {
        "mug_xy": [round(float(v), 4) for v in mug_xy],
        "drawer": round(drawer, 4),
        "faucet": round(faucet, 4),
    }


def _part_path(
    model: mujoco.MjModel, data: mujoco.MjData, joint: str, p0: np.ndarray, goal: float, points: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (points, 3) of a point ``p0`` on a part as its joint goes from now to ``goal``
    (minimum-jerk spacing) and the part's rotations relative to now (points, 3, 3)."""
    j = model.joint(joint).id
    q0 = float(data.qpos[model.jnt_qposadr[j]])
    axis, anchor = data.xaxis[j].copy(), data.xanchor[j].copy()
    qs = q0 + (goal - q0) * min_jerk(np.linspace(0, 1, points))
    if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
        return p0[None, :] + (qs - q0)[:, None] * axis[None, :], np.repeat(np.eye(3)[None], points, 0)
    turns = np.stack([np.stack([rotate_about(e, axis, q - q0) for e in np.eye(3)], axis=1) for q in qs])
    return np.stack([anchor + t @ (p0 - anchor) for t in turns]), turns


def _camera(variant: int) -> tuple[np.ndarray, float]:
    """The env camera's position (3,) and elevation (degrees) above its target."""
    spec = tt.VARIANTS[variant]
    pos, target = np.asarray(spec.camera_pos, float), np.asarray(spec.camera_target, float)
    return pos, float(np.rad2deg(np.arcsin((pos[2] - target[2]) / np.linalg.norm(pos - target))))


class WorkspaceContext(PlanContext):
    """The planners' context for a person standing where the robot stands (-y, the robot's base side).

    The forearm always comes from that side, turned 5-30 degrees towards the side the hand acts from
    (the wild clips' arm may come from far to the side: here that would sweep it over the drawer or
    the faucet next to the mug).
    """

    def elbow(
        self, behind: np.ndarray | None = None, elevation: tuple[float, float] = (8.0, 40.0)
    ) -> np.ndarray:
        rng = self.rng
        side = float(np.sign(np.dot(behind, self.right))) if behind is not None else 0.0
        side = side or float(rng.choice([-1.0, 1.0]))
        h = rotate_about(-self.away, UP, side * np.deg2rad(rng.uniform(5.0, 30.0)))
        lo, hi = elevation
        hi = max(lo + 1.0, min(hi, self.camera_elevation - 8.0))
        return unit(h + UP * np.tan(np.deg2rad(rng.uniform(lo, hi))))


def plan_task(
    ws: WorkspaceScene, task: str, method: str, look, rng: np.random.Generator
) -> tuple[HandPlan, str, dict]:
    """The hand plan of one attempt -> (plan, body the task acts on, action parameters)."""
    m, d = ws.model, ws.data
    cam_pos, elevation = _camera(ws.variant)
    action: dict = {"task": task, "method": method}
    drawer_q = float(d.qpos[m.joint(tt.DRAWER_JOINT).qposadr[0]])
    if FAMILY[task] == "drawer":
        body = tt.DRAWER_BODY
        handle = d.geom_xpos[m.geom("drawer_handle").id].copy()  # (3,) centre of the handle bar
        center = handle + UP * 0.02
    elif FAMILY[task] == "movable":
        body = tt.MUG_BODY
        mug = d.xpos[m.body(tt.MUG_BODY).id].copy()
        center = mug + UP * tt.MUG_HEIGHT / 2
    else:
        body = tt.FAUCET_HANDLE_BODY
        center = d.xpos[m.body(body).id].copy()
    extent = float(rng.uniform(0.22, 0.32))
    wander = int(rng.integers(0, 3))
    # free moves pass over the drawer cabinet, the mug and the faucet (not the coffee machine, which the
    # wandering region stays in front of)
    clearance = max(2 * tt.DRAWER_HALF[2] + 0.03, tt.MUG_HEIGHT, tt.FAUCET_PIVOT_HEIGHT + 0.03) + 0.06
    ctx = WorkspaceContext(rng, look, AWAY, RIGHT, center, extent, wander, cam_pos, elevation, clearance)
    action["wander"] = wander
    if task in ("push_cup_forward", "push_cup_left"):
        base = d.xpos[m.body(tt.MUG_BODY).id].copy()
        base[2] = 0.0
        d_task = AWAY if task == "push_cup_forward" else -RIGHT
        direction = rotate_about(d_task, UP, np.deg2rad(rng.uniform(-8, 8)))
        # the handle sticks out on the mug's +x side, where a push to the left starts
        radius = tt.MUG_RADIUS + (0.018 if task == "push_cup_left" else 0.0)
        dist = float(rng.uniform(0.05, 0.08))
        # 2 cm: on the mug's right in variants 1-3 the open drawer leaves a 9 cm gap for the hand
        plan = plan_push(ctx, base, radius, tt.MUG_HEIGHT, direction, dist, approach_gap=0.02)
        action.update(direction=[round(float(v), 4) for v in direction], dist=round(dist, 4))
        return plan, body, action
    if task == "close_drawer" and method == "push":
        direction = rotate_about(AWAY, UP, np.deg2rad(rng.uniform(-5, 5)))
        front = handle.copy()
        front[0] += rng.uniform(-0.03, 0.03)
        front[1] -= 0.007  # the handle bar's radius: the palm meets its front
        front[2] = 0.0
        # plan_push puts the palm 1.2 cm short of the surface, then moves it ``dist``: stop 0-1.5 cm
        # short of the closed stop so the palm never presses the drawer into its joint limit
        dist = 0.012 + abs(drawer_q) - float(rng.uniform(0.0, 0.015))
        plan = plan_push(ctx, front, 0.0, 0.13, direction, dist)
        action.update(direction=[round(float(v), 4) for v in direction], dist=round(dist, 4))
        return plan, body, action
    if FAMILY[task] == "drawer":
        goal = (
            float(rng.uniform(-0.012, -0.002))
            if task == "close_drawer"
            else max(drawer_q - float(rng.uniform(0.04, 0.055)), tt.DRAWER_RANGE[0] + 0.005)
        )
        path, turns = _part_path(m, d, tt.DRAWER_JOINT, handle, goal)
        outward = unit(-AWAY + UP * 0.25)
        action["q_goal"] = round(goal, 4)
        return plan_articulate(ctx, path, turns, outward, pretend=False), body, action
    # faucet: grip the lever part-way along it and turn it; right (tip to +x) is a negative angle
    hb = m.body(tt.FAUCET_HANDLE_BODY).id
    along = float(rng.uniform(0.6, 0.9)) * tt.FAUCET_LEVER_LENGTH
    p0 = d.xpos[hb] + d.xmat[hb].reshape(3, 3) @ np.array([0.0, -along, 0.015])
    q0 = float(d.qpos[m.joint(tt.FAUCET_JOINT).qposadr[0]])
    sign = -1.0 if task == "turn_faucet_right" else 1.0
    lim = tt.FAUCET_RANGE[1] - 0.05
    goal = float(np.clip(q0 + sign * rng.uniform(0.6, 1.1), -lim, lim))
    path, turns = _part_path(m, d, tt.FAUCET_JOINT, p0, goal)
    action.update(q_goal=round(goal, 4), grip_along=round(along, 4))
    return plan_articulate(ctx, path, turns, UP, pretend=False), body, action


def judge(task: str, states: np.ndarray, stable: bool) -> tuple[bool, str, dict]:
    """Accept a rollout by the TableTop success tests on its environment states (T, 9), first state as
    reference -> (ok, reason, metrics)."""
    achieved = achieved_tasks(states)
    s0, s1 = states[0], states[-1]
    w, x, y, z = s1[ENV_STATE_LAYOUT["mug_quat"]]
    upright = float(1 - 2 * (x * x + y * y)) / float(w * w + x * x + y * y + z * z)
    metrics = {
        "achieved": {t: bool(v) for t, v in achieved.items()},
        "env_state_start": [round(float(v), 5) for v in s0],
        "env_state_end": [round(float(v), 5) for v in s1],
        "mug_disp": [round(float(v), 4) for v in (s1 - s0)[ENV_STATE_LAYOUT["mug_pos"]]],
        "drawer_change": round(float(s1[7] - s0[7]), 4),
        "faucet_change": round(float(s1[8] - s0[8]), 4),
        "mug_upright_cos": round(upright, 3),
        "num_states": int(len(states)),
    }
    if not stable:
        return False, "unstable", metrics
    if not achieved[task]:
        return False, "not_achieved", metrics
    others = sorted(t for t, v in achieved.items() if v and t != task)
    if others:
        return False, "also_" + "+".join(others), metrics
    if upright < UPRIGHT_MIN_COS:
        return False, "toppled", metrics
    return True, "ok", metrics


def generate_workspace_clip(
    job: Job,
    num_frames: int,
    size: int,
    renderer: ClipRenderer | None = None,
    max_attempts: int = MAX_ATTEMPTS,
    agent_agnostic: bool = False,
) -> Clip:
    """The first attempt of a workspace ``job`` that passes its robot task's success test, rendered (without
    the hand and forearm if ``agent_agnostic``: the same simulation, other pixels).

    Attempt ``k`` draws everything from ``np.random.default_rng([job.seed, k])``, so the same job gives
    the same clip. Raises ``RuntimeError`` if no attempt of ``max_attempts`` passes.
    """
    task = job.robot_task
    if task not in TASKS or task not in ROBOT_TASK_CLASSES:
        raise ValueError(
            f"workspace job {job.key}: robot_task={task!r}, expected one of {sorted(ROBOT_TASK_CLASSES)}"
        )
    if ROBOT_TASK_CLASSES[task] != job.class_name:
        raise ValueError(f"workspace job {job.key}: robot_task={task!r} shows {ROBOT_TASK_CLASSES[task]!r}")
    variant = job_variant(job)
    rejections: Counter[str] = Counter()
    for attempt in range(max_attempts):
        rng = np.random.default_rng([job.seed, attempt])
        ws, roll, plan_info = run_workspace_attempt(job, variant, num_frames, size, rng)
        states = env_state(ws, roll["dense"].qpos)
        ok, reason, metrics = judge(task, states, roll["dense"].stable)
        if not ok:
            rejections[reason] += 1
            continue
        frames = render_states(
            ws.model,
            ws.data,
            roll["qpos"],
            roll["mocap_pos"],
            roll["mocap_quat"],
            tt.CAMERA_NAME,
            size,
            renderer or default_renderer(size),
            agent_agnostic,
        )
        dense = roll["dense"]
        params = dict(plan_info["params"], duration=round(float(dense.frame_times[-1]), 3))
        params["fps"] = round((num_frames - 1) / max(params["duration"], 1e-6), 3)
        outcome = {"reason": reason, "task": task, "touched": dense.touched, **metrics}
        if dense.first_touch is not None:
            outcome["first_touch"] = list(dense.first_touch)
        return Clip(
            frames=frames,
            class_name=job.class_name,
            ssv2_id=SSV2_CLASS_IDS[job.class_name],
            split=job.split,
            seed=job.seed,
            attempt=attempt,
            robot_task=task,
            style=plan_info["style"],
            params=params,
            outcome=outcome,
            rejections=dict(rejections),
        )
    raise RuntimeError(
        f"workspace job {job.key}: no attempt of {max_attempts} passed {task}: {dict(rejections)}"
    )


def run_workspace_attempt(
    job: Job, variant: int, num_frames: int, size: int, rng: np.random.Generator
) -> tuple[WorkspaceScene, dict, dict]:
    """Stage, plan and simulate one attempt (no rendering) -> (scene, rollout dict, {style, params}).

    The rollout is simulated with the states recorded about every ``STATE_PERIOD`` (``dense``, what the
    success tests read); the clip's ``num_frames`` frames are every ``m``-th of them, exactly the frames
    ``simulate`` would have recorded for ``num_frames``.
    """
    task = job.robot_task
    style = workspace_style(rng, job.split, task, variant)
    look = sample_hand_look(rng, style["hand_look"], style["sleeve"])
    method = str(rng.choice(METHODS[task]))
    grasp_body = (
        None if method == "push" else {"drawer": tt.DRAWER_BODY, "tap": tt.FAUCET_HANDLE_BODY}[FAMILY[task]]
    )
    ws = build_scene(variant, look, size, grasp_body)
    start = reset_objects(ws, rng)
    plan, body, action = plan_task(ws, task, method, look, rng)
    m_sub = max(1, int(np.ceil(plan.duration / (num_frames - 1) / STATE_PERIOD)))
    dense = simulate(ws.model, ws.data, plan, (num_frames - 1) * m_sub + 1, body)
    roll = {
        "dense": dense,
        "qpos": dense.qpos[::m_sub],
        "mocap_pos": dense.mocap_pos[::m_sub],
        "mocap_quat": dense.mocap_quat[::m_sub],
    }
    params = {
        "tier": TIER,
        "tabletop_variant": variant,
        "family": FAMILY[task],
        "camera": tt.CAMERA_NAME,
        "action": action,
        "initial": start,
        "hand": look.to_dict(),
        "wander": action["wander"],
        "num_frames": num_frames,
        "size": size,
    }
    return ws, roll, {"style": style, "params": params}
