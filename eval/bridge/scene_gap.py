"""Where the wild prompts get lost: human-to-human retrieval across scenes, beside human-to-robot (issue 10).

    python -m eval.bridge.scene_gap     # -> docs/results/scene_gap.json

For each encoder of the bridge experiments (the paper's e5, the 10k-clip e5 of ``eval.bridge.clip_count``, the
agent-agnostic e5 of ``eval.bridge.agent_agnostic``, with its robot-scale framing or the workspace clips, the e5
on clips with family distractors of ``eval.bridge.family_distractors``; both training seeds each), each variant
and each of the
committed prompt sets (10 held-out wild prompts and 10 workspace prompts per task, frames without the hand for
the agent-agnostic encoder): the share of a wild prompt's 5 nearest workspace prompts (under each similarity
of the encoder: f_theta's cosine, the backbone's cosine, the class probabilities', the DVD discriminator) that show
the same task (chance 1/3). Wild and workspace prompts are the same people doing the same actions,
filmed in other scenes; if a wild prompt does not find its task among the workspace clips, the loss is the
scene, before any robot is involved. Beside it, from the runs on disk, the translation precision of both tiers
against the robot library (k = 1%), the human validation top-1 of the encoder, and its action classifier's top-1
on the prompts themselves (``prompt_top1``: is a held-out wild clip, or a clip filmed in the robot's workspace,
put into its own class of the 13).
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from eval.bridge.temporal_focus import encoder_dir, paper_setting_prompts
from eval.provenance import provenance
from eval.translation_precision import load_similarities

K = 5
RESULTS = Path("docs/results/scene_gap.json")
ENCODERS = {  # setting -> (encoder folder of seed s, prompt-cache suffix, runs with the translation precision)
    "paper": (lambda s: encoder_dir(s), "", Path("outputs/exp/clip_count")),
    "paper+clips_10k": (
        lambda s: Path(f"outputs/exp/clip_count/enc_e5_n770_s{s}"), "", Path("outputs/exp/clip_count")
    ),
    # the named workspace_clips variant (camera_before_after e7: + 720 human clips filmed in the robot's workspace
    # by the training hands); its robot-side runs are in docs/results/translation_precision.json, not here
    "workspace_clips": (
        lambda s: Path(f"outputs/exp/camera/enc_e7_s{s}_new"), "", Path("outputs/exp/camera/none")
    ),
    "agent_agnostic": (
        lambda s: Path(f"outputs/exp/agent_agnostic/enc_e5_aa_s{s}"), "_aa", Path("outputs/exp/agent_agnostic")
    ),
    "agent_agnostic+robot_scale": (
        lambda s: Path(f"outputs/exp/agent_agnostic_robot_scale/enc_e5_aa_s{s}"), "_aa",
        Path("outputs/exp/agent_agnostic_robot_scale"),
    ),
    "agent_agnostic+workspace_clips": (
        lambda s: Path(f"outputs/exp/agent_agnostic_workspace_clips/enc_e7_aa_s{s}"), "_aa",
        Path("outputs/exp/agent_agnostic_workspace_clips"),
    ),
    # eval.bridge.family_distractors: still objects of the other task families in every wild training clip
    "paper+family_distractors": (
        lambda s: Path(f"outputs/exp/family_distractors/enc_e5_fd_s{s}"), "",
        Path("outputs/exp/family_distractors"),
    ),
}  # fmt: skip


SIMILARITIES = ("vip", "backbone_cosine", "class_probs", "dvd")


def cross_scene_precision(scores: np.ndarray, wild_tasks, workspace_tasks, k: int) -> dict:
    """{task: share of a wild prompt's k best-scored workspace prompts showing its task}; scores (P_wild, P_ws)."""
    nearest = np.argsort(-scores, axis=1, kind="stable")[:, :k]  # (P_wild, k)
    hits = np.asarray(workspace_tasks)[nearest] == np.asarray(wild_tasks)[:, None]
    return {t: float(hits[np.asarray(wild_tasks) == t].mean()) for t in sorted(set(wild_tasks))}


def prompt_top1(probs: np.ndarray, tasks, classes: list[str]) -> dict:
    """{task: share of its prompts whose most probable class (probs (P, C), in ``classes`` order) is the
    task's own human class}."""
    from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

    predicted = np.asarray(classes)[probs.argmax(1)]
    tasks = np.asarray(tasks)
    return {
        t: float((predicted[tasks == t] == ROBOT_TASK_CLASSES[t]).mean()) for t in sorted(set(tasks.tolist()))
    }


def translation_precision(runs: Path, setting: str, similarity: str, seed: int, variant: int) -> dict:
    """{tier: {task: precision}} against the robot library from the run on disk (vip and dvd were measured)."""
    path = runs / f"e5_s{seed}_v{variant}.json"
    if not path.is_file():
        return {}
    results = json.loads(path.read_text())["results"]
    cells = results.get(f"{setting}/{similarity}", {}).get(f"env{variant}", {})
    return {tier: {t: c["precision"] for t, c in tasks.items()} for tier, tasks in cells.items()}


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def main() -> None:
    cells = []
    for setting, (enc_of, suffix, runs) in ENCODERS.items():
        for seed in (0, 1):
            enc = enc_of(seed)
            if not (enc / "metrics.json").is_file():
                print(f"{enc} missing: {setting} seed {seed} skipped")
                continue
            metrics = json.loads((enc / "metrics.json").read_text())
            top1, classes = metrics["validation_top1"], metrics["classes"]
            for sim in load_similarities(enc, list(SIMILARITIES)):
                for variant in (1, 2, 3, 4):
                    wild, workspace = paper_setting_prompts(variant, suffix)
                    scores = sim.scores(sim.embed(wild.videos), sim.embed(workspace.videos))
                    human = cross_scene_precision(scores, wild.tasks, workspace.tasks, K)
                    robot = translation_precision(runs, setting, sim.name, seed, variant)
                    cells.append({"setting": setting, "similarity": sim.name, "seed": seed, "variant": variant,
                                  "human_validation_top1": top1, "wild_to_workspace_humans": human,
                                  "to_robot_library": robot})  # fmt: skip
                    if sim.name == "class_probs":  # the classifier's own verdict on each prompt
                        cells[-1]["prompt_top1"] = {
                            tier: prompt_top1(np.asarray(sim.embed(p.videos)), p.tasks, classes)
                            for tier, p in (("wild", wild), ("workspace", workspace))
                        }
                    print(setting, sim.name, seed, variant, {t[:6]: round(p, 2) for t, p in human.items()})
    summary = {}
    for setting in ENCODERS:
        for similarity in SIMILARITIES:
            mine = [c for c in cells if c["setting"] == setting and c["similarity"] == similarity]
            if not mine:
                continue
            summary[f"{setting}/{similarity}"] = {
                "wild_to_workspace_humans": _mean([p for c in mine for p in c["wild_to_workspace_humans"].values()]),
                **{f"{tier}_to_robot": _mean([p for c in mine for p in c["to_robot_library"].get(tier, {}).values()])
                   for tier in ("wild", "workspace")},
                "human_validation_top1": _mean([c["human_validation_top1"] for c in mine]),
                **{f"prompt_top1_{tier}": _mean([p for c in mine for p in c["prompt_top1"][tier].values()])
                   for tier in ("wild", "workspace") if all("prompt_top1" in c for c in mine)},
            }  # fmt: skip
    out = {"description": __doc__.strip().split("\n\n")[-1].replace("\n", " "), "k": K, "chance": 1 / 3,
           "summary": summary, "cells": cells, **provenance("eval.bridge.scene_gap", [])}  # fmt: skip
    RESULTS.write_text(json.dumps(out, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
