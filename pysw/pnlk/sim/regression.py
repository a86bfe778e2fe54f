"""Run the cocotb regression of the core (sim/tb_core.py) for one configuration."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from ..hw.config import CoreConfig
from ..hw.regmap import regmap
from .build import Results, sim_dir
from .config import exported_build, rtl_build


def run_regression(config: CoreConfig, weights: str | os.PathLike | None = None,
                   perf_points: int | None = None, waves: bool = False,
                   testcase: str | None = None, seed: int = 0, log=print,
                   rtl_dir: str | os.PathLike | None = None) -> tuple[Results, dict]:
    """Build (once) and run the regression; returns the results and the summary figures.

    ``rtl_dir``: run the same testbench on an exported Verilog directory (the HLS core) built
    for ``config``, instead of the handwritten RTL.
    """
    build = (exported_build(config, rtl_dir, waves=waves) if rtl_dir
             else rtl_build(config, waves=waves)).ensure(log=log)
    with tempfile.TemporaryDirectory(prefix="pnlk-tb-") as tmp:
        summary = Path(tmp) / "summary.json"
        tb_cfg = {
            "config": asdict(config),
            "weights": str(weights) if weights else None,
            "seed": seed,
            "summary": str(summary),
            "perf_points": perf_points,
        }
        t0 = time.perf_counter()
        # an exported directory may hold memory images ($readmemh) that the simulation loads
        # from its working directory
        run_dir = Path(tmp) / "run"
        run_dir.mkdir()
        for f in (Path(rtl_dir).glob("*.dat") if rtl_dir else []):
            shutil.copy(f, run_dir)
        results = build.run("tb_core", test_dir=run_dir if rtl_dir else sim_dir(), testcase=testcase,
                            extra_env={"PNLK_TB": json.dumps(tb_cfg)}, seed=seed,
                            results_name=f"results-{os.getpid()}.xml")
        figures = json.loads(summary.read_text()) if summary.is_file() else {}
    figures["wall_s"] = time.perf_counter() - t0
    figures["build_dir"] = str(build.directory)
    return results, figures


def format_summary(config: CoreConfig, results: Results, figures: dict) -> str:
    kind = regmap().kind_name(figures["core_kind"]) if "core_kind" in figures else "core"
    lines = [f"== pnlk core regression ({kind}): {config.summary()}"]
    lines.append(f"   cocotb tests: {len(results.passed)} passed, {len(results.failed)} failed, "
                 f"{len(results.skipped)} skipped")
    if "ack" in figures:
        lines.append(f"   weight upload: {figures['upload_words']} words, ack {figures['ack']} "
                     f"({'matches' if figures.get('ack_ok') else 'DOES NOT match'} the host's CRC)")
    if "bitexact_clouds" in figures:
        verdict = "bit-exact" if not results.failed else "see failures"
        lines.append(f"   features: {figures['bitexact_clouds']} clouds {verdict} vs pnlk.quant; "
                     f"max |rtl - torch| = {figures['max_err_vs_torch']:.3g} "
                     f"(tolerance from "
                     f"{f'W={config.bits}' if config.is_uniform else config.describe_format()}: "
                     f"{figures['tolerance_vs_torch']:.3g})")
    if "cycles_per_point" in figures:
        lines.append(f"   N={figures['perf_points']}: {figures['cycles_total']} cycles, "
                     f"{figures['cycles_per_point']:.1f} cycles/point steady state "
                     f"(ideal {figures['ideal_interval']}), multiplier utilization "
                     f"{100 * figures['utilization']:.1f}% of {config.multipliers}")
        lines.append(f"   co-simulation: {figures['sim_cycles_per_s']:,.0f} simulated cycles/s, "
                     f"one N={figures['perf_points']} extraction in {figures['extraction_wall_s']:.2f} s")
    for name, msg in results.failed.items():
        lines.append(f"   FAILED {name}: {msg}")
    return "\n".join(lines)

