"""Is a play *segment* a more coherent plan than a play episode? A no-policy probe (issue 9).

    PYTHONPATH=. python -m scripts.segment_plan_probe --dataset outputs/bench_size/play1000_s0v4 \
        --k 30 --episodes 50 --json docs/results/segment_plan_probe_v4.json

A play episode is three straight 20-step segments; a human prompt shows one task. ViP (Oracle, k) hands the
policy the mean of k positive *episodes'* plans, and the push that does the task sits in a different segment
of each, so the mean plan blurs it (`eval.replay_ceiling --modes mean_plan`: 12 / 6 / 0% tracked literally).
This probe asks whether the mean of k positive *segments* (each 20-step segment that did the task, judged
from its own first state) is a plan that does the task when tracked literally, with no policy:

- ``episode_mean``: the mean of k positive episodes' plans (``--value-points`` frames over 60 steps) tracked
  over the episode, as ``eval.replay_ceiling --modes mean_plan`` (the reference);
- ``segment_mean``: the mean of k positive segments' plans (``--segment-points`` frames over the 20 steps
  and the frame after them), reached in a straight line from the reset over ``--reach`` steps, then tracked
  over 20 steps, then held;
- ``segment_one``: one positive segment's plan, the same way (what ViP (Oracle, 1) could replay).

Segment labels are evaluation-only and read from the dataset's own ``observation.environment_state``; the
success of a rollout is the simulator's test, as everywhere. Evaluation seeds ``--seed + i``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from dataset_builders.build_segment_windows import segment_outcomes
from eval.policy_ceiling import EVAL_SEED, PAPER_TASKS
from eval.provenance import provenance, write_result
from eval.replay_ceiling import load_episode_columns, track_plan

MODES = ("episode_mean", "segment_mean", "segment_one")


def segment_plans(state: np.ndarray, segment_length: int, points: int) -> list[np.ndarray]:
    """(points, 4) plan per segment: ``observation.state`` over the segment and the frame after it."""
    from lerobot_vip.episode_values import resample_trajectory

    return [
        resample_trajectory(state[s : s + segment_length + 1], points)
        for s in range(0, len(state) - 1, segment_length)
    ]


def reach_then_track(plan: np.ndarray, reach: int, segment_length: int, steps: int) -> np.ndarray:
    """(Q, 4) plan over ``steps``: the segment's first point held from ``reach`` on, then the segment.

    ``track_plan`` interpolates evenly over its steps, so the plan is rebuilt on a one-step grid: the hand
    is driven from wherever the reset left it towards plan[0] over the first ``reach`` steps (the tracker's
    one-step-ahead goal is plan[0] throughout), follows the segment over the next ``segment_length``, and
    holds the segment's end for the rest.
    """
    seg_times = np.linspace(0.0, segment_length, len(plan))
    grid = np.arange(steps + 1, dtype=float)
    local = np.clip(grid - reach, 0.0, segment_length)
    return np.stack([np.interp(local, seg_times, plan[:, j]) for j in range(plan.shape[1])], axis=1)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset", type=Path, required=True, help="a play dataset from build_play_dataset")
    p.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    p.add_argument("--episodes", type=int, default=50, help="evaluation episodes per task and mode")
    p.add_argument("--k", type=int, default=30, help="positives averaged (episode_mean, segment_mean)")
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--value-points", type=int, default=13, help="frames per episode plan")
    p.add_argument("--segment-points", type=int, default=7, help="frames per segment plan")
    p.add_argument("--segment-length", type=int, default=20)
    p.add_argument("--reach", type=int, default=20, help="steps given to reach a segment's first point")
    p.add_argument("--seed", type=int, default=EVAL_SEED)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)

    from dataset_builders.build_play_dataset import load_episode_outcomes
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
    from lerobot_vip.episode_values import resample_trajectory

    outcomes = load_episode_outcomes(args.dataset)
    recorded = load_episode_columns(args.dataset, ["observation.state", "observation.environment_state"])
    steps = len(next(iter(recorded.values()))["observation.state"])
    cells = []
    for task in args.tasks:
        pos_episodes = [o["episode_index"] for o in outcomes["episodes"] if o["success"][task]]
        pos_segments = []  # (episode, segment index, plan (segment_points, 4))
        for e, cols in recorded.items():
            per_segment = segment_outcomes(cols["observation.environment_state"], args.segment_length)
            done = [o[task] for o in per_segment]
            plans = segment_plans(cols["observation.state"], args.segment_length, args.segment_points)
            pos_segments += [(e, s, plans[s]) for s in range(len(done)) if done[s]]
        by_segment = np.bincount([s for _, s, _ in pos_segments], minlength=steps // args.segment_length)
        print(
            f"{task}: {len(pos_episodes)} positive episodes, {len(pos_segments)} positive segments "
            f"(by segment index: {by_segment.tolist()})"
        )
        if min(len(pos_episodes), len(pos_segments)) < args.k:
            sys.exit(f"'{args.dataset}' has fewer than --k {args.k} positives for {task}: lower --k.")
        episode_plans = {
            e: resample_trajectory(recorded[e]["observation.state"], args.value_points) for e in pos_episodes
        }
        env = TableTopEnv(task=task, variant=outcomes["variant"], obs_type="state")
        for mode in args.modes:
            rng = np.random.default_rng(args.seed)  # the same draws for every task's run of a mode
            wins = []
            for i in tqdm(range(args.episodes), desc=f"{task} {mode}", unit="ep", leave=False):
                if mode == "episode_mean":
                    drawn = rng.choice(pos_episodes, size=args.k, replace=False)
                    plan = np.mean([episode_plans[d] for d in drawn], axis=0)
                else:
                    size = args.k if mode == "segment_mean" else 1
                    drawn = rng.choice(len(pos_segments), size=size, replace=False)
                    segment = np.mean([pos_segments[d][2] for d in drawn], axis=0)
                    plan = reach_then_track(segment, args.reach, args.segment_length, steps)
                wins.append(track_plan(env, plan, args.seed + i, steps))
            rate = float(np.mean(wins))
            se = float(np.sqrt(rate * (1 - rate) / len(wins)))
            cells.append(
                {"task": task, "mode": mode, "success": rate, "binomial_se": se, "episodes": len(wins)}
                | {"positive_episodes": len(pos_episodes), "positive_segments": len(pos_segments)}
                | {"positive_segments_by_index": by_segment.tolist()}
                | ({"k": args.k} if mode != "segment_one" else {})
            )
            print(f"  {mode:<13} {100 * rate:5.1f}% (se {100 * se:.1f}, {len(wins)} episodes)")
        env.close()
    if args.json:
        write_result(
            args.json,
            {
                **provenance("scripts.segment_plan_probe", argv),
                "dataset": str(args.dataset),
                "variant": outcomes["variant"],
                "eval_seeds": f"{args.seed}..{args.seed + args.episodes - 1}",
                "reach": args.reach,
                "segment_points": args.segment_points,
                "value_points": args.value_points,
                "cells": cells,
            },
        )


if __name__ == "__main__":
    main()
