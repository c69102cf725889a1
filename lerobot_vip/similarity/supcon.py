"""The Supervised Contrastive loss of the paper's eq. 2 (Khosla et al., 2020), used to train f^p_theta.

For a multiview batch of 2N embeddings e_l = f_theta(x~^h_l) with labels y~_l:

    L = sum_{i in I} -1/|P(i)| sum_{p in P(i)} log( exp(<e_i, e_p>/tau) / sum_{a in A(i)} exp(<e_i, e_a>/tau) )

with <.,.> the cosine similarity, I = all 2N indices, A(i) = I \\ {i}, P(i) = {p in A(i): y~_p = y~_i}.

Anchors with an empty P(i) -- a class with a single sample in the batch, possible when the batch is not a
multiview batch -- have no positive: their term is undefined, so they are excluded, and the loss averages
over the anchors that have positives, as the reference code does (Khosla et al.'s ``SupConLoss`` divides
by ``mask.sum(1)`` and such anchors are dropped from the mean in its maintained version). With
``reduction="sum"`` the kept terms are summed, eq. 2 exactly. A batch where no anchor has a positive gives
a loss of 0 (with a gradient of zeros), not NaN.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def supcon_loss(
    embeddings: torch.Tensor, labels: torch.Tensor, temperature: float = 0.1, reduction: str = "mean"
) -> torch.Tensor:
    """Eq. 2 on embeddings (M, D) (normalised here, so any scale works) with labels (M,); tau = temperature.

    For the paper's multiview batch pass M = 2N embeddings, the two views of each clip carrying its label
    (or embeddings of shape (N, V, D) with labels (N,): the V views are flattened).
    """
    if temperature <= 0:
        raise ValueError(f"supcon_loss: temperature (tau) must be > 0, got {temperature}.")
    if reduction not in ("mean", "sum"):
        raise ValueError(f"supcon_loss: reduction must be 'mean' or 'sum', got {reduction!r}.")
    if embeddings.ndim == 3:  # (N, V, D) multiview -> (N*V, D)
        n, v, _ = embeddings.shape
        embeddings = embeddings.reshape(n * v, -1)
        labels = labels.repeat_interleave(v)
    if embeddings.ndim != 2 or labels.shape != embeddings.shape[:1]:
        raise ValueError(
            f"supcon_loss: expected embeddings (M, D) and labels (M,), got {tuple(embeddings.shape)}, {tuple(labels.shape)}."
        )
    z = F.normalize(embeddings, dim=-1)
    logits = z @ z.T / temperature  # (M, M): <e_i, e_a> / tau
    m = len(z)
    not_self = ~torch.eye(m, dtype=torch.bool, device=z.device)  # A(i)
    positive = (labels[:, None] == labels[None, :]) & not_self  # P(i)
    # log( exp(s_ip) / sum_{a in A(i)} exp(s_ia) ), with the diagonal removed from the denominator
    logits = logits.masked_fill(~not_self, float("-inf"))
    log_prob = logits - torch.logsumexp(logits, dim=1, keepdim=True)  # (M, M)
    num_pos = positive.sum(1)  # |P(i)|
    has_pos = num_pos > 0
    per_anchor = -(log_prob.masked_fill(~positive, 0.0).sum(1)[has_pos]) / num_pos[has_pos]  # (M',)
    if per_anchor.numel() == 0:
        return embeddings.sum() * 0.0
    return per_anchor.mean() if reduction == "mean" else per_anchor.sum()
