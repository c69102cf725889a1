"""The projection network f^p_theta: representation f^b(x) (B, R) -> embedding e (B, D) (paper III-D, eq. 2).

As in supervised contrastive learning (Khosla et al., 2020): a two-layer MLP whose output is L2-normalised,
so the inner product of two embeddings is their cosine similarity <.,.> of eq. 2. ViP trains only this
network, on top of a frozen pretrained backbone.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class ProjectionHead(nn.Module):
    """f^p_theta: (B, R) -> unit-norm (B, D)."""

    def __init__(self, representation_dim: int, embedding_dim: int, hidden_dim: int = 256):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(representation_dim, hidden_dim),
            nn.ReLU(inplace=True),
            nn.Linear(hidden_dim, embedding_dim),
        )

    def forward(self, representation: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.net(representation), dim=-1)  # (B, D)
