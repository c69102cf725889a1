"""Run a hand plan through MuJoCo physics and record what happened (issue 4, item 1).

The hand is kinematic: its two mocap bodies and finger joints are set from the plan before every
step. Objects move only by contact and, while the plan says so, by an equality constraint between the
hand and the grasped body (connect for articulated parts, weld for lifted objects), switched on with
the relative pose they have at that instant so nothing jumps. The rollout keeps the full state at each
output frame (rendering happens afterwards, only for clips whose outcome check passed) and whether the
hand ever touched the target.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dataset_builders.human_videos import hand as hand_mod
from dataset_builders.human_videos.plans import HandPlan
from dataset_builders.human_videos.scene import GRASP_CONNECT, GRASP_WELD

SETTLE_SECONDS = 0.3


@dataclass
class Rollout:
    """States at the output frames (T of them) plus contact facts over every physics step."""

    frame_times: np.ndarray  # (T,) seconds
    qpos: np.ndarray  # (T, nq)
    mocap_pos: np.ndarray  # (T, nmocap, 3)
    mocap_quat: np.ndarray  # (T, nmocap, 4)
    qpos_start: np.ndarray  # (nq,) after settling, before the plan starts
    qpos_end: np.ndarray  # (nq,) after the last step
    touched: bool  # a hand or forearm geom touched the target at some step
    stable: bool  # no NaN state and no solver warning
    first_touch: tuple[str, float] | None = None  # (hand geom, time) of the first touch


def _body_tree(model: mujoco.MjModel, root: int) -> set[int]:
    out = {root}
    for b in range(model.nbody):
        p = b
        while p > 0 and p not in out:
            p = model.body_parentid[p]
        if p in out:
            out.add(b)
    return out


def hand_geoms(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) bool: geoms of the hand and the forearm."""
    bodies = _body_tree(model, model.body(hand_mod.HAND_BODY).id) | {model.body(hand_mod.FOREARM_BODY).id}
    return np.isin(model.geom_bodyid, list(bodies))


def simulate(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    plan: HandPlan,
    num_frames: int,
    target_body: str | None = None,
) -> Rollout:
    """Settle, then follow ``plan`` for its duration, recording ``num_frames`` evenly spaced states."""
    dt = model.opt.timestep
    n = int(np.ceil(plan.duration / dt)) + 1
    times = np.arange(n) * dt
    hs = plan.sample(times)
    hand_id, forearm_id = model.body(hand_mod.HAND_BODY).id, model.body(hand_mod.FOREARM_BODY).id
    h_mocap, f_mocap = model.body_mocapid[hand_id], model.body_mocapid[forearm_id]
    fj = [model.joint(j) for j in hand_mod.FINGER_JOINTS]
    f_qadr = np.array([j.qposadr[0] for j in fj])
    f_dadr = np.array([j.dofadr[0] for j in fj])
    eq = {1: _eq_id(model, GRASP_CONNECT), 2: _eq_id(model, GRASP_WELD)}
    target_id = model.body(target_body).id if target_body else -1
    is_hand = hand_geoms(model)
    is_target = np.isin(model.geom_bodyid, [target_id]) if target_id >= 0 else np.zeros(model.ngeom, bool)
    frame_steps = np.round(np.linspace(0, n - 1, num_frames)).astype(int)

    def place(i: int) -> None:
        data.mocap_pos[h_mocap] = hs["wrist"][i]
        data.mocap_quat[h_mocap] = hs["quat"][i]
        data.mocap_pos[f_mocap] = hs["wrist"][i]
        data.mocap_quat[f_mocap] = hs["forearm_quat"][i]
        data.qpos[f_qadr] = hs["fingers"][i]
        data.qvel[f_dadr] = 0.0

    place(0)
    mujoco.mj_forward(model, data)
    for _ in range(int(SETTLE_SECONDS / dt)):
        place(0)
        mujoco.mj_step(model, data)
    qpos_start = data.qpos.copy()
    rec_q = np.zeros((num_frames, model.nq))
    rec_mp = np.zeros((num_frames, model.nmocap, 3))
    rec_mq = np.zeros((num_frames, model.nmocap, 4))
    touched, touch, grasp, k = False, None, 0, 0
    for i in range(n):
        place(i)
        g = int(hs["grasp"][i])
        if g != grasp:
            if grasp and eq[grasp] >= 0:
                data.eq_active[eq[grasp]] = 0
            if g and eq[g] >= 0:
                _activate(model, data, eq[g], g, hand_id, target_id)
            grasp = g
        while k < num_frames and frame_steps[k] == i:
            rec_q[k], rec_mp[k], rec_mq[k] = data.qpos, data.mocap_pos, data.mocap_quat
            k += 1
        mujoco.mj_step(model, data)
        if target_id >= 0 and not touched and data.ncon:
            g1, g2 = data.contact.geom1, data.contact.geom2
            hit = (is_hand[g1] & is_target[g2]) | (is_hand[g2] & is_target[g1])
            if hit.any():
                touched = True
                c = int(np.flatnonzero(hit)[0])
                touch = (model.geom(int(g1[c] if is_hand[g1[c]] else g2[c])).name, round(float(times[i]), 3))
    stable = bool(np.all(np.isfinite(data.qpos))) and not any(
        data.warning[w].number for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS)
    )
    return Rollout(
        times[frame_steps], rec_q, rec_mp, rec_mq, qpos_start, data.qpos.copy(), touched, stable, touch
    )


def _eq_id(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, name)


def _activate(
    model: mujoco.MjModel, data: mujoco.MjData, eq: int, kind: int, hand_id: int, body_id: int
) -> None:
    """Switch on a grasp constraint with the hand-object relative pose of this instant."""
    mujoco.mj_kinematics(model, data)
    p1, r1 = data.xpos[hand_id], data.xmat[hand_id].reshape(3, 3)
    p2, r2 = data.xpos[body_id], data.xmat[body_id].reshape(3, 3)
    if kind == 1:  # connect: the hand's grip site, expressed in both bodies
        site = model.site(hand_mod.GRIP_SITE)
        world = p1 + r1 @ model.site_pos[site.id]
        model.eq_data[eq, 0:3] = model.site_pos[site.id]
        model.eq_data[eq, 3:6] = r2.T @ (world - p2)
    else:  # weld: body2's pose relative to body1, anchor at body2's origin
        q1, q2, q1inv, rel = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
        mujoco.mju_mat2Quat(q1, r1.ravel())
        mujoco.mju_mat2Quat(q2, r2.ravel())
        mujoco.mju_negQuat(q1inv, q1)
        mujoco.mju_mulQuat(rel, q1inv, q2)
        model.eq_data[eq, 0:3] = 0.0
        model.eq_data[eq, 3:6] = r1.T @ (p2 - p1)
        model.eq_data[eq, 6:10] = rel
        model.eq_data[eq, 10] = 1.0
    data.eq_active[eq] = 1
