"""The core's host interface: register map, word protocol, and (later) the device driver.

numpy only, so it runs on a PYNQ board as it does next to the simulator.
"""

from __future__ import annotations

from . import protocol
from .regmap import RegisterMap
from .regmap import regmap as register_map

__all__ = ["RegisterMap", "protocol", "register_map"]
