"""On-board deployment: load the overlay, upload the weights, register clouds on the FPGA core.

Run on a PYNQ board (ZCU104, Ultra96v2) as ``python3 -m pnlk.board --bitstream pnlk.bit ...`` or
``pnlk board ...``; with ``--sim`` the same script loads the board design with ``pynq.Overlay`` on a
simulated board (pnlk.sim.pynq_device.SimDevice: the RTL core in Verilator) and drives it through
the real ``pynq`` and the same PYNQ transport code. It prints the transform, the time split into
feature extraction and the rest (the paper's Fig. 10), and the speed-up over the same driver on
the CPU backend. numpy only: no torch, no scipy.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

from .errors import DeviceError, InputError, PnlkError
from .options import (add_format_options, add_stage_options, add_weights_option, format_from_args,
                      format_kwargs, stages_from_args)


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or argparse.ArgumentParser(prog="python -m pnlk.board", description=__doc__.split("\n\n")[0])
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--bitstream", metavar="FILE.bit", help="the overlay (its .hwh beside it)")
    where.add_argument("--sim", action="store_true",
                       help="no board: pynq.Overlay on a simulated board (the RTL in Verilator); "
                            "needs pynq (the board environment, make venv-board)")
    add_weights_option(p)
    add_format_options(p, "the core the bitstream holds")
    add_stage_options(p)
    p.add_argument("--core", default=None, help="IP name of the core in the overlay (default: found)")
    p.add_argument("--dma", default=None, help="IP name of the AXI DMA (default: found)")
    p.add_argument("--template", metavar="CLOUD", help="template cloud (.ply .off .txt .npy)")
    p.add_argument("--source", metavar="CLOUD", help="source cloud to register onto the template")
    p.add_argument("--sweep", metavar="DEG,...", default=None,
                   help="instead of --source: perturb the template by each angle (the paper's "
                        "protocol, seeded) and register each")
    p.add_argument("--num-points", type=int, default=None, help="resample the clouds to N points")
    p.add_argument("--normalize", action="store_true", help="unit-cube normalisation (the paper's)")
    p.add_argument("--max-iter", type=int, default=20)
    p.add_argument("--jacobian", choices=("auto", "hybrid", "analytic", "backward", "central"),
                   default="auto",
                   help="PointNetLK Jacobian: hybrid (the arg-max extraction and 3 translated "
                        "ones; rotation columns by each feature's lever arm), analytic (one "
                        "extraction with the arg-max reply, then forward-mode passes of the "
                        "network on the host), backward or central differences; auto = hybrid "
                        "where the core has the arg-max reply, else backward: the fastest on a "
                        "board's Cortex-A53 by `pnlk bench time` (docs/results.md) (default)")
    p.add_argument("--stop", choices=("auto", "xtol", "resolution"), default="auto",
                   help="stopping rule (auto: the format's resolution on the core)")
    p.add_argument("--passes", choices=("auto", "all", "winners"), default="auto",
                   help="which points the LK passes extract: all, or winners (after a pass "
                        "over the whole source, only the points its max-pool selected; a stop "
                        "is checked on the whole cloud); auto = winners where the core has "
                        "the arg-max reply, else all: the fastest on the board by `pnlk bench "
                        "time` (docs/results.md) (default)"),
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cpu-backend", default="float", choices=("float", "fixed"),
                   help="the CPU run the speed-up is measured against (default float)")
    p.add_argument("--clock-mhz", type=float, default=100.0,
                   help="core clock for converting cycles to time (default 100)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per core operation")
    p.add_argument("--json", action="store_true", help="print one JSON object per registration")
    return p


def _pairs(args):
    """The session's pairs: --template with --source, or the template perturbed by --sweep."""
    from .registration.session import load_pairs

    if not args.template:
        raise InputError("--template is required")
    sweep = None
    if args.sweep:
        try:
            sweep = [float(a) for a in args.sweep.split(",") if a.strip()]
        except ValueError:
            raise InputError(f"--sweep takes comma-separated degrees, got {args.sweep!r}") from None
        if not sweep:
            raise InputError("--sweep needs at least one angle")
    elif not args.source:
        raise InputError("give --source CLOUD, or --sweep DEG,... to perturb the template")
    return load_pairs(args.template, None if sweep else args.source, sweep=sweep,
                      num_points=args.num_points, seed=args.seed, normalize=args.normalize)


def open_fpga(args):
    """The ``pynq`` backend on the board (``--bitstream``) or on a simulated board (``--sim``),
    after a first line that says which, with the pynq version and the device."""
    from . import backends

    cfg = {**format_kwargs(format_from_args(args)), "core": args.core, "dma": args.dma,
           "timeout_s": args.timeout}
    if args.sim:
        print(f"[board] no board: pynq {_pynq_version()}, pynq.Overlay on a simulated board "
              "(device pnlk.sim.pynq_device.SimDevice: the RTL core in Verilator); feature times "
              "below are simulation times, board times are projected from cycles", flush=True)
        return backends.create("pynq", args.weights, sim=True, **cfg)
    fpga = backends.create("pynq", args.weights, overlay=args.bitstream, **cfg)
    device = getattr(fpga.overlay, "device", None)
    print(f"[board] pynq {_pynq_version()}, device {getattr(device, 'name', device)}", flush=True)
    return fpga


def _pynq_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pynq")
    except PackageNotFoundError:
        raise DeviceError("the pynq package is not installed: run this on a PYNQ board image, "
                          "or for --sim in the board environment (`make venv-board`, then "
                          ".venv-board/bin/pnlk board --sim ...)") from None


def run(args) -> int:
    from .registration.methods import parse_method
    from .registration.session import format_report, register_pair

    pairs = _pairs(args)
    t0 = time.perf_counter()
    fpga = open_fpga(args)
    try:
        info = fpga.driver.info
        print(f"[board] overlay loaded and weights uploaded in {time.perf_counter() - t0:.2f} s: "
              f"{info.describe()}; upload {fpga.driver.last_cycles:,} cycles")
        from .registration.methods import method_for

        fmt = fpga.fmt  # resolved for the model: the CPU run uses the very same integers
        jac = board_jacobian(args.jacobian, fpga.has_argmax)
        passes = board_passes(args.passes, fpga.has_argmax)
        print(f"[board] Jacobian: {jac}, passes: {passes}"
              + (" (auto: the board's choice by the projection of pnlk bench time)"
                 if "auto" in (args.jacobian, args.passes) else ""))
        stages = stages_from_args(args)
        on_core = (method_for("pynq", fmt) if not fmt.is_uniform
                   else parse_method(f"pynq{fmt.bits}")).with_options(jac, args.stop, passes)
        on_cpu = (parse_method("float") if args.cpu_backend == "float" else (
            method_for("fixed", fmt) if not fmt.is_uniform
            else parse_method(f"fixed{fmt.bits}"))).with_options(jac, args.stop, passes)
        on_core, on_cpu = on_core.with_stages(stages), on_cpu.with_stages(stages)
        uniform_frac = {"frac": fmt.frac} if on_cpu.bits and fmt.is_uniform else {}
        cpu = on_cpu.create_backend(fpga.weights, **uniform_frac)
        # one driver each for the session: pairs with the same template reuse its Jacobian
        lk_core = on_core.driver(fpga, max_iter=args.max_iter)
        lk_cpu = on_cpu.driver(cpu, max_iter=args.max_iter)
        for pair in pairs:
            rep = register_pair(pair, on_core, fpga, lk=lk_core)
            ref = register_pair(pair, on_cpu, cpu, lk=lk_cpu).result
            res = rep.result
            board_feat = rep.core_cycles / (args.clock_mhz * 1e6)
            feat_s = board_feat if args.sim else res.time_features_s
            total = feat_s + res.time_other_s
            rep.extra.update({
                "time_features_s": feat_s, "time_other_s": res.time_other_s, "time_s": total,
                "time_features_measured": not args.sim,
                "cpu_backend": args.cpu_backend, "cpu_time_s": ref.time_s,
                "cpu_time_features_s": ref.time_features_s, "speedup": ref.time_s / total,
                "speedup_features": ref.time_features_s / feat_s if feat_s > 0 else None,
                "simulation_wall_s": res.time_features_s if args.sim else None,
            })
            if args.json:
                print(json.dumps(rep.to_dict()))
                continue
            print(f"\n== {pair.label}: {rep.template_points} / {rep.source_points} points")
            print("\n".join(format_report(rep)))
            src = "projected from cycles at" if args.sim else "measured, core at"
            print(f"time: {1e3 * total:.2f} ms = feature extraction {1e3 * feat_s:.2f} ms "
                  f"({src} {args.clock_mhz:g} MHz) + rest {1e3 * res.time_other_s:.2f} ms "
                  f"(feature extraction {100 * feat_s / total:.1f}%)")
            speedup = rep.extra["speedup_features"]
            print(f"CPU ({args.cpu_backend}, this {platform.machine()} host): {1e3 * ref.time_s:.2f} ms "
                  f"(feature extraction {1e3 * ref.time_features_s:.2f} ms); speed-up "
                  f"{rep.extra['speedup']:.2f}x overall"
                  + (f", {speedup:.1f}x on feature extraction" if speedup else ""))
            if args.sim:
                print(f"(simulation wall time of the feature extraction: {res.time_features_s:.1f} s)")
        cpu.close()
    finally:
        fpga.close()
    return 0


def board_jacobian(choice: str, has_argmax: bool) -> str:
    """The Jacobian the board runs: ``choice``, or for ``auto`` the fastest on the board by the
    projection (the hybrid one needs the core's arg-max reply; backward differences otherwise)."""
    if choice != "auto":
        return choice
    return "hybrid" if has_argmax else "backward"


def board_passes(choice: str, has_argmax: bool) -> str:
    """The passes the board runs: ``choice``, or for ``auto`` the fastest on the board by the
    projection (``winners`` needs the core's arg-max reply; ``all`` otherwise)."""
    if choice != "auto":
        return choice
    return "winners" if has_argmax else "all"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except PnlkError as e:
        print(f"pnlk board: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pnlk board: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
