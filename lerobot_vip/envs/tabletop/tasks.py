"""TableTop tasks and their success tests on simulator state.

The paper (Sec. IV-A) evaluates "close the drawer, push the cup and turn the faucet to the right" in
DVD's TableTop; the three opposite tasks are added so a benchmark can hold tasks out. Success is
decided by the simulator's state only (DESIGN.md, zero-shot integrity), as the change from the
episode's first state, with DVD's thresholds (anniesch/dvd ``analysis.py``) as the reference:

========================  ==========================================================================
task                      success (``d`` = change from the first state, over the whole trajectory)
========================  ==========================================================================
close_drawer              ``|drawer(T)| < 0.05`` at the last state (DVD; the drawer starts at -0.07)
open_drawer               ``drawer(T) - drawer(0) < -0.03`` (pulled out 3 cm further)
push_cup_forward          ``max_t dy > 0.03`` and ``max_t |dx| < 0.05`` (+y, towards the machine)
push_cup_left             ``max_t -dx > 0.03`` and ``max_t |dy| < 0.05`` (-x, the robot's left)
turn_faucet_right         ``min_t d(faucet angle) < -0.01`` (lever tip towards +x)
turn_faucet_left          ``max_t d(faucet angle) > 0.01``
========================  ==========================================================================

Directions are in the table's world frame (x to the robot's right, y away from the robot, towards the
coffee machine), the same in every variant. Scene version 1's top-down cameras looked along +y, so there
they were also the camera's "away" and "left"; each oblique camera of scene version 2 sees them at its own
angle (``python -m eval.bridge.workspace_camera --directions``: variant 1 sees +y mostly as rightwards). The drawer joint is 0 when closed and negative when
open; the faucet joint turns about -z, so turning right is negative, as in DVD.

The state a test reads is ``environment_state`` (the env observation), a float vector laid out as
``ENV_STATE_LAYOUT``: mug position (3), mug quaternion (4, w x y z), drawer slide (1), faucet angle
(1). ``task_success(task, initial_state, trajectory)`` takes such vectors (or the dicts of
``env_state_to_dict``); ``achieved_tasks(env_states)`` labels a whole recorded episode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

# environment_state layout: name -> slice
ENV_STATE_LAYOUT: dict[str, slice] = {
    "mug_pos": slice(0, 3),
    "mug_quat": slice(3, 7),
    "drawer": slice(7, 8),
    "faucet": slice(8, 9),
}
ENV_STATE_DIM = 9

# DVD's thresholds (analysis.py): 0.03 m for object displacement, 0.05 for the drawer and the
# sideways tolerance, 0.01 rad for the faucet.
DRAWER_CLOSED = 0.05
DRAWER_OPENED = 0.03
CUP_MOVED = 0.03
CUP_SIDEWAYS = 0.05
FAUCET_TURNED = 0.01


def env_state_to_dict(env_state: np.ndarray) -> dict[str, np.ndarray]:
    """Split ``environment_state`` (..., 9) into named arrays (..., k) following ``ENV_STATE_LAYOUT``."""
    env_state = np.asarray(env_state, dtype=np.float64)
    if env_state.shape[-1] != ENV_STATE_DIM:
        raise ValueError(
            f"environment_state must have {ENV_STATE_DIM} values in its last axis (layout "
            f"{list(ENV_STATE_LAYOUT)}), got shape {env_state.shape}."
        )
    return {k: env_state[..., s] for k, s in ENV_STATE_LAYOUT.items()}


def _as_states(x: np.ndarray | Mapping | Sequence) -> np.ndarray:
    """(T, 9) float array from one state or a trajectory: vectors, dicts of arrays, or a list of either."""
    if isinstance(x, Mapping):
        if "environment_state" in x:
            return _as_states(x["environment_state"])
        parts = [np.asarray(x[k], dtype=np.float64) for k in ENV_STATE_LAYOUT]
        parts = [
            p.reshape(-1, s.stop - s.start) for p, s in zip(parts, ENV_STATE_LAYOUT.values(), strict=True)
        ]
        return np.concatenate(parts, axis=-1)
    if isinstance(x, Sequence) and len(x) > 0 and isinstance(x[0], Mapping):
        return np.concatenate([_as_states(s) for s in x], axis=0)
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[-1] != ENV_STATE_DIM:
        raise ValueError(
            f"Expected an environment_state of shape ({ENV_STATE_DIM},) or (T, {ENV_STATE_DIM}), got {arr.shape}."
        )
    return arr


def _close_drawer(s0: np.ndarray, traj: np.ndarray) -> bool:
    return bool(abs(traj[-1, 7]) < DRAWER_CLOSED)


def _open_drawer(s0: np.ndarray, traj: np.ndarray) -> bool:
    return bool(traj[-1, 7] - s0[7] < -DRAWER_OPENED)


def _push_cup_forward(s0: np.ndarray, traj: np.ndarray) -> bool:
    d = traj[:, 0:2] - s0[0:2]  # (T, 2) mug displacement in the table plane
    return bool(d[:, 1].max() > CUP_MOVED and np.abs(d[:, 0]).max() < CUP_SIDEWAYS)


def _push_cup_left(s0: np.ndarray, traj: np.ndarray) -> bool:
    d = traj[:, 0:2] - s0[0:2]
    return bool((-d[:, 0]).max() > CUP_MOVED and np.abs(d[:, 1]).max() < CUP_SIDEWAYS)


def _turn_faucet_right(s0: np.ndarray, traj: np.ndarray) -> bool:
    return bool((traj[:, 8] - s0[8]).min() < -FAUCET_TURNED)


def _turn_faucet_left(s0: np.ndarray, traj: np.ndarray) -> bool:
    return bool((traj[:, 8] - s0[8]).max() > FAUCET_TURNED)


@dataclass(frozen=True)
class TaskSpec:
    """A TableTop task.

    Args:
        name: the task id (``--env.task``).
        description: the natural-language instruction (``task_description``, LeRobot's ``task``).
        success: ``(initial_state (9,), trajectory (T, 9)) -> bool``.
        definition: the success test in words (for the README and error messages).
        ssv2_class: the Something-Something-v2 class the paper prompts it with, where there is one.
    """

    name: str
    description: str
    success: Callable[[np.ndarray, np.ndarray], bool]
    definition: str
    ssv2_class: str | None = None


TASKS: dict[str, TaskSpec] = {
    t.name: t
    for t in (
        TaskSpec(
            "close_drawer",
            "close the drawer",
            _close_drawer,
            "|drawer(T)| < 0.05 m",
            "5 Closing something",
        ),
        TaskSpec(
            "push_cup_forward",
            "push the cup forward, towards the coffee machine",
            _push_cup_forward,
            "max dy > 0.03 m and max |dx| < 0.05 m",
            "41 Moving something away from the camera",
        ),
        TaskSpec(
            "turn_faucet_right",
            "turn the faucet handle to the right",
            _turn_faucet_right,
            "min d(faucet angle) < -0.01 rad",
            "93 Moving something from left to right",
        ),
        TaskSpec("open_drawer", "open the drawer", _open_drawer, "drawer(T) - drawer(0) < -0.03 m"),
        TaskSpec(
            "push_cup_left",
            "push the cup to the left",
            _push_cup_left,
            "max -dx > 0.03 m and max |dy| < 0.05 m",
        ),
        TaskSpec(
            "turn_faucet_left",
            "turn the faucet handle to the left",
            _turn_faucet_left,
            "max d(faucet angle) > 0.01 rad",
        ),
    )
}
# The three tasks of the paper's tables, in its order.
PAPER_TASKS: tuple[str, ...] = ("close_drawer", "push_cup_forward", "turn_faucet_right")


def check_task(task: str) -> TaskSpec:
    """The spec of ``task``, or a ValueError listing the valid names."""
    if task not in TASKS:
        raise ValueError(f"Unknown TableTop task {task!r}: use one of {sorted(TASKS)}.")
    return TASKS[task]


def task_success(task: str, initial_state, trajectory) -> bool:
    """Whether ``trajectory`` achieves ``task``, judged against ``initial_state`` (simulator state only).

    Args:
        task: a name in ``TASKS``.
        initial_state: the episode's first ``environment_state`` (9,) or its dict.
        trajectory: the states after it: one state (the final one) or a sequence (T, 9) / list of
            dicts. Tests over "max_t" read every state given; close_drawer reads the last one.
    """
    spec = check_task(task)
    s0 = _as_states(initial_state)[0]
    return spec.success(s0, _as_states(trajectory))


def achieved_tasks(env_states) -> dict[str, bool]:
    """Label one recorded episode: ``{task: success}`` for every task, with its first state as reference.

    Args:
        env_states: the episode's environment states (T, 9), first state included.
    """
    traj = _as_states(env_states)
    return {name: spec.success(traj[0], traj) for name, spec in TASKS.items()}
