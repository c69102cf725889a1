"""Handed one task's ViP (Oracle, k), which tasks does the policy do? (issue 9, research probe)

Runs a ViP checkpoint through the policy ceiling's own rollout (``eval.rollouts.SavedPolicy``) with its draw rule
(``condition_rows``, seeded 0) and evaluation seeds (one draw of k library episodes per evaluation episode), once per
conditioning: ``oracle_k`` of each of ``--tasks`` and ``random``. Every episode's end records all six success tests
of the TableTop env (``info["task_success"]``; the scene and the reset do not depend on the env's task), so the
output is a matrix: conditioning (rows) x task done (columns), % of episodes.

    PYTHONPATH=. python -m scripts.cross_task_probe --checkpoint <pretrained_model> --dataset <play> --variant 4 \
        --k 100 --episodes 30 --json outputs/cross_task.json

Why: in variant 4 two checkpoints of one recipe do the cup's oracle 16% / 88% and the faucet's 98% / 28%
(docs/policy_ceiling.md); if the two tasks hand the policy the same code, the policy handed the cup's oracle should
turn the faucet where it does not push the cup.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from eval.policy_ceiling import EVAL_SEED, condition_rows, library_outcomes
from eval.provenance import provenance, write_result
from eval.rollouts import SavedPolicy
from lerobot_vip.embedding_library import KnnK
from lerobot_vip.envs.tabletop import tabletop_env
from lerobot_vip.episode_values import check_value_guidance

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
ENDINGS: list[dict[str, bool]] = []


def _record_endings() -> None:
    """Wrap TableTopEnv.step so every finished episode leaves its six success tests in ENDINGS (once a process)."""
    original = tabletop_env.TableTopEnv.step
    if getattr(original, "records_endings", False):
        return

    def step(self, action):
        out = original(self, action)
        if out[2] or out[3]:  # terminated or truncated: the episode is over
            ENDINGS.append({name: bool(ok) for name, ok in out[4]["task_success"].items()})
        return out

    step.records_endings = True
    tabletop_env.TableTopEnv.step = step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--dataset", type=Path, required=True)
    parser.add_argument("--variant", type=int, default=1)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--k", type=int, default=None)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument(
        "--value-guidance", type=float, default=None, help="override the checkpoint's --policy.value_guidance"
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    _record_endings()
    overrides = {}
    if args.value_guidance is not None:
        check_value_guidance(args.value_guidance, "scripts.cross_task_probe --value-guidance: ViPConfig")
        overrides["value_guidance"] = args.value_guidance
    saved = SavedPolicy(args.checkpoint, overrides)
    retrieval = saved.retrieval
    if retrieval is None:
        raise SystemExit(f"'{args.checkpoint}' is a {saved.config.type} policy: pass a ViP checkpoint.")
    outcomes = library_outcomes(args.dataset, retrieval.library.episode_index)
    k = args.k or KnnK.parse(saved.config.knn_k).resolve(len(retrieval.library))
    rows = {}
    for condition, task in [*(("oracle_k", t) for t in args.tasks), ("random", args.tasks[0])]:
        name = f"oracle_k {task}" if condition == "oracle_k" else "random"
        rng = np.random.default_rng(0)  # the policy ceiling's own draws for this condition
        draws = condition_rows(condition, task, outcomes[task], k, args.episodes, rng)
        start = len(ENDINGS)
        for i, library_rows in enumerate(draws):
            conditioning = retrieval.conditioning_for_rows(torch.as_tensor(library_rows))
            saved.rollout(task, args.variant, 1, EVAL_SEED + i, conditioning)
        endings = ENDINGS[start:]
        rows[name] = {t: float(np.mean([e[t] for e in endings])) for t in endings[0]}  # all six tests
        done = "  ".join(f"{t} {100 * r:5.1f}%" for t, r in rows[name].items())
        print(f"{name:<28} ({len(endings)} episodes): {done}", flush=True)
    saved.close()
    if args.json:
        write_result(
            args.json,
            {
                **provenance("scripts.cross_task_probe"),
                "checkpoint": str(args.checkpoint),
                "variant": args.variant,
                "k": k,
                "value_guidance": saved.config.value_guidance,
                "episodes": args.episodes,
                "seeds": f"{EVAL_SEED}..{EVAL_SEED + args.episodes - 1}",
                "success_by_conditioning": rows,
            },
        )


if __name__ == "__main__":
    main()
