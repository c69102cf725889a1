"""Does the TableTop camera's geometry break the scene hop? In-workspace prompts re-filmed from behind the robot
(issue 10 diagnostic; the paper setting's encoders, nothing trained here).

    python -m eval.bridge.workspace_camera     # -> docs/results/workspace_camera.json

Every TableTop camera stands 46-63 degrees off the table's forward axis (``scene.py``), so a cup pushed forward
moves mostly sideways in the image while its human class is "Moving something away from the camera", and the
paper's encoder calls 95% of in-workspace prompts by a wrong class (``scene_gap``'s ``prompt_top1``). Here the same
in-workspace prompts (variant 1, the same prompt seeds 700000+, hands, resets and hand plans) are filmed twice:
from variant 1's own camera and from a camera behind the robot's base looking along +y (forward = away from the
camera, as DVD's cam0; the same distance, elevation and field of view). For each, under the paper's e5 encoders
(both training seeds): the classifier's top-1 on the prompts, and the first hop (a wild prompt's 5 nearest
workspace prompts that show its task, chance 1/3). Only the camera differs between the two sets.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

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
from eval.translation_precision import PromptVideos, load_similarities
from lerobot_vip.envs.tabletop import scene as tt
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

RESULTS = Path("docs/results/workspace_camera.json")
TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
PER_TASK = 10
SEED0 = (
    700_000  # the committed in-workspace prompts' seeds (cache_workspace_clips prompts_workspace 10 700000)
)


def behind_camera(spec: tt.VariantSpec) -> tt.VariantSpec:
    """``spec`` with its camera moved behind the robot's base (-y), looking along +y at the same target from the
    same distance and elevation: the table's forward axis is the camera's depth axis."""
    pos, target = np.asarray(spec.camera_pos, float), np.asarray(spec.camera_target, float)
    offset = pos - target
    horizontal, height = float(np.hypot(offset[0], offset[1])), float(offset[2])
    moved = (float(target[0]), float(target[1] - horizontal), float(target[2] + height))
    return dataclasses.replace(spec, camera_pos=moved)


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


def main() -> None:
    original = tt.VARIANTS[1]
    sets = {"variant_1_camera": workspace_prompts(1)}
    tt.VARIANTS[1] = behind_camera(original)
    try:
        sets["behind_the_robot"] = workspace_prompts(1)
    finally:
        tt.VARIANTS[1] = original
    np.savez_compressed("outputs/exp/workspace_camera_prompts.npz",
                        **{name: np.stack(p.videos) for name, p in sets.items()})  # fmt: skip
    wild, _ = paper_setting_prompts(1)
    cells = []
    for seed in (0, 1):
        enc = encoder_dir(seed)
        classes = json.loads((enc / "metrics.json").read_text())["classes"]
        sims = {s.name: s for s in load_similarities(enc, ["vip", "class_probs"])}
        for name, prompts in sets.items():
            probs = np.asarray(sims["class_probs"].embed(prompts.videos))
            vip = sims["vip"]
            scores = vip.scores(vip.embed(wild.videos), vip.embed(prompts.videos))
            cells.append({"camera": name, "seed": seed,
                          "prompt_top1": prompt_top1(probs, prompts.tasks, classes),
                          "wild_to_workspace_humans": cross_scene_precision(scores, wild.tasks, prompts.tasks, K),
                          "predicted": [classes[i] for i in probs.argmax(1)]})  # fmt: skip
            print(
                name,
                seed,
                {t[:6]: round(v, 2) for t, v in cells[-1]["prompt_top1"].items()},
                {t[:6]: round(v, 2) for t, v in cells[-1]["wild_to_workspace_humans"].items()},
                flush=True,
            )
    out = {"description": __doc__.strip().split("\n\n")[1].replace("\n", " "), "k": K, "chance": 1 / 3,
           "camera_behind": behind_camera(original).camera_pos, "camera_variant_1": original.camera_pos,
           "cells": cells, **provenance("eval.bridge.workspace_camera", [])}  # fmt: skip
    RESULTS.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
