"""``pnlk register``: align a source cloud onto a template with PointNetLK or ICP."""

from __future__ import annotations

from ..options import add_stage_options
from .common import add_backend_options


def add_parser(sub) -> None:
    from ..registration import DEFAULT_MAX_ITER, JACOBIANS, NN_METHODS
    from ..registration.lk import PASSES, STOP_RULES

    p = sub.add_parser(
        "register", help="register a source cloud onto a template (PointNetLK or ICP)",
        description="Estimate the rigid transform that maps SOURCE onto TEMPLATE and print it "
                    "with the iterations and the time (feature extraction vs the rest).")
    p.add_argument("template", help="template cloud (.ply, .off, .txt or .npy)")
    p.add_argument("source", help="source cloud (.ply, .off, .txt or .npy)")
    p.add_argument("--method", choices=("pointnetlk", "icp", "icp-plane"), default="pointnetlk",
                   help="registration method: PointNetLK in its pipeline (the stage options), "
                        "point-to-point ICP, or the fine stage alone (robust point-to-plane ICP "
                        "from the centroid alignment) (default pointnetlk)")
    add_backend_options(p)
    add_stage_options(p)
    p.add_argument("--icp-nn", choices=NN_METHODS, default="kdtree",
                   help="ICP correspondence search: brute force O(N^2) or kd-tree (default kdtree)")
    p.add_argument("--max-iter", type=int, default=DEFAULT_MAX_ITER, metavar="K",
                   help=f"most iterations (default {DEFAULT_MAX_ITER})")
    p.add_argument("--xtol", type=float, default=1e-7,
                   help="stop when the update's twist norm is below this (default 1e-7; "
                        "PointNetLK: the rule of --stop xtol)")
    p.add_argument("--stop", choices=STOP_RULES, default="auto",
                   help="PointNetLK stopping rule: xtol, or resolution (the update is within what "
                        "one LSB of the features resolves, or the residual stopped decreasing); "
                        "auto = resolution on integer backends, xtol on float ones (default)")
    p.add_argument("--jacobian", choices=JACOBIANS, default="backward",
                   help="PointNetLK Jacobian: backward (6 extra extractions) or central (12) "
                        "finite differences, analytic (none: the template's extraction also "
                        "returns the max-pool's arg-max) or hybrid (3: translations, rotation "
                        "columns by the arg-max lever arms); default backward")
    p.add_argument("--passes", choices=PASSES, default="all",
                   help="PointNetLK passes: all (every pass extracts the whole source; default) "
                        "or winners (after a whole pass with the arg-max, only the points it "
                        "selected; a stop is checked on the whole cloud; docs/registration.md)")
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

    from .. import backends
    from ..data import read_ground_truth
    from ..errors import InputError
    from ..registration.methods import parse_method
    from ..registration.session import format_report, load_pairs, register_pair
    from ..options import stages_from_args
    from .common import backend_config, core_report, print_core_report

    T_gt = read_ground_truth(args.gt) if args.gt else None
    if args.method != "pointnetlk" and (args.weights is not None or args.backend != "float"):
        raise InputError(f"--backend/--weights apply to --method pointnetlk, not {args.method}")
    config = backend_config(args) if args.method == "pointnetlk" else {}
    (pair,) = load_pairs(args.template, args.source, num_points=args.num_points, seed=args.seed,
                         normalize=args.normalize, T_gt=T_gt)
    core = None
    simulated = args.backend == "rtl" or getattr(args, "sim", False)
    if args.method == "pointnetlk":
        with backends.create(args.backend, args.weights, **config) as be:
            backend_desc = be.describe()
            method = parse_method(backend_method_key(args)).with_options(args.jacobian, args.stop,
                                                                          args.passes)
            method = method.with_stages(stages_from_args(args))
            stages = "".join(f" + {s}" for s in method.stages.names)
            rep = register_pair(pair, method, be,
                                describe=f"pointnetlk ({args.jacobian}, {backend_desc}){stages}",
                                max_iter=args.max_iter, xtol=args.xtol, delta=args.delta)
            core = core_report(be)
    elif args.method == "icp-plane":
        backend_desc = None
        rep = register_pair(pair, parse_method("icp-plane"),
                            describe="icp-plane (robust point-to-plane, from the centroids)")
    else:
        backend_desc = None
        rep = register_pair(pair, parse_method("icp" if args.icp_nn == "kdtree" else "icp-brute"),
                            describe=f"icp ({args.icp_nn})", max_iter=args.max_iter,
                            xtol=args.xtol)
    if args.json:
        out = rep.to_dict()
        out.update(backend=backend_desc, normalized=bool(pair.norm))
        if core:
            out.update(core, core_simulated=simulated)
        print(json.dumps(out))
        return 0
    print(f"{rep.method}: template {rep.template_points} points, source {rep.source_points} points"
          + (" (normalised to the template's unit cube)" if pair.norm else ""))
    print("\n".join(format_report(rep)))
    res = rep.result
    if args.method == "pointnetlk":
        print(f"time: {res.time_s:.4f} s (feature extraction {res.time_features_s:.4f} s, "
              f"other {res.time_other_s:.4f} s)")
        print_core_report(core, simulated)
    else:
        print(f"time: {res.time_s:.4f} s")
    return 0


def backend_method_key(args) -> str:
    """The method name (pnlk.registration.methods) of PointNetLK on ``--backend`` in the format
    options' formats (``fixed32``, ``fixed-a27f15w18``)."""
    from ..registration.methods import method_for
    from .common import format_from_args

    if args.backend in ("float", "torch"):
        return args.backend
    fmt = format_from_args(args)
    return f"{args.backend}{fmt.bits}" if fmt.is_uniform else method_for(args.backend, fmt).key
