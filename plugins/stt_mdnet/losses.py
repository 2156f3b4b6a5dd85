"""Classification losses (cross-entropy / focal) and the instance-embedding loss (spec 10)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["binary_loss", "focal_loss", "instance_loss"]


def binary_loss(pos_logits: torch.Tensor, neg_logits: torch.Tensor) -> torch.Tensor:
    """RT-MDNet's BinaryLoss: 2-way softmax CE, positives class 1, averaged over pos + neg."""
    lp = F.log_softmax(pos_logits, dim=1)[:, 1]
    ln = F.log_softmax(neg_logits, dim=1)[:, 0]
    return -(lp.sum() + ln.sum()) / max(1, lp.numel() + ln.numel())


def focal_loss(pos_logits: torch.Tensor, neg_logits: torch.Tensor, gamma: float = 1.0,
               alpha: float | None = None, reduction: str = "mean") -> torch.Tensor:
    """Focal loss on the 2-way softmax: -(1 - p_t)^gamma log p_t (modulator not detached).

    ``alpha`` (Lin et al.) weights positives by alpha and negatives by 1 - alpha; None = no
    balancing (seed paper). ``reduction`` "mean" averages over pos + neg, "sum_pos" divides
    the sum by the number of positives.
    """
    lsp = F.log_softmax(pos_logits, dim=1)[:, 1]
    lsn = F.log_softmax(neg_logits, dim=1)[:, 0]
    # (1 - p_t) from the other class's probability, not 1 - p (numerically safer)
    mod_p = torch.softmax(pos_logits, dim=1)[:, 0]
    mod_n = torch.softmax(neg_logits, dim=1)[:, 1]
    lp = -(mod_p ** gamma if gamma != 0 else 1.0) * lsp
    ln = -(mod_n ** gamma if gamma != 0 else 1.0) * lsn
    if alpha is not None:
        lp = alpha * lp
        ln = (1.0 - alpha) * ln
    total = lp.sum() + ln.sum()
    if reduction == "mean":
        return total / max(1, lp.numel() + ln.numel())
    if reduction == "sum_pos":
        return total / max(1, lp.numel())
    raise ValueError(f"focal reduction must be 'mean' or 'sum_pos', got {reduction!r}")


def instance_loss(pos_logits_all: torch.Tensor, domain: int,
                  others: torch.Tensor | None = None) -> torch.Tensor:
    """RT-MDNet's instance loss: softmax over domains of the class-1 logit, target = own.

    ``pos_logits_all`` is (N_pos, K, 2): every branch's logits for the positives of domain
    ``domain``; ``others`` optionally restricts the competing domains (RT: <= 99 sampled).
    """
    scores = pos_logits_all[:, :, 1]
    if others is not None:
        cols = torch.cat([torch.tensor([domain], dtype=torch.long), others.long()])
        scores = scores[:, cols]
        target = torch.zeros(scores.shape[0], dtype=torch.long)
    else:
        target = torch.full((scores.shape[0],), domain, dtype=torch.long)
    if scores.shape[0] == 0:
        return scores.sum() * 0.0
    return F.cross_entropy(scores, target)
