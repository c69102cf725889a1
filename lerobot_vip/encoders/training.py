"""The three training stages of the similarities, all on human videos only (paper III-D, IV-C).

1. :func:`pretrain_backbone` -- f^b (+ classifier) for action classification, cross-entropy on augmented
   clips (the paper starts from an SSv2-pretrained classifier; this project trains its own).
2. :func:`train_projection_head` -- ViP: f^p_theta with the SupCon loss of eq. 2 on a multiview batch, the
   backbone frozen. The frozen backbone's features of ``num_views`` augmentations of every clip are
   computed once (:func:`extract_view_features`), so each step draws two distinct views per clip without
   running the backbone again.
3. :func:`train_dvd` -- the DVD-style pair discriminator on the same frozen features, human pairs only.
Every stage is seeded; with ``torch.set_num_threads(1)`` the same seed gives the same weights.
"""

from __future__ import annotations

import time

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from lerobot_vip.encoders.augment import VideoAugmentation
from lerobot_vip.encoders.backbone import VideoBackbone
from lerobot_vip.encoders.human_clips import HumanClips
from lerobot_vip.encoders.projection import ProjectionHead
from lerobot_vip.similarity.dvd import DVDSimilarity, sample_pairs
from lerobot_vip.similarity.supcon import supcon_loss


def pretrain_backbone(
    backbone: VideoBackbone,
    data: HumanClips,
    epochs: int = 20,
    batch_size: int = 32,
    lr: float = 3e-3,
    weight_decay: float = 1e-4,
    augment: VideoAugmentation | None = None,
    seed: int = 0,
    progress: bool = True,
) -> dict[str, float]:
    """Train f^b and its classifier on ``data`` (labels must be 0..num_classes-1). Returns a summary."""
    data.check_classes("backbone pretraining")
    if data.labels.max() >= backbone.config.num_classes:
        raise ValueError(
            f"label {data.labels.max()} >= num_classes={backbone.config.num_classes} of the backbone."
        )
    augment = augment or VideoAugmentation()
    gen = torch.Generator().manual_seed(seed)
    labels = torch.as_tensor(data.labels)
    opt = torch.optim.AdamW(backbone.parameters(), lr=lr, weight_decay=weight_decay)
    steps = epochs * max(1, len(data) // batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.15)
    backbone.train()
    start, seen, correct, loss_sum = time.perf_counter(), 0, 0, 0.0
    bar = tqdm(total=steps, desc="pretrain f^b", disable=not progress)
    for _ in range(epochs):
        order = torch.randperm(len(data), generator=gen)
        for s in range(0, len(order) - batch_size + 1 if len(order) >= batch_size else 1, batch_size):
            idx = order[s : s + batch_size]
            x = augment(data.batch(idx), gen)  # (B, T, 3, S, S)
            logits = backbone.classify(backbone(x))  # (B, C)
            loss = F.cross_entropy(logits, labels[idx], label_smoothing=0.1)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if sched.last_epoch < steps - 1:
                sched.step()
            seen += len(idx)
            correct += int((logits.argmax(1) == labels[idx]).sum())
            loss_sum += loss.item() * len(idx)
            bar.update(1)
            bar.set_postfix(loss=f"{loss.item():.3f}", acc=f"{correct / seen:.2f}")
    bar.close()
    backbone.eval()
    return {
        "train_seconds": time.perf_counter() - start,
        "train_loss": loss_sum / seen,
        "train_accuracy": correct / seen,
    }


@torch.no_grad()
def extract_view_features(
    backbone: VideoBackbone,
    data: HumanClips,
    num_views: int = 4,
    augment: VideoAugmentation | None = None,
    seed: int = 0,
    batch_size: int = 64,
    progress: bool = True,
) -> torch.Tensor:
    """Frozen f^b of ``num_views`` random augmentations of every clip -> (N, V, R)."""
    augment = augment or VideoAugmentation()
    gen = torch.Generator().manual_seed(seed)
    backbone.eval()
    out = []
    for s in tqdm(range(0, len(data), batch_size), desc="f^b of views", disable=not progress, leave=False):
        x = data.batch(np.arange(s, min(s + batch_size, len(data))))
        out.append(torch.stack([backbone(augment(x, gen)) for _ in range(num_views)], dim=1))  # (b, V, R)
    return torch.cat(out)


def _two_views(num_clips: int, num_views: int, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Two distinct view indices per clip (the multiview batch of eq. 2)."""
    first = torch.randint(0, num_views, (num_clips,), generator=gen)
    second = (first + torch.randint(1, num_views, (num_clips,), generator=gen)) % num_views
    return first, second


def train_projection_head(
    head: ProjectionHead,
    features: torch.Tensor,
    labels: np.ndarray,
    temperature: float = 0.1,
    epochs: int = 100,
    batch_size: int = 128,
    lr: float = 1e-3,
    seed: int = 0,
    progress: bool = True,
) -> dict[str, float]:
    """SupCon (eq. 2, tau = ``temperature``) on frozen view features (N, V>=2, R). Returns a summary."""
    n, v, _ = features.shape
    if v < 2:
        raise ValueError("train_projection_head needs at least 2 views per clip for the multiview batch.")
    if len(np.unique(labels)) < 2:
        raise ValueError("SupCon needs at least two classes of human videos.")
    gen = torch.Generator().manual_seed(seed)
    y = torch.as_tensor(labels)
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=1e-4)
    start, last = time.perf_counter(), float("nan")
    head.train()
    bar = tqdm(range(epochs), desc="SupCon f^p", disable=not progress)
    for _ in bar:
        order = torch.randperm(n, generator=gen)
        for s in range(0, n, batch_size):
            idx = order[s : s + batch_size]
            if len(idx) < 2:
                continue
            a, b = _two_views(len(idx), v, gen)
            z = head(torch.stack([features[idx, a], features[idx, b]], dim=1))  # (B, 2, D)
            loss = supcon_loss(z, y[idx], temperature)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            last = loss.item()
        bar.set_postfix(loss=f"{last:.3f}")
    head.eval()
    return {"train_seconds": time.perf_counter() - start, "final_loss": last}


def train_dvd(
    dvd: DVDSimilarity,
    features: torch.Tensor,
    labels: np.ndarray,
    steps: int = 2000,
    batch_size: int = 256,
    lr: float = 1e-3,
    seed: int = 0,
    progress: bool = True,
) -> dict[str, float]:
    """Same-task classification of balanced pairs of (L2-normalised) view features (N, V, R)."""
    n, v, _ = features.shape
    flat = F.normalize(features.reshape(n * v, -1), dim=-1)  # (N*V, R), as a head="none" encoder embeds
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    opt = torch.optim.AdamW(dvd.parameters(), lr=lr, weight_decay=1e-4)
    start, correct, seen = time.perf_counter(), 0, 0
    dvd.train()
    bar = tqdm(range(steps), desc="DVD pairs", disable=not progress)
    for step in bar:
        ia, ib, same = sample_pairs(labels, batch_size, rng, num_views=v)
        target = torch.from_numpy(same)
        logits = dvd.logits(flat[ia], flat[ib])
        loss = F.binary_cross_entropy_with_logits(logits, target)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if step >= steps - 100:
            correct += int(((logits > 0).float() == target).sum())
            seen += len(target)
        if step % 50 == 0:
            bar.set_postfix(loss=f"{loss.item():.3f}")
    dvd.eval()
    return {"train_seconds": time.perf_counter() - start, "final_pair_accuracy": correct / max(seen, 1)}
