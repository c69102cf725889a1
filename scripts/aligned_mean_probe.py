"""Research probe (issue 9, docs/policy_ceiling.md "The aligned mean"): the k retrieved plans averaged after
aligning them in time (DTW barycenter averaging, DBA) instead of point by point.

Why: a key/value value v^r is the hand's trajectory at ``value_points`` evenly spaced frames (13 over 60 steps).
Play is three 20-step segments and the same push happens in the second segment in some positives and in the third
in others (docs/policy_ceiling.md, "Where the cup fails"), so the point-by-point mean of k plans blurs the two into
a plan that stops short of the object. DBA (Petitjean et al. 2011) keeps the barycenter's length and time base,
and each of its points becomes the mean of the plan points DTW aligns with it:

    b_0 = the medoid of the v_i;  b_{t+1}[p] = mean {v_i[q] : (p, q) on the DTW path of v_i against b_t}

on the raw trajectories (metres; the DTW cost on xyz; warps of at most BAND points; each point clipped to the
range of the k plans at that point), then standardised as the library's values are. Label-free
and inference only: the same checkpoint, rows and seeds as the ``mean`` aggregate.

It patches ``episode_values.aggregate_values`` ("mean" becomes the aligned mean) in this process and runs
``eval.policy_ceiling`` with the rest of the arguments:

    PYTHONPATH=. python -m scripts.aligned_mean_probe --checkpoint CKPT --dataset LIB --episodes 50 --draws 50 \
        --conditions oracle_k random --no-sweep --k 90 --json out.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

import lerobot_vip.episode_values as ev

ITERATIONS = 10
BAND = 4  # points (one 20-step play segment is ~4 of the 13): a push may shift by a segment, not more


def dtw_path(a: np.ndarray, b: np.ndarray, band: int | None = None) -> list[tuple[int, int]]:
    """The DTW alignment of a (P, C) against b (Q, C), Euclidean cost: [(i, j)] from (0, 0) to (P-1, Q-1);
    ``band``: only |i - j| <= band (a Sakoe-Chiba band)."""
    cost = np.linalg.norm(a[:, None] - b[None], axis=-1)  # (P, Q)
    if band is not None:
        i, j = np.indices(cost.shape)
        cost[np.abs(i - j) > band] = np.inf
    acc = np.full((len(a) + 1, len(b) + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            acc[i, j] = cost[i - 1, j - 1] + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    i, j, path = len(a), len(b), []
    while i > 0 and j > 0:
        path.append((i - 1, j - 1))
        step = int(np.argmin([acc[i - 1, j - 1], acc[i - 1, j], acc[i, j - 1]]))
        i, j = (i - 1, j - 1) if step == 0 else (i - 1, j) if step == 1 else (i, j - 1)
    return path[::-1]


def dba(
    plans: np.ndarray, iterations: int = ITERATIONS, cost_dims: int = 3, band: int | None = BAND
) -> np.ndarray:
    """DTW barycenter of plans (k, P, S) -> (P, S); the alignment cost on the first ``cost_dims`` channels. It
    starts from the medoid plan (least summed L2 distance to the others): started from the point-by-point mean, a
    blur equidistant from both timings, DTW has no side to pull it to."""
    flat = plans.reshape(len(plans), -1)
    barycenter = plans[int(np.argmin(np.linalg.norm(flat[:, None] - flat[None], axis=-1).sum(1)))].copy()
    for _ in range(iterations):
        sums, counts = np.zeros_like(barycenter), np.zeros(len(barycenter))
        for plan in plans:
            for p, q in dtw_path(barycenter[:, :cost_dims], plan[:, :cost_dims], band):
                sums[p] += plan[q]
                counts[p] += 1
        barycenter = sums / counts[:, None]
    # within what the k plans do at each point: the reset pose (the first point, the same in every episode, a
    # near-zero std in the library's standardisation) must not move
    return np.clip(barycenter, plans.min(0), plans.max(0))


def main(argv: list[str]) -> None:
    from eval.policy_ceiling import main as policy_ceiling

    checkpoint = Path(argv[argv.index("--checkpoint") + 1])
    dataset = Path(argv[argv.index("--dataset") + 1])
    config = json.loads((checkpoint / "config.json").read_text())
    points, key = config["value_points"], config.get("value_key", "observation.state")
    _, raw = ev.episode_trajectories_from_dataset_root(dataset, points, key)
    standardised, mean, std = ev.standardise(raw)
    channels = raw.shape[1] // points
    original = ev.aggregate_values

    def aligned(values, keys, rows, how):
        if how != "mean":
            return original(values, keys, rows, how)
        if values.shape != standardised.shape or not torch.allclose(values.float(), standardised, atol=1e-4):
            raise ValueError(f"the library's values are not {dataset}'s standardised trajectories")
        plans = raw.index_select(0, torch.as_tensor(rows)).numpy().reshape(len(rows), points, channels)
        barycenter = torch.from_numpy(dba(plans).reshape(-1).astype(np.float32))
        return ((barycenter - mean) / std).to(values.dtype)

    ev.aggregate_values = aligned
    policy_ceiling(argv)


if __name__ == "__main__":
    main(sys.argv[1:])
