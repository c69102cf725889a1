"""How far apart are the tasks' ViP (Oracle, k) values? (issue 9, research probe)

For a play library, v^r of every episode (the key/value design's value: ``points`` frames of ``observation.state``,
``lerobot_vip.episode_values``), standardised over the library as g_psi sees it, then per task the mean over the
episodes that do it (evaluation-only outcomes): prints each task's positives and the norm of its mean, and for each
pair of tasks the cosine and the distance between their means (the codes the oracle hands the policy at k = all).

    PYTHONPATH=. python -m scripts.value_space_distances outputs/play3k_variants/play3000_s0v4 [--points 13]
"""

from __future__ import annotations

import argparse
from itertools import combinations

import numpy as np

from dataset_builders.build_play_dataset import load_episode_outcomes
from lerobot_vip.episode_values import episode_trajectories_from_dataset_root

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset")
    parser.add_argument("--points", type=int, default=13)
    args = parser.parse_args()
    episode_index, values = episode_trajectories_from_dataset_root(args.dataset, args.points)
    values = values.numpy()  # (N, points * state dim)
    outcomes = {
        int(o["episode_index"]): o["success"] for o in load_episode_outcomes(args.dataset)["episodes"]
    }
    standardised = (values - values.mean(0)) / (values.std(0) + 1e-6)
    means = {}
    for task in TASKS:
        positive = np.array([outcomes[int(e)][task] for e in episode_index])
        means[task] = standardised[positive].mean(0)
        print(
            f"{task}: {positive.sum()} positives, norm of the standardised mean {np.linalg.norm(means[task]):.2f}"
        )
    for a, b in combinations(TASKS, 2):
        cosine = means[a] @ means[b] / np.linalg.norm(means[a]) / np.linalg.norm(means[b])
        print(f"{a} - {b}: cosine {cosine:+.2f}, distance {np.linalg.norm(means[a] - means[b]):.2f}")


if __name__ == "__main__":
    main()
