"""``torch``: the torch PointNet in eval mode (FC -> BN -> ReLU, unfolded), float32."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import Backend


class TorchBackend(Backend):
    name = "torch"
    feature_dtype = np.float32

    def __init__(self, weights=None, device: str = "cpu", **config):
        super().__init__(weights, **config)
        try:
            import torch
        except ImportError:
            raise InputError("the torch backend needs torch: pip install 'pnlk[torch]'") from None
        from ..model.torch_net import PointNet

        self._torch = torch
        self.device = device
        self.net = PointNet.from_weights(self.weights).float().to(device).eval()

    def _features(self, points):
        torch = self._torch
        with torch.no_grad():
            x = torch.as_tensor(points, dtype=torch.float32, device=self.device)
            return self.net(x).double().cpu().numpy()

    def _features_argmax(self, points):
        torch = self._torch
        with torch.no_grad():
            x = torch.as_tensor(points, dtype=torch.float32, device=self.device)
            local = self.net.local_features(x[None])[0]     # (K, N) float32
        # numpy's argmax gives the first index of the maximum (torch's does not promise one)
        y = local.T.double().cpu().numpy()
        idx = y.argmax(axis=0)
        return y[idx, range(y.shape[1])], idx

    def describe(self) -> str:
        return f"torch ({self.device})"
