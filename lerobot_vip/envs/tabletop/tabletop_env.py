"""``TableTopEnv``: the Gymnasium env of the paper's TableTop benchmark (Sec. IV-A, after DVD).

One vx300s arm with its gripper pointing down, driven in end-effector space: the action moves a
mocap target welded to the gripper, DVD style (``mocap += clip(a[:3], -1, 1) / 20`` m per step,
kept inside ``WORKSPACE_LOW``/``WORKSPACE_HIGH``), and sets the gripper (``a[3]``: -1 open, +1
closed). Control runs at DVD's rate: 5 physics steps of 2.5 ms per env step (80 Hz), 60 steps per
episode.

Bad input: actions are clipped to [-1, 1] (documented behaviour, as Gymnasium's ``ClipAction``);
an action of the wrong shape or with NaN/inf raises ``ValueError``; a physics blow-up raises
``RuntimeError`` instead of MuJoCo's silent reset.

Observations (a dict, see ``observation_space``):
    pixels: (H, W, 3) uint8 from ``CAMERA_NAME`` (absent for ``obs_type="state"``).
    agent_pos: (4,) float32, end-effector xyz (m) and gripper closure in [-1, 1] (action convention).
    environment_state: (9,) float32, ``tasks.ENV_STATE_LAYOUT``: mug xyz, mug quaternion, drawer slide,
        faucet angle.
``info`` holds ``is_success`` (the env's task, over the episode so far) and ``task_success`` (every
task in ``TASKS``), both decided on simulator state by ``tasks.py``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from lerobot_vip.agent_agnostic import hidden_bodies, robot_bodies
from lerobot_vip.envs.tabletop import scene
from lerobot_vip.envs.tabletop.tasks import ENV_STATE_DIM, TASKS, check_task

ACTION_SCALE = 1.0 / 20.0  # DVD: metres of end-effector motion per step at |a| = 1
WORKSPACE_LOW = np.array([-0.30, 0.03, 0.02])
WORKSPACE_HIGH = np.array([0.30, 0.46, 0.22])
# The mocap target never runs further than this ahead of the hand: a blocked hand would otherwise
# wind the weld up until it throws objects about.
MAX_TARGET_LAG = 0.06
# The start pose: tucked in, 6 cm in front of the robot's base and 20 cm up, so that from every variant's
# camera the arm hides no object (measured with segmentation renders, scene.py); issue 3's pose
# (0, 0.12, 0.17) hid the faucet from an oblique camera.
HOME_EE_POS = np.array([0.0, 0.06, 0.20])
# Arm joints (waist, shoulder, elbow, wrist angle, wrist rotate) with the end effector at HOME_EE_POS,
# gripper down: found by letting the weld settle from issue 3's pose (contacts off, 4000 physics steps).
HOME_ARM_QPOS = np.array([0.0, -1.0319, 0.7355, 1.8672, 1.5708])
FINGER_OPEN, FINGER_CLOSED = 0.057, 0.021  # left finger slide positions; the right one mirrors it
SETTLE_STEPS = 120  # physics steps at reset for the arm to reach its randomised start pose
IMAGE_SIZE_RANGE = (16, 512)  # per side, pixels
# Width / height. The cameras frame every object in a square image (MuJoCo's fovy is vertical); a wider
# image shows more of the table around them, up to DVD's 180x120 (1.5). A taller one would cut them off.
IMAGE_ASPECT_RANGE = (1.0, 1.5)
OBS_TYPES = ("pixels_agent_pos", "state")

# Reset randomisation (uniform half-widths): DVD resets to fixed poses; small jitters keep episodes
# from being identical while every task stays achievable.
START_EE_JITTER = 0.02
MUG_JITTER = 0.015
DRAWER_JITTER = 0.005
FAUCET_JITTER = 0.05


class TableTopEnv(gym.Env):
    """The TableTop env for one task and variant (see the module docstring).

    Args:
        task: a name in ``TASKS`` (decides ``is_success`` and ``task_description``).
        variant: 1 original, 2 other colours, 3 other camera viewpoint, 4 other object arrangement.
        image_size: (height, width) of ``pixels``.
        episode_length: steps before truncation (DVD and the paper: 60).
        obs_type: ``"pixels_agent_pos"`` (pixels, agent_pos, environment_state) or ``"state"``
            (no rendering).
        render_mode: ``"rgb_array"`` or None.
        terminate_on_success: end the episode at the first success (default off: fixed-length
            episodes, as in the paper).
        render_robot: draw the robot in ``pixels`` and ``render()`` (default). False renders the agent-agnostic
            view (``lerobot_vip.agent_agnostic``): the scene and its objects only, for libraries of the bridge's
            agent-agnostic variant; a policy cannot act on it.
        success_at_end: report ``info["is_success"]`` on the episode's last step only, where it is the
            episode's outcome (default). The paper judges close_drawer on the final state, and
            ``lerobot-eval`` counts an episode as a success if any step reports one; reporting at the end
            makes the two agree. ``info["task_success"]`` always holds the tests on the episode so far.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / (scene.TIMESTEP * scene.FRAME_SKIP))}

    def __init__(
        self,
        task: str = "close_drawer",
        variant: int = 1,
        image_size: tuple[int, int] = (96, 96),
        episode_length: int = 60,
        obs_type: str = "pixels_agent_pos",
        render_mode: str | None = "rgb_array",
        terminate_on_success: bool = False,
        success_at_end: bool = True,
        render_robot: bool = True,
    ):
        self.task = check_task(task).name
        scene.check_variant(variant)
        self.variant = int(variant)
        self.image_size = _check_image_size(image_size)
        if not isinstance(episode_length, (int, np.integer)) or episode_length < 1:
            raise ValueError(f"episode_length must be a positive int, got {episode_length!r}.")
        if obs_type not in OBS_TYPES:
            raise ValueError(f"Unknown obs_type {obs_type!r}: use one of {OBS_TYPES}.")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"Unknown render_mode {render_mode!r}: use 'rgb_array' or None.")
        self.episode_length = int(episode_length)
        self._max_episode_steps = self.episode_length  # read by lerobot-eval's rollout
        self.obs_type = obs_type
        self.render_mode = render_mode
        if terminate_on_success and success_at_end:
            raise ValueError(
                "terminate_on_success=True needs success_at_end=False (a success must be reported when it "
                "happens to end the episode there)."
            )
        self.terminate_on_success = terminate_on_success
        self.success_at_end = success_at_end
        self.render_robot = bool(render_robot)

        self.model = scene.load_tabletop_model(self.variant, image_size=self.image_size)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._mocap_id = m.body(scene.MOCAP_BODY).mocapid[0]
        self._ee_site = m.site(scene.EE_SITE).id
        self._arm_qadr = np.array([m.joint(j).qposadr[0] for j in scene.ARM_JOINTS])
        self._finger_qadr = np.array([m.joint(j).qposadr[0] for j in scene.FINGER_JOINTS])
        self._mug_qadr = m.joint(scene.MUG_JOINT).qposadr[0]
        self._drawer_qadr = m.joint(scene.DRAWER_JOINT).qposadr[0]
        self._faucet_qadr = m.joint(scene.FAUCET_JOINT).qposadr[0]
        self._spec = scene.VARIANTS[self.variant]
        self._renderer: mujoco.Renderer | None = None
        self._robot_bodies: np.ndarray | None = None  # for render_agent_agnostic, found on first use

        h, w = self.image_size
        obs_spaces = {
            "agent_pos": spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float32),
            "environment_state": spaces.Box(-np.inf, np.inf, shape=(ENV_STATE_DIM,), dtype=np.float32),
        }
        if obs_type == "pixels_agent_pos":
            obs_spaces = {"pixels": spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8), **obs_spaces}
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)

        self._step_count = 0
        self._initial_state: np.ndarray | None = None
        self._states: list[np.ndarray] = []

    # ---- task ----
    @property
    def task_description(self) -> str:
        """The natural-language instruction of the env's task (LeRobot's ``task``)."""
        return TASKS[self.task].description

    # ---- physics helpers (domain quantities) ----
    def ee_pos(self) -> np.ndarray:
        """End-effector position (3,), the point between the fingertips."""
        return self.data.site_xpos[self._ee_site].copy()

    @property
    def target_pos(self) -> np.ndarray:
        """The mocap target the arm tracks (3,): what actions integrate."""
        return self.data.mocap_pos[self._mocap_id].copy()

    def gripper_closure(self) -> float:
        """Finger closure in [-1 (open), 1 (closed)], the action's convention."""
        q = self.data.qpos[self._finger_qadr[0]]
        return float(np.clip((FINGER_OPEN - q) / (FINGER_OPEN - FINGER_CLOSED) * 2.0 - 1.0, -1.0, 1.0))

    def environment_state(self) -> np.ndarray:
        """(9,) float64: mug xyz, mug quaternion, drawer slide, faucet angle (``ENV_STATE_LAYOUT``)."""
        q = self.data.qpos
        return np.concatenate(
            [q[self._mug_qadr : self._mug_qadr + 7], q[[self._drawer_qadr, self._faucet_qadr]]]
        ).astype(np.float64)

    # ---- gym API ----
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._arm_qadr] = HOME_ARM_QPOS
        d.qpos[self._finger_qadr] = (FINGER_OPEN, -FINGER_OPEN)
        d.ctrl[:] = (FINGER_OPEN, -FINGER_OPEN)
        start = HOME_EE_POS + rng.uniform(-START_EE_JITTER, START_EE_JITTER, 3)
        d.mocap_pos[self._mocap_id] = start
        d.mocap_quat[self._mocap_id] = scene.EE_QUAT
        mujoco.mj_step(m, d, nstep=SETTLE_STEPS)

        mug_xy = np.asarray(self._spec.mug_xy) + rng.uniform(-MUG_JITTER, MUG_JITTER, 2)
        d.qpos[self._mug_qadr : self._mug_qadr + 7] = (*mug_xy, 0.0, 1.0, 0.0, 0.0, 0.0)
        d.qpos[self._drawer_qadr] = scene.DRAWER_START + rng.uniform(-DRAWER_JITTER, DRAWER_JITTER)
        d.qpos[self._faucet_qadr] = rng.uniform(-FAUCET_JITTER, FAUCET_JITTER)
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self._check_physics()

        self._step_count = 0
        self._initial_state = self.environment_state()
        self._states = [self._initial_state]
        return self._get_obs(), self._info()

    def step(self, action):
        if self._initial_state is None:
            raise RuntimeError("TableTopEnv.step() called before reset().")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,):
            raise ValueError(
                f"TableTopEnv action must have shape (4,) (end-effector dx, dy, dz, gripper), got {a.shape}."
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(
                f"TableTopEnv action contains NaN or inf: {a}. Check the policy's output (an unnormalised "
                "or diverged network); actions must be finite, values outside [-1, 1] are clipped."
            )
        a = np.clip(a, -1.0, 1.0)
        d = self.data
        target = d.mocap_pos[self._mocap_id] + a[:3] * ACTION_SCALE
        target = np.clip(target, WORKSPACE_LOW, WORKSPACE_HIGH)
        lag = target - d.site_xpos[self._ee_site]
        norm = np.linalg.norm(lag)
        if norm > MAX_TARGET_LAG:
            target = d.site_xpos[self._ee_site] + lag * (MAX_TARGET_LAG / norm)
        d.mocap_pos[self._mocap_id] = target
        finger = FINGER_OPEN + (a[3] + 1.0) / 2.0 * (FINGER_CLOSED - FINGER_OPEN)
        d.ctrl[:] = (finger, -finger)
        mujoco.mj_step(self.model, d, nstep=scene.FRAME_SKIP)
        self._check_physics()

        self._step_count += 1
        self._states.append(self.environment_state())
        info = self._info()
        truncated = self._step_count >= self.episode_length
        if self.success_at_end and not truncated:
            info["is_success"] = False  # decided on the last step (see the class docstring)
        success = info["is_success"]
        terminated = bool(success and self.terminate_on_success)
        return self._get_obs(), float(success), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The camera image (H, W, 3) uint8, a fresh array each call."""
        if self.render_mode is None:
            return None
        return self._render()

    def render_agent_agnostic(self) -> np.ndarray:
        """The camera image (H, W, 3) uint8 with the robot removed (``lerobot_vip.agent_agnostic``): the scene
        and its objects only, what the agent-agnostic variant of the bridge embeds. Physics is untouched."""
        return self._render(robot=False)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()  # explicit: avoids EGL teardown noise at interpreter exit
            self._renderer = None

    # ---- internals ----
    def _render(self, robot: bool | None = None) -> np.ndarray:
        """(H, W, 3) uint8 from the env's camera; ``robot`` (default: ``render_robot``) draws the robot."""
        if not (self.render_robot if robot is None else robot):
            if self._robot_bodies is None:
                self._robot_bodies = robot_bodies(self.model)
            with hidden_bodies(self.model, self._robot_bodies):
                return self._render(robot=True)
        if self._renderer is None:
            h, w = self.image_size
            try:
                self._renderer = mujoco.Renderer(self.model, height=h, width=w)
            except mujoco.FatalError as e:
                raise RuntimeError(
                    f"MuJoCo could not create an OpenGL context ({e}). Headless machines render with EGL: "
                    "set MUJOCO_GL=egl in the environment before mujoco is first imported, or use "
                    "obs_type='state' (no rendering)."
                ) from e
        self._renderer.update_scene(self.data, camera=scene.CAMERA_NAME)
        return self._renderer.render().copy()

    def _get_obs(self) -> dict[str, np.ndarray]:
        obs = {
            "agent_pos": np.append(self.ee_pos(), self.gripper_closure()).astype(np.float32),
            "environment_state": self.environment_state().astype(np.float32),
        }
        if self.obs_type == "pixels_agent_pos":
            obs = {"pixels": self._render(), **obs}
        return obs

    def _info(self) -> dict[str, Any]:
        traj = np.stack(self._states)  # (t + 1, 9)
        s0 = traj[0]
        task_success = {name: spec.success(s0, traj) for name, spec in TASKS.items()}
        return {"is_success": task_success[self.task], "task_success": task_success}

    def _check_physics(self):
        d = self.data
        bad = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        if bad or not np.all(np.isfinite(d.qpos)):
            raise RuntimeError(
                f"TableTop physics became unstable (MuJoCo bad-qacc warnings: {bad}) in task {self.task!r}, "
                f"variant {self.variant}, step {self._step_count}; reset the env. Please report the seed "
                "and actions that caused it."
            )


def _check_image_size(image_size) -> tuple[int, int]:
    lo, hi = IMAGE_SIZE_RANGE
    a_lo, a_hi = IMAGE_ASPECT_RANGE
    try:
        h, w = (int(v) for v in image_size)
        ok = all(float(v) == int(v) for v in image_size)
    except (TypeError, ValueError):
        ok = False
    if not ok or not (lo <= h <= hi and lo <= w <= hi):
        raise ValueError(
            f"image_size must be (height, width) with integers in [{lo}, {hi}], got {image_size!r}; "
            "the default is (96, 96), DVD used (120, 180)."
        )
    if not a_lo <= w / h <= a_hi:
        raise ValueError(
            f"image_size (height, width) = {image_size!r} has aspect width/height {w / h:.2f}: the TableTop "
            f"cameras serve {a_lo:g} to {a_hi:g} (square frames every object; wider shows more table, up to "
            "DVD's 180x120). Use e.g. (96, 96) or (120, 180)."
        )
    return h, w
