"""``pnlk register``: align a source cloud onto a template with PointNetLK or ICP."""

from __future__ import annotations

from .common import add_backend_options


def add_parser(sub) -> None:
    from ..registration import DEFAULT_MAX_ITER, JACOBIANS, NN_METHODS

    p = sub.add_parser(
        "register", help="register a source cloud onto a template (PointNetLK or ICP)",
        description="Estimate the rigid transform that maps SOURCE onto TEMPLATE and print it "
                    "with the iterations and the time (feature extraction vs the rest).")
    p.add_argument("template", help="template cloud (.ply, .off, .txt or .npy)")
    p.add_argument("source", help="source cloud (.ply, .off, .txt or .npy)")
    p.add_argument("--method", choices=("pointnetlk", "icp"), default="pointnetlk",
                   help="registration method (default pointnetlk)")
    add_backend_options(p)
    p.add_argument("--icp-nn", choices=NN_METHODS, default="kdtree",
                   help="ICP correspondence search: brute force O(N^2) or kd-tree (default kdtree)")
    p.add_argument("--max-iter", type=int, default=DEFAULT_MAX_ITER, metavar="K",
                   help=f"most iterations (default {DEFAULT_MAX_ITER})")
    p.add_argument("--xtol", type=float, default=1e-7,
                   help="stop when the update's twist norm is below this (default 1e-7)")
    p.add_argument("--jacobian", choices=JACOBIANS, default="backward",
                   help="PointNetLK finite differences: backward (6 extractions) or central (12)")
    p.add_argument("--delta", type=float, default=1e-2,
                   help="PointNetLK finite-difference step (default 1e-2)")
    p.add_argument("--num-points", type=int, default=None, metavar="N",
                   help="resample both clouds to exactly N points (seeded)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the resampling (template: S, source: S+1; default 0)")
    p.add_argument("--normalize", action="store_true",
                   help="scale both clouds by the template's unit-cube normalisation before "
                        "registering (for clouds far from unit size, e.g. scans in metres); the "
                        "transform is mapped back to the original units")
    p.add_argument("--gt", metavar="GT.json", default=None,
                   help="ground truth (from `pnlk perturb`): also print the errors")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    import numpy as np

    from .. import backends
    from ..data import Normalization, read_ground_truth, resample
    from ..errors import InputError
    from ..geometry import registration_errors
    from ..registration import PointNetLK, icp
    from .common import backend_config, core_report, load_cloud_arg, print_core_report

    T_gt = read_ground_truth(args.gt) if args.gt else None
    if args.method == "icp" and (args.weights is not None or args.backend != "float"):
        raise InputError("--backend/--weights apply to --method pointnetlk, not icp")
    config = backend_config(args) if args.method == "pointnetlk" else {}
    template = load_cloud_arg(args.template)
    source = load_cloud_arg(args.source)
    if args.num_points is not None:
        template = resample(template, args.num_points, seed=args.seed)
        source = resample(source, args.num_points, seed=args.seed + 1)
    norm = Normalization.unit_cube(template) if args.normalize else None
    tmpl_in = norm.apply(template) if norm else template
    src_in = norm.apply(source) if norm else source

    backend_desc = None
    core = None
    simulated = args.backend == "rtl" or getattr(args, "sim", False)
    if args.method == "pointnetlk":
        with backends.create(args.backend, args.weights, **config) as be:
            backend_desc = be.describe()
            lk = PointNetLK(be, max_iter=args.max_iter, xtol=args.xtol, delta=args.delta,
                            jacobian=args.jacobian)
            result = lk.register(tmpl_in, src_in)
            core = core_report(be)
    else:
        result = icp(tmpl_in, src_in, nn=args.icp_nn, max_iter=args.max_iter, xtol=args.xtol)
    T = norm.transform_to_original(result.transform) if norm else result.transform

    out = result.to_dict()
    out["transform"] = T.tolist()
    out.update(backend=backend_desc, template_points=int(template.shape[0]),
               source_points=int(source.shape[0]), normalized=bool(norm))
    if core:
        out.update(core, core_simulated=simulated)
    if T_gt is not None:
        rot, trans = registration_errors(T, T_gt)
        out.update(rot_err_deg=rot, trans_err=trans)
    if args.json:
        print(json.dumps(out))
        return 0

    what = f"pointnetlk ({args.jacobian}, {backend_desc})" if backend_desc else f"icp ({args.icp_nn})"
    print(f"{what}: template {template.shape[0]} points, source {source.shape[0]} points"
          + (" (normalised to the template's unit cube)" if norm else ""))
    print("transform (source -> template):")
    for row in np.asarray(T):
        print("  " + " ".join(f"{v:12.6f}" for v in row))
    print(f"iterations: {result.iterations}, converged: {'yes' if result.converged else 'no'} "
          f"({result.reason})")
    if args.method == "pointnetlk":
        print(f"extractor calls: {result.extractor_calls}")
        print(f"time: {result.time_s:.4f} s (feature extraction {result.time_features_s:.4f} s, "
              f"other {result.time_other_s:.4f} s)")
        print_core_report(core, simulated)
    else:
        print(f"time: {result.time_s:.4f} s")
    if T_gt is not None:
        print(f"rotation error: {out['rot_err_deg']:.4f} deg")
        print(f"translation error: {out['trans_err']:.6f}")
    return 0
