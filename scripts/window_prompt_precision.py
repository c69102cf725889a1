"""Translation precision of human prompts against a segment-window library, under a given encoder (issue 9 -> the bridge).

success(p) on the windows libraries (docs/policy_ceiling.md, session 49) says what precision retrieval must reach over
the top k = 3% of the windows; this probe says what the encoder gives there. Each window is keyed by f_theta of its
segment alone (``scripts.window_key_separability.window_keys``), each held-out human prompt x^h by f_theta(x^h); the
top k windows by cosine are retrieved and the precision is the share that do the prompt's task (evaluation-only
labels), against the task's base rate (a random ranking's precision). Prompts come from a
``dataset_builders.build_human_videos`` folder's ``prompts_<tier>`` splits (in-workspace prompts only where filmed in
the library's variant).

    PYTHONPATH=. python -m scripts.window_prompt_precision --play outputs/play3000_v1 --windows outputs/win3000_v1 \
        --encoder outputs/encoders/vip --human outputs/human --json outputs/window_prompts_v1.json
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from eval.translation_precision import TASKS, translation_precision
from scripts.window_key_separability import load_window_library, window_library_parser, write_result


def prompt_precision(
    keys: np.ndarray, successes: dict[str, np.ndarray], prompts: list[tuple[str, np.ndarray]], k: int
) -> dict[str, dict]:
    """task -> {precision (mean over its prompts), per_prompt, base_rate, lift} for (task, prompt embedding) pairs:
    ``eval.translation_precision.translation_precision`` on the cosine of each prompt with each window's key."""

    def unit(x: np.ndarray) -> np.ndarray:
        return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)

    scores = unit(np.stack([z for _, z in prompts])) @ unit(keys).T  # (P, W) cosines
    cells = translation_precision(scores, [t for t, _ in prompts], successes, k)
    return {
        task: {
            "precision": cells[task]["precision"],
            "per_prompt": cells[task]["precision_per_prompt"],
            "base_rate": cells[task]["base_rate"],
            "lift": cells[task]["lift"],
        }
        for task in TASKS
        if task in cells
    }


def main(argv: list[str] | None = None) -> None:
    p = window_library_parser(__doc__, "f_theta, for the windows' segments and the prompts")
    p.add_argument(
        "--human", type=Path, required=True, help="a build_human_videos folder (its prompt splits)"
    )
    p.add_argument("--tiers", nargs="+", default=["wild", "workspace"])
    p.add_argument("--k-fraction", type=float, default=0.03, help="top k = this share of the windows (3%%)")
    args = p.parse_args(argv)
    encoder, labels, keys, successes = load_window_library(args)
    from lerobot_vip.human_video_dataset import load_human_videos

    variant = labels.get("variant")
    k = max(1, round(args.k_fraction * len(keys)))
    result = {"k": k, "library_size": len(keys), "variant": variant, "encoder": args.encoder, "tiers": {}}
    for tier in args.tiers:
        prompts = []
        for item in load_human_videos(args.human, split=f"prompts_{tier}"):
            filmed_in = (item.get("style") or {}).get("tabletop_variant")
            if item.get("robot_task") in TASKS and (tier != "workspace" or filmed_in in (None, variant)):
                prompts.append((item["robot_task"], np.asarray(encoder.encode(item["frames"]), np.float64)))
        if not prompts:
            sys.exit(
                f"'{args.human}' has no {tier} prompts of {TASKS} (variant {variant}): build them first."
            )
        result["tiers"][tier] = prompt_precision(keys, successes, prompts, k)
        for task, r in result["tiers"][tier].items():
            print(
                f"{tier:<9} {task:<18} precision@{k} {r['precision']:.3f} (base {r['base_rate']:.3f}, "
                f"lift {r['lift']:.1f}x, {len(r['per_prompt'])} prompts)"
            )
    write_result("scripts.window_prompt_precision", argv, args.json, result)


if __name__ == "__main__":
    main()
