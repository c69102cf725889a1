"""Success of the agent-agnostic variant with a strong policy: does retrieval that finds the right episodes make
ViP work end to end? (issue 10, item 3, measured on issue 9's best checkpoint)

    python -m dataset_builders.build_play_dataset --out PLAY_AA --agent-agnostic --encoder ENC_AA ...  # same seeds
    python -m lerobot_vip.rekey_library --policy CKPT --keys-dataset PLAY_AA --encoder ENC_AA --out REKEYED
    python -m eval.bridge.agent_agnostic_success --checkpoint CKPT --dataset PLAY --rekeyed REKEYED \
        --prompts 5 --episodes 10 --json docs/results/agent_agnostic_success.json

Two settings on the same policy weights, evaluation seeds and prompt seeds (the cached held-out human prompts
of docs/results/translation_precision.json: wild, seeds 500000+; workspace, filmed in variant 1, seeds 700000+):

- ``as_trained``: the checkpoint as ``lerobot-train`` wrote it (keys from its own encoder on the ordinary play
  frames), prompted by the ordinary clips;
- ``agent_agnostic``: the re-keyed checkpoint (keys from the encoder trained on hand-free human clips, on the
  same episodes rendered without the robot), prompted by the same clips rendered without the hand.

Beside them, on the same weights and evaluation seeds: ViP (Oracle, k) (k play episodes that do the task,
``--draws`` draws) and ViP (Random). Every cell records its translation precision against the base rate.
Variant 1 only (the checkpoint's).
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from eval.benchmark.runner import eval_seed
from eval.bridge.camera_before_after import CACHE, load_items
from eval.policy_ceiling import condition_rows, library_outcomes
from eval.provenance import provenance
from eval.rollouts import SavedPolicy
from lerobot_vip.embedding_library import KnnK
from lerobot_vip.envs.tabletop.scene import SCENE_VERSION

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
PROMPT_FILES = {
    "wild": CACHE + "/prompts_wild_n10_s500000{suffix}.npz",
    "workspace": CACHE + "/prompts_workspace_v1_n10_s700000_scene" + str(SCENE_VERSION) + "{suffix}.npz",
}


def prompt_videos(tier: str, suffix: str, task: str, count: int, folder: Path) -> list[Path]:
    """The first ``count`` cached prompts of ``task`` in ``tier``, saved as .npy videos the policy can read."""
    items = [i for i in load_items(PROMPT_FILES[tier].format(suffix=suffix)) if i["task"] == task][:count]
    paths = []
    for n, item in enumerate(items):
        path = folder / f"{tier}{suffix}_{task}_{n}.npy"
        np.save(path, item["frames"])
        paths.append(path)
    return paths


def prompted_cells(
    setting: str, policy: SavedPolicy, outcomes: dict, suffix: str, args, folder: Path
) -> list:
    retrieval, cells = policy.retrieval, []
    for tier in PROMPT_FILES:
        for t, task in enumerate(TASKS):
            for n, video in enumerate(prompt_videos(tier, suffix, task, args.prompts, folder)):
                rows = retrieval.retrieve_rows(video)
                result = policy.rollout(
                    task, 1, args.episodes, eval_seed(1, t), retrieval.conditioning_for_rows(rows)
                )
                cells.append({
                    "setting": setting, "tier": tier, "task": task, "prompt": n,
                    "success": float(np.mean(result["successes"])), "episodes": args.episodes,
                    "translation_precision": float(outcomes[task][rows.numpy()].mean()), "k": len(rows),
                    "base_rate": float(outcomes[task].mean()),
                })  # fmt: skip
                print(cells[-1], flush=True)
    return cells


def control_cells(policy: SavedPolicy, outcomes: dict, args) -> list:
    retrieval, cells = policy.retrieval, []
    k = KnnK.parse(retrieval.settings()["knn_k"]).resolve(len(retrieval.library))
    rng = np.random.default_rng(0)
    for t, task in enumerate(TASKS):
        for condition in ("oracle_k", "random"):
            wins = []
            for rows in condition_rows(condition, task, outcomes[task], k, args.draws, rng):
                cond = retrieval.conditioning_for_rows(torch.as_tensor(rows))
                wins += policy.rollout(task, 1, args.episodes, eval_seed(1, t), cond)["successes"]
            cells.append({"setting": condition, "task": task, "success": float(np.mean(wins)),
                          "episodes": len(wins), "draws": args.draws, "k": k})  # fmt: skip
            print(cells[-1], flush=True)
    return cells


def summary(cells: list) -> dict:
    """Mean success % per (setting, tier) over the three tasks, and per task."""
    out: dict = {}
    for c in cells:
        key = c["setting"] + (f"/{c['tier']}" if "tier" in c else "")
        out.setdefault(key, {}).setdefault(c["task"], []).append(c["success"])
    return {
        key: {"mean": 100 * float(np.mean([np.mean(v) for v in per.values()])),
              **{t: 100 * float(np.mean(v)) for t, v in per.items()}}
        for key, per in out.items()
    }  # fmt: skip


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--checkpoint", required=True, type=Path, help="the key/value checkpoint as trained")
    parser.add_argument(
        "--dataset", required=True, type=Path, help="its play dataset (evaluation-only outcomes)"
    )
    parser.add_argument("--rekeyed", required=True, type=Path, help="lerobot_vip.rekey_library's output")
    parser.add_argument("--prompts", type=int, default=5, help="held-out prompts per task and tier (<= 10)")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes per prompt / draw")
    parser.add_argument("--draws", type=int, default=5, help="draws of k episodes for Oracle and Random")
    parser.add_argument(
        "--setting",
        default="agent_agnostic",
        help="the re-keyed checkpoint's setting name in the results (e.g. agent_agnostic+workspace_clips when "
        "its encoder also saw the workspace clips)",
    )
    parser.add_argument(
        "--knn-k",
        default=None,
        help="override both checkpoints' knn_k (e.g. 100 or 3%%), as --policy.knn_k does",
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    overrides = {"knn_k": args.knn_k} if args.knn_k else None
    cells = []
    with tempfile.TemporaryDirectory() as tmp:
        for setting, checkpoint, suffix in (
            ("as_trained", args.checkpoint, ""),
            (args.setting, args.rekeyed, "_aa"),
        ):
            policy = SavedPolicy(checkpoint, config_overrides=overrides)
            outcomes = library_outcomes(args.dataset, policy.retrieval.library.episode_index)
            cells += prompted_cells(setting, policy, outcomes, suffix, args, Path(tmp))
            if setting == "as_trained":
                cells += control_cells(policy, outcomes, args)
            policy.close()
    out = {
        "summary": summary(cells),
        "cells": cells,
        **provenance("eval.bridge.agent_agnostic_success", argv),
    }
    print(json.dumps(out["summary"], indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
