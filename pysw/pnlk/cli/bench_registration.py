"""``pnlk bench registration``: time and extractor calls of PointNetLK and ICP for N = 128..4096.

PointNetLK's cost is a fixed number of feature extractions (1 + 6 + iterations), each linear in
N, so its time per point stays flat; brute-force ICP's nearest-neighbour search is O(N^2).
"""

from __future__ import annotations

DEFAULT_SIZES = "128,256,512,1024,2048,4096"
#: The default cloud (PNLK_DATA-relative): a 10,000-point ModelNet40 normal_resampled shape.
DEFAULT_CLOUD = "modelnet40/normal_resampled/chair/train/chair_0391.txt"
METHODS = ("lk-float", "lk-fixed", "icp-brute", "icp-kdtree")


def add_parser(bsub) -> None:
    p = bsub.add_parser(
        "registration", help="time PointNetLK (float, fixed) and ICP (brute, kd-tree) against N",
        description="For each N, resample one cloud to N points, perturb it (seeded) and "
                    "register it back with each method; print time, extractor calls, "
                    "iterations and error, then the time per point.")
    p.add_argument("--sizes", default=DEFAULT_SIZES,
                   help=f"comma-separated point counts (default {DEFAULT_SIZES})")
    p.add_argument("--methods", default=",".join(METHODS),
                   help=f"comma-separated subset of {', '.join(METHODS)} (default all)")
    p.add_argument("--weights", metavar="FILE", default=None,
                   help="weights .npz or a PyTorch checkpoint .pth (default: the packaged model, "
                        "else the shared pretrained checkpoint)")
    p.add_argument("--bits", "-W", type=int, default=32, metavar="W",
                   help="word width of the fixed backend (default 32)")
    p.add_argument("--cloud", default=None, metavar="FILE",
                   help=f"cloud to register (default <PNLK_DATA>/{DEFAULT_CLOUD})")
    p.add_argument("--angle", type=float, default=30.0, help="perturbation angle, degrees (default 30)")
    p.add_argument("--seed", type=int, default=0, help="resampling and perturbation seed (default 0)")
    p.add_argument("--repeat", type=int, default=3,
                   help="run each case R times and report the fastest, which filters out the "
                        "load of other processes (default 3)")
    p.set_defaults(func=run)


def _model(arg: str | None):
    """(Weights, description) for --weights, or the default model chain."""
    from pathlib import Path

    from .. import paths
    from ..errors import WeightsError
    from ..model import default_weights_path, load_weights
    from ..model.checkpoint import import_checkpoint

    if arg is not None:
        p = Path(arg)
        w = import_checkpoint(p) if p.suffix == ".pth" else load_weights(p)
        return w, str(p)
    if default_weights_path().is_file():
        return load_weights(None), "packaged default model"
    ckpt = paths.pretrained_checkpoint()
    if ckpt.is_file():
        return import_checkpoint(ckpt), f"{ckpt.name} (shared pretrained)"
    raise WeightsError("no model to benchmark: no packaged default model and no pretrained "
                       f"checkpoint at {ckpt}; pass --weights FILE")


def _cloud(arg: str | None):
    from .. import paths
    from ..data import normalize_unit_cube, read_cloud, synthetic_shape

    if arg is not None:
        return normalize_unit_cube(read_cloud(arg)), arg
    path = paths.data_dir() / DEFAULT_CLOUD
    if path.is_file():
        return normalize_unit_cube(read_cloud(path)), f"ModelNet40 {path.stem} (Wu et al., CVPR 2015)"
    return synthetic_shape("union", 8192, seed=0), "synthetic union shape (datasets not found)"


def make_extractors(methods, weights, bits: int) -> dict:
    """One backend per PointNetLK method ``lk-<backend>`` (float, torch, fixed at ``bits``)."""
    from .. import backends

    return {m: backends.create(m[3:], weights, **({"bits": bits} if m == "lk-fixed" else {}))
            for m in methods if m.startswith("lk-")}


def warm_up(methods, extractors: dict, cloud, seed: int) -> None:
    """One tiny run of each method, so imports (scipy's kd-tree) and BLAS start-up stay out of
    the measurements."""
    from ..data import resample
    from ..registration import PointNetLK, icp

    warm = resample(cloud, 64, seed=seed)
    for m in methods:
        if m.startswith("lk-"):
            PointNetLK(extractors[m], max_iter=1).register(warm, warm)
        else:
            icp(warm, warm, nn=m.split("-")[1], max_iter=1)


def run(args) -> int:
    import numpy as np

    from ..data import resample
    from ..errors import InputError
    from ..geometry import perturb, registration_errors
    from ..registration import PointNetLK, icp

    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--sizes: expected comma-separated integers, got {args.sizes!r}") from None
    if not sizes or min(sizes) < 3:
        raise InputError("--sizes: every N must be at least 3")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InputError(f"--methods: unknown {unknown}; choose from {', '.join(METHODS)}")
    if args.repeat < 1:
        raise InputError("--repeat must be at least 1")

    cloud, cloud_desc = _cloud(args.cloud)
    extractors = {}
    model_desc = "-"
    if any(m.startswith("lk-") for m in methods):
        weights, model_desc = _model(args.weights)
        extractors = make_extractors(methods, weights, args.bits)
    warm_up(methods, extractors, cloud, args.seed)

    print(f"cloud: {cloud_desc}, {cloud.shape[0]} points, unit cube; perturbation "
          f"{args.angle:g} deg, translation U[0, 0.3), seed {args.seed}")
    print(f"model: {model_desc}; fixed backend W={args.bits}; max_iter 20; "
          f"fastest of {args.repeat} run(s)")
    header = (f"{'N':>6} {'method':<11} {'time [s]':>9} {'features [s]':>12} {'calls':>5} "
              f"{'iters':>5} {'rot err [deg]':>13} {'us/point':>9}")
    print(header)
    print("-" * len(header))
    # per method and N: (N, time, units of work: extractions or ICP passes)
    table: dict[str, list[tuple[int, float, int]]] = {m: [] for m in methods}
    for n in sizes:
        tmpl = resample(cloud, n, seed=args.seed)
        src, T_gt = perturb(tmpl, args.angle, 0.3, seed=args.seed)
        for m in methods:
            best = None
            for _ in range(args.repeat):
                if m.startswith("lk-"):
                    r = PointNetLK(extractors[m]).register(tmpl, src)
                else:
                    r = icp(tmpl, src, nn=m.split("-")[1])
                if best is None or r.time_s < best.time_s:
                    best = r
            rot, _ = registration_errors(best.transform, T_gt)
            units = best.extractor_calls if m.startswith("lk-") else best.iterations + 1
            table[m].append((n, best.time_s, units))
            feat = f"{best.time_features_s:12.4f}" if m.startswith("lk-") else f"{'-':>12}"
            print(f"{n:6d} {m:<11} {best.time_s:9.4f} {feat} {best.extractor_calls:5d} "
                  f"{best.iterations:5d} {rot:13.4f} {1e6 * best.time_s / n:9.2f}", flush=True)
    for be in extractors.values():
        be.close()

    print()
    print("time per unit of work: per feature extraction (PointNetLK) or per iteration (ICP), in ms;")
    print("(xR) is the ratio to the previous N: 2 for time linear in N, 4 for quadratic")
    print(f"{'N':>6} " + " ".join(f"{m:>17}" for m in methods))
    per_unit: dict[str, list[float]] = {m: [] for m in methods}
    for i, n in enumerate(sizes):
        cells = []
        for m in methods:
            _, t, units = table[m][i]
            per_unit[m].append(t / max(units, 1))
            ratio = (f"(x{per_unit[m][-1] / per_unit[m][-2]:.2f})" if i and sizes[i] == 2 * sizes[i - 1]
                     else "")
            cells.append(f"{1e3 * per_unit[m][-1]:9.3f} {ratio:>7}")
        print(f"{n:6d} " + " ".join(cells))
    if len(sizes) > 1:
        ns = np.array(sizes, dtype=float)
        for m in methods:
            y = np.array(per_unit[m])
            slope, intercept = np.polyfit(ns, y, 1)
            resid = y - (slope * ns + intercept)
            r2 = 1.0 - np.sum(resid ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300)
            unit = "extraction" if m.startswith("lk-") else "iteration"
            print(f"{m}: time per {unit} ~ {intercept * 1e3:.3f} ms + {slope * 1e6:.3f} us x N "
                  f"(least squares, R^2 = {r2:.4f})")
    return 0
