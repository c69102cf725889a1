"""Outcome checks: a clip is kept only if what the simulation did matches its label (issue 4, item 2).

Each check reads the simulated state (never the plan) at the start and the end of the clip: how far the
target moved and in which camera direction, whether it rose, stayed upright, or how far its joint
turned or slid, and whether the hand touched it at all. Every check also requires that no distractor
moved, so a label never hides a second change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dataset_builders.human_videos.classes import ClassSpec
from dataset_builders.human_videos.objects import SceneObject
from dataset_builders.human_videos.simulate import Rollout

# thresholds (metres / radians)
PUSH_MIN = 0.04  # a moved object travels at least this far in the labelled direction
PUSH_MAX_SIDEWAYS = 0.6  # ... and at most this fraction of that sideways
UPRIGHT_MIN_COS = np.cos(np.deg2rad(30))
LIFT_MIN = 0.05
STILL = 0.004  # "does not move" for the target
DISTRACTOR_STILL = 0.01
POKE_MOVE = (0.008, 0.06)
POKE_LIGHT = 0.005
SLIDE_CLOSED, HINGE_CLOSED = 0.012, 0.12
SLIDE_OPENED, HINGE_OPENED = 0.04, 0.6
SLIDE_STILL, HINGE_STILL = 0.004, 0.04
TAP_TURN = 0.35


@dataclass
class Outcome:
    ok: bool
    reason: str
    metrics: dict = field(default_factory=dict)


def _free_adr(model: mujoco.MjModel, body: str) -> int:
    b = model.body(body).id
    return int(model.jnt_qposadr[model.body_jntadr[b]])


def _pose(model: mujoco.MjModel, qpos: np.ndarray, body: str) -> tuple[np.ndarray, float]:
    """Position (3,) and upright cosine of a free body in ``qpos``."""
    a = _free_adr(model, body)
    w, x, y, z = qpos[a + 3 : a + 7]
    return qpos[a : a + 3].copy(), float(1 - 2 * (x * x + y * y)) / float(w * w + x * x + y * y + z * z)


def _joint_q(model: mujoco.MjModel, qpos: np.ndarray, obj: SceneObject) -> float:
    return float(qpos[model.joint(obj.joint).qposadr[0]])


def distractors_still(
    model: mujoco.MjModel, roll: Rollout, distractors: list[SceneObject]
) -> tuple[bool, float]:
    """Whether no distractor moved: a free one by less than DISTRACTOR_STILL (m), an articulated one (a family
    distractor's drawer or tap) its part by less than DISTRACTOR_STILL (m or rad). -> (still, the worst move)."""
    worst = 0.0
    for d in distractors:
        if d.kind == "free":
            p0, _ = _pose(model, roll.qpos_start, d.body)
            p1, _ = _pose(model, roll.qpos_end, d.body)
            worst = max(worst, float(np.linalg.norm(p1 - p0)))
        elif d.joint is not None:  # slide or hinge
            q0, q1 = _joint_q(model, roll.qpos_start, d), _joint_q(model, roll.qpos_end, d)
            worst = max(worst, abs(q1 - q0))
    return worst < DISTRACTOR_STILL, worst


def check(
    spec: ClassSpec,
    model: mujoco.MjModel,
    roll: Rollout,
    target: SceneObject,
    distractors: list[SceneObject],
    direction: np.ndarray | None = None,
    q_sign: float = 1.0,
) -> Outcome:
    """Does the rollout show ``spec``'s outcome on ``target``? ``direction``: labelled table direction of a
    push; ``q_sign``: the joint sign that moves a tap handle in that direction."""
    if not roll.stable:
        return Outcome(False, "unstable")
    still, worst = distractors_still(model, roll, distractors)
    if not still:
        return Outcome(False, "distractor_moved", {"distractor_move": round(worst, 4)})
    if target.kind == "free":
        out = _check_free(spec, model, roll, target, direction)
    else:
        out = _check_joint(spec, model, roll, target, q_sign)
    out.metrics["touched"] = roll.touched
    if roll.first_touch is not None:
        out.metrics["first_touch"] = list(roll.first_touch)
    return out


def _check_free(spec, model, roll, target, direction) -> Outcome:
    p0, _ = _pose(model, roll.qpos_start, target.body)
    p1, up1 = _pose(model, roll.qpos_end, target.body)
    disp = p1 - p0
    flat = float(np.linalg.norm(disp[:2]))
    m = {"disp": [round(float(v), 4) for v in disp], "upright_cos": round(up1, 3)}
    if spec.action == "push":
        d = np.asarray(direction, float)
        along = float(np.dot(disp[:2], d[:2]))
        side = float(abs(disp[0] * d[1] - disp[1] * d[0]))
        m.update(along=round(along, 4), sideways=round(side, 4))
        if up1 < UPRIGHT_MIN_COS:
            return Outcome(False, "toppled", m)
        if along < PUSH_MIN:
            return Outcome(False, "not_moved_enough", m)
        if side > PUSH_MAX_SIDEWAYS * along:
            return Outcome(False, "wrong_direction", m)
        return Outcome(True, "ok", m)
    if spec.action == "lift":
        if spec.params["pretend"]:
            ok = abs(disp[2]) < STILL and flat < 2 * STILL and up1 > UPRIGHT_MIN_COS
            return Outcome(ok, "ok" if ok else "object_moved", m)
        ok = disp[2] > LIFT_MIN
        return Outcome(ok, "ok" if ok else "not_lifted", m)
    if spec.action == "poke":
        lo = spec.params["depth"][0]
        if up1 < UPRIGHT_MIN_COS:
            return Outcome(False, "toppled", m)
        if lo < 0:  # pretending: never touched, nothing moved
            ok = not roll.touched and flat < STILL / 2
            return Outcome(ok, "ok" if ok else ("touched" if roll.touched else "object_moved"), m)
        if not roll.touched:
            return Outcome(False, "not_touched", m)
        if lo < 0.005:  # so lightly that it (almost) doesn't move
            ok = flat < POKE_LIGHT
            return Outcome(ok, "ok" if ok else "moved_too_much", m)
        ok = POKE_MOVE[0] <= flat <= POKE_MOVE[1]
        return Outcome(
            ok, "ok" if ok else ("moved_too_little" if flat < POKE_MOVE[0] else "moved_too_much"), m
        )
    raise ValueError(f"{spec.name}: no free-object check for action {spec.action!r}")


def _check_joint(spec, model, roll, target, q_sign) -> Outcome:
    q0, q1 = _joint_q(model, roll.qpos_start, target), _joint_q(model, roll.qpos_end, target)
    qmax = max(abs(_joint_q(model, q, target) - q0) for q in roll.qpos)
    slide = target.kind == "slide"
    m = {"q_start": round(q0, 4), "q_end": round(q1, 4), "q_max_change": round(qmax, 4)}
    if spec.action == "push":  # a tap handle turned so that it moved in the labelled direction
        ok = (q1 - q0) * q_sign >= TAP_TURN
        return Outcome(ok, "ok" if ok else "not_turned", m)
    if spec.action != "articulate":
        raise ValueError(f"{spec.name}: no articulated check for action {spec.action!r}")
    if spec.params["pretend"]:
        ok = qmax < (SLIDE_STILL if slide else HINGE_STILL)
        return Outcome(ok, "ok" if ok else "part_moved", m)
    opened = SLIDE_OPENED if slide else HINGE_OPENED
    closed = SLIDE_CLOSED if slide else HINGE_CLOSED
    if spec.params["goal"] == "closed":
        ok = abs(q0 - target.q_closed) > opened and abs(q1 - target.q_closed) < closed
        return Outcome(ok, "ok" if ok else "not_closed", m)
    ok = abs(q0 - target.q_closed) < closed and abs(q1 - target.q_closed) > opened
    return Outcome(ok, "ok" if ok else "not_opened", m)
