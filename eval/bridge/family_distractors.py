"""The bridge issue, item 1 ("several objects"): wild human clips with still objects of the other task families on
the table, the paper setting.

    python -m eval.bridge.cache_human_clips train 100 0 --family-distractors         # 1,300 wild training clips
    python -m eval.bridge.cache_human_clips validation 12 300000 --family-distractors
    python -m eval.bridge.family_distractors --seeds 0 1 --variants 1 2 3 4
    python -m eval.bridge.family_distractors --merge   # -> docs/results/translation_precision_family_distractors.json

Why: in the wild clips the object in view nearly names the class (a cabinet: closing or opening; a tap: pushing
left or right), while every robot frame holds a drawer, a cup and a faucet at once, so an encoder that learned
"which object is there" sees the same thing in every robot episode (scene_gap: a wild prompt finds its task among
workspace humans at 0.40 against chance 0.33). Here each training clip also has 1-2 still objects of the task
families other than the target's (``ClipRequest.family_distractors``: a cabinet beside a pushed cup, a tap beside
a closed drawer), so only what changes tells the class.

Everything else is the paper setting of docs/results/translation_precision.json: the e5 recipe, wild human clips
only (1,300, the same class counts and seeds as the paper's cache; the draws differ after the extra objects), the
held-out wild and workspace prompts as recorded (no family distractors added to them), the same 1000 random-play
episodes per variant, k = 1%. Each (seed, variant) run measures the paper's e5 encoder beside it in the same
process.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from eval.bridge.agent_agnostic import Variant, sweep, sweep_arguments

FAMILY_DISTRACTORS = Variant(
    setting="paper+family_distractors",
    cache_suffix="_fd",
    runs=Path("outputs/exp/family_distractors"),
    results=Path("docs/results/translation_precision_family_distractors.json"),
    agent_agnostic=False,
    encoder_name="enc_e5_fd",
    description="Family distractors (issue 10, item 1, several objects): translation precision at k = 1% (top-10 "
    "of 1000 random-play episodes, seeds 0-999) of the e5 recipe trained on 1,300 wild human clips that each hold "
    "1-2 still objects of the other task families beside the target (a cabinet, a tap, a cup), beside the paper's "
    "e5 encoder (the same recipe on the usual wild clips) measured in the same runs; the paper setting otherwise "
    "(wild human clips only, the usual frames, the prompts as recorded); mean over encoder training seeds. "
    "self_knn: per run, setting and task, the share of a positive's 10 nearest other library episodes that are "
    "positive, and the library's mean pairwise cosine.",
    module="eval.bridge.family_distractors",
)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sweep(sweep_arguments(parser).parse_args(argv), argv, FAMILY_DISTRACTORS)


if __name__ == "__main__":
    main()
