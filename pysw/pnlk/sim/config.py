"""Configurations of the RTL core: W, F, layer widths and per-layer parallelism B_l.

A configuration maps to the Verilog parameters of ``pnlk_core`` and to one cached Verilator
build. ``CONFIGS`` names the ones the regressions and ``make sim`` use.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import InputError
from ..hw.regmap import regmap
from ..quant import FixedPoint
from .build import Build
from ..paths import repo_root

#: Verilator options of every simulator build: speed over X-propagation detail.
SIM_FLAGS = ["-O3", "--x-assign", "fast", "--x-initial", "fast"]

#: Makes the top-level ports visible to cocotb (see build._verilator_runner).
PUBLIC_VLT = repo_root() / "sim" / "public.vlt"

#: MACs per point of the paper's network 3-64-64-64-128-1024.
PAPER_MACS = 3 * 64 + 64 * 64 + 64 * 64 + 64 * 128 + 128 * 1024


@dataclass(frozen=True)
class CoreConfig:
    """One build of the RTL core."""

    name: str
    widths: tuple[int, ...]
    par: tuple[int, ...]
    bits: int = 32
    frac: int | None = None
    description: str = ""
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        fmt = FixedPoint(self.bits, self.frac)
        object.__setattr__(self, "frac", fmt.frac)
        widths, par = tuple(int(d) for d in self.widths), tuple(int(b) for b in self.par)
        object.__setattr__(self, "widths", widths)
        object.__setattr__(self, "par", par)
        max_layers = regmap().max_layers
        if widths[0] != 3 or not 1 <= len(widths) - 1 <= max_layers:
            raise InputError(f"{self.name}: widths must be 3, D_1..D_L with 1 <= L <= {max_layers}")
        if len(par) != len(widths) - 1:
            raise InputError(f"{self.name}: one B per layer needed, got {len(par)} for {len(widths) - 1}")
        for l, (d_in, d_out, b) in enumerate(zip(widths[:-1], widths[1:], par), start=1):
            if b < 1 or d_out % b:
                raise InputError(f"{self.name}: layer {l}: B={b} must divide D={d_out}")
            if l < len(par) and b > d_in:
                raise InputError(f"{self.name}: layer {l}: B={b} may not exceed D_in={d_in}")

    @property
    def fmt(self) -> FixedPoint:
        return FixedPoint(self.bits, self.frac)

    @property
    def num_layers(self) -> int:
        return len(self.widths) - 1

    @property
    def multipliers(self) -> int:
        return sum(self.par)

    @property
    def macs_per_point(self) -> int:
        return sum(a * b for a, b in zip(self.widths[:-1], self.widths[1:]))

    def stage_cycles(self) -> list[int]:
        """Ideal cycles per point of each layer engine: D_{l-1} * D_l / B_l."""
        return [a * b // p for a, b, p in zip(self.widths[:-1], self.widths[1:], self.par)]

    @property
    def ideal_interval(self) -> int:
        return max(self.stage_cycles())

    def utilization(self, cycles_per_point: float) -> float:
        """MACs per point / (cycles per point * multipliers)."""
        return self.macs_per_point / (cycles_per_point * self.multipliers)

    def parameters(self) -> dict[str, str]:
        ml = regmap().max_layers
        dims = list(self.widths) + [0] * (ml + 1 - len(self.widths))
        par = list(self.par) + [0] * (ml - len(self.par))
        return {
            "W": str(self.bits),
            "F": str(self.frac),
            "L": str(self.num_layers),
            "DIMS": f"{16 * (ml + 1)}'h" + "".join(f"{d:04X}" for d in reversed(dims)),
            "PAR": f"{16 * ml}'h" + "".join(f"{b:04X}" for b in reversed(par)),
        }

    def build(self, waves: bool = False) -> Build:
        """The Verilator build of the handwritten core for this configuration (lint-clean: -Wall)."""
        rtl = repo_root() / "rtl"
        return Build(name=f"rtl-{self.name}", toplevel="pnlk_core",
                     sources=[rtl / "pnlk.vlt", PUBLIC_VLT] + sorted(rtl.glob("*.v")),
                     parameters=self.parameters(), includes=[rtl], waves=waves,
                     build_args=["-Wall", *SIM_FLAGS])

    def exported_build(self, rtl_dir, waves: bool = False) -> Build:
        """A Verilator build of an exported Verilog directory (e.g. Vitis HLS's ``syn/verilog``).

        The directory's ``*.v`` files are used unchanged, with top ``pnlk_core``; its parameters
        are whatever the tool baked in (the testbench checks them against this configuration
        through the CFG registers). Tool-generated RTL is not lint-clean, so lint warnings are
        not fatal here.
        """
        from pathlib import Path

        d = Path(rtl_dir).resolve()
        sources = sorted(d.glob("*.v"))
        if not sources:
            raise InputError(f"{d}: no Verilog (*.v) files; point at the exported syn/verilog folder")
        if not any("module pnlk_core" in p.read_text(errors="replace") for p in sources):
            raise InputError(f"{d}: no module pnlk_core in its Verilog files")
        import hashlib

        tag = hashlib.sha256(str(d).encode()).hexdigest()[:8]
        return Build(name=f"export-{self.name}-{tag}", toplevel="pnlk_core",
                     sources=[PUBLIC_VLT] + sources, includes=[d], waves=waves,
                     build_args=["-Wno-fatal", "-Wno-lint", "-Wno-style", *SIM_FLAGS])

    def summary(self) -> str:
        return (f"{self.name}: widths {'-'.join(map(str, self.widths))}, W={self.bits} F={self.frac}, "
                f"B={'/'.join(map(str, self.par))} ({self.multipliers} multipliers)")


CONFIGS: dict[str, CoreConfig] = {
    c.name: c
    for c in [
        CoreConfig("paper-w32", (3, 64, 64, 64, 128, 1024), (1, 8, 8, 16, 256), 32,
                   description="the paper's 5-layer model, balanced at 512 cycles per point"),
        CoreConfig("pnlk3-w32", (3, 64, 128, 1024), (1, 16, 128), 32,
                   description="the PointNetLK_Revisited 3-layer model, B=128 on FC(128,1024) as in the paper"),
        CoreConfig("small-w16", (3, 8, 16, 32), (1, 2, 4), 16, description="small widths, W=16"),
        CoreConfig("small-w20", (3, 8, 16, 32), (1, 2, 4), 20, description="small widths, W=20"),
        CoreConfig("small-w32", (3, 8, 16, 32), (1, 2, 4), 32, description="small widths, W=32"),
        CoreConfig("small4-w24", (3, 6, 8, 16, 16), (3, 4, 8, 4), 24,
                   description="four small layers, W=24, uneven B"),
    ]
}

DEFAULT_CONFIG = "paper-w32"


def get_config(name: str) -> CoreConfig:
    if name not in CONFIGS:
        raise InputError(f"unknown core configuration {name!r}; known: {', '.join(CONFIGS)}")
    return CONFIGS[name]


def config_for(widths, bits: int = 32, frac: int | None = None) -> CoreConfig:
    """The named configuration that fits a model, or a balanced one made for it."""
    widths = tuple(int(d) for d in widths)
    fmt = FixedPoint(bits, frac)
    for c in CONFIGS.values():
        if c.widths == widths and c.bits == fmt.bits and c.frac == fmt.frac:
            return c
    par = balanced_parallelism(widths)
    name = f"w{'-'.join(map(str, widths))}-b{'-'.join(map(str, par))}-W{fmt.bits}F{fmt.frac}"
    return CoreConfig(name, widths, par, fmt.bits, fmt.frac, description="balanced for this model")


def resolve_config(config, widths, fmt: FixedPoint) -> CoreConfig:
    """A CoreConfig from ``config`` (a CoreConfig, a name, or None: the one that fits the model)."""
    if config is None:
        return config_for(widths, fmt.bits, fmt.frac)
    if isinstance(config, CoreConfig):
        return config
    return get_config(str(config))


def balanced_parallelism(widths, target: int | None = None) -> tuple[int, ...]:
    """Per-layer B_l so that every stage takes about ``target`` cycles (default: 512, or less).

    Each B_l divides D_l and (for all but the last layer) does not exceed D_{l-1}.
    """
    widths = tuple(int(d) for d in widths)
    macs = [a * b for a, b in zip(widths[:-1], widths[1:])]
    target = target or min(512, max(macs))
    par = []
    for l, (d_in, d_out) in enumerate(zip(widths[:-1], widths[1:])):
        last = l == len(widths) - 2
        best = 1
        for b in range(1, d_out + 1):
            if d_out % b or (not last and b > d_in):
                continue
            best = b
            if d_in * d_out / b <= target:
                break
        par.append(best)
    return tuple(par)
