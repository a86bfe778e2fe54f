"""``pnlk bench registration``: time and extractor calls of PointNetLK and ICP for N = 128..4096.

PointNetLK's cost is a fixed number of feature extractions (1 + 6 + iterations), each linear in
N, so its time per point stays flat; brute-force ICP's nearest-neighbour search is O(N^2).
"""

from __future__ import annotations

from ..registration.methods import KEYS_HELP as METHODS_HELP

#: Methods of the benchmark (pnlk.registration.methods names); fixed32 follows --bits.
METHODS = "float,fixed,icp-brute,icp"


def add_parser(bsub) -> None:
    p = bsub.add_parser(
        "registration", help="time PointNetLK (float, fixed) and ICP (brute, kd-tree) against N",
        description="For each N, resample one cloud to N points, perturb it (seeded) and "
                    "register it back with each method; print time, extractor calls, "
                    "iterations and error, then the time per point.")
    add_measure_options(p, METHODS, "word width of the fixed backend (default 32)")
    p.set_defaults(func=run)


def add_measure_options(p, methods: str, bits_help: str) -> None:
    """The options of :func:`pnlk.eval.timing.measure`, shared by both benchmarks."""
    from ..eval.timing import DEFAULT_CLOUD, DEFAULT_SIZES

    p.add_argument("--sizes", default=DEFAULT_SIZES,
                   help=f"comma-separated point counts (default {DEFAULT_SIZES})")
    p.add_argument("--methods", default=methods,
                   help=f"comma-separated methods ({METHODS_HELP}; 'fixed' is fixed<--bits>) "
                        f"(default {methods})")
    p.add_argument("--weights", metavar="FILE", default=None,
                   help="weights .npz or a PyTorch checkpoint .pth (default: the packaged model, "
                        "else the shared pretrained checkpoint)")
    p.add_argument("--bits", "-W", type=int, default=32, metavar="W", help=bits_help)
    p.add_argument("--cloud", default=None, metavar="FILE",
                   help=f"cloud to register (default <PNLK_DATA>/{DEFAULT_CLOUD})")
    p.add_argument("--angle", type=float, default=30.0, help="perturbation angle, degrees (default 30)")
    p.add_argument("--seed", type=int, default=0, help="resampling and perturbation seed (default 0)")
    p.add_argument("--repeat", type=int, default=3,
                   help="run each case R times and report the fastest, which filters out the "
                        "load of other processes (default 3)")


def bench_methods(text: str, bits: int):
    """The methods of ``--methods``, where a bare ``fixed`` means ``fixed<bits>`` (also with
    options: ``fixed:analytic``)."""
    from ..registration.methods import parse_methods

    keys = []
    for k in text.split(","):
        base, *opts = k.strip().split(":")
        keys.append(":".join([f"fixed{bits}" if base == "fixed" else base] + opts))
    return parse_methods(",".join(keys))


def run(args) -> int:
    import numpy as np

    from ..eval.timing import bench_cloud, bench_model, measure, parse_sizes

    sizes = parse_sizes(args.sizes, "--sizes")
    methods = bench_methods(args.methods, args.bits)
    cloud, cloud_desc = bench_cloud(args.cloud)
    weights, model_desc = (bench_model(args.weights) if any(m.kind == "lk" for m in methods)
                           else (None, "-"))
    print(f"cloud: {cloud_desc}, {cloud.shape[0]} points, unit cube; perturbation "
          f"{args.angle:g} deg, translation U[0, 0.3), seed {args.seed}")
    print(f"model: {model_desc}; max_iter 20; fastest of {args.repeat} run(s)")
    w = max(12, max(len(m.key) for m in methods) + 1)
    header = (f"{'N':>6} {'method':<{w}} {'time [s]':>9} {'features [s]':>12} {'calls':>5} "
              f"{'iters':>5} {'rot err [deg]':>13} {'us/point':>9}")
    print(header)
    print("-" * len(header))
    keys = {m.name: m.key for m in methods}

    def show(r: dict) -> None:
        feat = f"{r['time_features_s']:12.4f}" if r["extractor_calls"] else f"{'-':>12}"
        print(f"{r['num_points']:6d} {keys[r['method']]:<{w}} {r['time_s']:9.4f} {feat} "
              f"{r['extractor_calls']:5d} {r['iterations']:5d} {r['rot_err_deg']:13.4f} "
              f"{1e6 * r['time_s'] / r['num_points']:9.2f}", flush=True)

    rows = measure(methods, weights, cloud, sizes, args.angle, args.seed, args.repeat, log=show)

    print()
    print("time per unit of work: per feature extraction (PointNetLK) or per iteration (ICP), in ms;")
    print("(xR) is the ratio to the previous N: 2 for time linear in N, 4 for quadratic")
    print(f"{'N':>6} " + " ".join(f"{m.key:>17}" for m in methods))
    per_unit: dict[str, list[float]] = {m.name: [] for m in methods}
    for i, n in enumerate(sizes):
        cells = []
        for m in methods:
            r = next(x for x in rows if x["method"] == m.name and x["num_points"] == n)
            units = r["extractor_calls"] if m.kind == "lk" else r["iterations"] + 1
            per_unit[m.name].append(r["time_s"] / max(units, 1))
            pu = per_unit[m.name]
            ratio = f"(x{pu[-1] / pu[-2]:.2f})" if i and sizes[i] == 2 * sizes[i - 1] else ""
            cells.append(f"{1e3 * pu[-1]:9.3f} {ratio:>7}")
        print(f"{n:6d} " + " ".join(cells))
    if len(sizes) > 1:
        ns = np.array(sizes, dtype=float)
        for m in methods:
            y = np.array(per_unit[m.name])
            slope, intercept = np.polyfit(ns, y, 1)
            resid = y - (slope * ns + intercept)
            r2 = 1.0 - np.sum(resid ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300)
            unit = "extraction" if m.kind == "lk" else "iteration"
            print(f"{m.key}: time per {unit} ~ {intercept * 1e3:.3f} ms + {slope * 1e6:.3f} us x N "
                  f"(least squares, R^2 = {r2:.4f})")
    return 0
