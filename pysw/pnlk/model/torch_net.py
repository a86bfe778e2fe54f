"""The PointNet feature extractor in torch: FC (1x1 Conv1d) -> BatchNorm1d -> ReLU per layer, max-pool."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .weights import BN_EPS, DEFAULT_WIDTHS, LayerParams, Weights


class PointNet(nn.Module):
    """Shared MLP with widths (3, D_1, ..., D_L); ``forward`` maps (B, N, 3) or (N, 3) to (B, K) / (K,)."""

    def __init__(self, widths=DEFAULT_WIDTHS, bn_eps: float = BN_EPS):
        super().__init__()
        self.widths = tuple(int(d) for d in widths)
        if len(self.widths) < 2 or self.widths[0] != 3:
            raise ValueError(f"widths must start at 3 and have at least one layer, got {self.widths}")
        self.fcs = nn.ModuleList(nn.Conv1d(a, b, 1) for a, b in zip(self.widths[:-1], self.widths[1:]))
        self.bns = nn.ModuleList(nn.BatchNorm1d(b, eps=bn_eps) for b in self.widths[1:])

    def local_features(self, points: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) -> (B, K, N): per-point features before the max-pool."""
        x = points.transpose(1, 2)
        for fc, bn in zip(self.fcs, self.bns):
            x = torch.relu(bn(fc(x)))
        return x

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        single = points.dim() == 2
        if single:
            points = points.unsqueeze(0)
        phi = self.local_features(points).max(dim=2).values
        return phi[0] if single else phi

    @classmethod
    def from_weights(cls, weights: Weights, dtype: torch.dtype = torch.float32) -> "PointNet":
        """A network in eval mode holding ``weights``; parameters are cast once, to ``dtype``."""
        net = cls(weights.widths, bn_eps=weights.bn_eps).to(dtype)
        with torch.no_grad():
            for p, fc, bn in zip(weights.layers, net.fcs, net.bns):
                fc.weight.copy_(torch.as_tensor(p.weight)[:, :, None])
                fc.bias.copy_(torch.as_tensor(p.bias))
                if p.has_bn:
                    bn.weight.copy_(torch.as_tensor(p.bn_weight))
                    bn.bias.copy_(torch.as_tensor(p.bn_bias))
                    bn.running_mean.copy_(torch.as_tensor(p.bn_mean))
                    bn.running_var.copy_(torch.as_tensor(p.bn_var))
                else:  # identity BatchNorm: var + eps = 1
                    bn.weight.fill_(1.0)
                    bn.bias.zero_()
                    bn.running_mean.zero_()
                    bn.running_var.fill_(1.0 - weights.bn_eps)
        return net.eval()

    def to_weights(self, meta: dict | None = None) -> Weights:
        def a(t: torch.Tensor) -> np.ndarray:
            return t.detach().cpu().to(torch.float64).numpy().copy()

        layers = [
            LayerParams(weight=a(fc.weight)[:, :, 0], bias=a(fc.bias), bn_weight=a(bn.weight),
                        bn_bias=a(bn.bias), bn_mean=a(bn.running_mean), bn_var=a(bn.running_var))
            for fc, bn in zip(self.fcs, self.bns)
        ]
        return Weights(layers=layers, bn_eps=float(self.bns[0].eps), meta=dict(meta or {}))
