"""Agent-agnostic video: frames with the manipulator removed, in both domains (issue 10, item 3).

The bridge compares a human clip with robot episodes, and in both the largest moving thing in the frame is
the manipulator (a hand and forearm, a ViperX arm), which looks nothing alike across the two. With the
manipulator removed, what is left in either domain is the scene and how its objects change: the drawer
sliding shut, the mug moving, the faucet handle turning. That is what a task *is* in the paper's sense,
and the part of a video the two domains share.

Both domains here are MuJoCo scenes, so the manipulator is removed exactly: its geoms and sites are moved to
a group that MuJoCo's default render options hide (group 5; ``MjvOption.geomgroup`` and ``sitegroup`` show
0-2 only), for the one render, and put back after. The objects behind it are drawn as they are (not a masked-out hole, which
would still show the manipulator's silhouette moving), it casts no shadow, and physics is untouched
(geom groups decide visibility only). For real videos the same variant needs a video inpainter fed by a
manipulator mask: a hand segmenter for human prompts, the robot's kinematics (or a segmenter) for the
library; see docs/bridge_experiments.md.

    with hidden_bodies(model, robot_bodies(model)):
        frame = renderer.render()   # the scene without the arm

The human video generator hides the bodies of ``simulate.hand_geoms`` (the hand, its fingers and the
forearm) the same way.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

# MuJoCo's default render options (MjvOption.geomgroup = sitegroup = 1 1 1 0 0 0) hide groups 3-5; 3 holds the
# arm's collision-only gripper meshes and 4 the invisible control sites, so 5 is left for hiding.
HIDDEN_GROUP = 5
ROBOT_BODY_PREFIX = "vx300s"  # every body of gym-aloha's ViperX arm (the TableTop robot)


def subtree_bodies(model: mujoco.MjModel, root_bodies: tuple[str, ...]) -> np.ndarray:
    """(B,) ids of ``root_bodies`` and every body below them in the kinematic tree."""
    roots = {model.body(name).id for name in root_bodies}
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):  # bodies are numbered parents first, so one pass suffices
        inside[b] = b in roots or (b > 0 and inside[model.body_parentid[b]])
    return np.flatnonzero(inside)


def robot_bodies(model: mujoco.MjModel) -> np.ndarray:
    """(B,) ids of the TableTop robot's bodies (named ``vx300s*``); raises if the model has none."""
    names = tuple(
        model.body(b).name for b in range(model.nbody) if model.body(b).name.startswith(ROBOT_BODY_PREFIX)
    )
    if not names:
        raise ValueError(f"the model has no body named {ROBOT_BODY_PREFIX}*: is it a TableTop scene?")
    return subtree_bodies(model, names)


@contextmanager
def hidden_bodies(model: mujoco.MjModel, bodies: np.ndarray) -> Iterator[None]:
    """Within the block, renders with default options leave out every geom and site attached to ``bodies``
    ((B,) ids); their groups are restored after."""
    geoms = np.isin(model.geom_bodyid, bodies)
    sites = np.isin(model.site_bodyid, bodies)
    saved_geoms, saved_sites = model.geom_group[geoms].copy(), model.site_group[sites].copy()
    model.geom_group[geoms] = HIDDEN_GROUP
    model.site_group[sites] = HIDDEN_GROUP
    try:
        yield
    finally:
        model.geom_group[geoms] = saved_geoms
        model.site_group[sites] = saved_sites
