"""A human forearm and hand built from MuJoCo primitives, driven kinematically (issue 4, item 1).

Two mocap bodies: ``hand`` (a box palm, four two-segment capsule fingers and a thumb on hinge joints)
and ``forearm`` (a capsule forearm under a wider sleeve capsule). The generator sets both mocap poses
and the finger joint angles every physics step; objects respond through contacts and, for grasps, an
equality constraint (see ``simulate.py``). Hand frame: origin at the wrist, x from the wrist to the
fingertips, y towards the thumb, z out of the back of the hand (the palm faces -z). The forearm's
x axis points from the elbow to the wrist.

Collision groups: hand and forearm geoms collide with objects but neither with each other nor with
the table (contype 2 / conaffinity 4; objects are 5 / 3; scenery 1 / 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dataset_builders.human_videos import styles
from dataset_builders.human_videos.geometry import mat_to_quat

HAND_BODY = "hand"
FOREARM_BODY = "forearm"
FINGERS = ("index", "middle", "ring", "little")
FINGER_JOINTS = tuple(f"hand_{f}_{j}" for f in (*FINGERS, "thumb") for j in ("j1", "j2"))
PALM_SITE = "hand_palm"
GRIP_SITE = "hand_grip"
INDEX_TIP_SITE = "hand_index_tip"
HAND_CONTACT = 'contype="2" conaffinity="4"'

# finger flexion (rad) per joint, in FINGER_JOINTS order: (index, middle, ring, little, thumb) x (j1, j2)
POSES: dict[str, np.ndarray] = {
    "open": np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.0, 0.1]),
    "flat": np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.35, 0.1]),
    "point": np.array([0.0, 0.05, 1.4, 1.5, 1.45, 1.5, 1.45, 1.5, 0.9, 0.6]),
    "pinch": np.array([0.6, 0.7, 0.7, 0.8, 1.1, 1.2, 1.1, 1.2, 0.6, 0.3]),
    "grip": np.array([0.55, 0.6, 0.55, 0.6, 0.55, 0.6, 0.55, 0.6, 0.5, 0.3]),
    "fist": np.array([1.5, 1.6, 1.5, 1.6, 1.5, 1.6, 1.5, 1.6, 1.0, 0.8]),
}


@dataclass(frozen=True)
class HandLook:
    """Visual and size parameters of one clip's hand and arm."""

    skin: tuple[float, float, float]
    sleeve: tuple[float, float, float]
    scale: float  # 1.0 = an adult hand with a 8.5 cm palm
    forearm_length: float  # metres
    sleeve_cover: float  # fraction of the forearm, from the elbow, under the sleeve
    sleeve_width: float  # sleeve radius / forearm radius

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def sample_hand_look(rng: np.random.Generator, hand_look: int, sleeve: int) -> HandLook:
    """A hand look from a style's hand (skin or glove) and sleeve indices, with jittered colours and size."""
    skin = np.clip(np.asarray(styles.HAND_LOOKS[hand_look]) * rng.uniform(0.92, 1.08, 3), 0, 1)
    sleeve_rgb = np.clip(np.asarray(styles.SLEEVES[sleeve]) * rng.uniform(0.85, 1.15, 3), 0, 1)
    return HandLook(
        skin=tuple(float(c) for c in skin),
        sleeve=tuple(float(c) for c in sleeve_rgb),
        scale=float(rng.uniform(0.85, 1.15)),
        forearm_length=float(rng.uniform(0.28, 0.36)),
        sleeve_cover=float(rng.uniform(0.2, 0.95)),
        sleeve_width=float(rng.uniform(1.15, 1.6)),
    )


def _f(v) -> str:
    return " ".join(f"{x:.5g}" for x in np.atleast_1d(v))


def hand_xml(look: HandLook) -> tuple[str, str]:
    """(asset xml, worldbody xml) of the hand and forearm mocap bodies."""
    s = look.scale
    pl, pw, pt = 0.085 * s, 0.08 * s, 0.026 * s  # palm length, width, thickness
    r = 0.0085 * s
    lengths = np.array([0.072, 0.080, 0.076, 0.062]) * s
    ys = np.array([0.375, 0.125, -0.125, -0.375]) * pw
    joint = 'type="hinge" axis="0 1 0" range="-0.3 1.8" damping="0.01"'
    fingers = []
    for name, y, length in zip(FINGERS, ys, lengths, strict=True):
        l1, l2 = 0.55 * length, 0.45 * length
        tip = (
            f'<site name="{INDEX_TIP_SITE}" pos="{l2 + r:.5g} 0 0" size="0.004"/>' if name == "index" else ""
        )
        fingers.append(
            f'<body name="hand_{name}_1" pos="{pl:.5g} {y:.5g} 0">'
            f'<joint name="hand_{name}_j1" {joint}/>'
            f'<geom name="hand_{name}_g1" type="capsule" fromto="0 0 0 {l1:.5g} 0 0" size="{r:.5g}" material="skin" {HAND_CONTACT}/>'
            f'<body name="hand_{name}_2" pos="{l1:.5g} 0 0">'
            f'<joint name="hand_{name}_j2" {joint}/>'
            f'<geom name="hand_{name}_g2" type="capsule" fromto="0 0 0 {l2:.5g} 0 0" size="{0.92 * r:.5g}" material="skin" {HAND_CONTACT}/>'
            f"{tip}</body></body>"
        )
    # thumb: leaves the palm's side at 40 degrees towards the fingers, slightly under the palm
    th_dir = np.array([np.cos(0.7), np.sin(0.7), -0.25])
    th_dir /= np.linalg.norm(th_dir)
    th_z = np.cross(th_dir, np.cross([0, 0, 1.0], th_dir))
    th_y = np.cross(th_z, th_dir)
    th_quat = mat_to_quat(np.stack([th_dir, th_y, th_z], axis=1))
    t1, t2, rt = 0.038 * s, 0.032 * s, 1.15 * r
    tjoint = 'type="hinge" axis="0 0 -1" range="-0.3 1.6" damping="0.01"'
    thumb = (
        f'<body name="hand_thumb_1" pos="{0.18 * pl:.5g} {0.45 * pw:.5g} {-0.2 * pt:.5g}" quat="{_f(th_quat)}">'
        f'<joint name="hand_thumb_j1" {tjoint}/>'
        f'<geom name="hand_thumb_g1" type="capsule" fromto="0 0 0 {t1:.5g} 0 0" size="{rt:.5g}" material="skin" {HAND_CONTACT}/>'
        f'<body name="hand_thumb_2" pos="{t1:.5g} 0 0">'
        f'<joint name="hand_thumb_j2" {tjoint}/>'
        f'<geom name="hand_thumb_g2" type="capsule" fromto="0 0 0 {t2:.5g} 0 0" size="{0.92 * rt:.5g}" material="skin" {HAND_CONTACT}/>'
        "</body></body>"
    )
    fr = 0.029 * s
    fl = look.forearm_length
    sleeve_start = fl * (1 - look.sleeve_cover)
    worldbody = (
        f'<body name="{HAND_BODY}" mocap="true" pos="0 0 0.5">'
        f'<geom name="hand_palm" type="box" size="{pl / 2:.5g} {pw / 2:.5g} {pt / 2:.5g}" pos="{pl / 2:.5g} 0 0" '
        f'material="skin" {HAND_CONTACT}/>'
        f'<geom name="hand_wrist" type="sphere" size="{0.9 * fr:.5g}" pos="{0.2 * fr:.5g} 0 0" material="skin" '
        f"{HAND_CONTACT}/>"
        f'<site name="{PALM_SITE}" pos="{0.45 * pl:.5g} 0 {-pt / 2:.5g}" size="0.004"/>'
        f'<site name="{GRIP_SITE}" pos="{0.8 * pl:.5g} {0.15 * pw:.5g} {-pt / 2 - 0.022 * s:.5g}" size="0.004"/>'
        + "".join(fingers)
        + thumb
        + "</body>"
        f'<body name="{FOREARM_BODY}" mocap="true" pos="0 0 0.5">'
        f'<geom name="forearm_arm" type="capsule" fromto="{-0.2 * fr:.5g} 0 0 {-fl:.5g} 0 0" size="{fr:.5g}" '
        f'material="skin" {HAND_CONTACT}/>'
        f'<geom name="forearm_sleeve" type="capsule" fromto="{-sleeve_start:.5g} 0 0 {-fl - 0.2:.5g} 0 0" '
        f'size="{fr * look.sleeve_width:.5g}" material="sleeve" {HAND_CONTACT}/>'
        "</body>"
    )
    assets = (
        f'<material name="skin" rgba="{_f(look.skin)} 1" specular="0.15" shininess="0.2"/>'
        f'<material name="sleeve" rgba="{_f(look.sleeve)} 1" specular="0.05"/>'
    )
    return assets, worldbody


def site_offsets(look: HandLook) -> dict[str, np.ndarray]:
    """Hand-frame positions (3,) of the palm, grip and (pointing pose) index-tip sites."""
    s = look.scale
    pl, pw, pt, r = 0.085 * s, 0.08 * s, 0.026 * s, 0.0085 * s
    return {
        PALM_SITE: np.array([0.45 * pl, 0.0, -pt / 2]),
        GRIP_SITE: np.array([0.8 * pl, 0.15 * pw, -pt / 2 - 0.022 * s]),
        INDEX_TIP_SITE: np.array([pl + 0.072 * s + r, 0.375 * pw, 0.0]),
    }
