"""``pnlk features``: the global feature of one cloud."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import add_backend_options, backend_config, load_cloud_arg


def add_parser(sub) -> None:
    p = sub.add_parser("features", help="write the PointNet global feature of a cloud",
                       description="Compute the global feature phi (K values) of an (N, 3) cloud.")
    p.add_argument("cloud", help="input cloud (N, 3)")
    add_backend_options(p)
    p.add_argument("--raw", action="store_true",
                   help="write the integer words of an integer backend (int64), not reals")
    p.add_argument("-o", "--output", required=True, metavar="OUT.npy", help="output .npy")
    p.add_argument("--stats", action="store_true",
                   help="print per-layer saturation counts (fixed backend)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import backends
    from ..cloud import as_cloud
    from ..errors import InputError

    points = as_cloud(load_cloud_arg(args.cloud), name=args.cloud)
    config = backend_config(args)
    out = Path(args.output)
    if out.suffix != ".npy":
        raise InputError(f"output must be a .npy file, got {out.name}")
    with backends.create(args.backend, args.weights, **config) as be:
        if args.raw:
            phi = be.features_raw(points)
        else:
            phi = be.features(points)
        out.parent.mkdir(parents=True, exist_ok=True)
        np.save(out, phi)
        kind = "integer words" if args.raw else "values"
        print(f"{be.describe()}: {points.shape[0]} points -> {phi.shape[0]} feature {kind}, "
              f"max {phi.max():.6g}, wrote {out}")
        from .common import core_report, print_core_report

        print_core_report(core_report(be), simulated=args.backend == "rtl" or args.sim)
        stats = getattr(be, "last_stats", None)
        if args.stats and stats is not None:
            print(stats.report())
    return 0
