"""The SupCon loss equals a direct loop implementation of the paper's eq. 2."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from lerobot_vip.similarity.supcon import supcon_loss


def eq2_loop(z: torch.Tensor, y: list[int], tau: float) -> tuple[float, int]:
    """Eq. 2 written term by term: (sum over anchors with P(i) non-empty, number of such anchors)."""
    z = F.normalize(z, dim=-1)
    total, anchors = 0.0, 0
    idx = range(len(z))
    for i in idx:
        a_set = [a for a in idx if a != i]
        p_set = [p for p in a_set if y[p] == y[i]]
        if not p_set:  # P(i) empty: excluded (Khosla et al. reference code)
            continue
        denom = sum(math.exp(float(z[i] @ z[a]) / tau) for a in a_set)
        total += -1.0 / len(p_set) * sum(math.log(math.exp(float(z[i] @ z[p]) / tau) / denom) for p in p_set)
        anchors += 1
    return total, anchors


@pytest.fixture
def batch() -> tuple[torch.Tensor, list[int]]:
    gen = torch.Generator().manual_seed(0)
    # 7 embeddings: class 0 x3, class 1 x2, class 2 x1 (single sample: P(i) empty), class 3 x1
    return torch.randn(7, 5, generator=gen, dtype=torch.float64), [0, 1, 0, 2, 1, 0, 3]


@pytest.mark.parametrize("tau", [0.07, 0.5, 1.0])
def test_matches_loop_with_singleton_classes(batch, tau):
    z, y = batch
    total, anchors = eq2_loop(z, y, tau)
    assert anchors == 5
    got_sum = supcon_loss(z, torch.tensor(y), tau, reduction="sum")
    got_mean = supcon_loss(z, torch.tensor(y), tau)
    assert got_sum.item() == pytest.approx(total, rel=1e-9)
    assert got_mean.item() == pytest.approx(total / anchors, rel=1e-9)


def test_multiview_layout_equals_flat(batch):
    z, _ = batch
    views = z[:6].view(3, 2, 5)  # (N, V, D): clip k's two views are rows 2k, 2k+1
    labels = torch.tensor([4, 7, 4])
    flat = supcon_loss(views.reshape(6, 5), labels.repeat_interleave(2), 0.1)
    assert supcon_loss(views, labels, 0.1).item() == pytest.approx(flat.item(), rel=1e-12)
    total, anchors = eq2_loop(views.reshape(6, 5), [4, 4, 7, 7, 4, 4], 0.1)
    assert flat.item() == pytest.approx(total / anchors, rel=1e-9)


def test_scale_invariant_and_gradient_finite(batch):
    z, y = batch
    z = z.clone().requires_grad_(True)
    loss = supcon_loss(3.0 * z, torch.tensor(y), 0.1)
    assert loss.item() == pytest.approx(supcon_loss(z.detach(), torch.tensor(y), 0.1).item(), rel=1e-9)
    loss.backward()
    assert torch.isfinite(z.grad).all()
    assert z.grad[3].abs().sum() > 0  # a singleton still acts as a negative for others


def test_no_positive_anywhere_is_zero_not_nan():
    z = torch.randn(3, 4, requires_grad=True)
    loss = supcon_loss(z, torch.tensor([0, 1, 2]))
    assert loss.item() == 0.0
    loss.backward()
    assert torch.isfinite(z.grad).all()


def test_bad_arguments():
    with pytest.raises(ValueError, match="temperature"):
        supcon_loss(torch.randn(4, 3), torch.zeros(4), temperature=0.0)
    with pytest.raises(ValueError, match="labels"):
        supcon_loss(torch.randn(4, 3), torch.zeros(3))
