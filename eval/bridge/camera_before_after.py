"""Issue 8, item 4: translation precision on the old (top-down) and the new (DVD-style oblique) cameras.

    python -m eval.bridge.camera_before_after --recipe e5 --seeds 0 1 \
        --camera old=/path/to/checkout-before-issue-8 --camera new=.
    python -m eval.bridge.camera_before_after --recipe e7 --seeds 0 1 --camera old=... --camera new=.
    python -m eval.bridge.camera_before_after --merge   # -> docs/results/translation_precision.json

Recipes (docs/bridge_experiments.md): ``e5`` is the paper's setting (conv3d on differences + the change
frame, 14 epochs, wild human clips only: ``train_n100_s0``), so one encoder per seed serves both cameras;
``e7`` is the named "workspace_clips" variant (e5 + 720 human clips filmed in the robot's workspace by
that camera, ``train_workspace_n120_s800000``), trained once per camera and seed.

Each camera names a checkout root whose ``outputs/`` holds that camera's caches (made by its own
``eval.bridge.cache_play_library V 1000 0`` and ``cache_workspace_clips prompts_workspace 10 700000
--paper-tasks --variant V`` / ``train_workspace 120 800000``); wild clips are camera-free and read from
this checkout. Per variant, the workspace prompts are the ones filmed in that variant's scene and camera.

Per (recipe, seed, camera): translation precision of the ViP (SupCon) and DVD-style similarities at
k = 1% for every variant x task x tier, and the library's self-kNN precision under the ViP embedding
(for each positive episode of a task, the share of its 10 nearest other episodes that are positive) and
mean pairwise cosine. Each run is written to ``outputs/exp/camera/<recipe>_s<seed>_<camera>.json`` and
skipped when present, so a killed sweep resumes.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from eval.translation_precision import (
    PromptVideos,
    evaluate,
    library_separability,
    load_play_library,
    load_similarities,
)
from lerobot_vip.encoders.human_clips import preprocess_items
from lerobot_vip.encoders.train_encoder import parse_args, train_all
from lerobot_vip.encoders.vip_encoder import ViPEncoderConfig, ViPVideoEncoder
from lerobot_vip.envs.tabletop.scene import SCENE_VERSION

VARIANTS = (1, 2, 3, 4)
TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
CACHE = "outputs/human_cache"
RUNS = Path("outputs/exp/camera")
RESULTS = Path("docs/results/translation_precision.json")
SETTINGS = {"e5": "paper", "e7": "workspace_clips"}
# what each camera's caches are called (the old checkout predates the scene-version suffix)
NEW = f"_scene{SCENE_VERSION}"  # this checkout's cameras
LIBRARY_FILE = {
    "old": "outputs/libraries/play_env{v}_n1000_s0_96x96_f16.npz",
    "new": "outputs/libraries/play_env{v}_n1000_s0_96x96_f16" + NEW + ".npz",
}
WORKSPACE_PROMPTS = {
    "old": CACHE + "/prompts_workspace_v{v}_n10_s700000.npz",
    "new": CACHE + "/prompts_workspace_v{v}_n10_s700000" + NEW + ".npz",
}
WORKSPACE_TRAIN = {
    "old": CACHE + "/train_workspace_n120_s800000.npz",
    "new": CACHE + "/train_workspace_n120_s800000" + NEW + ".npz",
}
CAMERA_NAMES = {
    "old": "top-down (issue 3, scene 1)",
    "new": f"DVD-style oblique (issue 8, scene {SCENE_VERSION})",
}


def load_items(path: str | Path) -> list[dict]:
    d = np.load(path)
    return [
        {"frames": f, "label": int(lab), "class_name": str(n), "task": str(t)}
        for f, lab, n, t in zip(d["frames"], d["labels"], d["names"], d["tasks"], strict=True)
    ]


def train(recipe: str, seed: int, camera: str, root: Path) -> Path:
    """Train (or reuse) the recipe's encoders; returns their directory."""
    out = Path(f"outputs/exp/camera/enc_{recipe}_s{seed}" + (f"_{camera}" if recipe == "e7" else ""))
    train_files = [f"{CACHE}/train_n100_s0.npz"] + (
        [root / WORKSPACE_TRAIN[camera]] if recipe == "e7" else []
    )
    extra = ["--include-workspace-train"] if recipe == "e7" else []
    return train_e5_recipe(
        out, train_files, f"{CACHE}/validation_n12_s300000.npz", seed, extra, f"{recipe} {camera}"
    )


def train_e5_recipe(
    out: Path, train_files: list, val_file: str | Path, seed: int, extra: list[str] = (), tag: str = ""
) -> Path:
    """The e5 recipe (conv3d on differences + the change frame, 14 epochs) on cached clips; reused when
    ``out/metrics.json`` exists. Returns ``out``. Its metrics.json records what it saw (``record_training_data``),
    also for an encoder trained before that record existed."""
    if (out / "metrics.json").is_file():
        record_training_data(out, train_files, val_file, tag)
        return out
    train_items = [item for f in train_files for item in load_items(f)]
    cfg = parse_args(
        ["--dataset", "cached-npz", "--output-dir", str(out), "--no-progress", "--seed", str(seed)]
        + ["--inputs", "diff,change", "--epochs", "14"]
        + list(extra)
    )
    probe = ViPEncoderConfig(num_frames=cfg.num_frames, image_size=cfg.image_size)
    clips = preprocess_items(train_items, ViPVideoEncoder(probe), progress=False)
    val = preprocess_items(load_items(val_file), ViPVideoEncoder(probe), progress=False)
    metrics = train_all(cfg, clips, val)
    record_training_data(out, train_files, val_file, tag)
    print(f"[{tag} s{seed}] human validation top-1 {metrics['validation_top1']:.3f}", flush=True)
    return out


def record_training_data(out: Path, train_files: list, val_file: str | Path, tag: str = "") -> dict:
    """Write into ``out/metrics.json`` what an encoder trained on cached clips saw: the cache files, whether any
    were filmed in the robot's workspace (``training_scenes``, as ``train_encoder`` records it), whether every
    frame was hand-free (``agent_agnostic``), and the bridge setting (``setting``: the experiment's tag)."""
    path = out / "metrics.json"
    metrics = json.loads(path.read_text())
    names = [Path(f).name for f in train_files]
    workspace = any(n.startswith("train_workspace") for n in names)
    metrics.update(
        training_caches=names,
        validation_cache=Path(val_file).name,
        training_scenes="wild+workspace (named variant)" if workspace else "wild only",
        agent_agnostic=all(Path(f).stem.endswith("_aa") for f in train_files),
        family_distractors=all("_fd" in Path(f).stem for f in train_files if "train_workspace" not in str(f)),
        setting=tag or metrics.get("setting", ""),
    )
    path.write_text(json.dumps(metrics, indent=2))
    return metrics


def run(recipe: str, seed: int, camera: str, root: Path) -> Path:
    path = RUNS / f"{recipe}_s{seed}_{camera}.json"
    if path.is_file():
        print(f"{path} exists: skipped", flush=True)
        return path
    needed = [
        root / f.format(v=v) for v in VARIANTS for f in (LIBRARY_FILE[camera], WORKSPACE_PROMPTS[camera])
    ]
    missing = [p for p in needed if not p.is_file()]
    if missing:  # checked before training, which takes minutes
        sys.exit(f"missing cache {missing[0]}: make it in {root} first (see the module docstring)")
    start = time.time()
    enc_dir = train(recipe, seed, camera, root)
    sims = load_similarities(enc_dir, ["vip", "dvd"])
    wild_items = load_items(f"{CACHE}/prompts_wild_n10_s500000.npz")
    wild = PromptVideos([i["frames"] for i in wild_items], [i["task"] for i in wild_items], "wild")
    per_variant, separability = {}, {}
    for v in VARIANTS:
        lib = load_play_library(root / LIBRARY_FILE[camera].format(v=v), name=f"env{v}", seed=0)
        ws_items = load_items(root / WORKSPACE_PROMPTS[camera].format(v=v))
        ws = PromptVideos([i["frames"] for i in ws_items], [i["task"] for i in ws_items], "workspace")
        per_variant[v] = evaluate(sims, [lib], [wild, ws], progress=False)
        separability[v] = library_separability(sims[0].embed(lib.videos), lib.successes)
        print(f"[{recipe} s{seed} {camera}] env{v} done ({time.time() - start:.0f} s)", flush=True)
    metrics = json.loads((enc_dir / "metrics.json").read_text())
    RUNS.mkdir(parents=True, exist_ok=True)
    record = {
        "recipe": recipe,
        "setting": SETTINGS[recipe],
        "seed": seed,
        "camera": camera,
        "camera_description": CAMERA_NAMES[camera],
        "encoder_dir": str(enc_dir),
        "human_validation_top1": metrics["validation_top1"],
        "results": per_variant,
        "self_knn": separability,
        "seconds": time.time() - start,
    }
    path.write_text(json.dumps(record, indent=1))
    return path


def merge() -> dict:
    """All runs -> the cells of docs/results/translation_precision.json (mean and spread over seeds)."""
    runs = [json.loads(p.read_text()) for p in sorted(RUNS.glob("e*_s*_*.json"))]
    groups: dict[tuple, list] = {}
    for r in runs:
        for v, sims in r["results"].items():
            for sim, libs in sims.items():
                for tier, tasks in libs[f"env{v}"].items():
                    for task, cell in tasks.items():
                        key = (r["camera"], r["setting"], sim, int(v), task, tier)
                        groups.setdefault(key, []).append((r["seed"], cell, r["self_knn"][v][task]))
    cells = []
    for (camera, setting, sim, v, task, tier), items in sorted(groups.items()):
        prec = [c["precision"] for _, c, _ in items]
        knn = [s["precision"] for _, _, s in items]
        base = items[0][1]["base_rate"]
        cells.append(
            {
                "camera": camera,
                "variant": v,
                "task": task,
                "tier": tier,
                "setting": setting,
                "similarity": "vip" if sim == "vip" else sim,
                "precision": float(np.mean(prec)),
                "precision_seed_std": float(np.std(prec)),
                "precision_per_seed": prec,
                "precision_std_over_prompts": [c["precision_std"] for _, c, _ in items],
                "lift": float(np.mean(prec)) / base if base else float("nan"),
                "base_rate": base,
                "positives": items[0][1]["num_positives"],
                "k": items[0][1]["k"],
                "library_size": items[0][1]["library_size"],
                "seeds": [s for s, _, _ in items],
                "prompts": items[0][1]["num_prompts"],
                "self_knn_precision_vip": float(np.mean(knn)),
            }
        )
    import lerobot
    import mujoco

    out = {
        "description": "Translation precision at k = 1% (top-10 of 1000 random-play episodes, seeds 0-999), "
        "per camera (old: top-down, issue 3; new: DVD-style oblique, issue 8), TableTop variant, task, prompt "
        "tier (wild: 10 held-out wild prompts per task, seeds 500000+; workspace: 10 prompts per task filmed "
        "in that variant's scene by its camera, seeds 700000+), setting (paper: encoder trained on wild human "
        "clips only; workspace_clips: + 720 workspace clips, a named variant) and similarity; mean over "
        "encoder training seeds, with the per-seed values. self_knn_precision_vip: the library's own "
        "separability under the ViP embedding (positives' 10 nearest other episodes that are positive).",
        "command": "python -m eval.bridge.camera_before_after --recipe {e5,e7} --seeds 0 1 --camera old=<checkout "
        "b5a3aad> --camera new=.; python -m eval.bridge.camera_before_after --merge",
        "versions": {
            "python": platform.python_version(),
            "torch": torch.__version__,
            "mujoco": mujoco.__version__,
            "lerobot": getattr(lerobot, "__version__", "?"),
        },
        "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores",
        "self_knn": {f"{r['recipe']}_s{r['seed']}_{r['camera']}": r["self_knn"] for r in runs},
        "human_validation_top1": {
            f"{r['recipe']}_s{r['seed']}_{r['camera']}": r["human_validation_top1"] for r in runs
        },
        "cells": cells,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=1))
    return out


def markdown_tables(out: dict) -> str:
    """The log's tables: per setting and similarity, precision (lift) per variant x task x tier, old vs new."""
    cells = {
        (c["camera"], c["setting"], c["similarity"], c["variant"], c["task"], c["tier"]): c
        for c in out["cells"]
    }
    lines = []
    for setting in ("paper", "workspace_clips"):
        for sim in ("vip", "dvd"):
            if not any(k[1] == setting and k[2] == sim for k in cells):
                continue
            lines += [
                f"\n{setting}, {sim}: precision at k = 1% (lift over base), mean of seeds (seed spread)\n",
                "| variant | tier | camera | " + " | ".join(TASKS) + " |",
                "|---|---|---|" + "---|" * len(TASKS),
            ]
            for v in VARIANTS:
                for tier in ("wild", "workspace"):
                    for camera in ("old", "new"):
                        row = [cells.get((camera, setting, sim, v, t, tier)) for t in TASKS]
                        if not all(row):
                            continue
                        lines.append(
                            f"| {v} | {tier} | {camera} | "
                            + " | ".join(
                                f"{c['precision']:.2f} ({c['lift']:.1f}x, +-{c['precision_seed_std']:.2f})"
                                for c in row
                            )
                            + " |"
                        )
    lines += [
        "\nbase rates (1000 play episodes, seeds 0-999) and self-kNN precision (ViP embedding, k = 10, paper setting, mean of seeds)\n"
    ]
    lines += [
        "| variant | camera | "
        + " | ".join(f"{t} base / self-kNN" for t in TASKS)
        + " | mean pairwise cosine |"
    ]
    lines += ["|---|---|" + "---|" * (len(TASKS) + 1)]
    for v in VARIANTS:
        for camera in ("old", "new"):
            row = [cells.get((camera, "paper", "vip", v, t, "wild")) for t in TASKS]
            runs = [
                r[str(v)]
                for name, r in out["self_knn"].items()
                if name.startswith("e5_") and name.endswith(camera)
            ]
            if not all(row) or not runs:
                continue
            cos = np.mean([r["mean_pairwise_cosine"] for r in runs])
            lines.append(
                f"| {v} | {camera} | "
                + " | ".join(f"{c['base_rate']:.3f} / {c['self_knn_precision_vip']:.2f}" for c in row)
                + f" | {cos:.3f} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--recipe", choices=sorted(SETTINGS))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--camera", action="append", default=[], help="NAME=CHECKOUT_ROOT (old or new)")
    p.add_argument("--merge", action="store_true")
    args = p.parse_args(argv)
    if args.merge:
        out = merge()
        print(f"{len(out['cells'])} cells -> {RESULTS}")
        print(markdown_tables(out))
        return
    if not args.recipe or not args.camera:
        sys.exit("give --recipe and at least one --camera NAME=ROOT (or --merge)")
    for seed in args.seeds:
        for spec in args.camera:
            name, _, root = spec.partition("=")
            if name not in LIBRARY_FILE or not root:
                sys.exit(f"--camera {spec!r}: use NAME=CHECKOUT_ROOT with NAME one of {sorted(LIBRARY_FILE)}")
            run(args.recipe, seed, name, Path(root))


if __name__ == "__main__":
    main()
