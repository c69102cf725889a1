"""Does the TableTop camera's geometry break the scene hop? In-workspace prompts re-filmed from behind the robot
(issue 10 diagnostic; the paper setting's encoders, nothing trained here).

    python -m eval.bridge.workspace_camera     # -> docs/results/workspace_camera.json
    python -m eval.bridge.workspace_camera --elevation 65 --robot-library 1000   # + a library filmed from there
    #  -> docs/results/workspace_camera_e65.json
    python -m eval.bridge.workspace_camera --directions   # each camera's view of the directional tasks

Every TableTop camera stands 46-63 degrees off the table's forward axis (``scene.py``), so a cup pushed forward
moves mostly sideways in the image while its human class is "Moving something away from the camera", and the
paper's encoder calls 95% of in-workspace prompts by a wrong class (``scene_gap``'s ``prompt_top1``). Here the same
in-workspace prompts (variant 1, the same prompt seeds 700000+, hands, resets and hand plans) are filmed twice:
from variant 1's own camera and from a camera behind the robot's base looking along +y (forward = away from the
camera, as DVD's cam0; the same distance, elevation and field of view). For each, under the paper's e5 encoders
(both training seeds): the classifier's top-1 on the prompts, and the first hop (a wild prompt's 5 nearest
workspace prompts that show its task, chance 1/3). Only the camera differs between the two sets.

``--elevation DEG`` raises the behind camera on the same distance (at variant 1's own 31 degrees the robot's arm
hides the mug and the faucet at the start pose; from 65 degrees it hides nothing, ``eval.camera_visibility``), and
``--robot-library N`` also films N random-play episodes of variant 1 (seeds 0..N-1) from each camera and measures
the translation precision of both prompt tiers against them (k = 1%, the ViP and DVD similarities): the paper
setting's whole bridge on the other camera, beside variant 1's own (its cached library).
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from dataset_builders.human_videos.splits import Job
from dataset_builders.human_videos.workspace import generate_workspace_clip
from eval.bridge.scene_gap import K, cross_scene_precision, prompt_top1
from eval.bridge.temporal_focus import encoder_dir, paper_setting_prompts
from eval.provenance import provenance
from eval.translation_precision import PromptVideos, build_play_library, evaluate, load_similarities
from lerobot_vip.envs.tabletop import scene as tt
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

RESULTS = Path("docs/results/workspace_camera.json")
TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
PER_TASK = 10
SEED0 = (
    700_000  # the committed in-workspace prompts' seeds (cache_workspace_clips prompts_workspace 10 700000)
)


def behind_camera(spec: tt.VariantSpec, elevation: float | None = None) -> tt.VariantSpec:
    """``spec`` with its camera moved behind the robot's base (-y), looking along +y at the same target from the
    same distance and (unless ``elevation``, degrees above the horizontal, is given) the same elevation: the
    table's forward axis is the camera's depth axis."""
    pos, target = np.asarray(spec.camera_pos, float), np.asarray(spec.camera_target, float)
    offset = pos - target
    horizontal, height = float(np.hypot(offset[0], offset[1])), float(offset[2])
    if elevation is not None:
        distance = float(np.linalg.norm(offset))
        horizontal, height = (
            distance * np.cos(np.radians(elevation)),
            distance * np.sin(np.radians(elevation)),
        )
    moved = (float(target[0]), float(target[1] - horizontal), float(target[2] + height))
    return dataclasses.replace(spec, camera_pos=moved)


def image_direction(spec: tt.VariantSpec, point, delta) -> dict:
    """Where a table displacement ``delta`` (3,) at ``point`` (3,) goes in ``spec``'s camera (pinhole, up = world
    z): its angle in the image (0 = to the right, 90 = up, degrees) and the share of the motion along the
    camera's depth axis (1 = straight away from the camera, -1 = towards it)."""
    pos, target = np.asarray(spec.camera_pos, float), np.asarray(spec.camera_target, float)
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    a, b = np.asarray(point, float), np.asarray(point, float) + np.asarray(delta, float)

    def project(x: np.ndarray) -> np.ndarray:
        v = x - pos
        return np.array([v @ right, v @ up]) / (v @ forward)

    du, dv = project(b) - project(a)
    move = np.asarray(delta, float) / np.linalg.norm(delta)
    return {
        "image_angle": round(float(np.degrees(np.arctan2(dv, du))), 1),
        "depth_share": round(float(move @ forward), 2),
    }


def task_directions() -> dict:
    """{variant: {push_cup_forward: the mug moved +y, turn_faucet_right: the lever tip moved +x}} in each
    variant's camera (``image_direction``): what the camera-relative human classes see of the table-relative
    tasks ("Moving something away from the camera" wants depth_share near 1; "left to right" an image angle
    near 0)."""
    out = {}
    for v, spec in tt.VARIANTS.items():
        mug = (*spec.mug_xy, 0.05)
        faucet = (*spec.faucet_xy, 0.12)
        out[v] = {"push_cup_forward": image_direction(spec, mug, (0, 0.05, 0)),
                  "turn_faucet_right": image_direction(spec, faucet, (0.05, 0, 0))}  # fmt: skip
    return out


def workspace_prompts(variant: int) -> PromptVideos:
    """The in-workspace prompts of the paper's tasks in ``variant`` (as cache_workspace_clips makes them)."""
    videos, tasks = [], []
    for j, task in enumerate(TASKS):
        for i in range(PER_TASK):
            job = Job(key=f"prompts_workspace-{task}-{i}", split="prompts_workspace",
                      class_name=ROBOT_TASK_CLASSES[task], index=i, seed=SEED0 + 1000 * j + i,
                      robot_task=task, tier="workspace", extra={"tabletop_variant": variant})  # fmt: skip
            videos.append(generate_workspace_clip(job, 16, 96).frames)
            tasks.append(task)
    return PromptVideos(videos, tasks, f"workspace_v{variant}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--elevation", type=float, default=None, help="of the behind camera (default: v1's)")
    parser.add_argument("--robot-library", type=int, default=0, help="also N play episodes from each camera")
    parser.add_argument(
        "--directions",
        action="store_true",
        help="only print where each variant's camera sees the directional tasks",
    )
    args = parser.parse_args(argv)
    if args.directions:
        print(json.dumps(task_directions(), indent=1))
        return
    tag = "" if args.elevation is None else f"_e{args.elevation:g}"
    original, behind = tt.VARIANTS[1], behind_camera(tt.VARIANTS[1], args.elevation)
    sets, libraries = {"variant_1_camera": workspace_prompts(1)}, {}
    if args.robot_library:
        libraries["variant_1_camera"] = build_play_library(1, args.robot_library, 0, (96, 96))
    tt.VARIANTS[1] = behind
    try:
        sets["behind_the_robot"] = workspace_prompts(1)
        if args.robot_library:  # cached apart: the library's file name does not know the camera
            libraries["behind_the_robot"] = build_play_library(
                1, args.robot_library, 0, (96, 96), cache_dir=f"outputs/libraries_behind_camera{tag}"
            )
    finally:
        tt.VARIANTS[1] = original
    wild, _ = paper_setting_prompts(1)
    cells = []
    for seed in (0, 1):
        enc = encoder_dir(seed)
        classes = json.loads((enc / "metrics.json").read_text())["classes"]
        sims = {s.name: s for s in load_similarities(enc, ["vip", "class_probs", "dvd"])}
        for name, prompts in sets.items():
            probs = np.asarray(sims["class_probs"].embed(prompts.videos))
            vip = sims["vip"]
            scores = vip.scores(vip.embed(wild.videos), vip.embed(prompts.videos))
            cell = {"camera": name, "seed": seed, "prompt_top1": prompt_top1(probs, prompts.tasks, classes),
                    "wild_to_workspace_humans": cross_scene_precision(scores, wild.tasks, prompts.tasks, K),
                    "predicted": [classes[i] for i in probs.argmax(1)]}  # fmt: skip
            if name in libraries:  # the whole bridge: both prompt tiers against this camera's robot library
                cell["to_robot_library"] = robot_precision(
                    [sims["vip"], sims["dvd"]],
                    libraries[name],
                    [wild, dataclasses.replace(prompts, tier="workspace")],
                )
            cells.append(cell)
            print(name, seed, {t[:6]: round(v, 2) for t, v in cell["prompt_top1"].items()},
                  {t[:6]: round(v, 2) for t, v in cell["wild_to_workspace_humans"].items()},
                  {sim: {tier: {t[:6]: round(c["lift"], 1) for t, c in x.items()} for tier, x in v.items()}
                   for sim, v in cell.get("to_robot_library", {}).items()}, flush=True)  # fmt: skip
    out = {"description": __doc__.strip().split("\n\n")[1].replace("\n", " "), "k": K, "chance": 1 / 3,
           "camera_behind": behind.camera_pos, "camera_variant_1": original.camera_pos,
           "robot_library": args.robot_library, "cells": cells,
           **provenance("eval.bridge.workspace_camera", argv)}  # fmt: skip
    RESULTS.with_name(RESULTS.stem + tag + ".json").write_text(json.dumps(out, indent=1))


def robot_precision(sims: list, library, prompt_sets: list[PromptVideos]) -> dict:
    """{similarity: {tier: {task: precision, base rate, lift}}} at k = 1% of ``library``."""
    result = evaluate(sims, [library], prompt_sets, progress=False)
    return {
        sim: {tier: {t: {key: c[key] for key in ("precision", "base_rate", "lift")}
                     for t, c in per_tier.items() if isinstance(c, dict)}
              for tier, per_tier in per_library[library.name].items() if isinstance(per_tier, dict)}
        for sim, per_library in result.items()
    }  # fmt: skip


if __name__ == "__main__":
    main()
