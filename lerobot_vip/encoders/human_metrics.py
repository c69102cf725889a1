"""Human-validation metrics of an encoder: top-1 classification and k-NN retrieval accuracy (issue 5).

- top-1: the backbone's classifier on validation clips.
- k-NN retrieval, for any similarity given as a score matrix (validation x train): ``knn1_accuracy``
  (the nearest training clip has the query's class) and ``precision_at_k`` (mean fraction of the k nearest
  training clips with the query's class), beside ``chance`` (the mean share of the query's class in train).
"""

from __future__ import annotations

import numpy as np
import torch

from lerobot_vip.encoders.backbone import VideoBackbone
from lerobot_vip.encoders.human_clips import HumanClips


@torch.no_grad()
def classification_accuracy(backbone: VideoBackbone, data: HumanClips, batch_size: int = 64) -> float:
    backbone.eval()
    preds = []
    for s in range(0, len(data), batch_size):
        x = data.batch(np.arange(s, min(s + batch_size, len(data))))
        preds.append(backbone.classify(backbone(x)).argmax(1))
    return float((torch.cat(preds).numpy() == data.labels).mean())


def retrieval_metrics(
    scores: np.ndarray, query_labels: np.ndarray, key_labels: np.ndarray, k: int = 10
) -> dict[str, float]:
    """Scores (Q, K), higher = more similar -> knn1_accuracy, precision_at_k and chance."""
    k = min(k, scores.shape[1])
    top = np.argsort(-scores, axis=1, kind="stable")[:, :k]  # (Q, k)
    hits = key_labels[top] == query_labels[:, None]
    chance = np.mean([(key_labels == y).mean() for y in query_labels])
    return {
        "knn1_accuracy": float(hits[:, 0].mean()),
        f"precision_at_{k}": float(hits.mean()),
        "chance": float(chance),
    }
