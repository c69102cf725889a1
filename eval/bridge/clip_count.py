"""The bridge issue, item 1 (its clip-count half): ten thousand wild human clips at equal compute, the paper setting.

    python -m eval.bridge.cache_human_clips train 770 0          # 10,010 wild training clips (seeds as n100's, more)
    python -m eval.bridge.clip_count --seeds 0 1 --variants 1 2 3 4
    python -m eval.bridge.clip_count --merge                     # -> docs/results/translation_precision_clip_count.json

Everything but the number of training clips is the paper setting of docs/results/translation_precision.json: the
e5 recipe (``camera_before_after.train_e5_recipe``: conv3d on differences + the change frame), wild human clips
only, the same 156 validation clips, the same 10 held-out wild and 10 workspace prompts per task, the same 1000
random-play episodes per variant, k = 1%. The encoder trains on 770 clips per class (10,010) in place of 100
(1,300) for the same number of gradient steps: 2 backbone epochs in place of 14 (20,020 clip passes against
18,200) and 8 SupCon-head epochs in place of 60. Each (seed, variant) run measures the paper's e5 encoder (the
control) and this one in the same process (``eval.bridge.agent_agnostic.run``, frames with the manipulator).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from eval.bridge.agent_agnostic import Variant, sweep, sweep_arguments

CLIPS_10K = Variant(
    setting="paper+clips_10k",
    cache_suffix="",
    runs=Path("outputs/exp/clip_count"),
    results=Path("docs/results/translation_precision_clip_count.json"),
    train_cache="train_n770_s0",
    agent_agnostic=False,
    encoder_name="enc_e5_n770",
    extra_args=("--epochs", "2", "--head-epochs", "8"),
    description="More human clips at equal compute (issue 10, item 1): translation precision at k = 1% (top-10 "
    "of 1000 random-play episodes, seeds 0-999) of the e5 recipe trained on 10,010 wild human clips (770 per "
    "class; 2 backbone epochs, 8 SupCon-head epochs) beside the paper's e5 encoder trained on 1,300 (100 per "
    "class; 14 and 60 epochs), measured in the same runs; the paper setting otherwise (wild human clips only, "
    "the usual frames); mean over encoder training seeds. self_knn: per run, setting and task, the share of a "
    "positive's 10 nearest other library episodes that are positive, and the library's mean pairwise cosine.",
    module="eval.bridge.clip_count",
)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sweep(sweep_arguments(parser).parse_args(argv), argv, CLIPS_10K)


if __name__ == "__main__":
    main()
