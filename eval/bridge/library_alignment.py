"""The bridge issue, item 4 (alignment with unlabelled robot play), its cheapest form: align the two domains'
embedding statistics at retrieval time, no labels and no pairs.

    python -m eval.bridge.library_alignment --seeds 0 1 --variants 1 2 3 4
    python -m eval.bridge.library_alignment --merge   # -> docs/results/translation_precision_alignment.json

A named variant ("robot_play_statistics"), never the paper's setting: it uses statistics of the unlabelled robot
play library (the data the policy trains on). Similarities, all on the paper-setting e5 encoders (wild human clips
only, one per training seed) with the prompts and 1000-episode libraries of docs/results/translation_precision.json:

- ``vip``: the paper's cosine (the control, recomputed in the same run);
- ``vip_libcentred``: cosine after centring each domain on its own mean (prompts on the mean of the human training
  clips, the library on its own mean): first moments matched;
- ``vip_libwhitened``: each domain whitened by its own mean and covariance (CORAL-style, shrunk towards the
  identity by ``--shrinkage``), then cosine: second moments matched too. A library whose embeddings all sit in one
  narrow cone (mean pairwise cosine ~0.7-0.8) has its few varying directions stretched to unit scale.

Each (seed, variant) is a file under ``outputs/exp/alignment/``, skipped when present.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from eval.bridge.camera_before_after import CACHE, LIBRARY_FILE, load_items
from eval.bridge.temporal_focus import encoder_dir, paper_setting_prompts, print_table
from eval.bridge.temporal_focus import merge as merge_runs
from eval.translation_precision import (
    CentredCosineSimilarity,
    WhitenedCosineSimilarity,
    evaluate,
    load_play_library,
    load_similarities,
)

RUNS = Path("outputs/exp/alignment")
RESULTS = Path("docs/results/translation_precision_alignment.json")


def run(seed: int, variant: int, shrinkage: float) -> Path:
    path = RUNS / f"e5_s{seed}_v{variant}.json"
    if path.is_file():
        print(f"{path} exists: skipped", flush=True)
        return path
    start = time.time()
    base = load_similarities(encoder_dir(seed), ["vip"])[0]
    train = load_items(f"{CACHE}/train_n100_s0.npz")  # the clips the encoder trained on (wild, human)
    picks = np.unique(np.linspace(0, len(train) - 1, 300).astype(int))  # spread over the class-ordered split
    human = base.embed([train[int(i)]["frames"] for i in picks])
    sims = [
        base,
        CentredCosineSimilarity(base.encoder, "vip", human.mean(0)),
        WhitenedCosineSimilarity(base.encoder, "vip", human, shrinkage),
    ]
    wild, ws = paper_setting_prompts(variant)
    library = load_play_library(LIBRARY_FILE["new"].format(v=variant), name=f"env{variant}", seed=0)
    result = evaluate(sims, [library], [wild, ws], progress=False)
    RUNS.mkdir(parents=True, exist_ok=True)
    record = {
        "seed": seed,
        "variant": variant,
        "shrinkage": shrinkage,
        "results": result,
        "seconds": time.time() - start,
    }
    path.write_text(json.dumps(record, indent=1))
    print(f"[s{seed} v{variant}] done in {time.time() - start:.0f} s", flush=True)
    return path


def merge(argv: list[str] | None) -> dict:
    description = (
        "Alignment with unlabelled robot play statistics (issue 10, item 4, a named variant: robot_play_statistics): "
        "translation precision at k = 1% with each domain centred (vip_libcentred) or whitened (vip_libwhitened) "
        "on its own statistics, against the paper's cosine (vip); e5 encoders, the prompts and libraries of "
        "docs/results/translation_precision.json; mean over encoder training seeds."
    )
    return merge_runs(argv, RUNS, RESULTS, lambda sim: "paper" if sim == "vip" else "robot_play_statistics",
                      description, "eval.bridge.library_alignment")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--variants", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--shrinkage", type=float, default=0.1, help="covariance shrinkage towards tr(C)/D I")
    parser.add_argument("--merge", action="store_true", help="only merge the runs into " + str(RESULTS))
    args = parser.parse_args(argv)
    if not args.merge:
        for variant in args.variants:
            for seed in args.seeds:
                run(seed, variant, args.shrinkage)
    print_table(merge(argv))


if __name__ == "__main__":
    main()
