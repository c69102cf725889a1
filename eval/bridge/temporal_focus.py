"""The bridge issue, item 5 (temporal focus): score a human prompt against every window of a robot play
episode and keep the best window, against one embedding of the whole episode (ViP's default).

    python -m eval.bridge.temporal_focus --seeds 0 1 --variants 1 2 3 4 --windows 20:10 30:10
    python -m eval.bridge.temporal_focus --merge   # -> docs/results/translation_precision_temporal.json

Everything but the library's pooling is the paper setting of docs/results/translation_precision.json: the
``e5`` encoders (``eval.bridge.camera_before_after``: wild human clips only, one per training seed), its
prompts (10 held-out wild prompts per task, seeds 500000+; 10 workspace prompts per task filmed in each
variant's scene), and the same 1000 random-play episodes (seeds 0-999) per variant, here kept at every
one of their 60 steps (``build_play_library(..., num_frames=60)``, cached beside the 16-frame libraries)
so that each window can be embedded as a clip. k = 1% of the library. The whole-episode row is recomputed
in the same run from the 60-step library (the encoder samples its 16 frames from the 60, the frames the
16-frame library holds), so it is the control for the windowed rows. Each (seed, variant) is a file under
``outputs/exp/temporal/``, skipped when present.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from eval.bridge.camera_before_after import CACHE, load_items
from eval.provenance import provenance
from eval.translation_precision import (
    CosineSimilarity,
    PromptVideos,
    WindowMaxSimilarity,
    build_play_library,
    evaluate,
    load_similarities,
    parse_window,
)
from lerobot_vip.envs.tabletop.scene import SCENE_VERSION

RUNS = Path("outputs/exp/temporal")
RESULTS = Path("docs/results/translation_precision_temporal.json")


def encoder_dir(seed: int) -> Path:
    path = Path(f"outputs/exp/camera/enc_e5_s{seed}")
    if not (path / "metrics.json").is_file():
        raise FileNotFoundError(
            f"'{path}' is missing: train the paper-setting encoder first with "
            f"`python -m eval.bridge.camera_before_after --recipe e5 --seeds {seed} --camera new=.`."
        )
    return path


def cached_prompts(path: str | Path, tier: str) -> PromptVideos:
    """A prompt cache of ``cache_human_clips`` (.npz) as :class:`PromptVideos` of ``tier``."""
    items = load_items(path)
    return PromptVideos([i["frames"] for i in items], [i["task"] for i in items], tier)


def paper_setting_prompts(variant: int, suffix: str = "") -> tuple[PromptVideos, PromptVideos]:
    """The prompts of docs/results/translation_precision.json: 10 held-out wild prompts per task (seeds 500000+)
    and 10 workspace prompts per task filmed in ``variant``'s scene (seeds 700000+); ``suffix`` "_aa": the same
    clips rendered without the hand (``cache_human_clips --agent-agnostic``)."""
    return (
        cached_prompts(f"{CACHE}/prompts_wild_n10_s500000{suffix}.npz", "wild"),
        cached_prompts(
            f"{CACHE}/prompts_workspace_v{variant}_n10_s700000_scene{SCENE_VERSION}{suffix}.npz", "workspace"
        ),
    )


def run(seed: int, variant: int, windows: list[tuple[int, int]], episodes: int) -> Path:
    path = RUNS / f"e5_s{seed}_v{variant}.json"
    if path.is_file():
        print(f"{path} exists: skipped", flush=True)
        return path
    start = time.time()
    base = load_similarities(encoder_dir(seed), ["vip"])[0]
    assert isinstance(base, CosineSimilarity)
    sims = [base] + [WindowMaxSimilarity(base, n, s) for n, s in windows]
    wild, ws = paper_setting_prompts(variant)
    library = build_play_library(variant, episodes, 0, (96, 96), num_frames=60)
    library.name = f"env{variant}"
    result = evaluate(sims, [library], [wild, ws])
    RUNS.mkdir(parents=True, exist_ok=True)
    record = {"seed": seed, "variant": variant, "results": result, "seconds": time.time() - start}
    path.write_text(json.dumps(record, indent=1))
    print(f"[s{seed} v{variant}] done in {time.time() - start:.0f} s", flush=True)
    return path


def merge(
    argv: list[str] | None, runs: Path = RUNS, results: Path = RESULTS, setting_of=lambda sim: "paper",
    description: str | None = None, module: str = "eval.bridge.temporal_focus",
) -> dict:  # fmt: skip
    """Every run file ``runs/e5_s<seed>_v<variant>.json`` -> cells (mean and spread over seeds) in
    translation_precision.json's layout, written to ``results``."""
    groups: dict[tuple, list] = {}
    for p in sorted(runs.glob("e5_s*_v*.json")):
        r = json.loads(p.read_text())
        for sim, libs in r["results"].items():
            for tier, tasks in libs[f"env{r['variant']}"].items():
                for task, cell in tasks.items():
                    groups.setdefault((r["variant"], task, tier, sim), []).append((r["seed"], cell))
    cells = []
    for (v, task, tier, sim), items in sorted(groups.items()):
        prec = [c["precision"] for _, c in items]
        base = items[0][1]["base_rate"]
        cells.append(
            {
                "variant": v, "task": task, "tier": tier, "setting": setting_of(sim), "similarity": sim,
                "precision": float(np.mean(prec)), "precision_seed_std": float(np.std(prec)),
                "precision_per_seed": prec, "lift": float(np.mean(prec)) / base if base else float("nan"),
                "base_rate": base, "k": items[0][1]["k"], "library_size": items[0][1]["library_size"],
                "seeds": [s for s, _ in items], "prompts": items[0][1]["num_prompts"],
            }
        )  # fmt: skip
    out = {
        "description": description
        or "Temporal focus (issue 10, item 5): translation precision at k = 1% with the library "
        "embedded per window (vip_window<L>s<S>: the best of windows of L steps every S steps) against the "
        "whole episode (vip), paper setting (e5 encoders, wild human clips only), same prompts and libraries "
        "as docs/results/translation_precision.json; mean over encoder training seeds.",
        "cells": cells,
        **provenance(module, argv),
    }
    args = sys.argv[1:] if argv is None else argv
    if (
        "--merge" in args and results.is_file()
    ):  # a re-merge keeps the command of the sweep that made the runs
        out["command"] = json.loads(results.read_text()).get("command", out["command"])
    results.write_text(json.dumps(out, indent=1))
    return out


def print_table(out: dict) -> None:
    sims = sorted({c["similarity"] for c in out["cells"]}, key=lambda s: (s != "vip", s))
    by = {(c["variant"], c["task"], c["tier"], c["similarity"]): c for c in out["cells"]}
    print("variant tier      task               base  " + "  ".join(f"{s:>16}" for s in sims))
    for v, task, tier in sorted({k[:3] for k in by}, key=lambda k: (k[0], k[2], k[1])):
        vals = [by.get((v, task, tier, s)) for s in sims]
        base = vals[0]["base_rate"] if vals[0] else float("nan")
        cols = "  ".join(
            f"{c['precision']:6.3f} ({c['lift']:4.1f}x)".rjust(16) if c else " " * 16 for c in vals
        )
        print(f"{v:7d} {tier:9s} {task:18s} {base:5.3f}  {cols}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--variants", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--windows", nargs="+", default=["20:10", "30:10"], metavar="LENGTH:STRIDE")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--merge", action="store_true", help="only merge the runs into " + str(RESULTS))
    args = parser.parse_args(argv)
    if not args.merge:
        try:
            windows = [parse_window(w) for w in args.windows]
        except ValueError as err:
            parser.error(str(err))
        for variant in args.variants:  # the library is the slow part: every seed on one library first
            for seed in args.seeds:
                run(seed, variant, windows, args.episodes)
    print_table(merge(argv))


if __name__ == "__main__":
    main()
