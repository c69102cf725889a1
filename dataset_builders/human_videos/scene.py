"""Scene assembly: table, walls, lights, camera, objects and the hand as one MJCF string.

Rendering settings follow DESIGN.md's measurement (no shadow map, no multisampling, an offscreen buffer
the size of the image, coarse primitive tessellation): a scene renders in about a millisecond.
Textures are declared as flat buffers and filled by :func:`apply_textures` after compilation.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dataset_builders.human_videos import styles
from dataset_builders.human_videos.geometry import lookat_xyaxes, unit
from dataset_builders.human_videos.hand import HAND_BODY, HandLook, hand_xml
from dataset_builders.human_videos.objects import SceneObject
from dataset_builders.human_videos.textures import TEXTURE_SIZE, make_texture

CAMERA = "clip_cam"
TIMESTEP = 0.005
GRASP_CONNECT = "grasp_connect"
GRASP_WELD = "grasp_weld"


@dataclass
class CameraSpec:
    """A camera at ``pos`` looking at ``target``; ``azimuth`` (rad) is its world heading around the target."""

    pos: np.ndarray
    target: np.ndarray
    fovy: float  # degrees
    roll: float  # rad
    azimuth: float

    @property
    def away(self) -> np.ndarray:
        """Unit table-plane direction away from the camera (3,)."""
        return np.array([-np.sin(self.azimuth), np.cos(self.azimuth), 0.0])

    @property
    def right(self) -> np.ndarray:
        """Unit table-plane direction to the image's right (3,)."""
        return np.array([np.cos(self.azimuth), np.sin(self.azimuth), 0.0])

    def to_dict(self) -> dict:
        return {
            "pos": [round(float(v), 4) for v in self.pos],
            "target": [round(float(v), 4) for v in self.target],
            "fovy": round(self.fovy, 3),
            "roll": round(self.roll, 4),
            "azimuth": round(self.azimuth, 4),
        }


def camera_azimuth(rng: np.random.Generator, style: dict, world_yaw: float) -> float:
    """World heading (rad) of a camera whose azimuth relative to the scene front lies in the style's bin."""
    lo, hi = styles.AZIMUTH_BINS[style["azimuth_bin"]]
    return world_yaw + np.deg2rad(rng.uniform(lo, hi))


FRAMINGS = ("close", "robot_scale")


def frame_camera(
    rng: np.random.Generator, style: dict, azimuth: float, center: np.ndarray, extent: float,
    framing: str = "close",
) -> CameraSpec:  # fmt: skip
    """A camera at the style's elevation whose view fits a region of size ``extent`` (m) around ``center``.

    ``framing="close"`` (the default): the region fills 40-75 % of the frame height, so objects and their state
    changes stay large in frame; the camera stays at least 32 cm away so a hand between it and the object does
    not fill the image. ``"robot_scale"`` (the bridge's item 1, a named variant): half the clips, drawn at
    random, frame the region at 12-40 % of the frame height from up to 2.5 m, so objects also appear at the
    pixel sizes they have in the TableTop camera (a mug of ~8 px in 96); the other half as ``close``.
    """
    if framing not in FRAMINGS:
        raise ValueError(f"framing={framing!r}: choose one of {FRAMINGS}")
    lo, hi = styles.ELEVATION_BINS[style["elevation_bin"]]
    elevation = np.deg2rad(rng.uniform(lo, hi))
    fovy = float(rng.uniform(38.0, 60.0))
    wide = framing == "robot_scale" and rng.uniform() < 0.5
    frac = rng.uniform(0.12, 0.4) if wide else rng.uniform(0.4, 0.75)
    dist = float(np.clip(extent / (frac * 2 * np.tan(np.deg2rad(fovy) / 2)), 0.32, 2.5 if wide else 1.2))
    target = np.asarray(center, float) + rng.normal(0, 0.06 * extent, 3) * [1, 1, 0.5]
    offset = np.array(
        [np.sin(azimuth) * np.cos(elevation), -np.cos(azimuth) * np.cos(elevation), np.sin(elevation)]
    )
    return CameraSpec(target + dist * offset, target, fovy, float(np.deg2rad(rng.uniform(-6, 6))), azimuth)


def _f(v) -> str:
    return " ".join(f"{x:.5g}" for x in np.atleast_1d(v))


def _lights(rng: np.random.Generator) -> str:
    out = []
    for i in range(int(rng.integers(1, 4))):
        d = unit(np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), -rng.uniform(0.8, 2.0)]))
        tint = np.clip(rng.uniform(0.15, 0.5) * (1 + rng.normal(0, 0.12, 3)), 0, 1)
        out.append(
            f'<light name="light{i}" directional="true" dir="{_f(d)}" pos="{_f(-d * 2)}" diffuse="{_f(tint)}" '
            f'specular="0.1 0.1 0.1" castshadow="false"/>'
        )
    return "".join(out)


def sample_scenery(rng: np.random.Generator, style: dict, split_hues: tuple[int, ...]) -> dict:
    """Table, wall and floor looks and lights of one scene (JSON-able)."""
    tex = {}
    for surface, recipe in (
        ("table", style["table_texture"]),
        ("wall", style["wall_texture"]),
        ("floor", str(rng.choice(styles.TEXTURE_RECIPES))),
    ):
        c1 = styles.pool_colour(rng, split_hues)
        c2 = np.clip(c1 * rng.uniform(0.4, 1.4) + rng.normal(0, 0.08, 3), 0, 1)
        tex[surface] = {
            "recipe": recipe,
            "c1": c1.round(3).tolist(),
            "c2": c2.round(3).tolist(),
            "seed": int(rng.integers(2**31)),
            "repeat": round(float(rng.uniform(1.0, 6.0)), 2),
        }
    return {
        "textures": tex,
        "table_half": [round(float(rng.uniform(0.45, 0.9)), 3), round(float(rng.uniform(0.45, 0.9)), 3)],
        "table_shift": [round(float(v), 3) for v in rng.uniform(-0.25, 0.25, 2)],
        "wall_dist": round(float(rng.uniform(0.35, 1.2)), 3),
        "side_wall": int(rng.choice([-1, 0, 0, 1])),
        "side_dist": round(float(rng.uniform(0.4, 1.0)), 3),
        "ambient": round(float(rng.uniform(0.1, 0.35)), 3),
        "headlight": round(float(rng.uniform(0.1, 0.4)), 3),
        "light_seed": int(rng.integers(2**31)),
    }


def scene_xml(
    scenery: dict,
    camera: CameraSpec,
    objects: list[SceneObject],
    hand: HandLook,
    grasp_body: str | None,
    size: int,
    hand_excluded: list[str] = (),
) -> str:
    """The MJCF of one clip's scene. ``grasp_body`` gets inactive connect and weld constraints to the hand;
    hand bodies are excluded from colliding with the bodies in ``hand_excluded``."""
    hand_assets, hand_body = hand_xml(hand)
    tex_assets = "".join(
        f'<texture name="tex_{s}" type="2d" builtin="flat" width="{TEXTURE_SIZE}" height="{TEXTURE_SIZE}" rgb1="1 1 1"/>'
        f'<material name="mat_{s}" texture="tex_{s}" texrepeat="{t["repeat"]:.3g} {t["repeat"]:.3g}" texuniform="true" '
        f'specular="0.1"/>'
        for s, t in scenery["textures"].items()
    )
    th = scenery["table_half"]
    shift = np.asarray(scenery["table_shift"]) + camera.target[:2]
    away, right = camera.away, camera.right
    wall_c = camera.target + away * scenery["wall_dist"]
    wall_yaw = camera.azimuth
    walls = (
        f'<geom name="wall_back" type="box" size="3 0.02 1.5" pos="{wall_c[0]:.4g} {wall_c[1]:.4g} 0.6" '
        f'euler="0 0 {wall_yaw:.4g}" material="mat_wall" contype="1" conaffinity="1"/>'
    )
    if scenery["side_wall"]:
        sc = camera.target + right * scenery["side_wall"] * scenery["side_dist"]
        walls += (
            f'<geom name="wall_side" type="box" size="0.02 3 1.5" pos="{sc[0]:.4g} {sc[1]:.4g} 0.6" '
            f'euler="0 0 {wall_yaw:.4g}" material="mat_wall" contype="1" conaffinity="1"/>'
        )
    light_rng = np.random.default_rng(scenery["light_seed"])
    xyaxes = lookat_xyaxes(camera.pos, camera.target, camera.roll)
    excludes = "".join(f'<exclude body1="{a}" body2="{b}"/>' for o in objects for a, b in o.exclude)
    hand_bodies = [HAND_BODY] + [
        f"hand_{f}_{i}" for f in ("index", "middle", "ring", "little", "thumb") for i in (1, 2)
    ]
    excludes += "".join(f'<exclude body1="{h}" body2="{b}"/>' for b in hand_excluded for h in hand_bodies)
    equality = ""
    if grasp_body is not None:
        equality = (
            f'<equality><connect name="{GRASP_CONNECT}" body1="{HAND_BODY}" body2="{grasp_body}" anchor="0 0 0" '
            f'active="false" solref="0.01 1"/>'
            f'<weld name="{GRASP_WELD}" body1="{HAND_BODY}" body2="{grasp_body}" active="false" solref="0.01 1"/></equality>'
        )
    amb, hl = scenery["ambient"], scenery["headlight"]
    return f"""<mujoco model="human_clip">
<compiler angle="radian" autolimits="true"/>
<option timestep="{TIMESTEP}" integrator="implicitfast"/>
<statistic extent="2" center="0 0 0.3"/>
<visual><quality shadowsize="0" offsamples="0" numslices="12" numstacks="6" numquads="1"/>
<global offwidth="{size}" offheight="{size}"/>
<headlight ambient="{amb:.3g} {amb:.3g} {amb:.3g}" diffuse="{hl:.3g} {hl:.3g} {hl:.3g}" specular="0.05 0.05 0.05"/>
<map znear="0.01" zfar="30"/></visual>
<asset>{tex_assets}{hand_assets}{"".join(o.assets for o in objects)}</asset>
<worldbody>{_lights(light_rng)}
<geom name="table" type="box" size="{th[0]:.4g} {th[1]:.4g} 0.02" pos="{shift[0]:.4g} {shift[1]:.4g} -0.02"
 euler="0 0 {camera.azimuth:.4g}" material="mat_table" contype="1" conaffinity="1" friction="0.7 0.005 0.0001"/>
<geom name="floor" type="plane" size="6 6 0.1" pos="0 0 -0.75" material="mat_floor" contype="1" conaffinity="1"/>
{walls}
<camera name="{CAMERA}" pos="{_f(camera.pos)}" xyaxes="{_f(xyaxes)}" fovy="{camera.fovy:.4g}"/>
{"".join(o.xml for o in objects)}
{hand_body}
</worldbody>
<contact>{excludes}</contact>
{equality}
</mujoco>"""


def apply_textures(model: mujoco.MjModel, scenery: dict) -> None:
    """Fill the flat texture buffers ``tex_<surface>`` with the scenery's procedural recipes."""
    for surface, t in scenery["textures"].items():
        tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, f"tex_{surface}")
        img = make_texture(
            t["recipe"], np.random.default_rng(t["seed"]), np.array(t["c1"]), np.array(t["c2"])
        )
        adr, n = model.tex_adr[tid], model.tex_width[tid] * model.tex_height[tid] * model.tex_nchannel[tid]
        model.tex_data[adr : adr + n] = img.reshape(-1)[:n]
