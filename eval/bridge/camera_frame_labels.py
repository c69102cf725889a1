"""The cup task stated in each camera's frame: does the robot side follow the camera-relative human class?
(issue 10 diagnostic; the paper setting's encoders and libraries, nothing trained)

    python -m eval.bridge.camera_frame_labels     # -> docs/results/camera_frame_labels.json

The human prompts of push_cup_forward are "Moving something away from the camera"; the robot task is "the mug
moves +y" (``tasks._push_cup_forward``), which each TableTop camera sees partly sideways
(``eval.bridge.workspace_camera --directions``). Here the same 1000 random-play episodes per variant (the cached
libraries of the bridge tables, seeds 0-999; their trajectories read from the 1000-episode play datasets of the
same seeds) are labelled twice: by the task as defined, and by the same thresholds along the camera's own
horizontal depth axis ("the mug moves away from this camera by > 3 cm, < 5 cm sideways"). For the paper's e5
encoders (both seeds), the lift (top-10 precision / base rate) of the held-out cup prompts of both tiers under
each labelling. If the encoder followed the camera-relative class, the camera-frame lift would be the higher.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import torch

torch.set_num_threads(1)

from eval.bridge.temporal_focus import encoder_dir, paper_setting_prompts
from eval.provenance import provenance
from eval.translation_precision import load_play_library, load_similarities
from lerobot_vip.envs.tabletop import scene as tt
from lerobot_vip.envs.tabletop.tasks import CUP_MOVED, CUP_SIDEWAYS

RESULTS = Path("docs/results/camera_frame_labels.json")
PLAY = {1: "outputs/ceiling/play1000", 2: "outputs/ceiling/play1000_v2", 3: "outputs/ceiling/play1000_v3",
        4: "outputs/ceiling/play1000_v4"}  # fmt: skip
LIBRARY = "outputs/libraries/play_env{v}_n1000_s0_96x96_f16_scene" + str(tt.SCENE_VERSION) + ".npz"
K = 10


def mug_paths(root: str) -> list[np.ndarray]:
    """Per episode, the mug's table-plane position at every frame ((T, 2) each) from a play dataset."""
    files = sorted(Path(root).glob("data/*/*.parquet"))
    if not files:
        raise FileNotFoundError(
            f"No play dataset at '{root}': build it with `python -m dataset_builders.build_play_dataset --out {root} "
            "--variant V --episodes 1000 --seed 0` (the seeds of the cached library)."
        )
    index, xy = [], []
    for f in files:
        table = pq.read_table(f, columns=["episode_index", "observation.environment_state"])
        index.append(table.column("episode_index").to_numpy())
        xy.append(
            np.stack(table.column("observation.environment_state").to_numpy(zero_copy_only=False))[:, :2]
        )
    index, xy = np.concatenate(index), np.concatenate(xy)
    return [xy[index == i] for i in range(int(index.max()) + 1)]


def pushed_along(paths: list[np.ndarray], axis: np.ndarray) -> np.ndarray:
    """(E,) bool: the mug moved > CUP_MOVED along unit ``axis`` (2,) and never > CUP_SIDEWAYS across it."""
    across = np.array([-axis[1], axis[0]])
    return np.array(
        [
            ((p - p[0]) @ axis).max() > CUP_MOVED and np.abs((p - p[0]) @ across).max() < CUP_SIDEWAYS
            for p in paths
        ]
    )


def main() -> None:
    cells = []
    for v, root in PLAY.items():
        spec = tt.VARIANTS[v]
        depth = np.asarray(spec.camera_target[:2], float) - np.asarray(spec.camera_pos[:2], float)
        paths = mug_paths(root)
        labels = {"as_defined": pushed_along(paths, np.array([0.0, 1.0])),
                  "camera_frame": pushed_along(paths, depth / np.linalg.norm(depth))}  # fmt: skip
        library = load_play_library(LIBRARY.format(v=v), name=f"env{v}", seed=0)
        agree = float((library.successes["push_cup_forward"] == labels["as_defined"]).mean())
        for seed in (0, 1):
            sim = load_similarities(encoder_dir(seed), ["vip"])[0]
            keys = sim.embed(library.videos)
            for prompts in paper_setting_prompts(v):
                cup = [
                    video
                    for video, task in zip(prompts.videos, prompts.tasks, strict=True)
                    if task == "push_cup_forward"
                ]
                top = np.argsort(-np.asarray(sim.scores(sim.embed(cup), keys)), axis=1, kind="stable")[:, :K]
                cells.append({"variant": v, "seed": seed, "tier": prompts.tier, "label_agreement": agree,
                              **{f"{name}_base_rate": float(lab.mean()) for name, lab in labels.items()},
                              **{f"{name}_lift": float(lab[top].mean() / lab.mean()) for name, lab in labels.items()}})  # fmt: skip
                print(
                    {k: round(x, 3) if isinstance(x, float) else x for k, x in cells[-1].items()}, flush=True
                )
    out = {"description": __doc__.strip().split("\n\n")[2].replace("\n", " "), "k": K, "cells": cells,
           **provenance("eval.bridge.camera_frame_labels", [])}  # fmt: skip
    RESULTS.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
