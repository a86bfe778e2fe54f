"""Import PyTorch PointNet checkpoints into the pnlk weights format.

Known layouts (detected from the keys):

* PointNetLK_Revisited (Li et al., CVPR 2021): ``[prefix.]mlp{i}.0.weight`` (D_out, D_in, 1) with
  ``.0.bias`` and BatchNorm ``mlp{i}.1.{weight,bias,running_mean,running_var}``.
* pnlk's own torch PointNet: ``[prefix.]fcs.{i}.weight`` and ``bns.{i}.*``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import WeightsError
from .weights import LayerParams, Weights

_LAYOUTS = {
    "pointnetlk_revisited": (re.compile(r"^(?P<prefix>(?:.*\.)?)mlp(?P<i>\d+)\.0\.weight$"),
                             "{prefix}mlp{i}.0.{k}", "{prefix}mlp{i}.1.{k}", 1),
    "pnlk": (re.compile(r"^(?P<prefix>(?:.*\.)?)fcs\.(?P<i>\d+)\.weight$"),
             "{prefix}fcs.{i}.{k}", "{prefix}bns.{i}.{k}", 0),
}


def _to_numpy(t) -> np.ndarray:
    if hasattr(t, "detach"):
        t = t.detach().cpu().double().numpy()
    return np.asarray(t, dtype=np.float64)


def weights_from_state_dict(state: dict, source: str = "state_dict") -> Weights:
    """Detect the layout of a state dict and convert it; unknown layouts raise WeightsError."""
    keys = list(state.keys())
    for name, (pattern, fc_fmt, bn_fmt, first) in _LAYOUTS.items():
        found = {}
        for k in keys:
            m = pattern.match(k)
            if m:
                found.setdefault(m["prefix"], []).append(int(m["i"]))
        if not found:
            continue
        if len(found) > 1:
            raise WeightsError(f"{source}: several {name} networks under prefixes {sorted(found)}")
        prefix, idx = next(iter(found.items()))
        idx = sorted(idx)
        if idx != list(range(first, first + len(idx))):
            raise WeightsError(f"{source}: {name} layers are not numbered consecutively: {idx}")
        layers = []
        for i in idx:
            def get(fmt, k, required=True):
                key = fmt.format(prefix=prefix, i=i, k=k)
                if key not in state:
                    if required:
                        raise WeightsError(f"{source}: {name} layout, but key '{key}' is missing")
                    return None
                return _to_numpy(state[key])

            w = get(fc_fmt, "weight")
            if w.ndim == 3 and w.shape[2] == 1:
                w = w[:, :, 0]
            if w.ndim != 2:
                raise WeightsError(f"{source}: layer {i} weight has shape {w.shape}, expected (D_out, D_in[, 1])")
            b = get(fc_fmt, "bias", required=False)
            if b is None:
                b = np.zeros(w.shape[0])
            bn = {"bn_weight": get(bn_fmt, "weight", False), "bn_bias": get(bn_fmt, "bias", False),
                  "bn_mean": get(bn_fmt, "running_mean", False), "bn_var": get(bn_fmt, "running_var", False)}
            if any(v is None for v in bn.values()):
                raise WeightsError(f"{source}: layer {i} has no complete BatchNorm ({bn_fmt.format(prefix=prefix, i=i, k='*')})")
            layers.append(LayerParams(weight=w, bias=b, **bn))
        return Weights(layers=layers, meta={"source": source, "layout": name})
    shown = ", ".join(keys[:8]) + (", ..." if len(keys) > 8 else "")
    raise WeightsError(
        f"{source}: unknown checkpoint layout; known layouts are {sorted(_LAYOUTS)} "
        f"(keys like 'ptnet.mlp1.0.weight' or 'fcs.0.weight'). Keys found: {shown or 'none'}"
    )


def import_checkpoint(path: str | os.PathLike) -> Weights:
    """Load a ``.pth`` checkpoint (a state dict, or a dict holding one) and convert it."""
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"checkpoint not found: {path}")
    try:
        import torch
    except ImportError:
        raise WeightsError("importing a PyTorch checkpoint needs torch: pip install 'pnlk[torch]'") from None
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise WeightsError(f"{path}: not a readable PyTorch checkpoint ({type(e).__name__}: "
                           f"{first})") from None
    if isinstance(obj, dict):
        for wrapper in ("state_dict", "model_state_dict", "model"):
            if wrapper in obj and isinstance(obj[wrapper], dict):
                obj = obj[wrapper]
                break
    if not isinstance(obj, dict):
        raise WeightsError(f"{path}: expected a state dict, got {type(obj).__name__}")
    w = weights_from_state_dict(obj, source=path.name)
    w.meta["source"] = str(path.name)
    return w
