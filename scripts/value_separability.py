"""How well a value representation keeps the episodes that do a task together (issue 9; evaluation-only labels).

ViP (Oracle, k) hands the policy the mean of k positives' values. Whether that mean says something the policy can
act on depends on the space it is taken in. For each representation (``episode_values.VALUE_REPRESENTATIONS``) and
each task, on the library's standardised values z_i:

    |mean|      the norm of the positives' mean value, against one value's norm (a mean of disagreeing values is short)
    self-kNN    the share of a positive's 30 nearest values (itself excluded) that are positives, against the base rate
    d'          (mean over positives - mean over the rest) / std of z_i projected on the positives' mean direction
    cos(a, b)   the cosine between two tasks' positive means (tasks the policy must tell apart)

The labels are read from ``meta/vip_episode_outcomes.json`` and used for nothing but these numbers.

    PYTHONPATH=. python -m scripts.value_separability outputs/ensemble/play3000_s0v4 --grids 8,8,2 4,4,2
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lerobot_vip.episode_values import (
    episode_frames_from_dataset_root,
    occupancy_values,
    standardise,
    trajectory_values,
)

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")


def separability(values: torch.Tensor, positives: dict[str, np.ndarray], neighbours: int = 30) -> dict:
    """The numbers above for (N, V) raw values and task -> (N,) bool."""
    z = standardise(values)[0].double()  # (N, V)
    distances = torch.cdist(z, z)  # (N, N)
    distances.fill_diagonal_(float("inf"))
    nearest = torch.topk(distances, neighbours, largest=False).indices.numpy()  # (N, neighbours)
    out = {"value_norm": float(z.norm(dim=1).mean()), "tasks": {}}
    means = {}
    for task, is_positive in positives.items():
        mean = z[torch.from_numpy(is_positive)].mean(0)
        means[task] = mean
        projection = (z @ (mean / mean.norm())).numpy()
        out["tasks"][task] = {
            "positives": int(is_positive.sum()),
            "base_rate": float(is_positive.mean()),
            "mean_norm": float(mean.norm()),
            "self_knn_precision": float(is_positive[nearest[is_positive]].mean()),
            "d_prime": float(
                (projection[is_positive].mean() - projection[~is_positive].mean()) / projection.std()
            ),
        }
    names = list(means)
    out["cosines"] = {
        f"{a}|{b}": float(torch.nn.functional.cosine_similarity(means[a], means[b], dim=0))
        for i, a in enumerate(names)
        for b in names[i + 1 :]
    }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("dataset", type=Path, help="a play dataset with meta/vip_episode_outcomes.json")
    parser.add_argument("--points", type=int, default=13, help="frames of the trajectory representation")
    parser.add_argument(
        "--grids", nargs="+", default=["8,8,2"], help="occupancy grids to compare, cells per axis as a,b,c"
    )
    parser.add_argument("--json", type=Path, help="write the numbers here")
    args = parser.parse_args()
    outcomes_file = args.dataset / "meta" / "vip_episode_outcomes.json"
    if not outcomes_file.is_file():
        raise SystemExit(
            f"{outcomes_file} is missing: build the play dataset with dataset_builders.build_play_dataset."
        )
    episodes = json.loads(outcomes_file.read_text())["episodes"]
    positives = {t: np.array([bool(e["success"][t]) for e in episodes]) for t in TASKS}
    _, frames = episode_frames_from_dataset_root(args.dataset)  # read once for every space
    spaces = {"trajectory": trajectory_values(frames, args.points)}
    for grid in args.grids:
        cells = tuple(int(c) for c in grid.split(","))
        spaces[f"occupancy {grid}"] = occupancy_values(frames, cells, "observation.state")
    report = {"dataset": str(args.dataset), "spaces": {}}
    for name, values in spaces.items():
        result = separability(values, positives)
        report["spaces"][name] = result
        print(f"{name} ({values.shape[1]} numbers; one value's norm {result['value_norm']:.1f})")
        for task, row in result["tasks"].items():
            print(
                f"  {task:18s} |mean| {row['mean_norm']:5.2f}  self-kNN {row['self_knn_precision']:.3f} "
                f"(base {row['base_rate']:.3f})  d' {row['d_prime']:.2f}"
            )
        print("  " + "  ".join(f"cos({k.replace('|', ', ')}) {v:+.2f}" for k, v in result["cosines"].items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
