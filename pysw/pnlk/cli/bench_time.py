"""``pnlk bench time``: wall-clock time against N (Fig. 9), the breakdown feature extraction vs
the rest (Fig. 10), and the RTL core's cycles projected to board time, as CSV and PNG.

Measure (:func:`pnlk.eval.timing.measure`: PointNetLK on the CPU backends and ICP), project
(:func:`pnlk.eval.timing.project`: the core's cycle model, or counts measured on the rtl backend
with ``--rtl``, the DMA at the interface's width and clock, the host's share measured here),
report: per N, and per kind of call at ``--breakdown-n``.
"""

from __future__ import annotations

#: Methods of the benchmark (pnlk.registration.methods names); a bare fixed is fixed<--bits>.
#: Every fixed-point method is projected onto the core.
METHODS = "float,torch,fixed,fixed:analytic,icp-brute,icp"


def add_parser(bsub) -> None:
    from ..hw.config import DEFAULT_CONFIG
    from .bench_registration import add_measure_options

    p = bsub.add_parser(
        "time", help="time vs N (Fig. 9), its breakdown (Fig. 10) and the RTL projection; CSV + PNG",
        description="For each N, resample one cloud, perturb it (seeded) and register it back "
                    "with each method (fastest of --repeat runs); then project the RTL core's "
                    "feature extraction to board time at --clock-mhz. Writes bench_time.csv "
                    "and bench_time.png into --out-dir. Nothing is asserted about time.")
    add_measure_options(p, METHODS, "word width of the fixed backend and the projected core "
                                    "(default 32)")
    p.add_argument("--clock-mhz", type=float, default=100.0,
                   help="core clock of the projection, MHz (default 100)")
    p.add_argument("--dma-width", type=int, default=32, metavar="BITS",
                   help="width of the DMA's memory port and streams, bits (default 32, the "
                        "paper's HP port)")
    p.add_argument("--dma-mhz", type=float, default=None,
                   help="clock of the DMA, MHz (default: --clock-mhz)")
    p.add_argument("--dma-latency-us", type=float, default=0.0,
                   help="start-up latency per extraction (descriptors, first burst, interrupt), "
                        "us; not measured here (default 0)")
    p.add_argument("--config", default=None,
                   help=f"core configuration of the projection (default: the one for the model, "
                        f"{DEFAULT_CONFIG} for the paper's 5-layer W=32 model)")
    p.add_argument("--par", default=None, metavar="B1,...,BL",
                   help="instead of a named --config: a core of the model's widths in the fixed "
                        "method's format with these multipliers per layer (e.g. "
                        "2,32,32,64,1024 for 128 cycles per point)")
    p.add_argument("--host-cpu", default="a53", choices=("a53",),
                   help="the board's host CPU the counted host work is priced on (default a53: "
                        "one Cortex-A53 core, docs/results.md gives the figures' sources)")
    p.add_argument("--pairs", default=None, metavar="CSV",
                   help="also project every PointNetLK registration of an eval CSV (pnlk eval "
                        "accuracy/variants, fixed-point methods) onto the core: per method the "
                        "mean, median and largest time with a new template, and the share "
                        "registered")
    p.add_argument("--rtl", action="store_true",
                   help="measure the core's cycles on the rtl backend (Verilator) at --rtl-sizes")
    p.add_argument("--rtl-sizes", default="128,1024",
                   help="rtl: point counts to measure (default 128,1024)")
    p.add_argument("--breakdown-n", type=int, default=1024, help="N of the breakdown plot (default 1024)")
    p.add_argument("--out-dir", default="build/bench", metavar="DIR", help="output directory (default build/bench)")
    p.set_defaults(func=run)


def run(args) -> int:
    import math

    from ..errors import InputError
    from ..eval.timing import Interface, bench_cloud, bench_model, host_io_s, measure, parse_sizes, project
    from ..quant import QuantizedNet
    from .bench_registration import bench_methods

    sizes = parse_sizes(args.sizes, "--sizes")
    methods = bench_methods(args.methods, args.bits)
    if not (math.isfinite(args.clock_mhz) and args.clock_mhz > 0):
        raise InputError(f"--clock-mhz must be a positive number, got {args.clock_mhz}")
    if args.breakdown_n not in sizes:
        raise InputError(f"--breakdown-n {args.breakdown_n} is not among --sizes")
    rtl_sizes = parse_sizes(args.rtl_sizes, "--rtl-sizes") if args.rtl else []
    cloud, cloud_desc = bench_cloud(args.cloud)
    weights, model_desc = bench_model(args.weights)
    core = _core(args, weights, methods)
    if core.widths != weights.widths or core.bits != args.bits:
        raise InputError(f"core configuration {core.name} ({'-'.join(map(str, core.widths))}, "
                         f"W={core.bits}) does not fit the model {'-'.join(map(str, weights.widths))} "
                         f"at W={args.bits}")

    print(f"cloud: {cloud_desc}, {cloud.shape[0]} points, unit cube; perturbation {args.angle:g} deg, "
          f"translation U[0, 0.3), seed {args.seed}")
    print(f"model: {model_desc} ({'-'.join(map(str, weights.widths))}); max_iter 20; fastest of "
          f"{args.repeat} run(s)")
    iface = Interface(args.dma_width, args.dma_mhz or args.clock_mhz, args.dma_latency_us)
    from ..eval.hostcpu import get_host_cpu

    host_cpu = get_host_cpu(args.host_cpu)
    rows = measure(methods, weights, cloud, sizes, args.angle, args.seed, args.repeat,
                   log=_measured_line(methods))
    measured, measured_argmax, upload_cycles = _rtl_cycles(core, weights, cloud, rtl_sizes,
                                                           args.seed)
    # the projection: the calls of each fixed-point method (the same integers as the core)
    refs = [m.name for m in methods if m.backend == "fixed" and m.bits == core.bits]
    if not refs:
        raise InputError("--methods needs a fixed-point method (fixed, fixed:analytic) to project "
                         "onto the core: it makes the same calls as the core")
    from ..data import resample

    qnet = QuantizedNet(weights.fold(), core.fmt)
    io = {n: host_io_s(qnet, resample(cloud, n, seed=args.seed)) for n in sizes}
    rows += project(rows, core, sizes, args.clock_mhz, refs, measured, iface, io, measured_argmax,
                    host_cpu)
    _report(rows, core, refs, upload_cycles, args.clock_mhz, iface, args.breakdown_n)
    if args.pairs:
        from ..eval.timing import project_pairs

        _report_pairs(project_pairs(args.pairs, core, weights, args.clock_mhz, iface, host_cpu),
                      args.pairs)
    _write(rows, args, core, cloud_desc, model_desc, measured, measured_argmax, upload_cycles,
           weights, iface)
    return 0


def _core(args, weights, methods):
    """The CoreConfig of --config, --par (the model's widths, the fixed method's format) or the
    one that fits the model."""
    from ..errors import InputError
    from ..hw.config import config_for, custom_config, get_config

    if args.config and args.par:
        raise InputError("give --config NAME or --par B1,...,BL, not both")
    if args.config:
        return get_config(args.config)
    fixed = [m for m in methods if m.backend == "fixed"]
    fmt = (fixed[0].fmt or None) if fixed else None
    from ..quant import FixedPoint

    fmt = (fmt or FixedPoint(args.bits)).resolve(weights.fold())
    if not args.par:
        return config_for(weights.widths, fmt)
    from .config import parse_ints

    return custom_config(weights.widths, fmt.bits, fmt.frac, par=parse_ints(args.par, "--par"),
                         weight_bits=fmt.weight_bits,
                         weight_frac=fmt.weight_fracs(len(weights.widths) - 1))


def _report_pairs(stats: list[dict], path: str) -> None:
    w = max([44] + [len(st["method"]) for st in stats])
    print(f"\n  every registration of {path}, projected with a new template [ms]:")
    print(f"    {'method':<{w}} {'pairs':>5} {'registered':>10} {'calls':>6} {'mean':>7} "
          f"{'median':>7} {'max':>7} {'host':>6}  (theta <= 60: registered, mean)")
    for st in stats:
        print(f"    {st['method']:<{w}} {st['pairs']:5d} {st['registered']:10d} "
              f"{st['calls_mean']:6.2f} {st['mean_ms']:7.2f} {st['median_ms']:7.2f} "
              f"{st['max_ms']:7.2f} {st['host_mean_ms']:6.2f}  ({st['registered_le60']}/"
              f"{st['pairs_le60']}, {st['mean_le60_ms']:.2f})")


def _measured_line(methods):
    keys = {m.name: m.key for m in methods}
    w = max(12, max(len(k) for k in keys.values()) + 1)
    print(f"{'N':>6} {'method':<{w}} {'time [s]':>9} {'features [s]':>12} {'other [s]':>10} "
          f"{'calls':>5} {'iters':>5} {'rot err [deg]':>13}")

    def show(r: dict) -> None:
        feat = f"{r['time_features_s']:12.4f} " if r["extractor_calls"] else f"{'-':>12} "
        print(f"{r['num_points']:6d} {keys[r['method']]:<{w}} {r['time_s']:9.4f} {feat}"
              f"{r['time_other_s']:10.4f} {r['extractor_calls']:5d} {r['iterations']:5d} "
              f"{r['rot_err_deg']:13.4f}", flush=True)

    return show


def _rtl_cycles(core, weights, cloud, sizes, seed: int):
    """The core's own cycle counts of one extraction at each N, on the rtl backend, without and
    with the arg-max reply, and of the weight upload."""
    if not sizes:
        return {}, {}, None
    from .. import backends
    from ..data import resample
    from ..errors import PnlkError

    try:
        be = backends.create("rtl", weights, bits=core.bits, frac=core.frac, config=core)
    except (PnlkError, ImportError, OSError, RuntimeError) as e:
        raise PnlkError(f"the rtl backend is unavailable ({type(e).__name__}: {e}); run "
                        "without --rtl for the cycle model alone") from None
    measured, argmax = {}, {}
    with be:
        for n in sizes:
            pts = resample(cloud, n, seed=seed)
            be.features(pts)
            measured[n] = int(be.last_cycles)
            if be.has_argmax:
                be.features_argmax(pts)
                argmax[n] = int(be.last_cycles)
            print(f"rtl ({core.name}): N = {n}: {measured[n]:,} cycles measured, model "
                  f"{core.extraction_cycles(n):,}"
                  + (f"; with the arg-max reply {argmax[n]:,}" if n in argmax else ""), flush=True)
        return measured, argmax, getattr(be, "upload_cycles", None)


def _report(rows, core, refs, upload_cycles, clock_mhz: float, iface, breakdown_n: int) -> None:
    from ..eval.hostcpu import MMIO_PER_EXTRACTION

    print()
    print(f"PROJECTION (not measured on a board): the core {core.summary()} at {clock_mhz:g} MHz; "
          f"{iface.describe()}; the host's work counted and priced on the board's CPU, and "
          f"measured on this one ({_cpu()}) beside it")
    fill = sum(core.stage_cycles()) - core.ideal_interval
    batches = (f"; the last layer's batches of {core.points} points add "
               f"{core.extraction_cycles(1024) - (1024 * core.ideal_interval + fill + core.feature_dim):,}"
               f" at N = 1024" if core.points > 1 else "")
    print(f"  cycles per extraction (CoreConfig.extraction_cycles) = N x {core.ideal_interval} "
          f"(interval) + {fill} (fill) + {core.feature_dim} reply words (+{core.feature_dim} index "
          f"words with the arg-max, mode FEATURES_ARGMAX){batches}")
    words = core.weight_words
    up_core = (upload_cycles or core.upload_cycles()) / (clock_mhz * 1e6)
    up_s = iface.words_s(words, iface.mm2s_efficiency) + iface.start_s()
    print(f"  weight upload, once per session: {words:,} words, "
          + (f"{upload_cycles:,} cycles measured" if upload_cycles else
             f"{core.upload_cycles():,} cycles by the model")
          + f": {1e3 * max(up_core, up_s):.2f} ms (not in the per-registration times)")
    for ref in refs:
        label = next(r["label"] for r in rows if r["method"] == ref)
        print(f"\n  {label}: per registration [ms], with the template / with it reused")
        print(f"{'N':>8} {'cycles/extr.':>13} {'source':<34} {'calls':>9} {'total':>9} "
              f"{'reused':>9} {'host':>7} {'host x86':>9}")
        for r in rows:
            if r["kind"] != "projection" or not r["method"].endswith(f"{ref}-fresh"):
                continue
            n = r["num_points"]
            again = next(x for x in rows if x["method"] == r["method"][:-5] + "reused"
                         and x["num_points"] == n)
            print(f"{n:8d} {r['cycles_per_extraction']:13,d} {r['cycle_source']:<34} "
                  f"{r['template_calls']:3d} + {r['source_calls']:2d} {1e3 * r['time_s']:9.2f} "
                  f"{1e3 * again['time_s']:9.2f} {1e3 * r['host_s']:7.2f} "
                  f"{1e3 * r['host_x86_s']:9.2f}")
        r = next((x for x in rows if x["kind"] == "projection" and x["num_points"] == breakdown_n
                  and x["method"].endswith(f"{ref}-fresh")), None)
        if r is not None:
            _report_breakdown(r["_projection"], core, clock_mhz, iface, breakdown_n)
    print(f"\n  not priced: numpy's and the interpreter's fixed cost per call, and the at least "
          f"{MMIO_PER_EXTRACTION} register accesses per extraction through PYNQ's MMIO")


def _report_breakdown(pr, core, clock_mhz: float, iface, breakdown_n: int) -> None:
    from ..eval.timing import extraction_s

    print(f"  per part at N = {breakdown_n} [ms]:")
    print(f"    {'part':<36} {'calls':>5} {'core/call':>11} {'DMA+':>7} {'host':>7} "
          f"{'total':>9} {'host x86':>9}")
    parts = pr.parts()
    for kind, what in (("template", "template and its Jacobian"
                        + (" (arg-max)" if pr.argmax else " (differences)")),
                       ("passes", "passes (one extraction each)"),
                       ("host", "LK loop on the host")):
        v = parts[kind]
        # per call, the mean over the part's extractions (their sizes differ with
        # passes="winners", and the template's first carries the arg-max reply)
        each = ((v["core_s"] / v["calls"], v["dma_s"] / v["calls"])
                if kind != "host" and v["calls"] else None)
        cells = (f"{v['calls']:5d} {1e3 * each[0]:11.3f} {1e3 * each[1]:7.3f}" if each
                 else f"{'-':>5} {'-':>11} {'-':>7}")
        print(f"    {what:<36} {cells} {1e3 * v['host_s']:7.3f} {1e3 * v['total_s']:9.3f} "
              f"{1e3 * v['host_x86_s']:9.3f}")
    print(f"    {'registration (template reused)':<36} {pr.source_calls:5d} {'':>27} "
          f"{1e3 * pr.total_s(reused=True):9.3f} {1e3 * pr.host_x86_s(reused=True):9.3f}")
    print(f"    {'registration':<36} {pr.calls:5d} {'':>27} {1e3 * pr.total_s():9.3f} "
          f"{1e3 * pr.host_x86_s():9.3f}")
    print(f"  the host's work at N = {breakdown_n}, per kind of call, priced on "
          f"{pr.host_cpu.describe()}:")
    print(f"    {'kind':<16} {'calls':>6} {'MFLOP':>9} {'MB':>9} {'ms':>8}")
    for kind, v in pr.host_work().items():
        print(f"    {kind:<16} {v['calls']:6d} {v['flops'] / 1e6:9.3f} {v['bytes'] / 1e6:9.3f} "
              f"{1e3 * v['s']:8.3f}")
    _, dma = extraction_s(core, breakdown_n, clock_mhz, iface)
    print(f"    (DMA+ per extraction {1e3 * dma:.4f} ms: the channels' start-up and where the "
          f"transfers of {3 * breakdown_n:,} words in and {core.feature_dim:,} out are slower "
          f"than the core)")


def _write(rows, args, core, cloud_desc, model_desc, measured, measured_argmax, upload_cycles,
           weights, iface) -> None:
    import json
    from pathlib import Path

    import numpy as np

    from ..eval.plots import plot_time
    from ..eval.runner import write_csv
    from ..eval.timing import COLUMNS

    out = Path(args.out_dir)
    csv_path = write_csv(rows, out / "bench_time.csv", columns=COLUMNS)
    title = (f"time on this CPU ({_cpu()}) vs the core's projected time at {args.clock_mhz:g} MHz "
             f"[PROJECTION: cycle model / Verilator counts, no board]\n"
             f"{cloud_desc}, theta = {args.angle:g} deg, model {'-'.join(map(str, weights.widths))}")
    png = plot_time(rows, out / "bench_time.png", title, args.breakdown_n)
    (out / "bench_time.json").write_text(json.dumps(
        {"cloud": cloud_desc, "model": model_desc, "core": core.summary(), "clock_mhz": args.clock_mhz,
         "dma": iface.describe(), "cpu": _cpu(), "host_cpu": _host_cpu(args),
         "measured_cycles": measured, "upload_cycles": upload_cycles,
         "measured_argmax_cycles": measured_argmax,
         "rows": [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]},
        indent=1, default=lambda o: o.item() if isinstance(o, np.generic) else str(o)))
    print(f"wrote {csv_path}, {png} and {out / 'bench_time.json'}")


def _host_cpu(args) -> dict:
    from ..eval.hostcpu import get_host_cpu

    h = get_host_cpu(args.host_cpu)
    return {"name": h.name, "gflops": h.gflops, "gbytes_s": h.gbytes_s, "source": h.source}


def _cpu() -> str:
    import os
    from pathlib import Path

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()}, {os.cpu_count()} cores"
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine()
