"""How far apart are the plans of a task's positive windows, and where do their mean and median put the hand?
(issue 9, research probe; no policy, no rollout)

For a segment-window library (``dataset_builders.build_segment_windows``), each window's plan is its
``observation.segment_state`` over the segment (the last half of the window, after the reach): (x, y, z, gripper) per
frame. Per task (evaluation-only labels from the library's outcomes file), prints the positives' plan at its start,
middle and end under the mean and the per-number median, the spread of the start's x, and a histogram of the start's
x (where along the table the move that did the task begins), so that the aggregates can be compared with where the
object is (TableTop's scene: ``lerobot_vip/envs/tabletop/scene.py``).

    PYTHONPATH=. python -m scripts.positive_plan_spread outputs/segments/win1000p_v1 [--tasks push_cup_forward ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dataset_builders.build_play_dataset import load_episode_outcomes
from dataset_builders.build_segment_windows import SEGMENT_STATE


def segment_plans(windows: Path) -> dict[int, np.ndarray]:
    """window index -> (L, S) its segment's plan (the frames after the reach) of ``observation.segment_state``."""
    return {episode: frames[len(frames) // 2 :] for episode, frames in window_states(windows).items()}


def window_states(windows: Path) -> dict[int, np.ndarray]:
    """window index -> (2L, S) its whole ``observation.segment_state``: the reach (the segment's start held), then
    the segment. A folder that is not a segment-window library is refused with the builder named."""
    import pandas as pd

    files = sorted(windows.glob("data/*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"No data/*/*.parquet under '{windows}': pass a segment-window library.")
    import pyarrow.parquet as pq

    if SEGMENT_STATE not in pq.read_schema(files[0]).names:
        raise ValueError(
            f"'{windows}' has no '{SEGMENT_STATE}': it is not a segment-window library; build one with "
            "python -m dataset_builders.build_segment_windows --play PLAY --out WINDOWS."
        )
    table = pd.concat([pd.read_parquet(f, columns=["episode_index", SEGMENT_STATE]) for f in files])
    return {int(e): np.stack(rows.values) for e, rows in table.groupby("episode_index")[SEGMENT_STATE]}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("windows", type=Path, help="a segment-window library")
    p.add_argument("--tasks", nargs="+", default=["push_cup_forward", "turn_faucet_right", "close_drawer"])
    args = p.parse_args(argv)
    plans = segment_plans(args.windows)
    outcomes = load_episode_outcomes(args.windows)["episodes"]
    for task in args.tasks:
        positives = [int(o["episode_index"]) for o in outcomes if o["success"][task]]
        if not positives:
            print(f"{task}: no positives in '{args.windows}'")
            continue
        chosen = np.stack([plans[e] for e in positives])  # (P, L, S)
        print(f"{task}: {len(positives)} positive windows of {len(plans)}")
        for name, plan in (("mean", chosen.mean(0)), ("median", np.median(chosen, 0))):
            middle = len(plan) // 2
            print(
                f"  {name:6s} start {plan[0].round(3)}  middle {plan[middle].round(3)}  end {plan[-1].round(3)}"
            )
        start_x = chosen[:, 0, 0]
        print(f"  start x: sd {start_x.std():.3f}")
        edges = np.round(np.arange(-0.45, 0.50, 0.05), 2)
        counts, _ = np.histogram(start_x, bins=edges)
        print(
            "  start x histogram: "
            + ", ".join(
                f"[{a:+.2f}, {b:+.2f}): {c}"
                for a, b, c in zip(edges[:-1], edges[1:], counts, strict=True)
                if c
            )
        )


if __name__ == "__main__":
    main()
