"""Registration: the PointNetLK driver and the ICP baselines, one result type. numpy only
(kd-tree ICP imports scipy when it runs). See docs/registration.md.
"""

from __future__ import annotations

from .icp import NN_METHODS, icp, kabsch
from .lk import JACOBIANS, PointNetLK, pointnetlk
from .result import DEFAULT_MAX_ITER, RegistrationResult

__all__ = [
    "DEFAULT_MAX_ITER",
    "JACOBIANS",
    "NN_METHODS",
    "PointNetLK",
    "RegistrationResult",
    "icp",
    "kabsch",
    "pointnetlk",
]
