"""``rtl``: the handwritten core in Verilator + cocotb, driven by the same driver as the board.

The simulator runs in a child process (pnlk.sim.process), started once per backend and reused
for every extraction; ``close()`` (or leaving a ``with`` block) stops it.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ..errors import InputError
from ..quant import FixedPoint, QuantizedNet
from .base import Backend


def _to_stderr(msg: str) -> None:
    """Build progress (only printed when a configuration is built for the first time)."""
    print(msg, file=sys.stderr, flush=True)


class RtlBackend(Backend):
    name = "rtl"
    integer = True

    def __init__(self, weights=None, bits: int = 32, frac: int | None = None, config=None,
                 timeout_s: float = 600.0, waves: bool = False, log=None, **options):
        """``config``: a CoreConfig or its name (default: the named one that fits the model, or a
        balanced one made for it); ``log``: where build progress goes (default stderr)."""
        super().__init__(weights, **options)
        from ..hw.driver import CoreDriver
        from ..sim.config import CoreConfig, config_for, get_config
        from ..sim.process import SimTransport, SimulatorProcess

        self.fmt = FixedPoint(bits, frac)
        if config is None:
            self.config = config_for(self.weights.widths, self.fmt.bits, self.fmt.frac)
        elif isinstance(config, CoreConfig):
            self.config = config
        else:
            self.config = get_config(str(config))
        self.qnet = QuantizedNet(self.weights.fold(), self.fmt)
        self.sim = None
        self.cycles = 0              # core cycles of all extractions so far
        self.last_cycles = 0
        self.sim_wall_s = 0.0
        t0 = time.perf_counter()
        self.sim = SimulatorProcess(self.config, waves=waves, log=log or _to_stderr)
        try:
            self.driver = CoreDriver(SimTransport(self.sim), timeout_s=timeout_s)
            self.driver.check_model(self.weights.widths, self.fmt)
            self.driver.load_weights(self.qnet)
        except BaseException:
            self.close()
            raise
        self.startup_s = time.perf_counter() - t0
        self.upload_cycles = self.driver.last_cycles

    def _features_raw(self, points) -> np.ndarray:
        pq, _ = self.qnet.quantize_points(points)
        if self.sim is None:
            raise InputError("the rtl backend is closed")
        t0 = time.perf_counter()
        phi = self.driver.extract(pq)
        self.sim_wall_s += time.perf_counter() - t0
        self.last_cycles = self.driver.last_cycles
        self.cycles += self.last_cycles
        return phi

    def describe(self) -> str:
        return f"rtl ({self.config.name}, {self.fmt})"

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None
