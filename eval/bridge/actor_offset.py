"""The bridge issue, item 1 (oblique views): wild human clips whose person acts turned from the camera.

    python -m dataset_builders.build_human_videos --out outputs/actor/human_actor_offset --clips-per-class 60 \
        --val-clips-per-class 6 --prompts-per-task 0 --no-workspace-prompts --actor-offset
    python -m lerobot_vip.encoders.train_encoder --output-dir outputs/actor/enc_actor_offset_s0 \
        --dataset outputs/actor/human_actor_offset --epochs 10 --seed 0          # and seed 1; the paper's
        # encoders: the full benchmark's s0/encoders and the same command on its human/ with --seed 1
    python -m eval.bridge.actor_offset --human outputs/benchmark_full/human \
        --play 1=outputs/benchmark_full/s0/v1/play 2=outputs/benchmark_full/s0/v2/play \
        --encoders paper:0=outputs/benchmark_full/s0/encoders actor_offset:0=outputs/actor/enc_actor_offset_s0 ... \
        --json docs/results/translation_precision_actor_offset.json

Why: SSv2's directional classes are the camera's ("away from the camera", "left to right"): the generated wild
person stands at the camera, so "away" is always the image's depth axis. The robot's tasks are the table's, and
every TableTop camera stands 46-63 degrees off the robot's forward axis, so the robot's forward push is "right, a
little up" in its image (docs/bridge_experiments.md, "The cameras' geometry"). Here the wild training clips' person
acts in their own frame, turned up to 65 degrees from the camera (``ClipRequest.actor_offset``): pushing a cup away
from themselves, turning a tap to their right, closing a drawer that faces them, filmed obliquely, as the robot
camera films the robot. The held-out prompts are the benchmark's own, camera-aligned (SSv2's classes). A named
variant of the encoder's training data; everything else is the full benchmark's setting (its human clip counts, the
e5 recipe of train_encoder at 10 epochs, its 1000-episode play libraries, embedded here by each encoder).

Per (encoder, variant, tier, task): translation precision of the top k (k = 1% and 3% of the library) against the
base rate, over the held-out prompts (wild: every prompts_wild clip of the task, 12; workspace: those filmed in the
variant, 3); the first hop of the scene gap (each wild prompt's 5 nearest workspace prompts of the variant, share of
its task, chance 1/3); the library's self-kNN precision per task and mean pairwise cosine.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from eval.provenance import provenance, write_result

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
KS = ("1%", "3%")
FIRST_HOP_NEIGHBOURS = 5


def library_frames(play: Path, num_frames: int, cache: Path) -> tuple[np.ndarray, np.ndarray]:
    """(episode_index (N,), frames uint8 (N, T, H, W, 3)) of a play dataset, sampled as the encoders sample an
    episode (``lerobot_vip.episode_video.episode_frames``); decoded once and cached as ``cache``."""
    if cache.is_file():
        data = np.load(cache)
        return data["episode_index"], data["frames"]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_vip.episode_video import episode_frames

    dataset = LeRobotDataset(f"local/{play.name}", root=play)
    camera = dataset.meta.camera_keys[0]
    episodes = np.arange(dataset.meta.total_episodes)
    frames = np.stack(
        [
            episode_frames(dataset, int(e), camera, num_frames)
            for e in tqdm(episodes, desc=f"frames {play}", unit="ep")
        ]
    )
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, episode_index=episodes, frames=frames)
    return episodes, frames


def prompts(human: Path, variant: int) -> dict[str, dict[str, list[np.ndarray]]]:
    """tier -> task -> prompt clips (T, H, W, 3): every wild prompt of the task, the workspace ones filmed in
    ``variant``."""
    from lerobot_vip.human_video_dataset import load_human_videos

    out: dict[str, dict[str, list[np.ndarray]]] = {"wild": {}, "workspace": {}}
    for tier in out:
        for item in load_human_videos(human, split=f"prompts_{tier}"):
            task = item.get("robot_task")
            filmed_in = (item.get("style") or {}).get("tabletop_variant")
            if task in TASKS and (tier == "wild" or filmed_in == variant):
                out[tier].setdefault(task, []).append(np.asarray(item["frames"]))
    return out


def unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)


def measure(encoder, frames: np.ndarray, outcomes: dict[str, np.ndarray], clips: dict) -> dict:
    """Every number of one (encoder, variant)."""
    library = unit(encoder.encode_batch(list(frames)))  # (N, D), cosine keys as the policy's library
    n = len(library)
    cells = []
    embedded = {
        tier: {t: unit(encoder.encode_batch(v)) for t, v in tasks.items()} for tier, tasks in clips.items()
    }
    for tier, tasks in embedded.items():
        for task, e in tasks.items():
            scores = e @ library.T  # (P, N)
            for knn_k in KS:
                k = max(1, round(float(knn_k.rstrip("%")) / 100 * n))
                top = np.argpartition(-scores, k - 1, axis=1)[:, :k]  # (P, k), the top-k set
                per_prompt = outcomes[task][top].mean(1)
                cells.append({"tier": tier, "task": task, "k": k, "knn_k": knn_k, "precision": float(per_prompt.mean()),
                              "precision_per_prompt": per_prompt.round(4).tolist(), "base_rate": float(outcomes[task].mean()),
                              "library_size": n, "prompts": len(e)})  # fmt: skip
    # the first hop: a wild prompt's nearest workspace prompts of the variant, the share that show its task
    workspace = np.concatenate([embedded["workspace"][t] for t in TASKS])
    labels = np.concatenate([[t] * len(embedded["workspace"][t]) for t in TASKS])
    first_hop = {}
    for task in TASKS:
        near = np.argsort(-(embedded["wild"][task] @ workspace.T), axis=1)[:, :FIRST_HOP_NEIGHBOURS]
        first_hop[task] = float((labels[near] == task).mean())
    sims = library @ library.T
    np.fill_diagonal(sims, -np.inf)
    knn = np.argsort(-sims, axis=1)[:, :10]
    self_knn = {
        t: float(outcomes[t][knn[outcomes[t]]].mean()) if outcomes[t].any() else float("nan") for t in TASKS
    }
    mean_cos = float((sims[np.isfinite(sims)]).mean())
    return {"cells": cells, "first_hop": first_hop, "self_knn": self_knn, "mean_pairwise_cosine": mean_cos}


def parse_pairs(values: list[str], what: str) -> list[tuple[str, Path]]:
    out = []
    for value in values:
        if "=" not in value:
            sys.exit(f"{what} '{value}': write NAME=PATH")
        name, path = value.split("=", 1)
        if not Path(path).exists():
            sys.exit(f"{what} '{value}': {path} does not exist")
        out.append((name, Path(path)))
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--human", type=Path, required=True, help="the human dataset holding the held-out prompts")
    p.add_argument("--play", nargs="+", required=True, help="VARIANT=PLAY_DATASET")
    p.add_argument("--encoders", nargs="+", required=True, help="SETTING:SEED=TRAIN_ENCODER_OUTPUT")
    p.add_argument("--cache", type=Path, default=Path("outputs/actor/frames"))
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)

    from eval.policy_ceiling import library_outcomes
    from lerobot_vip.encoders.base import load_video_encoder

    pairs = parse_pairs(args.encoders, "--encoders")
    bad = [name for name, _ in pairs if name.count(":") != 1 or not name.split(":")[1].isdigit()]
    if bad:
        sys.exit(f"--encoders {bad}: name each encoder SETTING:SEED (e.g. paper:0=outputs/.../encoders)")
    encoders = [(name, load_video_encoder(path / "vip")) for name, path in pairs]
    num_frames = {e.config.num_frames for _, e in encoders}
    if len(num_frames) != 1:
        sys.exit(f"The encoders sample different frame counts {num_frames}: compare encoders of one recipe.")
    runs = []
    for variant, play in parse_pairs(args.play, "--play"):
        cache = args.cache / f"v{variant}_{play.parent.parent.name}_{play.name}_t{next(iter(num_frames))}.npz"
        episodes, frames = library_frames(play, next(iter(num_frames)), cache)
        outcomes = library_outcomes(play, torch.as_tensor(episodes))
        clips = prompts(args.human, int(variant))
        for name, encoder in encoders:
            setting, seed = name.split(":")
            result = measure(encoder, frames, outcomes, clips)
            runs.append({"setting": setting, "seed": int(seed), "variant": int(variant), **result})
            wild = {
                c["task"]: c["precision"] / c["base_rate"]
                for c in result["cells"]
                if c["tier"] == "wild" and c["knn_k"] == "1%"
            }
            work = {
                c["task"]: c["precision"] / c["base_rate"]
                for c in result["cells"]
                if c["tier"] == "workspace" and c["knn_k"] == "1%"
            }
            print(f"v{variant} {name:<18} lift at 1%, wild {' / '.join(f'{wild[t]:4.1f}' for t in TASKS)}; workspace "
                  f"{' / '.join(f'{work[t]:4.1f}' for t in TASKS)}; first hop {' / '.join(f'{result['first_hop'][t]:.2f}' for t in TASKS)}; "
                  f"self-kNN {' / '.join(f'{result['self_knn'][t]:.2f}' for t in TASKS)}", flush=True)  # fmt: skip
    settings = sorted({r["setting"] for r in runs})
    print("\nmean over seeds and variants (lift at k = 1% / 3%; first hop):")
    for setting in settings:
        mine = [r for r in runs if r["setting"] == setting]
        for tier in ("wild", "workspace"):
            lifts = {
                knn_k: [np.mean([c["precision"] / c["base_rate"] for r in mine for c in r["cells"]
                                 if c["tier"] == tier and c["task"] == t and c["knn_k"] == knn_k]) for t in TASKS]
                for knn_k in KS
            }  # fmt: skip
            print(
                f"  {setting:<14} {tier:<9} "
                + "   ".join(f"k={kk}: " + " / ".join(f"{v:4.2f}" for v in lifts[kk]) for kk in KS)
            )
        hop = [np.mean([r["first_hop"][t] for r in mine]) for t in TASKS]
        print(f"  {setting:<14} first hop {' / '.join(f'{v:.2f}' for v in hop)}")
    if args.json:
        write_result(args.json, {**provenance("eval.bridge.actor_offset", argv), "runs": runs})


if __name__ == "__main__":
    main()
