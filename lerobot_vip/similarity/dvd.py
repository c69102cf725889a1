"""A DVD-style similarity: a discriminator over pairs of backbone features (paper III-D, IV-C ablation).

DVD (Chen et al., 2021) learns d(x, x') = P(same task | f^b(x), f^b(x')) with a classifier on pairs of video
features. Here it is trained on pairs of *human* videos only (features from the frozen backbone, the
paper's "ViP (DVD similarity)" row without paired data); training with labelled robot demos too (Table I)
is possible by passing those features and labels, and must then be named as such.

Features are the backbone representations as a ``head="none"`` :class:`ViPVideoEncoder` embeds them
(L2-normalised f^b(x), shape (R,)). The pair classifier sees [u, v, u * v, |u - v|] and is symmetrised,
d(u, v) = (g(u, v) + g(v, u)) / 2.

Retrieval with it (what the benchmark does; the policy's prompt step uses cosine encoders only):

    features = load_video_encoder(backbone_dir)            # a head="none" encoder
    library = features.encode_batch(robot_videos)           # (N, R)
    scores = dvd.score(features.encode(prompt), library)    # (N,) = P(same task), higher = more similar
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from torch import nn

CONFIG_NAME = "dvd_config.json"
WEIGHTS_NAME = "dvd.safetensors"


class DVDSimilarity(nn.Module):
    """d(u, v) in [0, 1]: the probability that features u, v (R,) show the same task."""

    def __init__(self, feature_dim: int, hidden_dim: int = 256, dropout: float = 0.1):
        super().__init__()
        self.feature_dim = feature_dim
        self.hidden_dim = hidden_dim
        self.dropout = dropout
        self.net = nn.Sequential(
            nn.Linear(4 * feature_dim, hidden_dim),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
            nn.Linear(hidden_dim, hidden_dim),
            nn.ReLU(inplace=True),
            nn.Linear(hidden_dim, 1),
        )

    def _g(self, u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([u, v, u * v, (u - v).abs()], dim=-1)).squeeze(-1)

    def logits(self, u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """Pairs (B, R), (B, R) -> same-task logits (B,), symmetric in u and v."""
        return 0.5 * (self._g(u, v) + self._g(v, u))

    @torch.no_grad()
    def score(
        self, prompt: np.ndarray | torch.Tensor, library: np.ndarray | torch.Tensor, batch_size: int = 4096
    ) -> np.ndarray:
        """Prompt features (R,) or (P, R) vs library features (N, R) -> P(same task), (N,) or (P, N) float32."""
        was_training = self.training
        self.eval()
        q = torch.as_tensor(np.asarray(prompt), dtype=torch.float32)
        lib = torch.as_tensor(np.asarray(library), dtype=torch.float32)
        single = q.ndim == 1
        q = q[None] if single else q
        for name, x in (("prompt", q), ("library", lib)):
            if x.ndim != 2 or x.shape[1] != self.feature_dim:
                raise ValueError(
                    f"DVDSimilarity.score: {name} features must have width {self.feature_dim}, got {tuple(x.shape)}."
                )
        out = torch.empty(len(q), len(lib))
        for i, row in enumerate(q):
            for s in range(0, len(lib), batch_size):
                chunk = lib[s : s + batch_size]
                out[i, s : s + len(chunk)] = torch.sigmoid(self.logits(row.expand_as(chunk), chunk))
        self.train(was_training)
        scores = out.numpy().astype(np.float32)
        return scores[0] if single else scores

    def save_pretrained(self, directory: str | Path) -> Path:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        config = {"feature_dim": self.feature_dim, "hidden_dim": self.hidden_dim, "dropout": self.dropout}
        (directory / CONFIG_NAME).write_text(json.dumps(config, indent=2))
        save_file({k: v.contiguous() for k, v in self.state_dict().items()}, str(directory / WEIGHTS_NAME))
        return directory

    @classmethod
    def from_pretrained(cls, directory: str | Path, expected_feature_dim: int | None = None) -> DVDSimilarity:
        directory = Path(directory)
        if not (directory / CONFIG_NAME).is_file():
            raise FileNotFoundError(f"'{directory}' has no {CONFIG_NAME}: it is not a saved DVD similarity.")
        model = cls(**json.loads((directory / CONFIG_NAME).read_text()))
        if expected_feature_dim is not None and model.feature_dim != expected_feature_dim:
            raise ValueError(
                f"DVD similarity in '{directory}' takes {model.feature_dim}-dimensional features, but the feature "
                f"encoder gives {expected_feature_dim}; use the backbone it was trained on."
            )
        model.load_state_dict(load_file(str(directory / WEIGHTS_NAME)))
        return model.eval()


def sample_pairs(
    labels: np.ndarray, num_pairs: int, generator: np.random.Generator, num_views: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Balanced same/different pairs over clips with ``labels`` (N,): (idx_a, idx_b, same) of length num_pairs.

    With ``num_views`` > 1 the indices address a flattened (N * num_views) feature array, and a "same"
    pair never pairs a view with itself.
    """
    labels = np.asarray(labels)
    classes = np.unique(labels)
    if len(classes) < 2:
        raise ValueError("DVD pairs need at least two classes, got a dataset with a single class.")
    by_class = {c: np.flatnonzero(labels == c) for c in classes}
    half = num_pairs // 2
    a = generator.integers(0, len(labels), num_pairs)
    b = np.empty(num_pairs, dtype=np.int64)
    for j in range(num_pairs):
        same_class = labels[a[j]]
        pool = by_class[same_class] if j < half else np.flatnonzero(labels != same_class)
        if j < half and num_views == 1 and len(pool) > 1:
            pool = pool[pool != a[j]]  # another clip of the class, not the clip itself
        b[j] = generator.choice(pool)
    va = generator.integers(0, num_views, num_pairs)
    vb = generator.integers(0, num_views, num_pairs)
    clash = (a == b) & (va == vb)
    vb[clash] = (vb[clash] + 1) % max(num_views, 1) if num_views > 1 else vb[clash]
    same = (labels[a] == labels[b]).astype(np.float32)
    return a * num_views + va, b * num_views + vb, same


class DVDLibraryScorer:
    """DVD logits of one prompt against a whole library, fast: the library's share of the first layer is
    computed once.

    The first layer sees [u, v, u * v, |u - v|]: W1 = [W_u | W_v | W_uv | W_d] (H, 4R). For a prompt u and
    library features V (N, R): g(u, v) pre-activation = W_u u + V W_v^T + (V * u) W_uv^T + |V - u| W_d^T + b,
    g(v, u) = V W_u^T + W_v u + (the same two shared terms) + b. ``V W_u^T`` and ``V W_v^T`` (N, H) are
    precomputed; per prompt two (N, R) x (R, H) products remain. Equal to ``DVDSimilarity.logits`` (tested).

    Args:
        dvd: the trained pair discriminator (eval mode).
        library_features: (N, R) backbone features f^b(x^r_i) of the library's episodes.
    """

    def __init__(self, dvd: DVDSimilarity, library_features: torch.Tensor):
        dvd = dvd.eval()
        first, _, _, second, _, last = dvd.net  # Linear, ReLU, Dropout, Linear, ReLU, Linear
        r = dvd.feature_dim
        if library_features.ndim != 2 or library_features.shape[1] != r:
            raise ValueError(
                f"DVD library features must be (N, {r}) for this discriminator, got {tuple(library_features.shape)}; "
                "compute them with the discriminator's own feature encoder."
            )
        w = first.weight.detach()  # (H, 4R)
        self.w_u, self.w_v, self.w_uv, self.w_d = (
            w[:, :r],
            w[:, r : 2 * r],
            w[:, 2 * r : 3 * r],
            w[:, 3 * r :],
        )
        self.b1 = first.bias.detach()
        self.second, self.last = second, last
        self.features = library_features.float().contiguous()  # V (N, R)
        self.v_wu = self.features @ self.w_u.T  # (N, H)
        self.v_wv = self.features @ self.w_v.T  # (N, H)

    def __len__(self) -> int:
        return self.features.shape[0]

    @torch.no_grad()
    def logits(self, prompt_features: torch.Tensor, chunk_size: int = 16_384) -> torch.Tensor:
        """Prompt features u (R,) -> symmetrised same-task logits against every library entry (N,)."""
        u = torch.as_tensor(prompt_features, dtype=torch.float32).reshape(-1)
        out = torch.empty(len(self))
        u_wu, u_wv = self.w_u @ u, self.w_v @ u  # (H,)
        for s in range(0, len(self), chunk_size):
            v = self.features[s : s + chunk_size]  # (C, R)
            shared = (v * u) @ self.w_uv.T + (v - u).abs() @ self.w_d.T + self.b1  # (C, H)
            h_uv = torch.relu(shared + u_wu + self.v_wv[s : s + chunk_size])  # g(u, v), first layer
            h_vu = torch.relu(shared + self.v_wu[s : s + chunk_size] + u_wv)  # g(v, u)
            g = self.last(torch.relu(self.second(torch.stack([h_uv, h_vu])))).squeeze(-1)  # (2, C)
            out[s : s + len(v)] = 0.5 * (g[0] + g[1])
        return out

    def top_k(self, prompt_features: torch.Tensor, k: int) -> torch.Tensor:
        """Rows of the k highest logits (not saturated probabilities), ties broken by row order (stable), as
        ``eval.translation_precision`` ranks: (k,) int64."""
        logits = self.logits(prompt_features).numpy()
        return torch.from_numpy(np.argsort(-logits, kind="stable")[: max(1, min(int(k), len(self)))].copy())
