"""Kinematic hand plans: keyframed wrist poses, finger poses and grasp switches (issue 4, item 1).

A plan is a list of keyframes (time, wrist position, hand rotation, forearm direction, finger pose,
grasp mode) interpolated with minimum-jerk timing. Planners place a chosen hand site (palm, grip point
or index tip) where an action needs it; objects then move only through the simulated contacts or the
grasp constraint, and the outcome checks look at what the simulation did, not at the plan.

Every plan embeds its action in a longer clip: the hand may wander over the table first, approaches,
acts, and retreats or wanders again, so the state change covers only part of the clip.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dataset_builders.human_videos import hand as hand_mod
from dataset_builders.human_videos.geometry import (
    UP,
    frame_from_z,
    frame_matrix,
    mat_to_quat,
    min_jerk,
    slerp,
    unit,
)

DOWN = -UP
MIN_CAMERA_FRACTION = 0.7  # free hand moves keep the wrist this fraction of the camera distance away


@dataclass
class Keyframe:
    t: float
    wrist: np.ndarray  # (3,) mocap position of the hand (wrist)
    rot: np.ndarray  # (3, 3) hand rotation
    elbow: np.ndarray  # (3,) unit direction from the wrist to the elbow
    pose: str  # key of hand.POSES
    grasp: str | None = None  # None, "connect" (articulated parts) or "weld" (lifted objects)
    ease: bool = True  # minimum-jerk timing on the segment ending here, else linear


@dataclass
class HandPlan:
    keyframes: list[Keyframe] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return self.keyframes[-1].t

    def add(
        self, dt: float, wrist, rot, elbow, pose: str, grasp: str | None = None, ease: bool = True
    ) -> None:
        t = (self.keyframes[-1].t if self.keyframes else 0.0) + float(dt)
        self.keyframes.append(
            Keyframe(t, np.asarray(wrist, float), np.asarray(rot, float), unit(elbow), pose, grasp, ease)
        )

    def hold(self, dt: float, grasp: str | None = "same") -> None:
        k = self.keyframes[-1]
        self.add(dt, k.wrist, k.rot, k.elbow, k.pose, k.grasp if grasp == "same" else grasp)

    def sample(self, times: np.ndarray) -> dict[str, np.ndarray]:
        """Per-time hand state: wrist (N, 3), quat (N, 4), forearm_quat (N, 4), fingers (N, 10), grasp (N,)."""
        kt = np.array([k.t for k in self.keyframes])
        idx = np.clip(np.searchsorted(kt, times, side="right") - 1, 0, len(kt) - 1)
        n = len(times)
        wrist, quat, fquat = np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 4))
        fingers = np.zeros((n, len(hand_mod.FINGER_JOINTS)))
        grasp = np.zeros(n, dtype=np.int8)  # 0 none, 1 connect, 2 weld
        code = {None: 0, "connect": 1, "weld": 2}
        quats = [mat_to_quat(k.rot) for k in self.keyframes]
        fquats = [mat_to_quat(frame_matrix(-k.elbow, UP)) for k in self.keyframes]
        for i in np.unique(idx):
            sel = idx == i
            a = self.keyframes[i]
            b = self.keyframes[min(i + 1, len(kt) - 1)]
            span = max(b.t - a.t, 1e-6)
            s = np.clip((times[sel] - a.t) / span, 0.0, 1.0)
            w = (min_jerk(s) if b.ease else s) if b is not a else np.zeros(sel.sum())
            wrist[sel] = a.wrist + (b.wrist - a.wrist) * w[:, None]
            quat[sel] = slerp(quats[i], quats[min(i + 1, len(kt) - 1)], w)
            fquat[sel] = slerp(fquats[i], fquats[min(i + 1, len(kt) - 1)], w)
            fingers[sel] = (
                hand_mod.POSES[a.pose] + (hand_mod.POSES[b.pose] - hand_mod.POSES[a.pose]) * w[:, None]
            )
            grasp[sel] = code[a.grasp]
        return {"wrist": wrist, "quat": quat, "forearm_quat": fquat, "fingers": fingers, "grasp": grasp}


def wrist_for(site_world: np.ndarray, rot: np.ndarray, site_local: np.ndarray) -> np.ndarray:
    """Wrist position that puts a hand-frame point ``site_local`` at ``site_world`` under rotation ``rot``."""
    return np.asarray(site_world, float) - rot @ site_local


@dataclass
class PlanContext:
    """What every planner needs: the randomness, the hand, and the camera's table-plane directions."""

    rng: np.random.Generator
    look: hand_mod.HandLook
    away: (
        np.ndarray
    )  # (3,) unit, away from the person: from the camera unless ClipRequest.actor_offset turns them
    right: np.ndarray  # (3,) unit, the person's right (the image's right when they stand at the camera)
    center: np.ndarray  # (3,) centre of the action region
    extent: float  # size of the action region (m)
    wander: int  # how many free hand moves to add before the action
    camera_pos: np.ndarray  # (3,)
    camera_elevation: float  # degrees
    clearance: float  # height (m) above which free hand moves pass over every object

    @property
    def sites(self) -> dict[str, np.ndarray]:
        return hand_mod.site_offsets(self.look)

    def elbow(
        self, behind: np.ndarray | None = None, elevation: tuple[float, float] = (8.0, 40.0)
    ) -> np.ndarray:
        """Unit wrist->elbow direction: towards the person's side (the camera's, unless the person is turned from it)
        and ``behind`` the hand if given, rising.

        The arm leans to one side of the camera and rises less steeply than the line of sight, so it enters
        the frame from a lower corner instead of pointing into the lens.
        """
        rng = self.rng
        base = (
            -self.away
            if behind is None
            else unit(behind * rng.uniform(0.6, 1.2) - self.away * rng.uniform(0.3, 1.0))
        )
        side = np.sign(np.dot(base, self.right)) or float(rng.choice([-1.0, 1.0]))
        h = unit(base + self.right * side * rng.uniform(0.4, 1.2))
        lo, hi = elevation
        hi = max(lo + 1.0, min(hi, self.camera_elevation - 8.0))
        return unit(h + UP * np.tan(np.deg2rad(rng.uniform(lo, hi))))

    def above(self, wrist: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """``wrist`` raised so that the whole hand (fingers included) clears every object."""
        reach = 0.19 * self.look.scale * max(0.0, -float(rot[2, 0]))
        out = np.array(wrist, float)
        out[2] = max(out[2], self.clearance + reach)
        return out

    def approach(
        self, plan: HandPlan, wrist: np.ndarray, rot: np.ndarray, elbow: np.ndarray, pose: str
    ) -> None:
        """Come down onto ``wrist`` from above it, so the hand never sweeps through an object on its way."""
        rng = self.rng
        plan.add(rng.uniform(0.3, 0.7), self.above(wrist + UP * 0.02, rot), rot, elbow, pose)
        plan.add(rng.uniform(0.25, 0.5), wrist, rot, elbow, pose)

    def free_point(self, p: np.ndarray) -> np.ndarray:
        """``p`` kept at least :data:`MIN_CAMERA_FRACTION` of the camera's distance from it (free moves only)."""
        v = p - self.camera_pos
        dist = float(np.linalg.norm(v))
        least = MIN_CAMERA_FRACTION * float(np.linalg.norm(self.center - self.camera_pos))
        return p if dist >= least else self.camera_pos + v / max(dist, 1e-6) * least

    def start(self, plan: HandPlan, elbow: np.ndarray, rot: np.ndarray) -> None:
        """The first keyframe (hand held back towards the person) and optional wandering moves."""
        rng = self.rng
        wrist = self.center + elbow * rng.uniform(0.18, 0.3) + UP * rng.uniform(0.04, 0.12)
        plan.add(
            0.0,
            self.above(self.free_point(wrist), rot),
            rot,
            elbow,
            str(rng.choice(["open", "flat", "fist"])),
        )
        for _ in range(self.wander):
            p = (
                self.center
                + (rng.uniform(-0.6, 0.6) * self.right + rng.uniform(-0.5, 0.4) * self.away) * self.extent
            )
            r = frame_matrix(
                unit(-elbow + DOWN * rng.uniform(0.0, 0.8) + self.right * rng.normal(0, 0.5)), UP
            )
            p = self.above(self.free_point(p + UP * rng.uniform(0.0, 0.1)), r)
            plan.add(rng.uniform(0.3, 0.7), p, r, elbow, str(rng.choice(["open", "flat", "point", "fist"])))

    def finish(self, plan: HandPlan, retreat: bool = True) -> None:
        """Retreat towards the person, sometimes after a pause; maybe wander once more."""
        rng = self.rng
        k = plan.keyframes[-1]
        if rng.random() < 0.4:
            plan.hold(rng.uniform(0.1, 0.4), grasp="same")
        if retreat:
            back = k.wrist + k.elbow * rng.uniform(0.06, 0.16) + UP * rng.uniform(0.04, 0.1)
            back[2] = max(back[2], k.wrist[2] + 0.03)
            plan.add(
                rng.uniform(0.3, 0.7),
                self.free_point(back),
                k.rot,
                k.elbow,
                str(rng.choice(["open", "flat", "fist"])),
            )
            if rng.random() < 0.3:
                p = self.center + (rng.uniform(-0.5, 0.5) * self.right) * self.extent
                p = self.above(self.free_point(p + UP * rng.uniform(0.0, 0.08)), k.rot)
                plan.add(rng.uniform(0.3, 0.6), p, k.rot, k.elbow, "open")


def plan_push(
    ctx: PlanContext,
    center: np.ndarray,
    radius: float,
    height: float,
    d: np.ndarray,
    dist: float,
    approach_gap: float = 0.05,
):
    """Palm pushes a free object (base centre ``center``) along unit table direction ``d`` by ``dist``.

    The hand comes down ``approach_gap`` (m) short of the contact point, then closes in along ``d``."""
    rng = ctx.rng
    towards = float(np.dot(d, ctx.away)) < -0.5
    # pulling an object closer: the hand reaches round its far side from one side
    behind = ctx.right * float(rng.choice([-1.0, 1.0])) if towards else -d
    elbow = ctx.elbow(behind=behind, elevation=(25.0, 45.0) if towards else (8.0, 35.0))
    rot = frame_from_z(-d, -elbow + UP * rng.uniform(0.3, 1.5))
    palm = ctx.sites[hand_mod.PALM_SITE]
    hc = float(np.clip(height * rng.uniform(0.25, 0.45), 0.025, 0.07))
    contact = center + UP * hc - d * (radius + 0.012)
    plan = HandPlan()
    ctx.start(plan, elbow, rot)
    ctx.approach(plan, wrist_for(contact - d * approach_gap + UP * 0.015, rot, palm), rot, elbow, "flat")
    plan.add(rng.uniform(0.15, 0.35), wrist_for(contact, rot, palm), rot, elbow, "flat")
    plan.add(dist / rng.uniform(0.12, 0.3), wrist_for(contact + d * dist, rot, palm), rot, elbow, "flat")
    ctx.finish(plan)
    return plan


def plan_poke(
    ctx: PlanContext, center: np.ndarray, radius: float, height: float, d: np.ndarray, depth: float
):
    """Index finger pokes a free object along ``d``: ``depth`` > 0 goes past its surface, < 0 stops short."""
    rng = ctx.rng
    elbow = ctx.elbow(behind=-d)
    rot = frame_matrix(unit(d + DOWN * np.tan(np.deg2rad(rng.uniform(5, 30)))), UP)
    tip = ctx.sites[hand_mod.INDEX_TIP_SITE]
    surface = center + UP * float(np.clip(height * rng.uniform(0.4, 0.7), 0.02, 0.08)) - d * radius
    plan = HandPlan()
    ctx.start(plan, elbow, rot)
    ctx.approach(plan, wrist_for(surface - d * 0.05, rot, tip), rot, elbow, "point")
    for _ in range(int(rng.integers(1, 3))):
        plan.add(rng.uniform(0.2, 0.4), wrist_for(surface + d * depth, rot, tip), rot, elbow, "point")
        plan.hold(rng.uniform(0.05, 0.2))
        plan.add(
            rng.uniform(0.2, 0.4),
            wrist_for(surface - d * rng.uniform(0.03, 0.06), rot, tip),
            rot,
            elbow,
            "point",
        )
    ctx.finish(plan)
    return plan


def plan_lift(ctx: PlanContext, center: np.ndarray, radius: float, height: float, lift: float, pretend: bool):
    """Grip a free object and raise it by ``lift`` (held up to the end), or mime it beside the object."""
    rng = ctx.rng
    elbow = ctx.elbow(elevation=(15.0, 45.0))
    horiz = unit(-np.array([elbow[0], elbow[1], 0.0]))
    rot = frame_matrix(unit(horiz + DOWN * (rng.uniform(0.9, 1.4) if pretend else rng.uniform(0.3, 1.0))), UP)
    grip = ctx.sites[hand_mod.GRIP_SITE]
    point = center + UP * height * rng.uniform(0.45, 0.7)
    if pretend:  # beside the object on the person's side, fingertips short of it
        point = point - horiz * (radius + rng.uniform(0.085, 0.1))
    plan = HandPlan()
    ctx.start(plan, elbow, rot)
    ctx.approach(plan, wrist_for(point - horiz * 0.06 + UP * 0.04, rot, grip), rot, elbow, "open")
    plan.add(rng.uniform(0.2, 0.4), wrist_for(point, rot, grip), rot, elbow, "open")
    plan.add(
        rng.uniform(0.15, 0.3),
        wrist_for(point, rot, grip),
        rot,
        elbow,
        "pinch" if pretend else "grip",
        None if pretend else "weld",
    )
    up = point + UP * lift + (rng.normal(0, 0.02, 3) * [1, 1, 0])
    plan.add(
        lift / rng.uniform(0.1, 0.25),
        wrist_for(up, rot, grip),
        rot,
        elbow,
        "pinch" if pretend else "grip",
        None if pretend else "weld",
    )
    plan.hold(rng.uniform(0.2, 0.6))
    if pretend:
        ctx.finish(plan)
    return plan


def plan_articulate(
    ctx: PlanContext, handle_path: np.ndarray, turns: np.ndarray, outward: np.ndarray, pretend: bool
) -> HandPlan:
    """Hold a handle and move it through ``handle_path`` (K, 3) world points, equally spaced in time.

    ``turns`` (K, 3, 3) are the part's rotations along the path relative to its start (identity for slides):
    the hand turns with the part. ``outward`` (3,) is the unit direction from the part towards the hand at
    the start (the handle's face normal). Pretending follows a path that never touches the part, with the
    fingers curled (a fist's knuckles reach only ~3 cm past the grip point).
    """
    rng = ctx.rng
    flat_out = np.array([outward[0], outward[1], 0.0])
    elbow = ctx.elbow(
        behind=unit(flat_out) if np.linalg.norm(flat_out) > 0.1 else None, elevation=(20.0, 45.0)
    )
    rot = frame_matrix(unit(-outward + DOWN * rng.uniform(0.2, 0.9) + ctx.right * rng.normal(0, 0.3)), UP)
    grip = ctx.sites[hand_mod.GRIP_SITE]
    pose = "fist" if pretend else str(rng.choice(["grip", "pinch"]))
    near = "fist" if pretend else "open"
    mode = None if pretend else "connect"
    plan = HandPlan()
    ctx.start(plan, elbow, rot)
    first = handle_path[0] + outward * 0.005
    ctx.approach(plan, wrist_for(first + outward * 0.06 + UP * 0.03, rot, grip), rot, elbow, near)
    plan.add(rng.uniform(0.2, 0.4), wrist_for(first, rot, grip), rot, elbow, near)
    plan.add(rng.uniform(0.1, 0.25), wrist_for(first, rot, grip), rot, elbow, pose, mode)
    length = float(np.linalg.norm(np.diff(handle_path, axis=0), axis=1).sum())
    dt = max(length / rng.uniform(0.1, 0.3), 0.3) / (len(handle_path) - 1)
    for p, turn in zip(handle_path[1:], turns[1:], strict=True):
        r = turn @ rot
        plan.add(dt, wrist_for(p + turn @ outward * 0.005, r, grip), r, elbow, pose, mode, ease=False)
    plan.hold(rng.uniform(0.05, 0.2), grasp=None)
    ctx.finish(plan)
    return plan
