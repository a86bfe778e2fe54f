"""Feature-extraction backends: one interface, many executions of the same PointNet.

``create(name, weights, **config)`` builds one; every backend loads the weights once and then maps
an (N, 3) cloud to its K-dimensional global feature with :meth:`Backend.features`.

=========  ==========================================================  ============
name       execution                                                   config
=========  ==========================================================  ============
float      numpy float64, BatchNorm folded                             -
torch      torch float32 (eval mode), unfolded FC -> BN -> ReLU       device
fixed      bit-exact integer model of the core (:mod:`pnlk.quant`)     formats
rtl        the RTL core in Verilator + cocotb (pnlk.sim)                formats, config
pynq       the core on a PYNQ board (or a simulated one, sim=True)      formats, overlay
=========  ==========================================================  ============

formats: ``bits``, ``frac`` (the uniform W, F, or the activations' W_a, F_a) and
``weight_bits``, ``weight_frac`` (W_w and F_w,l), as :class:`pnlk.quant.FixedPoint` takes them.
"""

from __future__ import annotations

import importlib

from ..errors import InputError
from .base import Backend

_REGISTRY: dict[str, str] = {
    "float": "pnlk.backends.float_:FloatBackend",
    "torch": "pnlk.backends.torch_:TorchBackend",
    "fixed": "pnlk.backends.fixed:FixedBackend",
    "rtl": "pnlk.backends.rtl:RtlBackend",
    "pynq": "pnlk.backends.pynq_:PynqBackend",
}


def register(name: str, target: str) -> None:
    """Register a backend class by ``"module:Class"`` path (imported on first use)."""
    _REGISTRY[name] = target


def available() -> list[str]:
    return sorted(_REGISTRY)


def backend_class(name: str) -> type[Backend]:
    if name not in _REGISTRY:
        raise InputError(f"unknown backend {name!r}; available backends: {', '.join(available())}")
    module, cls = _REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)


def create(name: str, weights=None, **config) -> Backend:
    """Build backend ``name`` for ``weights`` (a Weights, a .npz path, or None for the default)."""
    return backend_class(name)(weights, **config)


__all__ = ["Backend", "available", "backend_class", "create", "register"]
