"""What each TableTop camera shows at the start pose: object sizes, arm occlusion, objects cut by the frame.

    MUJOCO_GL=egl .venv/bin/python -m eval.camera_visibility [--image-size 96 96] [--seeds 0 1 2]

For every variant and reset seed, two segmentation renders of the first observation (MuJoCo's
``Renderer.enable_segmentation_rendering``): one as the policy sees it, one with the arm's geoms made
transparent. Per object (mug, drawer, faucet, coffee machine):

- ``pixels``: the object's pixels without the arm (its size in the frame);
- ``visible``: the share of those pixels still visible with the arm at its start pose (1.0: the arm
  hides nothing);
- ``border``: the object's pixels on the image's outer rows and columns (0: not cut by the frame).

The camera issue (8) asks for every object in full view at the start pose and as large as the geometry
allows; the tests check the same quantities on one seed.
"""

from __future__ import annotations

import argparse
import json

import mujoco
import numpy as np

from lerobot_vip.envs.tabletop import scene
from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

# object -> the bodies whose geoms draw it
OBJECT_BODIES: dict[str, tuple[str, ...]] = {
    "mug": (scene.MUG_BODY,),
    "drawer": (scene.DRAWER_BODY, "drawer_cabinet"),
    "faucet": ("faucet_base", scene.FAUCET_HANDLE_BODY),
    "machine": ("coffee_machine",),
}


def _object_masks(model: mujoco.MjModel, segmentation: np.ndarray) -> dict[str, np.ndarray]:
    """(H, W) bool mask per object from a segmentation render (H, W, 2): (object id, object type)."""
    geom_ids = np.where(segmentation[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, segmentation[..., 0], -1)
    masks = {}
    for name, bodies in OBJECT_BODIES.items():
        body_ids = [model.body(b).id for b in bodies]
        geoms = np.flatnonzero(np.isin(model.geom_bodyid, body_ids))
        masks[name] = np.isin(geom_ids, geoms)
    return masks


def start_pose_visibility(
    variant: int, image_size: tuple[int, int] = (96, 96), seed: int = 0
) -> dict[str, dict[str, float]]:
    """``{object: {"pixels", "visible", "border"}}`` of ``variant``'s first observation after ``reset(seed)``."""
    env = TableTopEnv(variant=variant, image_size=image_size)
    h, w = env.image_size
    renderer = mujoco.Renderer(env.model, height=h, width=w)
    try:
        env.reset(seed=seed)
        model = env.model
        renderer.enable_segmentation_rendering()
        renderer.update_scene(env.data, camera=scene.CAMERA_NAME)
        with_arm = _object_masks(model, renderer.render().copy())
        arm_geoms = [
            g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name.startswith("vx300s")
        ]
        saved_rgba = model.geom_rgba.copy()
        model.geom_rgba[arm_geoms, 3] = 0.0  # transparent geoms are left out of segmentation renders
        renderer.update_scene(env.data, camera=scene.CAMERA_NAME)
        without_arm = _object_masks(model, renderer.render().copy())
        model.geom_rgba[:] = saved_rgba
    finally:
        renderer.close()
        env.close()
    out = {}
    for name, mask in without_arm.items():
        total = int(mask.sum())
        edge = int(mask[0].sum() + mask[-1].sum() + mask[1:-1, 0].sum() + mask[1:-1, -1].sum())
        visible = float((with_arm[name] & mask).sum() / total) if total else 0.0
        out[name] = {"pixels": total, "visible": round(visible, 3), "border": edge}
    return out


def camera_report(image_size: tuple[int, int] = (96, 96), seeds=(0, 1, 2)) -> dict:
    """Per variant: the camera pose, and per object the worst case over ``seeds`` (fewest pixels and
    least visible share, most border pixels)."""
    report = {}
    for variant, spec in scene.VARIANTS.items():
        per_seed = [start_pose_visibility(variant, image_size, s) for s in seeds]
        objects = {
            name: {
                "pixels_min": min(r[name]["pixels"] for r in per_seed),
                "visible_min": min(r[name]["visible"] for r in per_seed),
                "border_max": max(r[name]["border"] for r in per_seed),
            }
            for name in OBJECT_BODIES
        }
        pos, target = np.asarray(spec.camera_pos), np.asarray(spec.camera_target)
        down = float(np.degrees(np.arcsin((pos[2] - target[2]) / np.linalg.norm(pos - target))))
        report[variant] = {
            "camera_pos": spec.camera_pos,
            "camera_target": spec.camera_target,
            "camera_fovy": spec.camera_fovy,
            "degrees_below_horizontal": round(down, 1),
            "objects": objects,
        }
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--image-size", type=int, nargs=2, default=[96, 96], metavar=("H", "W"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()
    report = camera_report(tuple(args.image_size), tuple(args.seeds))
    print(f"start-pose view at {args.image_size[0]}x{args.image_size[1]}, worst of seeds {args.seeds}")
    print("variant | camera (deg down, fovy) | object: pixels / visible with the arm / border pixels")
    for v, r in report.items():
        objs = "; ".join(
            f"{n} {o['pixels_min']} / {o['visible_min']:.2f} / {o['border_max']}"
            for n, o in r["objects"].items()
        )
        print(
            f"{v} | {r['camera_pos']} {r['degrees_below_horizontal']:.0f} deg, {r['camera_fovy']:g} | {objs}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"image_size": args.image_size, "seeds": args.seeds, "variants": report}, f, indent=2)


if __name__ == "__main__":
    main()
