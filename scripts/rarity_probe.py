"""Are a task's positives rarer than the rest of play in a label-free space? (issue 9, research probe)

A label-free reweighting of training samples (rare plans weighted up) could only help the cup if the cup's positives
were rare in the space the weights are computed in. For a play library, each episode's rarity is its distance to its
k-th nearest library neighbour, r_k, divided by the library's median r_k (1 = typical, > 1 = rarer than most), in
three spaces:

    plan:   v^r, the key/value design's value (``points`` frames of ``observation.state``), standardised as g_psi
            sees it (``lerobot_vip.episode_values``);
    key:    e^r = f_theta(x^r), the library's retrieval keys (``observation.video_embedding``), unit-normalised;
    scene:  what the episode did to the objects, last frame minus first of ``observation.environment_state``
            (privileged, a reference only: no real robot has it), standardised.

Prints, per space, the mean rarity of each task's positives (evaluation-only outcomes) beside the library's.

    PYTHONPATH=. python -m scripts.rarity_probe outputs/ensemble/play3000_s0v4 [--k 30] [--points 13]
"""

from __future__ import annotations

import argparse

import torch

from eval.policy_ceiling import library_outcomes
from lerobot_vip.embedding_library import EmbeddingLibrary
from lerobot_vip.episode_values import (
    episode_trajectories_from_dataset_root,
    scene_changes_from_dataset_root,
    standardise,
)


def rarity(points: torch.Tensor, k: int) -> torch.Tensor:
    """(N, D) -> (N,): each row's distance to its k-th nearest other row, over the median of those distances."""
    distances = torch.cdist(points, points)
    distances.fill_diagonal_(float("inf"))
    r_k = distances.topk(k, largest=False).values[:, -1]
    return r_k / r_k.median()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset")
    parser.add_argument("--k", type=int, default=30)
    parser.add_argument("--points", type=int, default=13)
    args = parser.parse_args()
    library = EmbeddingLibrary.from_dataset_root(args.dataset, "observation.video_embedding")
    episodes = library.episode_index
    plan_episodes, plans = episode_trajectories_from_dataset_root(args.dataset, args.points)
    scene_episodes, scene = scene_changes_from_dataset_root(args.dataset)
    if not (torch.equal(plan_episodes, episodes) and torch.equal(scene_episodes, episodes)):
        raise ValueError(
            f"'{args.dataset}': the embeddings and the frames list their episodes in different orders."
        )
    spaces = {
        "plan": standardise(plans)[0],
        "key": torch.nn.functional.normalize(library.embeddings.float(), dim=1),
        "scene (privileged)": standardise(scene)[0],
    }
    outcomes = library_outcomes(args.dataset, episodes)
    print(f"{args.dataset}: {len(episodes)} episodes; rarity = r_{args.k} / median r_{args.k} (1 = typical)")
    for name, points in spaces.items():
        r = rarity(points, args.k)
        per_task = ", ".join(
            f"{task} {float(r[torch.as_tensor(positive)].mean()):.2f} ({int(positive.sum())})"
            for task, positive in outcomes.items()
            if positive.any()
        )
        print(f"  {name}: library {float(r.mean()):.2f}; positives: {per_task}")


if __name__ == "__main__":
    main()
