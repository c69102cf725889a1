"""ViP end to end on any checkpoint, the full benchmark's way: held-out human prompts -> retrieval -> rollouts.

The benchmark's prompted cell (``eval/benchmark/runner.py``, ``Benchmark.prompted_cells``) outside the benchmark,
for a checkpoint the benchmark did not train (a research recipe, another play library): per tier, task and
prompt, the checkpoint's own retrieval over its own library (translation precision read from the library's
evaluation-only outcomes), then ``--episodes`` rollouts on the benchmark's evaluation seeds of that (variant,
task), so the numbers sit beside the benchmark's own cells. With ``--base-rate`` also the play behaviour that
made the library (``behaviour`` in its ``meta/vip_episode_outcomes.json``: ``random`` or ``object``) rolled out on the same evaluation seeds, no
policy: the Random row.

    PYTHONPATH=. python -m scripts.prompted_success --checkpoint CKPT --dataset PLAY \
        --prompts outputs/benchmark_full/prompts --variant 1 --episodes 9 --base-rate --json outputs/prompted.json

``--value-guidance G`` hands the policy the guided aggregate (``lerobot_vip/episode_values.py``, ``guide_value``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from dataset_builders.build_play_dataset import load_episode_outcomes
from eval.benchmark.runner import control_success, eval_seed
from eval.benchmark.sizes import SIZES
from eval.policy_ceiling import library_outcomes
from eval.provenance import provenance, write_result
from eval.rollouts import SavedPolicy
from lerobot_vip.embedding_library import KnnK
from lerobot_vip.episode_values import VALUE_AGGREGATES

TASKS = SIZES["full"].tasks + SIZES["full"].held_out_tasks  # eval_seed's task index is the position here


def play_base_rate(behaviour: str, task: str, variant: int, episodes: int) -> float:
    """Success of the play ``behaviour`` itself on the evaluation seeds of (variant, task)."""
    from dataset_builders.build_play_dataset import make_behaviour  # the builder's own spec: the same play
    from lerobot_vip.envs.tabletop.behaviours import rollout
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

    env = TableTopEnv(task=task, variant=variant, obs_type="state", render_mode=None)
    start = eval_seed(variant, TASKS.index(task))
    wins = [bool(rollout(env, make_behaviour(behaviour), start + i)["is_success"]) for i in range(episodes)]
    env.close()
    return float(np.mean(wins))


def controls(policy: SavedPolicy, outcomes: dict, settings: dict, args: argparse.Namespace) -> dict:
    """ViP (Random) and ViP (Oracle, k) per task on the same seeds, drawn as the benchmark's control cells
    (``eval.benchmark.runner.control_success``, the draws seeded by ``--controls-seed``)."""
    k = KnnK.parse(settings["knn_k"]).resolve(len(policy.retrieval.library))
    n = args.episodes * args.prompts_per_task
    out = {}
    for condition in ("random", "oracle_k"):
        out[condition] = {
            task: control_success(policy, condition, task, outcomes[task], k, n, args.variant,
                                  eval_seed(args.variant, TASKS.index(task)), args.controls_seed, settings)
            for task in args.tasks
        }  # fmt: skip
        print(f"{condition} (k = {k}, {n} episodes a task):", out[condition])
    return {"k": k, "episodes": n, "success": out}


def main(argv=None) -> None:
    from lerobot_vip.prompts import PromptSet

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", required=True, type=Path)
    parser.add_argument(
        "--dataset", required=True, type=Path, help="the play dataset the checkpoint trained on"
    )
    parser.add_argument("--prompts", required=True, type=Path, help="the benchmark's prompts folder")
    parser.add_argument("--variant", type=int, default=1)
    parser.add_argument("--tiers", nargs="+", default=["wild", "workspace"])
    parser.add_argument("--tasks", nargs="+", default=list(SIZES["full"].tasks))
    parser.add_argument("--prompts-per-task", type=int, default=SIZES["full"].prompts_per_task)
    parser.add_argument("--episodes", type=int, default=SIZES["full"].episodes, help="per prompt")
    parser.add_argument("--k", default=None, help="override the checkpoint's knn_k ('90', '9%%')")
    parser.add_argument(
        "--value-guidance", type=float, default=None,
        help="override the checkpoint's value_guidance g (key/value design: mu + g (value - mu))",
    )  # fmt: skip
    parser.add_argument(
        "--value-aggregate", choices=VALUE_AGGREGATES, default=None,
        help="override the checkpoint's value_aggregate (key/value design; 'median': ViPConfig.value_median_dims)",
    )  # fmt: skip
    parser.add_argument(
        "--hold-after-plan", action="store_true",
        help="zero motion once the clock passes the training horizon (ViPConfig.hold_after_plan; inference only)",
    )  # fmt: skip
    parser.add_argument("--base-rate", action="store_true", help="also the library's play on the same seeds")
    parser.add_argument(
        "--controls",
        action="store_true",
        help="also ViP (Random) and ViP (Oracle, k) on the same seeds, drawn as the benchmark's control cells",
    )
    parser.add_argument(
        "--controls-seed", type=int, default=0, help="the draws' seed (the benchmark: its training seed)"
    )
    parser.add_argument(
        "--all-tests",
        action="store_true",
        help="also record every task's success test on each prompted episode (does a prompt of one task do another?)",
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.all_tests:
        from scripts.cross_task_probe import ENDINGS, _record_endings

        _record_endings()  # every finished episode leaves all six success tests in ENDINGS

    policy = SavedPolicy(args.checkpoint, {"hold_after_plan": True} if args.hold_after_plan else None)
    retrieval = policy.retrieval
    if retrieval is None:
        raise SystemExit(
            f"'{args.checkpoint}' is a {policy.config.type} policy; this measures ViP's retrieval."
        )
    # task -> (N,) bool aligned with the library's rows (evaluation-only labels, for the precision)
    outcomes = library_outcomes(args.dataset, retrieval.library.episode_index)
    settings = retrieval.settings()
    if args.k is not None:
        KnnK.parse(args.k)  # a bad k is refused here, before any rollout
        settings["knn_k"] = args.k
    if args.value_guidance is not None:
        from lerobot_vip.episode_values import check_value_guidance

        check_value_guidance(args.value_guidance, "scripts.prompted_success --value-guidance: ViPConfig")
        settings["value_guidance"] = args.value_guidance
    if args.value_aggregate is not None:
        settings["value_aggregate"] = args.value_aggregate
    cells = []
    for tier in args.tiers:
        prompt_set = PromptSet.from_json(args.prompts / f"{tier}_v{args.variant}.json")
        for task in args.tasks:
            for i in tqdm(range(args.prompts_per_task), desc=f"{tier} {task}", leave=False):
                rows = retrieval.retrieve_rows(prompt_set.video_for(task, i), settings)
                first_ending = len(ENDINGS) if args.all_tests else 0
                result = policy.rollout(
                    task, args.variant, args.episodes, eval_seed(args.variant, TASKS.index(task)),
                    retrieval.conditioning_for_rows(rows, settings),
                )  # fmt: skip
                cells.append({
                    "tier": tier, "task": task, "prompt": i, "success": float(np.mean(result["successes"])),
                    "translation_precision": float(outcomes[task][rows.numpy()].mean()), "k": len(rows),
                    "library_base_rate": float(outcomes[task].mean()), "episodes": args.episodes,
                })  # fmt: skip
                if args.all_tests:  # {task test: share of this prompt's episodes that pass it}
                    endings = ENDINGS[first_ending:]
                    cells[-1]["task_success"] = {
                        t: float(np.mean([e[t] for e in endings])) for t in args.tasks
                    }
    summary = {}
    for tier in args.tiers:
        per_task = {
            t: {
                key: float(np.mean([c[key] for c in cells if c["tier"] == tier and c["task"] == t]))
                for key in ("success", "translation_precision", "library_base_rate")
            }
            for t in args.tasks
        }
        summary[tier] = per_task
        print(f"{tier}: " + "  ".join(
            f"{t} {v['success']:.1%} (precision {v['translation_precision']:.2f}, base {v['library_base_rate']:.2f})"
            for t, v in per_task.items()
        ) + f"  avg {np.mean([v['success'] for v in per_task.values()]):.1%}")  # fmt: skip
    if args.all_tests:
        for tier in args.tiers:
            print(f"{tier}, prompted task (rows) x task done (columns), % of episodes:")
            for task in args.tasks:
                at = [c["task_success"] for c in cells if c["tier"] == tier and c["task"] == task]
                print(
                    f"  {task:<18} "
                    + "  ".join(f"{t} {100 * np.mean([a[t] for a in at]):5.1f}" for t in args.tasks)
                )
    result = {"checkpoint": str(args.checkpoint), "library": str(args.dataset), "variant": args.variant,
              "value_guidance": settings.get("value_guidance"), "value_aggregate": settings.get("value_aggregate"),
              "value_median_dims": settings.get("value_median_dims"),
              "hold_after_plan": policy.config.hold_after_plan, "cells": cells, "summary": summary}  # fmt: skip
    if args.base_rate:
        behaviour = load_episode_outcomes(args.dataset)["behaviour"]
        n = args.episodes * args.prompts_per_task
        result["base_rate"] = {"behaviour": behaviour, "episodes": n, "success": {
            t: play_base_rate(behaviour, t, args.variant, n) for t in args.tasks}}  # fmt: skip
        print(f"{behaviour} play on the same seeds ({n} episodes):", result["base_rate"]["success"])
    if args.controls:
        result["controls"] = controls(policy, outcomes, settings, args)
    if args.json:
        write_result(args.json, {**result, **provenance("scripts.prompted_success", argv)})


if __name__ == "__main__":
    main()
