"""How a core configuration (:class:`pnlk.hw.config.CoreConfig`) becomes a Verilator build.

What a core *is* lives in :mod:`pnlk.hw.config`; this module only knows how to Verilate it:
the handwritten RTL with the configuration's parameters, or an exported Verilog folder, each
under the simulation top (sim/pnlk_sim_top.v: the core and the bench's stream feeder).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from ..errors import InputError
from ..hw.config import CoreConfig
from ..paths import repo_root
from .build import Build

#: Verilator options of every simulator build: speed over X-propagation detail.
SIM_FLAGS = ["-O3", "--x-assign", "fast", "--x-initial", "fast"]

#: How the Verilated C++ is compiled: -O3 for the per-cycle code (OPT_FAST) and Verilator's
#: runtime, VPI included (OPT_GLOBAL), instead of Verilator's -Os (docs/simulation.md has the
#: figures of `pnlk bench sim --options`).
SIM_MAKE_VARS = {"OPT_FAST": "-O3", "OPT_GLOBAL": "-O3"}

#: The simulation top around the core (the bench's stream feeder), and the control file that
#: makes its ports visible to cocotb (see build._verilator_runner).
SIM_TOP = repo_root() / "sim" / "pnlk_sim_top.v"
PUBLIC_VLT = repo_root() / "sim" / "public.vlt"


def rtl_sources() -> list[Path]:
    """The handwritten core: its lint waivers and every Verilog file of rtl/."""
    rtl = repo_root() / "rtl"
    return [rtl / "pnlk.vlt"] + sorted(rtl.glob("*.v"))


def rtl_build(config: CoreConfig, waves: bool = False) -> Build:
    """The Verilator build of the handwritten core for ``config`` (lint-clean: -Wall)."""
    return Build(name=f"rtl-{config.name}", toplevel="pnlk_sim_top",
                 sources=[PUBLIC_VLT, SIM_TOP] + rtl_sources(), parameters=config.parameters(),
                 includes=[repo_root() / "rtl"], waves=waves,
                 build_args=["-Wall", *SIM_FLAGS], make_vars=dict(SIM_MAKE_VARS))


def exported_build(config: CoreConfig, rtl_dir, waves: bool = False) -> Build:
    """A Verilator build of an exported Verilog directory (e.g. Vitis HLS's ``syn/verilog``).

    The directory's ``*.v`` files are used unchanged, with top ``pnlk_core``; its parameters are
    whatever the tool baked in (the testbench checks them against ``config`` through the CFG
    registers). Tool-generated RTL is not lint-clean, so lint warnings are not fatal here.
    """
    d = Path(rtl_dir).resolve()
    sources = sorted(d.glob("*.v"))
    if not sources:
        raise InputError(f"{d}: no Verilog (*.v) files; point at the exported syn/verilog folder")
    if not any("module pnlk_core" in p.read_text(errors="replace") for p in sources):
        raise InputError(f"{d}: no module pnlk_core in its Verilog files")
    tag = hashlib.sha256(str(d).encode()).hexdigest()[:8]
    return Build(name=f"export-{config.name}-{tag}", toplevel="pnlk_sim_top",
                 sources=[PUBLIC_VLT, SIM_TOP] + sources, includes=[d, repo_root() / "rtl"],
                 waves=waves, build_args=["-Wno-fatal", "-Wno-lint", "-Wno-style",
                                          "-DPNLK_SIM_EXPORTED", *SIM_FLAGS],
                 make_vars=dict(SIM_MAKE_VARS))
