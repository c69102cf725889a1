"""How often a play episode that did a task does it again when replayed under another reset (issue 9).

    python -m eval.replay_ceiling --dataset outputs/ceiling/play1000 --episodes 40 --json out.json

A policy conditioned on one retrieved episode can at best redo that episode. TableTop resets jitter the start
pose (+-2 cm), the mug (+-1.5 cm), the drawer and the faucet, so an episode that grazed the mug may miss it
the next time. For each task this replays up to ``--episodes`` library episodes that did it, each under the
evaluation seed ``--seed + i`` (the seeds ``eval.policy_ceiling`` uses), two ways:

- ``open_loop``: the recorded actions, step by step;
- ``keypoints``: DVD's closed-loop play behaviour re-aimed at the episode's own keypoints (where each
  20-step segment ended, read from ``observation.state``) and gripper commands, so the start jitter does not
  carry through the whole episode.

Success is the simulator's test, as in every other table. The rates bound ViP (Oracle, 1) for any policy that
reproduces the episode it is handed; beating them takes a policy that reacts to the objects.

Two more modes (``--modes``) ask what the key/value design's value is worth by itself, with no policy:

- ``plan``: one positive's v^r (its ``observation.state`` resampled to ``--value-points`` frames, the
  checkpoint's ``value_points``) tracked in closed loop: the end-effector target is driven along the
  time-interpolated plan, the gripper set to the plan's sign;
- ``mean_plan``: the same with the mean of ``--k`` positives' plans (ViP (Oracle, k)'s aggregate: what the
  policy is handed at precision 1), drawn per evaluation episode.

If ``mean_plan`` succeeds far more often than the policy's ViP (Oracle, k), the policy's following is short;
if not, the aggregate plan itself is.

- ``aggregate_plan``: the same with the checkpoint-side aggregate of k positives' plans, ``--value-aggregate``
  (``episode_values.aggregate_values`` on the library's standardised plans, the median for x, y, z) and, with
  ``--value-runup d``, its start moved d back along its direction (``episode_values.run_up_plan``): what a policy
  that follows its plan faithfully does with what ``--policy.value_aggregate`` / ``--policy.value_runup`` hand
  it. ``--value-key observation.segment_state`` reads a segment-window library's plans (docs/policy_ceiling.md,
  "A run-up before the plan").

A plan shorter than the env's episode (a window's 40 frames against 60) is held at its end for the rest, as
``--policy.hold_after_plan`` does, so the test is read on the episode's last step as in every evaluation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from eval.policy_ceiling import EVAL_SEED, PAPER_TASKS
from eval.provenance import provenance, write_result
from lerobot_vip.episode_values import RUN_UP_PROGRESS

MODES = ("open_loop", "keypoints", "plan", "mean_plan", "aggregate_plan")
# aggregate_plan: aggregates of the standardised plans alone (medoid reads the keys, code_mean encodes each plan)
PLAN_AGGREGATES = ("mean", "median", "mode", "trimmed_mean", "geometric_median")


def load_episode_columns(dataset: Path, columns: list[str]) -> dict[int, dict[str, np.ndarray]]:
    """episode_index -> {column: (T, ...) in frame order} from a LeRobotDataset's parquet files."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted(Path(dataset).glob("data/*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"No data parquet files under '{dataset}/data': not a LeRobotDataset root.")
    table = pa.concat_tables(
        [pq.read_table(f, columns=["episode_index", "frame_index", *columns]) for f in files]
    )
    episodes = table.column("episode_index").to_numpy()
    order = np.lexsort((table.column("frame_index").to_numpy(), episodes))
    data = {c: np.stack(table.column(c).to_numpy(zero_copy_only=False))[order] for c in columns}
    episodes = episodes[order]
    return {int(e): {c: data[c][episodes == e] for c in columns} for e in np.unique(episodes)}


def load_episodes(dataset: Path) -> dict[int, dict[str, np.ndarray]]:
    """episode_index -> {"actions" (T, 4), "state" (T, 4)} from a play dataset's parquet files."""
    return {
        e: {"actions": cols["action"], "state": cols["observation.state"]}
        for e, cols in load_episode_columns(dataset, ["action", "observation.state"]).items()
    }


def replay(env, episode: dict[str, np.ndarray], seed: int, mode: str, segment_length: int = 20) -> bool:
    """Replay one recorded episode under ``seed``; True if the env's task succeeded."""
    from lerobot_vip.envs.tabletop.behaviours import RandomKeypointPlay
    from lerobot_vip.envs.tabletop.tabletop_env import ACTION_SCALE

    actions, state = episode["actions"], episode["state"]
    obs, _ = env.reset(seed=seed)
    if mode == "open_loop":
        steps = iter(actions)
        policy = lambda _obs: next(steps)  # noqa: E731
    elif mode == "keypoints":
        n = len(actions) // segment_length
        ends = [state[(i + 1) * segment_length, :3] for i in range(n - 1)]
        ends.append(state[-1, :3] + actions[-1, :3] * ACTION_SCALE)  # where the last segment's target ended
        policy = RandomKeypointPlay(n_keypoints=n, segment_length=segment_length)
        policy.reset(env, np.random.default_rng(0))
        policy.keypoints = np.stack(ends)
        policy.gripper = actions[::segment_length, 3][:n]
    else:
        raise ValueError(f"mode={mode!r}: use 'open_loop' or 'keypoints'.")
    info = {}
    for _ in range(len(actions)):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
    return bool(info.get("is_success"))


def track_plan(env, plan: np.ndarray, seed: int, steps: int) -> bool:
    """Drive the end-effector along ``plan`` ((P, 4): xyz and gripper at P evenly spaced times over ``steps``).

    At step t the mocap target is sent towards the plan's position at time t + 1 (one step ahead: the hand lags
    its target), |action| <= 1 as the policy's; the gripper command is the sign of the plan's gripper there.
    After ``steps`` (a plan shorter than the env's episode) the hand is held still, the gripper as it was, to
    the episode's end, where the env reports its test.
    """
    from lerobot_vip.envs.tabletop.tabletop_env import ACTION_SCALE

    env.reset(seed=seed)
    times = np.linspace(0.0, steps, len(plan))
    info = {}
    grip = 1.0
    for t in range(max(steps, env.episode_length)):
        if t < steps:
            goal = np.array([np.interp(t + 1, times, plan[:, j]) for j in range(3)])
            grip = 1.0 if np.interp(t + 1, times, plan[:, 3]) >= 0 else -1.0
            xyz = np.clip((goal - env.target_pos) / ACTION_SCALE, -1.0, 1.0)
        else:
            xyz = np.zeros(3)
        _, _, terminated, truncated, info = env.step(np.append(xyz, grip))
        if terminated or truncated:
            break
    return bool(info.get("is_success"))


def aggregate_plan(
    chosen: np.ndarray, how: str, runup: float = 0.0, statistics: tuple | None = None, progress: str = "time"
) -> np.ndarray:
    """(k, P, S) raw plans -> (P, S): aggregated as the retrieval step does (on plans standardised by the
    library's ``statistics`` (mean, std), each (P * S,) tensors, or over the k when None: the same for the mean and
    the median, not for distance-based aggregates; the median for x, y, z; ``episode_values.aggregate_values``),
    un-standardised, then run up by ``runup`` metres (``episode_values.run_up_plan`` with ``progress``)."""
    import torch

    from lerobot_vip.episode_values import aggregate_values, run_up_plan, standardise

    k, points, size = chosen.shape
    flat = torch.as_tensor(chosen.reshape(k, -1), dtype=torch.float32)
    if statistics is None:
        values, mean, std = standardise(flat)
    else:
        mean, std = statistics
        values = (flat - mean) / std
    value = aggregate_values(values, values, torch.arange(k), how, median_dims=(0, 1, 2), frame_dim=size)
    plan = (value * std + mean).reshape(points, size)
    return (run_up_plan(plan, runup, progress=progress) if runup else plan).numpy()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset", type=Path, required=True, help="a play dataset from build_play_dataset")
    p.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    p.add_argument("--episodes", type=int, default=40, help="positives replayed per task")
    p.add_argument("--seed", type=int, default=EVAL_SEED)
    p.add_argument("--modes", nargs="+", default=["open_loop", "keypoints"], choices=MODES)
    p.add_argument("--k", type=int, default=30, help="positives averaged per episode (mean_plan)")
    p.add_argument(
        "--value-points", type=int, default=13, help="frames per plan (the checkpoint's value_points)"
    )
    p.add_argument(
        "--value-key",
        default="observation.state",
        help="the per-frame feature the plans are read from (a segment-window library: observation.segment_state)",
    )
    p.add_argument(
        "--value-aggregate",
        choices=PLAN_AGGREGATES,
        default="median",
        help="aggregate_plan: how the k combine",
    )
    p.add_argument(
        "--value-runup",
        type=float,
        default=0.0,
        help="aggregate_plan: the start moved this far back (metres)",
    )
    p.add_argument(
        "--value-runup-progress",
        choices=RUN_UP_PROGRESS,
        default="time",
        help="aggregate_plan: how far each point moves back under --value-runup (ViPConfig.value_runup_progress)",
    )
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    if args.value_runup < 0:
        sys.exit(f"--value-runup must be >= 0 (metres; 0 = off), got {args.value_runup}.")

    from dataset_builders.build_play_dataset import load_episode_outcomes
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
    from lerobot_vip.episode_values import episode_trajectories_from_dataset_root, standardise

    outcomes = load_episode_outcomes(args.dataset)
    recorded = load_episodes(args.dataset)
    all_plans, library_statistics = {}, None
    if any(mode.endswith("plan") for mode in args.modes):  # read the plans only for the modes that track them
        ids, raw = episode_trajectories_from_dataset_root(args.dataset, args.value_points, args.value_key)
        library_statistics = tuple(standardise(raw.float())[1:])  # the library's, as the retrieval step's
        all_plans = {
            int(e): raw[i].numpy().reshape(args.value_points, -1) for i, e in enumerate(ids.tolist())
        }
    cells = []
    for task in args.tasks:
        all_positives = [o["episode_index"] for o in outcomes["episodes"] if o["success"][task]]
        positives = all_positives[: args.episodes]
        if not positives:
            sys.exit(f"No episode of '{args.dataset}' does {task}: nothing to replay.")
        if {"mean_plan", "aggregate_plan"} & set(args.modes) and len(all_positives) < args.k:
            sys.exit(
                f"'{args.dataset}' has {len(all_positives)} episodes that do {task}, fewer than --k {args.k}."
            )
        plans = {e: all_plans[e] for e in all_positives if e in all_plans}  # e -> (P, S), v^r before g_psi
        env = TableTopEnv(task=task, variant=outcomes["variant"], obs_type="state")
        steps = len(recorded[positives[0]]["actions"])
        for mode in args.modes:
            rng = np.random.default_rng(args.seed)  # the same draws for every task's run of a mode
            wins = []
            for i, e in enumerate(tqdm(positives, desc=f"{task} {mode}", unit="ep", leave=False)):
                if mode == "plan":
                    wins.append(track_plan(env, plans[e], args.seed + i, steps))
                elif mode == "mean_plan":
                    drawn = rng.choice(all_positives, size=args.k, replace=False)
                    mean = np.mean([plans[d] for d in drawn], axis=0)
                    wins.append(track_plan(env, mean, args.seed + i, steps))
                elif mode == "aggregate_plan":
                    drawn = rng.choice(all_positives, size=args.k, replace=False)
                    chosen = np.stack([plans[d] for d in drawn])  # (k, P, S)
                    plan = aggregate_plan(
                        chosen,
                        args.value_aggregate,
                        args.value_runup,
                        library_statistics,
                        args.value_runup_progress,
                    )
                    wins.append(track_plan(env, plan, args.seed + i, steps))
                else:
                    wins.append(replay(env, recorded[e], args.seed + i, mode))
            rate = float(np.mean(wins))
            se = float(np.sqrt(rate * (1 - rate) / len(wins)))
            cells.append(
                {"task": task, "mode": mode, "success": rate, "binomial_se": se, "episodes": len(wins)}
                | ({"k": args.k} if mode in ("mean_plan", "aggregate_plan") else {})
                | ({"value_points": args.value_points, "value_key": args.value_key} if "plan" in mode else {})
                | (
                    {
                        "value_aggregate": args.value_aggregate,
                        "value_runup": args.value_runup,
                        "value_runup_progress": args.value_runup_progress if args.value_runup else None,
                    }
                    if mode == "aggregate_plan"
                    else {}
                )
            )
            print(
                f"{task:<18} {mode:<10} {100 * rate:5.1f}% (se {100 * se:.1f}, {len(wins)} positives replayed)"
            )
        env.close()
    if args.json:
        write_result(
            args.json,
            {
                **provenance("eval.replay_ceiling", argv),
                "dataset": str(args.dataset),
                "variant": outcomes["variant"],
                "eval_seeds": f"{args.seed}..{args.seed + args.episodes - 1}",
                "cells": cells,
            },
        )


if __name__ == "__main__":
    main()
