"""Does the policy follow the plan it is handed? (issue 9, research probe)

For a checkpoint trained on a library of segment windows (``dataset_builders.build_segment_windows``, the value
``observation.segment_state``: the window's 2L frames, the reach with the segment's first state held, then the
segment), rolls ``--task`` out through the policy ceiling's own rollout under

- ``oracle_1``: one window that did the task, its own plan, as in training;
- ``oracle_k``: k such windows and the checkpoint's aggregate of their plans (``--value-aggregate`` overrides it),

and compares where the hand went with where the plan put it: the hand minus the plan (x, y, z, cm) at the reach's
end (step L), halfway through the segment and at its last frame (2L - 1), averaged over the episodes, beside the
success rate and the plan's own start and end. A policy that follows its plan has errors near 0 under both; one
that follows single plans only has them under ``oracle_1`` alone.

The plan compared with is the aggregate of the k windows' raw frames (x, y, z) by the same rule the preprocessor
applies to their standardised values (mean, median, trimmed mean: each commutes with the per-number standardisation,
so it is the plan the policy was handed, un-standardised); with ``--value-runup d`` the checkpoint's run-up
(``--policy.value_runup``) is applied to both, the policy's plan and the one compared with
(``episode_values.run_up_plan`` on x, y).

    PYTHONPATH=. python -m scripts.plan_tracking_probe --checkpoint CKPT/pretrained_model \
        --dataset outputs/segments/win1000p_v4 --variant 4 --task push_cup_forward --k 60 --episodes 30 \
        --hold-after-plan --json outputs/plan_tracking.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from eval.policy_ceiling import EVAL_SEED, condition_rows, library_outcomes
from eval.provenance import provenance, write_result
from eval.rollouts import SavedPolicy
from lerobot_vip.envs.tabletop import tabletop_env
from lerobot_vip.episode_values import RUN_UP_PROGRESS

PROBED_AGGREGATES = ("mean", "median", "trimmed_mean")  # the ones that commute with the value standardisation


def window_frames(windows: Path) -> dict[int, np.ndarray]:
    """window index -> (2L, 3) the hand's x, y, z of its ``observation.segment_state`` (the plan it conditions on)."""
    from scripts.positive_plan_spread import window_states

    return {e: frames[:, :3].astype(np.float64) for e, frames in window_states(windows).items()}


def aggregate_plan(plans: np.ndarray, how: str, median_dims: tuple[int, ...] | None) -> np.ndarray:
    """(k, 2L, 3) plans -> (2L, 3) by ``how`` through ``episode_values.aggregate_values`` itself, on the raw
    numbers (x, y, z per frame; the median for the dimensions ``median_dims`` among them, the mean for the others)."""
    from lerobot_vip.episode_values import aggregate_values

    if how not in PROBED_AGGREGATES:
        raise ValueError(
            f"plan_tracking_probe compares plans aggregated by one of {PROBED_AGGREGATES}, not {how!r}."
        )
    k, frames, numbers = plans.shape
    dims = None if median_dims is None else tuple(d for d in median_dims if d < numbers)
    value = aggregate_values(torch.as_tensor(plans.reshape(k, -1)), torch.empty(k, 0), torch.arange(k), how,
                             median_dims=dims, frame_dim=numbers)  # fmt: skip
    return value.numpy().reshape(frames, numbers)


def tracking_errors(hand: np.ndarray, plans: np.ndarray, steps: dict[str, int]) -> dict[str, list[float]]:
    """Mean hand minus plan (cm) at each named step. hand: (E, T + 1, 3) the hand after each step (index 0: the
    reset); plans: (E, 2L, 3), frame t the state the plan holds before step t + 1."""
    return {name: (100 * (hand[:, t] - plans[:, t]).mean(0)).round(2).tolist() for name, t in steps.items()}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--dataset", type=Path, required=True, help="the segment-window library it was trained on")
    p.add_argument("--variant", type=int, default=1)
    p.add_argument("--task", default="push_cup_forward")
    p.add_argument("--k", type=int, default=None, help="oracle_k's k (default: the checkpoint's)")
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--value-aggregate", choices=PROBED_AGGREGATES, default=None)
    p.add_argument("--hold-after-plan", action=argparse.BooleanOptionalAction, default=None)
    p.add_argument("--value-runup", type=float, default=None, help="override ViPConfig.value_runup (metres)")
    p.add_argument(
        "--value-runup-progress", choices=RUN_UP_PROGRESS, default=None,
        help="override ViPConfig.value_runup_progress",
    )  # fmt: skip
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)

    frames = window_frames(args.dataset)
    overrides = {"value_aggregate": args.value_aggregate, "hold_after_plan": args.hold_after_plan,
                 "value_runup": args.value_runup, "value_runup_progress": args.value_runup_progress}  # fmt: skip
    saved = SavedPolicy(args.checkpoint, {n: v for n, v in overrides.items() if v is not None})
    retrieval, config = saved.retrieval, saved.config
    if retrieval is None or config.value_key != "observation.segment_state":
        raise SystemExit(f"'{args.checkpoint}' is not a ViP checkpoint trained on segment windows "
                         "(--policy.value_key=observation.segment_state): the probe compares the hand with such plans.")  # fmt: skip
    if config.value_aggregate not in PROBED_AGGREGATES:
        raise SystemExit(f"'{args.checkpoint}' aggregates its plans by {config.value_aggregate!r}; the probe compares "
                         f"the hand with plans aggregated by one of {PROBED_AGGREGATES}: pass --value-aggregate.")  # fmt: skip
    from eval.policy_ceiling import ensure_runup_statistics
    from lerobot_vip.embedding_library import KnnK
    from lerobot_vip.episode_values import run_up_plan

    ensure_runup_statistics(retrieval.library, config, args.dataset)

    episodes = [int(e) for e in retrieval.library.episode_index]
    positives = library_outcomes(args.dataset, retrieval.library.episode_index)[args.task]
    k = args.k or KnnK.parse(config.knn_k).resolve(len(episodes))
    length = next(iter(frames.values())).shape[0] // 2  # L: the reach's frames, then the segment's
    steps = {"reach end": length, "segment middle": length + length // 2, "segment end": 2 * length - 1}

    paths: list[np.ndarray] = []
    successes: list[bool] = []
    original = tabletop_env.TableTopEnv.step

    def step(self, action):  # record the hand after each step of every episode
        if self._step_count == 0:
            self._probe_hand = [self.ee_pos()]
        out = original(self, action)
        self._probe_hand.append(self.ee_pos())
        if out[2] or out[3]:
            paths.append(np.asarray(self._probe_hand))
            successes.append(bool(out[4]["task_success"][args.task]))
        return out

    tabletop_env.TableTopEnv.step = step
    result = {"task": args.task, "variant": args.variant, "k": k, "value_aggregate": config.value_aggregate,
              "value_runup": config.value_runup, "value_runup_progress": config.value_runup_progress,
              "hold_after_plan": config.hold_after_plan, "episodes": args.episodes, "steps": steps, "conditions": {}}  # fmt: skip
    try:
        for condition, count in (("oracle_1", 1), ("oracle_k", k)):
            paths.clear()
            successes.clear()
            draws = condition_rows(
                condition, args.task, positives, count, args.episodes, np.random.default_rng(0)
            )
            plans = []
            for i, rows in enumerate(draws):
                saved.rollout(
                    args.task,
                    args.variant,
                    1,
                    EVAL_SEED + i,
                    retrieval.conditioning_for_rows(torch.as_tensor(rows)),
                )
                chosen = np.stack([frames[episodes[r]] for r in rows])  # (count, 2L, 3)
                plan = aggregate_plan(chosen, config.value_aggregate, tuple(config.value_median_dims))
                if config.value_runup:
                    plan = run_up_plan(
                        torch.as_tensor(plan),
                        config.value_runup,
                        tuple(config.value_runup_dims),
                        config.value_runup_progress,
                    ).numpy()
                plans.append(plan)
            # an episode that ended before the plan did keeps its last position (the hand no longer moves)
            hand = np.stack(
                [np.concatenate([path, path[-1:].repeat(2 * length, 0)])[: 2 * length] for path in paths]
            )
            plan = np.stack(plans)
            row = {"success": float(np.mean(successes)), "hand_minus_plan_cm": tracking_errors(hand, plan, steps),
                   "plan_start": plan[:, length].mean(0).round(3).tolist(), "plan_end": plan[:, -1].mean(0).round(3).tolist(),
                   # the mean paths (2L, 3) over the episodes, for scripts/plan_tracking_picture.py
                   "hand_path_mean": hand.mean(0).round(4).tolist(), "plan_path_mean": plan.mean(0).round(4).tolist()}  # fmt: skip
            result["conditions"][condition] = row
            print(f"{condition} ({config.value_aggregate} of {count}): success {100 * row['success']:.0f}% of "
                  f"{args.episodes}; hand - plan (cm) " + "; ".join(f"{n} {e}" for n, e in row["hand_minus_plan_cm"].items())
                  + f"; plan from {row['plan_start']} to {row['plan_end']}")  # fmt: skip
    finally:
        tabletop_env.TableTopEnv.step = original
        saved.close()
    if args.json:
        write_result(args.json, {**result, **provenance("scripts.plan_tracking_probe")})


if __name__ == "__main__":
    main()
