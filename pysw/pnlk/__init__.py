"""pnlk: co-simulation framework and reference implementation of a PointNetLK FPGA accelerator.

The core package needs numpy alone (it runs on a PYNQ board); torch, the simulator and plotting
are imported only by the modules that need them.
"""

from __future__ import annotations

import os

# pnlk's numpy work is many small matrix products (PointNet layers on ~1k points); a
# multi-threaded BLAS only adds synchronisation there, and on a busy 2-core machine it made
# the fixed-point model 20x slower. Takes effect only if numpy is not imported yet, and an
# explicit setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .errors import DeviceError, DeviceTimeout, InputError, PnlkError, WeightsError
from .quant import FixedPoint
from .model import Weights, FoldedWeights, fold_batchnorm, load_weights, random_weights

__version__ = "0.1.0"

__all__ = [
    "DeviceError",
    "DeviceTimeout",
    "FixedPoint",
    "FoldedWeights",
    "InputError",
    "PnlkError",
    "Weights",
    "WeightsError",
    "fold_batchnorm",
    "load_weights",
    "random_weights",
    "__version__",
]
