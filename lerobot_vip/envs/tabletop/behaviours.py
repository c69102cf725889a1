"""Behaviours that generate TableTop robot data: DVD-style random keypoint play and scripted experts.

- Random play is the paper's unlabelled robot experience (Sec. IV-A: "controlling the robot end
  effector to go through three keypoints randomly sampled in the environment"; DVD's
  ``collect_data.py``): per segment of ``segment_length`` steps, a constant end-effector velocity
  that brings the target to a keypoint drawn uniformly in ``KEYPOINT_LOW``/``KEYPOINT_HIGH``, a
  random gripper command, optional Gaussian action noise.
- A scripted expert per task follows waypoints computed from the simulator state at reset (object
  poses read by name): for oracle embeddings, labelled baselines and testing the success tests.
- ``rollout(env, behaviour, seed)`` runs one episode and returns arrays ready for a LeRobotDataset.

A behaviour is any object with ``reset(env, rng)`` (called after ``env.reset``) and
``__call__(obs) -> action (4,)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from lerobot_vip.envs.tabletop import scene
from lerobot_vip.envs.tabletop.tabletop_env import ACTION_SCALE, TableTopEnv
from lerobot_vip.envs.tabletop.tasks import achieved_tasks, check_task

# Keypoints cover the objects at the heights where the hand touches them (DVD samples its whole hand
# workspace; a box capped at 9 cm doubles the rate of contacts, measured here: close_drawer 11% -> 17.5%,
# push_cup_forward 2% -> 4.5% against a 12 cm cap, variant 1, 200 episodes).
KEYPOINT_LOW = np.array([-0.28, 0.12, 0.02])
KEYPOINT_HIGH = np.array([0.28, 0.42, 0.09])

# Half extents of the closed finger block around the end-effector point (gripper pointing down,
# fingers closing along world y), from gym-aloha's finger meshes.
_FINGER_HALF_Y = 0.023
_FINGER_HALF_X = 0.0305


class Behaviour(Protocol):
    def reset(self, env: TableTopEnv, rng: np.random.Generator) -> None: ...

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...


# ---------------------------------------------------------------- random play


def sample_keypoints(rng: np.random.Generator, n_keypoints: int = 3, low=KEYPOINT_LOW, high=KEYPOINT_HIGH):
    """(n_keypoints, 3) end-effector keypoints drawn uniformly in the box [low, high]."""
    return rng.uniform(np.asarray(low), np.asarray(high), size=(n_keypoints, 3))


def random_play_actions(
    rng: np.random.Generator,
    start_pos: np.ndarray,
    n_keypoints: int = 3,
    segment_length: int = 20,
    action_noise: float = 0.0,
    low=KEYPOINT_LOW,
    high=KEYPOINT_HIGH,
) -> np.ndarray:
    """Open-loop DVD random play: (n_keypoints * segment_length, 4) actions from the target ``start_pos``.

    Segment k moves the end-effector target in a straight line from keypoint k-1 (``start_pos`` for
    k = 0) to keypoint k at constant speed, with one random gripper command (+-1) per segment;
    ``action_noise`` is the std of Gaussian noise added to the xyz actions (then clipped to [-1, 1]).
    """
    keypoints = sample_keypoints(rng, n_keypoints, low, high)
    starts = np.vstack([np.asarray(start_pos, float)[None], keypoints[:-1]])
    velocity = (keypoints - starts) / (segment_length * ACTION_SCALE)  # (K, 3), |.| <= 1 in the box
    gripper = rng.choice([-1.0, 1.0], size=n_keypoints)
    actions = np.concatenate([velocity, gripper[:, None]], axis=1).repeat(segment_length, axis=0)
    if action_noise > 0:
        actions[:, :3] += rng.normal(0.0, action_noise, size=(len(actions), 3))
    return np.clip(actions, -1.0, 1.0)


@dataclass
class RandomKeypointPlay:
    """Closed-loop random keypoint play (DVD style): each segment re-aims at its keypoint from the
    current target, so clipping at the workspace bounds never accumulates.

    Args:
        n_keypoints: keypoints per episode (the paper: 3).
        segment_length: steps per keypoint (DVD: 20; 3 x 20 = the 60-step episode).
        action_noise: std of Gaussian noise on the xyz actions.
        low: keypoint box lower corner (m).
        high: keypoint box upper corner (m).
    """

    n_keypoints: int = 3
    segment_length: int = 20
    action_noise: float = 0.0
    low: np.ndarray = field(default_factory=lambda: KEYPOINT_LOW.copy())
    high: np.ndarray = field(default_factory=lambda: KEYPOINT_HIGH.copy())

    def reset(self, env: TableTopEnv, rng: np.random.Generator) -> None:
        self._env, self._rng, self._t = env, rng, 0
        self.keypoints = sample_keypoints(rng, self.n_keypoints, self.low, self.high)
        self.gripper = rng.choice([-1.0, 1.0], size=self.n_keypoints)
        self._velocity = np.zeros(3)

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        seg, k = divmod(self._t, self.segment_length)
        self._t += 1
        if seg >= self.n_keypoints:
            return np.zeros(4)
        if k == 0:
            self._velocity = (self.keypoints[seg] - self._env.target_pos) / (
                self.segment_length * ACTION_SCALE
            )
        xyz = self._velocity.copy()
        if self.action_noise > 0:
            xyz += self._rng.normal(0.0, self.action_noise, 3)
        return np.clip(np.append(xyz, self.gripper[seg]), -1.0, 1.0)


def faucet_lever_point(env: TableTopEnv, reach: float = 0.07) -> np.ndarray:
    """(2,) xy of the faucet lever ``reach`` m from its pivot, along the lever at its current angle."""
    pivot = env.data.body(scene.FAUCET_HANDLE_BODY).xpos
    theta = float(env.environment_state()[8])
    along_lever = np.array([-np.sin(theta), -np.cos(theta)])  # from the pivot; the joint axis is -z
    return pivot[:2] + reach * along_lever


# Where the hand touches each object, for object-centric play: the scripted experts' push heights (m).
CONTACT_HEIGHT = {"drawer": 0.045, "mug": 0.035, "faucet": 0.085}


def contact_sites(env: TableTopEnv) -> list[tuple[np.ndarray, float]]:
    """[(xy (2,), contact height)] of the drawer front, the mug and the faucet lever tip (7 cm from its
    pivot), read from the simulator: where an object is, never what to do with it."""
    s = env.environment_state()
    return [
        (env.data.geom("drawer_front").xpos[:2].copy(), CONTACT_HEIGHT["drawer"]),
        (s[:2].copy(), CONTACT_HEIGHT["mug"]),
        (faucet_lever_point(env), CONTACT_HEIGHT["faucet"]),
    ]


@dataclass
class ObjectCentricPlay(RandomKeypointPlay):
    """Random keypoint play that seeks objects (a named play variant, not the paper's): each keypoint is, with
    probability ``p_object``, moved in the table plane to within +-``radius`` of one of the objects'
    contact sites (``contact_sites``), the object drawn at random; its height stays uniform in the box.

    Still task-agnostic: it knows where the objects are, not which one to move or how. Measured (variant 1,
    300 episodes, ``scripts/play_rate_probe.py``): p = 1, r = 5 cm raises the share of episodes that close
    the drawer 8.7% -> 27%, push the cup forward 5.7% -> 10.3%, turn the faucet right 7.7% -> 18%.

    Args (besides ``RandomKeypointPlay``'s):
        p_object: probability that a keypoint is drawn near an object.
        radius: half side (m) of the square around the contact site a keypoint is drawn in.
    """

    p_object: float = 1.0
    radius: float = 0.05

    def reset(self, env: TableTopEnv, rng: np.random.Generator) -> None:
        super().reset(env, rng)
        sites = contact_sites(env)
        for i in range(self.n_keypoints):
            if rng.random() < self.p_object:
                centre, _ = sites[rng.integers(len(sites))]
                xy = centre + rng.uniform(-self.radius, self.radius, 2)
                self.keypoints[i, :2] = np.clip(xy, self.low[:2], self.high[:2])


# ---------------------------------------------------------------- scripted experts


@dataclass(frozen=True)
class Waypoint:
    """An end-effector target: position (m), gripper command, speed (m per step)."""

    pos: tuple[float, float, float]
    gripper: float = 1.0
    speed: float = 0.02


def _waypoints(task: str, env: TableTopEnv) -> list[Waypoint]:
    """The expert's path for ``task`` from the current simulator state (object poses read by name)."""
    d = env.data
    s = env.environment_state()
    if task in ("close_drawer", "open_drawer"):
        front = d.geom("drawer_front").xpos  # centre of the tray's front wall
        x = float(front[0])
        y_front = float(front[1]) - scene.DRAWER_WALL / 2  # outer face, towards the robot
        q0 = float(s[7])
        if task == "close_drawer":
            # push the front face until the tray is 1.5 cm from closed (success: |q| < 0.05)
            y_push = y_front - q0 - 0.015 - _FINGER_HALF_Y
            return [
                Waypoint((x, y_front - 0.06, 0.10)),
                Waypoint((x, y_front - 0.045, 0.045), speed=0.015),
                Waypoint((x, y_push, 0.045), speed=0.012),
            ]
        # open: the closed fingers go down into the open part of the tray and pull its front wall
        y_inner = y_front + scene.DRAWER_WALL
        y_cabinet = y_front - q0
        y_mid = (y_inner + y_cabinet) / 2
        return [
            Waypoint((x, y_mid, 0.12)),
            Waypoint((x, y_mid, 0.03), speed=0.015),
            Waypoint((x, y_mid - 0.05, 0.03), speed=0.01),
        ]
    if task in ("push_cup_forward", "push_cup_left"):
        mx, my = float(s[0]), float(s[1])
        if task == "push_cup_forward":
            y0 = my - scene.MUG_RADIUS - _FINGER_HALF_Y - 0.02
            return [
                Waypoint((mx, y0, 0.10)),
                Waypoint((mx, y0, 0.03), speed=0.015),
                Waypoint((mx, y0 + 0.075, 0.03), speed=0.006),
            ]
        # from the right, past the handle (it sticks out towards +x)
        x0 = mx + scene.MUG_RADIUS + 0.018 + _FINGER_HALF_X + 0.015
        return [
            Waypoint((x0, my, 0.10)),
            Waypoint((x0, my, 0.03), speed=0.015),
            Waypoint((x0 - 0.065, my, 0.03), speed=0.006),
        ]
    # faucet: push the lever sideways at 7 cm from the pivot
    cx, cy = faucet_lever_point(env)
    side = -1.0 if task == "turn_faucet_right" else 1.0  # start on the left to push right, and back
    x0 = cx + side * (_FINGER_HALF_X + 0.011 + 0.012)
    return [
        Waypoint((x0, cy, 0.17)),
        Waypoint((x0, cy, 0.085), speed=0.015),
        Waypoint((x0 - side * 0.07, cy, 0.085), speed=0.01),
    ]


@dataclass
class ScriptedExpert:
    """Waypoint-following expert for one task (privileged: reads the simulator at reset).

    The target moves to each waypoint at the waypoint's speed; once there, the expert waits for the
    hand to come within ``tolerance`` (at most ``max_wait`` steps) and takes the next waypoint. A
    waypoint the target cannot reach (workspace bounds, a blocked hand) is dropped after
    ``max_steps_per_waypoint`` steps.

    Args:
        task: a name in ``TASKS``.
        tolerance: distance (m) of the hand to a waypoint before the next one is taken.
        max_wait: steps to wait at a reached waypoint for the hand to catch up.
        max_steps_per_waypoint: steps after which a waypoint is given up.
    """

    task: str
    tolerance: float = 0.008
    max_wait: int = 6
    max_steps_per_waypoint: int = 40

    def __post_init__(self):
        check_task(self.task)

    def reset(self, env: TableTopEnv, rng: np.random.Generator | None = None) -> None:
        self._env = env
        self.waypoints = _waypoints(self.task, env)
        self._i, self._wait, self._steps = 0, 0, 0

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        while self._i < len(self.waypoints):
            wp = self.waypoints[self._i]
            goal = np.asarray(wp.pos)
            delta = goal - self._env.target_pos
            dist = float(np.linalg.norm(delta))
            self._steps += 1
            if dist > 1e-4 and self._steps <= self.max_steps_per_waypoint:
                step = delta if dist <= wp.speed else delta * (wp.speed / dist)
                return np.clip(np.append(step / ACTION_SCALE, wp.gripper), -1.0, 1.0)
            hand_there = np.linalg.norm(goal - self._env.ee_pos()) < self.tolerance
            if hand_there or self._wait >= self.max_wait or self._steps > self.max_steps_per_waypoint:
                self._i, self._wait, self._steps = self._i + 1, 0, 0
                continue
            self._wait += 1
            return np.append(delta / ACTION_SCALE, wp.gripper)
        return np.array([0.0, 0.0, 0.0, self.waypoints[-1].gripper])


def scripted_expert(task: str) -> ScriptedExpert:
    """The scripted expert of ``task`` (see ``ScriptedExpert``)."""
    return ScriptedExpert(task)


# ---------------------------------------------------------------- rollouts


def rollout(env: TableTopEnv, behaviour: Behaviour, seed: int) -> dict[str, np.ndarray | dict | int | str]:
    """Run one episode of ``behaviour`` in ``env`` from ``env.reset(seed=seed)``.

    The behaviour's own randomness comes from ``np.random.default_rng(seed)``, so one seed fixes the
    whole episode. Returns (T = env.episode_length steps):
        frames: (T, H, W, 3) uint8, the observation before each action (absent for obs_type="state").
        agent_pos: (T, 4) float32; environment_state: (T, 9) float32; actions: (T, 4) float32.
        final_frame, final_agent_pos, final_environment_state: the observation after the last action.
        success: {task: bool} for every task, judged on the whole episode (first and final states
            included); is_success: the env's own task.
        seed, task, variant.
    """
    obs, _ = env.reset(seed=seed)
    behaviour.reset(env, np.random.default_rng(seed))
    keys = [k for k in ("pixels", "agent_pos", "environment_state") if k in obs]
    record: dict[str, list] = {k: [] for k in keys}
    actions = []
    truncated = terminated = False
    while not (terminated or truncated):
        for k in keys:
            record[k].append(obs[k])
        action = np.asarray(behaviour(obs), dtype=np.float32)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
    env_states = np.stack([*record["environment_state"], obs["environment_state"]])
    out: dict = {
        "agent_pos": np.stack(record["agent_pos"]),
        "environment_state": np.stack(record["environment_state"]),
        "actions": np.stack(actions),
        "final_agent_pos": obs["agent_pos"],
        "final_environment_state": obs["environment_state"],
        "success": achieved_tasks(env_states),
        "is_success": bool(info["is_success"]),
        "seed": int(seed),
        "task": env.task,
        "variant": env.variant,
    }
    if "pixels" in record:
        out["frames"] = np.stack(record["pixels"])
        out["final_frame"] = obs["pixels"]
    return out
