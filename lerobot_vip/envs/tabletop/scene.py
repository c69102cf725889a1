"""The TableTop scene: MJCF for the four variants of the paper's benchmark environment.

ViP (paper, Sec. IV-A) evaluates on DVD's TableTop: "a robot arm in four variations of a simulated
environment containing a drawer, a cup in front of a coffee machine and a faucet handle. The four
environments differ by object positions, camera locations and colors." This module rebuilds that
scene on current MuJoCo with the ViperX 300s arm of gym-aloha (meshes and kinematics read from the
installed ``gym_aloha`` package at build time, never copied):

- variant 1: the original scene; 2: other colours; 3: other camera viewpoint; 4: other object
  arrangement (drawer and faucet swap sides, the mug and the machine move right). As in DVD, each
  variant's camera is an oblique view from beside the robot (variant 1 from behind and to its right,
  31 degrees down; 2 and 4 share a second view from the right, 42 degrees down; 3 looks from the left),
  and all four frame every object at the start pose (``eval/camera_visibility.py``).
- world frame: x to the right of the camera, y away from the camera (towards the coffee machine),
  z up; the table top is the plane z = 0 and the robot base stands at the origin facing +y.
- the arm is driven in end-effector space by a mocap body ``MOCAP_BODY`` welded to the gripper
  (as gym-aloha's end-effector tasks do), with an explicit ``relpose`` so the end-effector site
  ``EE_SITE`` (between the fingertips, gripper pointing down) coincides with the mocap body.
  Changes to gym-aloha's arm, made on the text read from the package (reasons at each edit in
  ``_robot_snippets``): base re-posed, joint friction loss replaced by light damping, gravity
  compensation, forearm roll removed (5 joints suffice with the gripper pointing down), and the two
  heaviest gripper meshes drawn as boxes (they still collide).

Public API (other code relies on these names):

- ``build_tabletop_xml(variant, include_robot=True, extra_assets="", extra_worldbody="") -> str``:
  the MJCF text of a variant. ``include_robot=False`` leaves out the arm, the mocap body and the
  weld (the scene for filming a human hand in the workspace, the "in-workspace" prompt tier);
  ``extra_assets`` / ``extra_worldbody`` are MJCF snippets inserted into ``<asset>`` /
  ``<worldbody>`` (a hand model, extra cameras or lights). Mesh paths are absolute, so the text
  compiles from anywhere with ``mujoco.MjModel.from_xml_string``.
- ``load_tabletop_model(variant, image_size=(96, 96), **build_kwargs) -> mujoco.MjModel``: compiles
  the text and sizes the offscreen buffer to the image (DESIGN.md: a buffer larger than the image
  costs render time).
- ``CAMERA_NAME``: the fixed camera every observation is rendered from (its pose depends on the
  variant). Element names (``DRAWER_JOINT``, ``MUG_BODY``, ``FAUCET_JOINT``, ...) are constants here.
- ``VARIANTS``: the ``VariantSpec`` of each variant (colours, camera pose, object positions).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

# ---- element names (looked up by name everywhere, dm_control style) ----
CAMERA_NAME = "tabletop_cam"
MOCAP_BODY = "ee_mocap"
EE_SITE = "ee"
GRIPPER_BODY = "vx300s_right/gripper_link"
ARM_JOINTS = (
    "vx300s_right/waist",
    "vx300s_right/shoulder",
    "vx300s_right/elbow",
    "vx300s_right/wrist_angle",
    "vx300s_right/wrist_rotate",
)
FINGER_JOINTS = ("vx300s_right/left_finger", "vx300s_right/right_finger")
MUG_BODY = "mug"
MUG_JOINT = "mug_free"
DRAWER_BODY = "drawer"
DRAWER_JOINT = "drawer_slide"
FAUCET_HANDLE_BODY = "faucet_handle"
FAUCET_JOINT = "faucet_hinge"

# ---- geometry shared by the scene, the tasks and the scripted experts (metres, radians) ----
TIMESTEP = 0.0025  # DVD's Meta-World Sawyer timestep; with FRAME_SKIP 5 the control rate is 80 Hz
FRAME_SKIP = 5
# gripper_link origin to the point between the fingertips, along the gripper's x axis (measured from
# the finger meshes of gym-aloha's vx300s: fingertips at x = 0.1537).
EE_OFFSET = 0.150
# The gripper points straight down with its fingers opening along world y (closed, the finger block
# is 4.6 cm thick along y and 6.1 cm wide along x).
EE_QUAT = (0.70710678, 0.0, 0.70710678, 0.0)  # (w, x, y, z): gripper x -> world -z, gripper y -> world y
MUG_RADIUS = 0.035
MUG_HEIGHT = 0.085
DRAWER_START = -0.07  # slide joint: 0 = closed, negative = pulled out towards the robot (DVD: -0.07)
DRAWER_RANGE = (-0.13, 0.0)
DRAWER_HALF = (0.075, 0.07, 0.035)  # the tray's outer half extents (x, y, z)
DRAWER_WALL = 0.006
FAUCET_LEVER_LENGTH = 0.10
FAUCET_PIVOT_HEIGHT = 0.105
FAUCET_RANGE = (-1.3, 1.3)

_ARM_BASE_POS = "0 0 0"
_ARM_BASE_EULER = "0 0 1.5708"  # gym-aloha's right arm faces -x; rotate it to face +y


@dataclass(frozen=True)
class VariantSpec:
    """Everything that differs between the four TableTop variants.

    Args:
        name: a short description.
        colors: rgba of the named parts (table, drawer, cabinet, mug, machine, faucet, lever, floor).
        camera_pos: world position of ``CAMERA_NAME``.
        camera_target: the point the camera looks at.
        camera_fovy: vertical field of view, degrees.
        mug_xy: nominal mug position on the table.
        machine_xy: coffee machine position (the mug stands in front of it, at smaller y).
        drawer_xy: position of the drawer cabinet's front face centre.
        faucet_xy: position of the faucet base.
    """

    name: str
    colors: dict[str, tuple[float, float, float, float]]
    camera_pos: tuple[float, float, float]
    camera_target: tuple[float, float, float]
    camera_fovy: float
    mug_xy: tuple[float, float]
    machine_xy: tuple[float, float]
    drawer_xy: tuple[float, float]
    faucet_xy: tuple[float, float]


_COLORS_1 = {
    "table": (0.62, 0.47, 0.33, 1),
    "floor": (0.25, 0.25, 0.27, 1),
    "cabinet": (0.85, 0.85, 0.80, 1),
    "drawer": (0.55, 0.70, 0.85, 1),
    "mug": (0.80, 0.15, 0.12, 1),
    "machine": (0.18, 0.18, 0.20, 1),
    "faucet": (0.70, 0.70, 0.72, 1),
    "lever": (0.15, 0.35, 0.85, 1),
}
_COLORS_2 = {
    "table": (0.30, 0.36, 0.45, 1),
    "floor": (0.55, 0.50, 0.40, 1),
    "cabinet": (0.35, 0.22, 0.15, 1),
    "drawer": (0.30, 0.70, 0.35, 1),
    "mug": (0.95, 0.80, 0.15, 1),
    "machine": (0.90, 0.90, 0.88, 1),
    "faucet": (0.80, 0.60, 0.25, 1),
    "lever": (0.85, 0.20, 0.60, 1),
}
# Cameras after DVD's (DESIGN.md, "The TableTop protocol"): oblique views from behind and beside the
# robot, as a person films their own hands, about 35-45 degrees down (DVD's cam0: 30 degrees from the
# robot's base; its env2-env4 cameras: other oblique views). DVD's cam0 sits straight behind its arm;
# here the ViperX's upper arm would hide the mug and the machine from there, so every camera stands to
# one side of the arm. Each pose was chosen by measuring, with segmentation renders of the start pose
# (``eval/camera_visibility.py``), that the arm hides no object (every variant, reset seeds 0-4: all of
# each object's pixels visible, none on the image border) and that the objects fill as much of the frame
# as the fov allows. At 96x96 the mug covers 126-234 px (12-16 px across; DVD's 180x120: ~10 px).
SCENE_VERSION = 2  # 1: the top-down cameras of issue 3 (before issue 8); 2: DVD-style oblique cameras
# (position, look-at point, vertical fov in degrees); the look-at points sit 5 cm above the table among
# the objects.
_CAMERA_1 = dict(
    camera_pos=(0.5, -0.1, 0.45), camera_target=(0.04, 0.38, 0.05), camera_fovy=46.0
)  # 31 deg down
_CAMERA_2 = dict(
    camera_pos=(0.55, 0.1, 0.6), camera_target=(0.0, 0.38, 0.05), camera_fovy=46.0
)  # 42 deg down
_CAMERA_3 = dict(
    camera_pos=(-0.45, 0.0, 0.5), camera_target=(0.0, 0.38, 0.05), camera_fovy=40.0
)  # other side, 37 deg
# The mug stands in front of the coffee machine, 6 cm beyond the centre of the play keypoint box
# (behaviours.KEYPOINT_LOW/HIGH): the per-step mean of random play ends there, so with the mug at the
# box's centre (issue 3's layout) the average play behaviour pushed it forward by itself (issue 8).
_LAYOUT_1 = dict(mug_xy=(0.0, 0.35), machine_xy=(0.0, 0.50), drawer_xy=(0.22, 0.33), faucet_xy=(-0.22, 0.38))

# As in DVD: env2 (other colours) and env4 (other arrangement) share a second oblique camera, env3
# (other camera viewpoint) looks from the other side of the robot.
VARIANTS: dict[int, VariantSpec] = {
    1: VariantSpec(name="original", colors=_COLORS_1, **_CAMERA_1, **_LAYOUT_1),
    2: VariantSpec(name="other colours", colors=_COLORS_2, **_CAMERA_2, **_LAYOUT_1),
    3: VariantSpec(name="other camera viewpoint", colors=_COLORS_1, **_CAMERA_3, **_LAYOUT_1),
    4: VariantSpec(
        name="other object arrangement",
        colors=_COLORS_1,
        **_CAMERA_2,
        mug_xy=(0.06, 0.33),
        machine_xy=(0.06, 0.48),
        drawer_xy=(-0.22, 0.35),
        faucet_xy=(0.24, 0.36),
    ),
}


def check_variant(variant: int) -> VariantSpec:
    """The spec of ``variant``, or a ValueError naming the valid ones."""
    if (
        isinstance(variant, bool)
        or not isinstance(variant, (int, np.integer))
        or int(variant) not in VARIANTS
    ):
        raise ValueError(
            f"Unknown TableTop variant {variant!r}: use one of {sorted(VARIANTS)} "
            "(1 original, 2 other colours, 3 other camera viewpoint, 4 other object arrangement)."
        )
    return VARIANTS[int(variant)]


def aloha_assets_dir() -> Path:
    """gym-aloha's installed asset folder (vx300s MJCF and meshes)."""
    import gym_aloha

    return Path(gym_aloha.__file__).parent / "assets"


@cache
def _robot_snippets() -> tuple[str, str]:
    """(mesh assets, arm body) MJCF read from gym-aloha, re-posed and tuned for mocap control."""
    assets = aloha_assets_dir()
    deps = (assets / "vx300s_dependencies.xml").read_text()
    arm = (assets / "vx300s_right.xml").read_text()
    mesh_assets = re.search(r"<asset>(.*?)</asset>", deps, re.S).group(1)
    arm = re.sub(r"</?mujocoinclude>", "", arm)
    arm = arm.replace(
        'pos="0.469 0.5 0" euler="0 0 3.1416"', f'pos="{_ARM_BASE_POS}" euler="{_ARM_BASE_EULER}"'
    )
    # gym-aloha's joints carry 30-60 Nm of friction loss tuned for its joint-space puppets; under a
    # mocap weld that friction fights the weld and the hand lags its target by centimetres.
    arm = re.sub(r'frictionloss="[0-9.]+"', 'frictionloss="0.1" damping="1"', arm)
    # With the gripper pointing down, waist, shoulder, elbow, wrist angle and wrist rotate reach every
    # target. A free forearm roll lets the weld flip the wrist into a second solution that then runs
    # into the roll limit (an equality lock is too soft against the weld), so the roll joint is removed:
    # the lower forearm is rigidly fixed at roll 0, the kinematics are otherwise gym-aloha's.
    arm = re.sub(r'<joint name="vx300s_right/forearm_roll"[^>]*/>', "", arm)
    # The weld then only carries the arm's motion, not its weight.
    arm = re.sub(r'<body name="(vx300s_right[^"]*)"', r'<body name="\1" gravcomp="1"', arm)
    # The gripper and gripper-bar meshes hold 16.6k of the arm's 30k triangles and cost 2 of the 5 ms a
    # 96x96 frame takes on the CPU (measured here). They still collide but move to geom group 3, which
    # MuJoCo's default render options hide; boxes of their bounding extents (in the gripper_link
    # frame, measured from the meshes) are drawn instead.
    for mesh_geom in ("7_gripper", "9_gripper_bar"):
        arm = re.sub(rf'(name="vx300s_right/{mesh_geom}")', r'\1 group="3"', arm, count=1)
    visuals = (
        '<geom name="gripper_visual" type="box" pos="0.0214 0 0.0076" size="0.0214 0.02 0.0276" '
        'contype="0" conaffinity="0" mass="0"/>'
        '<geom name="gripper_bar_visual" type="box" pos="0.0469 0 0" size="0.0296 0.075 0.0351" '
        'contype="0" conaffinity="0" mass="0"/>'
    )
    ee_site = f'<site name="{EE_SITE}" pos="{EE_OFFSET} 0 0" size="0.006" rgba="1 0 0 0" group="4"/>'
    arm = re.sub(r'(<body name="vx300s_right/gripper_link"[^>]*>)', r"\1" + ee_site + visuals, arm, count=1)
    return mesh_assets, arm


def _rgba(c: tuple[float, ...]) -> str:
    return " ".join(f"{v:g}" for v in c)


def _lookat_xyaxes(pos: tuple[float, ...], target: tuple[float, ...]) -> str:
    """MJCF ``xyaxes`` of a camera at ``pos`` looking at ``target`` with the image's up towards +z."""
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return " ".join(f"{v:.5f}" for v in (*right, *up))


def _drawer_xml(spec: VariantSpec) -> str:
    """A hollow cabinet with an open-topped tray on a slide joint along y (the drawer starts open)."""
    x, y = spec.drawer_xy
    hx, hy, hz = DRAWER_HALF
    w = DRAWER_WALL
    c, d = _rgba(spec.colors["cabinet"]), _rgba(spec.colors["drawer"])
    # cabinet: top, two sides and a back around the tray's closed position, front face at y
    cab_hx, cab_hy, cab_hz = hx + 0.012, hy + 0.008, hz + 0.010
    cy = y + cab_hy
    tray_z = hz + 0.002
    return f"""
    <body name="drawer_cabinet" pos="{x:g} {cy:g} 0">
      <geom name="cabinet_top" type="box" size="{cab_hx:g} {cab_hy:g} 0.006" pos="0 0 {2 * cab_hz:g}" rgba="{c}"/>
      <geom name="cabinet_left" type="box" size="0.006 {cab_hy:g} {cab_hz:g}" pos="{-cab_hx:g} 0 {cab_hz:g}"
            rgba="{c}"/>
      <geom name="cabinet_right" type="box" size="0.006 {cab_hy:g} {cab_hz:g}" pos="{cab_hx:g} 0 {cab_hz:g}"
            rgba="{c}"/>
      <geom name="cabinet_back" type="box" size="{cab_hx:g} 0.006 {cab_hz:g}" pos="0 {cab_hy:g} {cab_hz:g}"
            rgba="{c}"/>
      <body name="{DRAWER_BODY}" pos="0 {hy - cab_hy:g} {tray_z:g}">
        <joint name="{DRAWER_JOINT}" type="slide" axis="0 1 0" range="{DRAWER_RANGE[0]:g} {DRAWER_RANGE[1]:g}"
               damping="8" frictionloss="0.3" armature="0.05"/>
        <inertial pos="0 0 -0.02" mass="0.4" diaginertia="0.002 0.002 0.002"/>
        <geom name="drawer_bottom" type="box" size="{hx:g} {hy:g} {w / 2:g}" pos="0 0 {-hz + w / 2:g}" rgba="{d}"/>
        <geom name="drawer_front" type="box" size="{hx:g} {w / 2:g} {hz:g}" pos="0 {-hy + w / 2:g} 0" rgba="{d}"/>
        <geom name="drawer_back" type="box" size="{hx:g} {w / 2:g} {hz:g}" pos="0 {hy - w / 2:g} 0" rgba="{d}"/>
        <geom name="drawer_left" type="box" size="{w / 2:g} {hy:g} {hz:g}" pos="{-hx + w / 2:g} 0 0" rgba="{d}"/>
        <geom name="drawer_right" type="box" size="{w / 2:g} {hy:g} {hz:g}" pos="{hx - w / 2:g} 0 0" rgba="{d}"/>
        <geom name="drawer_handle" type="capsule" size="0.007" fromto="-0.03 {-hy - 0.012:g} 0.012 0.03 {-hy - 0.012:g} 0.012"
              rgba="{c}"/>
      </body>
    </body>"""


def _mug_xml(spec: VariantSpec) -> str:
    x, y = spec.mug_xy
    m = _rgba(spec.colors["mug"])
    r, h = MUG_RADIUS, MUG_HEIGHT
    return f"""
    <body name="{MUG_BODY}" pos="{x:g} {y:g} 0.0005">
      <freejoint name="{MUG_JOINT}"/>
      <!-- a weighted base (centre of mass 1 cm up): a pushed mug mostly slides; with the centre of mass
           at 2.5 cm, random play tipped it over (> 30 deg) in 19% of episodes, with this 10% -->
      <inertial pos="0 0 0.01" mass="0.2" diaginertia="0.00018 0.00018 0.00012"/>
      <geom name="mug_body" type="cylinder" size="{r:g} {h / 2:g}" pos="0 0 {h / 2:g}" rgba="{m}" friction="0.5 0.005 0.0001"/>
      <geom name="mug_handle" type="box" size="0.006 0.012 0.025" pos="{r + 0.012:g} 0 {h / 2:g}" rgba="{m}"/>
      <geom name="mug_rim" type="cylinder" size="{r * 0.8:g} 0.002" pos="0 0 {h + 0.001:g}" rgba="0.15 0.1 0.08 1"
            contype="0" conaffinity="0"/>
    </body>"""


def _machine_xml(spec: VariantSpec) -> str:
    x, y = spec.machine_xy
    c = _rgba(spec.colors["machine"])
    return f"""
    <body name="coffee_machine" pos="{x:g} {y:g} 0">
      <geom name="machine_column" type="box" size="0.075 0.05 0.12" pos="0 0.05 0.12" rgba="{c}"/>
      <geom name="machine_head" type="box" size="0.075 0.04 0.03" pos="0 -0.03 0.21" rgba="{c}"/>
      <geom name="machine_spout" type="cylinder" size="0.012 0.015" pos="0 -0.04 0.165" rgba="0.6 0.6 0.6 1"/>
      <geom name="machine_tray" type="box" size="0.06 0.045 0.004" pos="0 -0.01 0.004" rgba="0.3 0.3 0.3 1"/>
    </body>"""


def _faucet_xml(spec: VariantSpec) -> str:
    x, y = spec.faucet_xy
    f, lv = _rgba(spec.colors["faucet"]), _rgba(spec.colors["lever"])
    z = FAUCET_PIVOT_HEIGHT
    # The hinge axis points down (-z) so that, as in DVD, turning the lever to the right (its tip
    # moving towards +x, the camera's right) makes the joint angle negative.
    return f"""
    <body name="faucet_base" pos="{x:g} {y:g} 0">
      <geom name="faucet_column" type="cylinder" size="0.025 {z / 2:g}" pos="0 0 {z / 2:g}" rgba="{f}"/>
      <geom name="faucet_spout" type="capsule" size="0.012" fromto="0 0 {z - 0.02:g} 0 0.09 {z - 0.02:g}" rgba="{f}"/>
      <body name="{FAUCET_HANDLE_BODY}" pos="0 0 {z:g}">
        <joint name="{FAUCET_JOINT}" type="hinge" axis="0 0 -1" range="{FAUCET_RANGE[0]:g} {FAUCET_RANGE[1]:g}"
               damping="0.4" frictionloss="0.05" armature="0.002"/>
        <inertial pos="0 -0.04 0.01" mass="0.08" diaginertia="0.0002 0.0002 0.0002"/>
        <geom name="faucet_cap" type="cylinder" size="0.03 0.012" pos="0 0 0.012" rgba="{f}"/>
        <geom name="faucet_lever" type="capsule" size="0.011" fromto="0 0 0.015 0 {-FAUCET_LEVER_LENGTH:g} 0.015" rgba="{lv}"/>
      </body>
    </body>"""


def build_tabletop_xml(
    variant: int, include_robot: bool = True, extra_assets: str = "", extra_worldbody: str = ""
) -> str:
    """MJCF text of TableTop ``variant`` (1-4), see the module docstring.

    Args:
        variant: 1 original, 2 other colours, 3 other camera viewpoint, 4 other object arrangement.
        include_robot: include the vx300s arm, its mocap body and the weld. False gives the bare scene.
        extra_assets: MJCF inserted into ``<asset>``.
        extra_worldbody: MJCF inserted at the end of ``<worldbody>``.
    """
    spec = check_variant(variant)
    mesh_assets, arm = _robot_snippets() if include_robot else ("", "")
    robot = ""
    equality = ""
    actuators = ""
    if include_robot:
        robot = f"""
    {arm}
    <body name="{MOCAP_BODY}" mocap="true" pos="0 0.2 0.12" quat="{_rgba(EE_QUAT)}">
      <site name="ee_target" size="0.006" rgba="0 1 0 0" group="4"/>
    </body>"""
        # relpose: the gripper_link frame seen from the mocap frame, so the ee site sits on the target
        equality = f"""
  <equality>
    <weld name="ee_weld" body1="{MOCAP_BODY}" body2="{GRIPPER_BODY}" relpose="{-EE_OFFSET:g} 0 0 1 0 0 0"
          solref="0.01 1"/>
  </equality>"""
        actuators = """
  <actuator>
    <position name="left_finger" joint="vx300s_right/left_finger" ctrlrange="0.021 0.057" kp="200"/>
    <position name="right_finger" joint="vx300s_right/right_finger" ctrlrange="-0.057 -0.021" kp="200"/>
  </actuator>"""
    cam_xyaxes = _lookat_xyaxes(spec.camera_pos, spec.camera_target)
    cam_pos = _rgba(spec.camera_pos)
    return f"""<mujoco model="vip_tabletop_variant{int(variant)}">
  <compiler angle="radian" meshdir="{aloha_assets_dir()}" inertiafromgeom="auto" inertiagrouprange="4 5"/>
  <option timestep="{TIMESTEP:g}" integrator="implicitfast"/>
  <visual>
    <!-- DESIGN.md: no shadow map, no MSAA; the offscreen buffer is resized to the image by
         load_tabletop_model -->
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="96" offheight="96"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>{mesh_assets}
    {extra_assets}
  </asset>
  <worldbody>
    <light name="key_light" directional="true" castshadow="false" pos="0.3 -0.3 1" dir="-0.3 0.4 -1"
           diffuse="0.4 0.4 0.4" specular="0.1 0.1 0.1"/>
    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 -0.75" rgba="{_rgba(spec.colors["floor"])}"/>
    <geom name="table" type="box" size="0.9 0.8 0.02" pos="0 0.3 -0.02" rgba="{_rgba(spec.colors["table"])}"
          friction="0.5 0.005 0.0001"/>
    <camera name="{CAMERA_NAME}" pos="{cam_pos}" xyaxes="{cam_xyaxes}" fovy="{spec.camera_fovy:g}"/>
    {_drawer_xml(spec)}
    {_machine_xml(spec)}
    {_mug_xml(spec)}
    {_faucet_xml(spec)}
    {robot}
    {extra_worldbody}
  </worldbody>{equality}{actuators}
</mujoco>
"""


def load_tabletop_model(
    variant: int, image_size: tuple[int, int] = (96, 96), **build_kwargs
) -> mujoco.MjModel:
    """Compile ``build_tabletop_xml(variant, **build_kwargs)`` with an offscreen buffer of ``image_size``.

    Args:
        variant: 1-4.
        image_size: (height, width) of the images that will be rendered from this model.
        **build_kwargs: ``include_robot``, ``extra_assets``, ``extra_worldbody``.
    """
    model = mujoco.MjModel.from_xml_string(build_tabletop_xml(variant, **build_kwargs))
    height, width = image_size
    model.vis.global_.offheight = int(height)
    model.vis.global_.offwidth = int(width)
    return model
