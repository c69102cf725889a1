"""One labelled clip from a seed: stage a scene, simulate the hand's action, check it, render it.

``generate_clip(ClipRequest(class_name, seed, split))`` is deterministic: attempt ``k`` of a request
draws everything from ``np.random.default_rng([seed, k])``, attempts whose simulated outcome does not
match the label are rejected (and counted by reason), and the first accepted attempt is rendered.
Staging follows DESIGN.md's levers for the human-to-robot bridge: the action region fills most of the
frame, viewpoints vary widely, one to four distractors share the table, the action is only part of the
clip, pretend classes give hand motion without state change, and left/right is defined by the camera,
so no mirroring is ever applied to a clip.
"""

from __future__ import annotations

import atexit
from collections import Counter
from dataclasses import dataclass, field

import mujoco
import numpy as np

from dataset_builders.human_videos import styles
from dataset_builders.human_videos.classes import CLASS_SPECS, ClassSpec
from dataset_builders.human_videos.geometry import UP, min_jerk, rotate_about, unit
from dataset_builders.human_videos.hand import sample_hand_look
from dataset_builders.human_videos.objects import BUILDERS, DISTRACTOR_KINDS, SceneObject, make_distractor
from dataset_builders.human_videos.outcomes import Outcome, check
from dataset_builders.human_videos.plans import PlanContext, plan_articulate, plan_lift, plan_poke, plan_push
from dataset_builders.human_videos.render import ClipRenderer
from dataset_builders.human_videos.scene import (
    CAMERA,
    CameraSpec,
    apply_textures,
    camera_azimuth,
    frame_camera,
    sample_scenery,
    scene_xml,
)
from dataset_builders.human_videos.simulate import Rollout, hand_geoms, simulate
from lerobot_vip.agent_agnostic import hidden_bodies
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

DEFAULT_NUM_FRAMES = 16
DEFAULT_SIZE = 96
MAX_ATTEMPTS = 40
# ClipRequest.actor_offset: the person's heading turned by up to this many degrees from the camera's (the TableTop
# cameras stand 46-63 degrees off the robot's forward axis, lerobot_vip/envs/tabletop/scene.py)
ACTOR_OFFSET_MAX = 65.0
# prompts for a robot task show the object family the task acts on
TASK_FAMILIES = {
    "close_drawer": "drawer",
    "open_drawer": "drawer",
    "push_cup_forward": "movable",
    "push_cup_left": "movable",
    "turn_faucet_right": "tap",
    "turn_faucet_left": "tap",
}


@dataclass(frozen=True)
class ClipRequest:
    """What to generate. ``robot_task`` (prompt splits) fixes the object family to the task's."""

    class_name: str
    seed: int
    split: str = "train"
    num_frames: int = DEFAULT_NUM_FRAMES
    size: int = DEFAULT_SIZE
    robot_task: str | None = None
    # render without the hand and forearm (the agent-agnostic variant, lerobot_vip.agent_agnostic); the clip
    # simulates exactly as without, so the flag changes its pixels only
    agent_agnostic: bool = False
    # camera framing of wild clips (scene.FRAMINGS): "close" or "robot_scale" (also robot-sized objects)
    framing: str = "close"
    # also place 1-2 still objects of the *other* task families on the table (a cabinet with a drawer, a tap, a
    # cup beside a clip that acts on something else), as the robot's workspace always holds all three: which
    # object is in view no longer tells the class, what changes does (the bridge's item 1, a named variant)
    family_distractors: bool = False
    # the person acts in their own frame, turned up to ACTOR_OFFSET_MAX degrees from the camera's (one uniform draw a
    # clip): "away" and "left to right" are the person's and the camera films them obliquely, as the robot camera
    # films the robot's forward push from beside it (the bridge's item 1, oblique views; a named variant). Off: the
    # person stands at the camera, SSv2's camera-relative classes, bit-identical clips.
    actor_offset: bool = False


@dataclass
class Clip:
    frames: np.ndarray  # (T, H, W, 3) uint8
    class_name: str
    ssv2_id: int
    split: str
    seed: int
    attempt: int
    robot_task: str | None
    style: dict
    params: dict
    outcome: dict
    rejections: dict[str, int] = field(default_factory=dict)


@dataclass
class Staged:
    """A scene ready to simulate, with what the check needs to know."""

    spec: ClassSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    target: SceneObject
    distractors: list[SceneObject]
    camera: CameraSpec
    style: dict
    params: dict
    direction: np.ndarray | None = None
    q_sign: float = 1.0


_RENDERER: ClipRenderer | None = None


def default_renderer(size: int) -> ClipRenderer:
    """This process's shared renderer (created on first use, closed at exit)."""
    global _RENDERER
    if _RENDERER is None or _RENDERER.max_size < size:
        if _RENDERER is not None:
            _RENDERER.close()
        _RENDERER = ClipRenderer(max(256, size))
        atexit.register(_close_default_renderer)
    return _RENDERER


def _close_default_renderer() -> None:
    global _RENDERER
    if _RENDERER is not None:
        _RENDERER.close()
        _RENDERER = None


def generate_clip(
    request: ClipRequest, renderer: ClipRenderer | None = None, max_attempts: int = MAX_ATTEMPTS
) -> Clip:
    """The first attempt of ``request`` whose simulated outcome matches its class, rendered."""
    if request.class_name not in CLASS_SPECS:
        raise ValueError(f"unknown class {request.class_name!r}; known: {sorted(CLASS_SPECS)}")
    if request.robot_task is not None and ROBOT_TASK_CLASSES[request.robot_task] != request.class_name:
        raise ValueError(
            f"robot_task={request.robot_task!r} shows {ROBOT_TASK_CLASSES[request.robot_task]!r}"
        )
    spec = CLASS_SPECS[request.class_name]
    rejections: Counter[str] = Counter()
    for attempt in range(max_attempts):
        rng = np.random.default_rng([request.seed, attempt])
        staged, roll, outcome = run_attempt(spec, rng, request)
        if not outcome.ok:
            rejections[outcome.reason] += 1
            continue
        frames = render_rollout(
            staged, roll, request.size, renderer or default_renderer(request.size), request.agent_agnostic
        )
        params = dict(staged.params, duration=round(float(roll.frame_times[-1]), 3))
        params["fps"] = round((request.num_frames - 1) / max(params["duration"], 1e-6), 3)
        return Clip(
            frames=frames,
            class_name=spec.name,
            ssv2_id=spec.ssv2_id,
            split=request.split,
            seed=request.seed,
            attempt=attempt,
            robot_task=request.robot_task,
            style=staged.style,
            params=params,
            outcome={"reason": outcome.reason, **outcome.metrics},
            rejections=dict(rejections),
        )
    raise RuntimeError(
        f"{request}: no attempt of {max_attempts} passed its outcome check: {dict(rejections)}"
    )


def run_attempt(
    spec: ClassSpec, rng: np.random.Generator, request: ClipRequest
) -> tuple[Staged, Rollout, Outcome]:
    """Stage, plan, simulate and check one attempt (no rendering)."""
    staged, plan = stage(spec, rng, request)
    roll = simulate(staged.model, staged.data, plan, request.num_frames, staged.target.body)
    outcome = check(
        spec, staged.model, roll, staged.target, staged.distractors, staged.direction, staged.q_sign
    )
    return staged, roll, outcome


def render_rollout(
    staged: Staged, roll: Rollout, size: int, renderer: ClipRenderer, agent_agnostic: bool = False
) -> np.ndarray:
    """(T, size, size, 3) uint8 frames of a rollout's recorded states (without the hand if ``agent_agnostic``)."""
    return render_states(
        staged.model,
        staged.data,
        roll.qpos,
        roll.mocap_pos,
        roll.mocap_quat,
        CAMERA,
        size,
        renderer,
        agent_agnostic,
    )


def render_states(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    qpos: np.ndarray,
    mocap_pos: np.ndarray,
    mocap_quat: np.ndarray,
    camera: str,
    size: int,
    renderer: ClipRenderer,
    agent_agnostic: bool = False,
) -> np.ndarray:
    """(T, size, size, 3) uint8 frames of recorded states (T, ...) seen by ``camera``; with ``agent_agnostic``
    the hand and forearm are left out of every frame."""
    renderer.bind(model)
    frames = np.empty((len(qpos), size, size, 3), dtype=np.uint8)
    hand = np.unique(model.geom_bodyid[hand_geoms(model)]) if agent_agnostic else np.zeros(0, dtype=int)
    with hidden_bodies(model, hand):
        for k in range(len(qpos)):
            data.qpos[:] = qpos[k]
            data.mocap_pos[:] = mocap_pos[k]
            data.mocap_quat[:] = mocap_quat[k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            frames[k] = renderer.render(data, camera, size, size)
    return frames


def _directions(azimuth: float) -> tuple[np.ndarray, np.ndarray]:
    """Table-plane unit vectors (away from the camera, image right) for a camera heading."""
    return np.array([-np.sin(azimuth), np.cos(azimuth), 0.0]), np.array(
        [np.cos(azimuth), np.sin(azimuth), 0.0]
    )


def _front(yaw: float) -> np.ndarray:
    """World direction of an object's local -y (its front) under heading ``yaw``."""
    return np.array([np.sin(yaw), -np.cos(yaw), 0.0])


def _place_distractors(
    rng: np.random.Generator,
    n: int,
    target: SceneObject,
    away: np.ndarray,
    avoid: list[tuple[np.ndarray, np.ndarray]],
    hue_bins: tuple[int, ...],
    extent: float,
) -> list[SceneObject]:
    """Up to ``n`` distractors around the target, off the camera side and clear of ``avoid`` segments."""
    out: list[SceneObject] = []
    for i in range(n):
        kind = str(rng.choice(DISTRACTOR_KINDS))
        for _ in range(30):
            ang = rng.uniform(-np.deg2rad(115), np.deg2rad(115))
            dist = target.radius + rng.uniform(0.08, 0.12 + 0.5 * extent)
            pos = target.pos + rotate_about(away, UP, ang) * dist
            d = make_distractor(
                rng,
                f"distractor{i}",
                kind,
                styles.pool_colour(rng, hue_bins, (0.2, 0.9)),
                pos,
                float(rng.uniform(0, 2 * np.pi)),
            )
            if _clear_of(pos, d.radius, out + [target], target.radius, avoid):
                out.append(d)
                break
    return out


# the task families' groups: a family distractor comes from a group other than the target's
FAMILY_GROUPS = {"articulated": ("drawer", "lidbox", "door"), "movable": ("movable",), "tap": ("tap",)}


def _group_of(family: str) -> str:
    return next(g for g, families in FAMILY_GROUPS.items() if family in families)


def _place_family_distractors(
    rng: np.random.Generator,
    target: SceneObject,
    others: list[SceneObject],
    azimuth: float,
    away: np.ndarray,
    avoid: list[tuple[np.ndarray, np.ndarray]],
    pool: styles.StylePool,
    extent: float,
) -> list[SceneObject]:
    """1-2 objects of the task families other than the target's (``ClipRequest.family_distractors``), built by the
    family's own builder from the split's shape variants and hues, articulated ones facing the camera with their
    part at a random state between closed and open; clear of the target, ``others`` and ``avoid``. Nothing acts
    on them (the outcome check requires they stay still)."""
    groups = [g for g in FAMILY_GROUPS if g != _group_of(target.family)]
    chosen = rng.choice(groups, size=int(rng.integers(1, len(groups) + 1)), replace=False)
    out: list[SceneObject] = []
    for i, group in enumerate(chosen):
        family = str(rng.choice(FAMILY_GROUPS[str(group)]))
        variant = str(rng.choice(pool.variants[family]))
        colour = styles.hue_colour(rng, int(rng.choice(pool.hue_bins)))
        for _ in range(30):
            ang = rng.uniform(-np.deg2rad(110), np.deg2rad(110))
            dist = target.radius + rng.uniform(0.12, 0.2 + 0.5 * extent)
            pos = target.pos + rotate_about(away, UP, ang) * dist
            facing = family != "movable"
            yaw = azimuth + np.deg2rad(rng.uniform(-35, 35)) if facing else rng.uniform(0, 2 * np.pi)
            d = BUILDERS[family](rng, f"family{i}", variant, colour, pos, float(yaw))
            if _clear_of(pos, d.radius, out + others + [target], target.radius, avoid):
                if d.joint is not None:
                    d.q_init = float(d.q_closed + rng.uniform(0, 1) * (d.q_open - d.q_closed))
                out.append(d)
                break
    return out


def _clear_of(
    pos: np.ndarray,
    radius: float,
    placed: list[SceneObject],
    target_radius: float,
    avoid: list[tuple[np.ndarray, np.ndarray]],
) -> bool:
    """Whether a footprint of ``radius`` at ``pos`` keeps 3 cm from every ``placed`` object and 5 cm (plus the
    target's radius) from every ``avoid`` segment (the path of a pushed object)."""
    clear = all(np.linalg.norm((pos - o.pos)[:2]) > radius + o.radius + 0.03 for o in placed)
    for a, b in avoid:
        ab = b - a
        t = np.clip(np.dot(pos - a, ab) / max(np.dot(ab, ab), 1e-9), 0, 1)
        clear &= np.linalg.norm((a + t * ab - pos)[:2]) > radius + target_radius + 0.05
    return bool(clear)


def stage(spec: ClassSpec, rng: np.random.Generator, request: ClipRequest):
    """Build the scene of one attempt and the hand plan for it -> (Staged, HandPlan)."""
    if request.robot_task is not None:
        family = TASK_FAMILIES[request.robot_task]
    else:
        fams = list(spec.families)
        family = str(
            rng.choice(fams, p=np.array([spec.families[f] for f in fams]) / sum(spec.families.values()))
        )
    style = styles.sample_style(rng, request.split, family)
    pool = styles.style_pool(request.split)
    world_yaw = float(rng.uniform(0, 2 * np.pi))
    azimuth = camera_azimuth(rng, style, world_yaw)
    # away / right: the person's table-plane directions (the action and the objects they act on are set in them);
    # camera_away: the camera's (what it must see: distractors stay off its side)
    offset = float(rng.uniform(-ACTOR_OFFSET_MAX, ACTOR_OFFSET_MAX)) if request.actor_offset else 0.0
    actor_azimuth = azimuth + np.deg2rad(offset)
    away, right = _directions(actor_azimuth)
    camera_away = _directions(azimuth)[0]
    colour = styles.hue_colour(rng, style["hue_bin"])
    origin = np.zeros(3)
    if family in ("drawer", "lidbox", "door"):
        yaw = actor_azimuth + np.deg2rad(rng.uniform(-35, 35))
    elif family == "tap":
        yaw = actor_azimuth + np.deg2rad(rng.uniform(-40, 40))
    else:
        yaw = float(rng.uniform(0, 2 * np.pi))
    target = BUILDERS[family](rng, "target", style["variant"], colour, origin, float(yaw))
    p = spec.params
    direction, avoid, grasp_body, excluded = None, [], None, []
    action = {"action": spec.action}
    if spec.action == "articulate":
        opened = p["goal"] == "closed"  # closing (or pretending to) starts from an open part
        target.q_init = target.q_open if opened else target.q_closed
        travel = abs(target.q_open) * (0.12 if target.kind == "slide" else 0.0)
        center = target.pos + UP * target.height * 0.6 + _front(yaw) * travel
        extent = max(2.2 * target.radius + 0.08, 0.26)
        if not p["pretend"]:
            grasp_body, excluded = target.body, [target.body]
        action.update(goal=p["goal"], pretend=p["pretend"], q_init=round(target.q_init, 4))
    elif spec.action == "push":
        sign = {"away": (away, 1), "towards": (-away, 1), "right": (right, 1), "left": (-right, 1)}[
            p["direction"]
        ][0]
        direction = rotate_about(sign, UP, np.deg2rad(rng.uniform(-12, 12)))
        if family == "tap":
            target.q_init = float(rng.uniform(-0.3, 0.3))
            center, extent = target.pos + UP * target.height * 0.8, 0.26
            grasp_body, excluded = target.body, [target.body]
        else:
            dist = float(rng.uniform(0.07, 0.15))
            center = target.pos + direction * dist / 2 + UP * target.height / 2
            extent = max(2 * target.radius + dist + 0.12, 0.24)
            avoid = [(target.pos - direction * 0.12, target.pos + direction * (dist + 0.12))]
            action["dist"] = round(dist, 4)
        action["direction"] = [round(float(v), 4) for v in direction]
    elif spec.action == "lift":
        lift = float(rng.uniform(0.08, 0.15))
        center = target.pos + UP * (target.height + lift) / 2
        extent = max(target.height + lift + 0.12, 0.24)
        if not p["pretend"]:
            grasp_body, excluded = target.body, [target.body]
        action.update(lift=round(lift, 4), pretend=p["pretend"])
    else:  # poke
        direction = rotate_about(away, UP, np.deg2rad(rng.uniform(-70, 70)))
        center = target.pos + UP * target.height / 2
        extent = max(2 * target.radius + 0.16, 0.22)
        action.update(
            depth=round(float(rng.uniform(*p["depth"])), 4), direction=[round(float(v), 4) for v in direction]
        )
    camera = frame_camera(rng, style, azimuth, center, extent, request.framing)
    distractors = _place_distractors(
        rng, int(rng.integers(1, 5)), target, camera_away, avoid, pool.hue_bins, extent
    )
    if request.family_distractors:
        distractors += _place_family_distractors(
            rng, target, distractors, azimuth, camera_away, avoid, pool, extent
        )
    scenery = sample_scenery(rng, style, pool.hue_bins)
    look = sample_hand_look(rng, style["hand_look"], style["sleeve"])
    xml = scene_xml(scenery, camera, [target, *distractors], look, grasp_body, request.size, excluded)
    model = mujoco.MjModel.from_xml_string(xml)
    apply_textures(model, scenery)
    data = mujoco.MjData(model)
    for obj in (target, *distractors):
        if obj.joint is not None:
            data.qpos[model.joint(obj.joint).qposadr[0]] = obj.q_init
    mujoco.mj_forward(model, data)
    wander = (
        int(rng.integers(1, 4))
        if spec.params.get("pretend") or spec.action == "poke"
        else int(rng.integers(0, 3))
    )
    clearance = max([target.height, *(d.height for d in distractors)]) + 0.06
    elevation = float(
        np.rad2deg(np.arcsin((camera.pos[2] - camera.target[2]) / np.linalg.norm(camera.pos - camera.target)))
    )
    ctx = PlanContext(rng, look, away, right, center, extent, wander, camera.pos, elevation, clearance)
    q_sign = 1.0
    if spec.action == "articulate":
        goal = target.q_closed if p["goal"] == "closed" else target.q_open
        path, turns, outward = _handle_path(model, data, target, goal, _closed_outward(family, yaw))
        if p["pretend"]:
            path, turns = _pretend_path(path, turns, outward, closing=p["goal"] == "closed", rng=rng)
        plan = plan_articulate(ctx, path, turns, outward, pretend=p["pretend"])
    elif spec.action == "push" and family == "tap":
        j = model.joint(target.joint).id
        handle = data.site_xpos[model.site(target.handle_site).id]
        tangent = np.cross(data.xaxis[j], handle - data.xanchor[j])
        q_sign = 1.0 if np.dot(tangent, direction) > 0 else -1.0
        goal = float(np.clip(target.q_init + q_sign * rng.uniform(0.6, 1.1), -1.45, 1.45))
        path, turns, _ = _handle_path(model, data, target, goal, UP)
        plan = plan_articulate(ctx, path, turns, UP, pretend=False)
        action["q_goal"] = round(goal, 4)
    elif spec.action == "push":
        plan = plan_push(ctx, target.pos, target.radius, target.height, direction, action["dist"])
    elif spec.action == "lift":
        plan = plan_lift(ctx, target.pos, target.radius, target.height, action["lift"], p["pretend"])
    else:
        plan = plan_poke(ctx, target.pos, target.radius, target.height, direction, action["depth"])
    params = {
        "tier": "wild",
        "family": family,
        "variant": style["variant"],
        "action": action,
        "target": target.to_dict(),
        "distractors": [d.to_dict() for d in distractors],
        "camera": camera.to_dict(),
        "scenery": scenery,
        "hand": look.to_dict(),
        "wander": wander,
        "num_frames": request.num_frames,
        "size": request.size,
    }
    if request.actor_offset:
        params["actor_offset_deg"] = round(offset, 2)  # the person's heading minus the camera's
    staged = Staged(spec, model, data, target, distractors, camera, style, params, direction, q_sign)
    return staged, plan


def _closed_outward(family: str, yaw: float) -> np.ndarray:
    """Unit normal of a closed part's handle face: the front, tilted up (mostly up for a lid's edge)."""
    return unit(_front(yaw) + UP * (1.4 if family == "lidbox" else 0.25))


def _handle_path(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    obj: SceneObject,
    goal: float,
    outward_closed: np.ndarray,
    points: int = 10,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The handle's world positions (points, 3) as ``obj``'s joint goes from its current value to ``goal``
    (minimum-jerk spacing), the part's rotations along the way relative to the start (points, 3, 3), and
    the handle's face normal now, from its normal ``outward_closed`` when closed."""
    j = model.joint(obj.joint).id
    q0 = float(data.qpos[model.jnt_qposadr[j]])
    p0 = data.site_xpos[model.site(obj.handle_site).id].copy()
    axis, anchor = data.xaxis[j].copy(), data.xanchor[j].copy()
    qs = q0 + (goal - q0) * min_jerk(np.linspace(0, 1, points))
    if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
        return (
            p0[None, :] + (qs - q0)[:, None] * axis[None, :],
            np.repeat(np.eye(3)[None], points, 0),
            outward_closed,
        )
    turns = np.stack([_rotation(axis, q - q0) for q in qs])
    outward = _rotation(axis, q0 - obj.q_closed) @ outward_closed
    return np.stack([anchor + t @ (p0 - anchor) for t in turns]), turns, outward


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    return np.stack([rotate_about(e, axis, angle) for e in np.eye(3)], axis=1)


def _pretend_path(
    path: np.ndarray, turns: np.ndarray, outward: np.ndarray, closing: bool, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A hand path that mimes the action without touching the part.

    Opening moves the handle along its face normal, so the hand follows the real path a gap off the face.
    Closing pushes into the face, so pretending is a push towards the handle that stops short of it.
    """
    gap = rng.uniform(0.06, 0.09)
    if closing:
        s = min_jerk(np.linspace(0, 1, len(path)))
        reach = rng.uniform(0.05, 0.1)
        return path[0][None, :] + outward[None, :] * (gap + reach * (1 - s))[:, None], np.repeat(
            np.eye(3)[None], len(path), 0
        )
    return path + np.einsum("kij,j->ki", turns, outward) * gap, turns
