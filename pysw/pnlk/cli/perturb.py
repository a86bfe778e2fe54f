"""``pnlk perturb``: the paper's perturbation of a cloud, with its ground truth beside it."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser(
        "perturb", help="rotate and translate a cloud by a seeded random perturbation",
        description="Rotate a cloud about a random axis by a fixed angle, then translate it by a "
                    "vector with elements drawn from U[0, MAX_TRANS). Writes SOURCE.npy and, "
                    "beside it, SOURCE.gt.json: the 4x4 transform mapping SOURCE back onto "
                    "CLOUD and its twist (rotation first).")
    p.add_argument("cloud", help="input cloud (.ply, .off, .txt or .npy)")
    p.add_argument("--angle", type=float, required=True, metavar="DEG",
                   help="rotation angle in degrees, 0..180")
    p.add_argument("--max-trans", type=float, default=0.3, metavar="T",
                   help="translation elements are drawn from U[0, T) (default 0.3)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--num-points", type=int, default=None, metavar="N",
                   help="resample the cloud to exactly N points first (seeded)")
    p.add_argument("--normalize", action="store_true",
                   help="put the cloud into the unit cube first (mean at 0, largest side 1; the "
                        "paper's ModelNet preprocessing), so --max-trans is in those units")
    p.add_argument("--template-out", metavar="TEMPLATE.npy", default=None,
                   help="also write the template that was perturbed (after --num-points and "
                        "--normalize), which the ground truth maps SOURCE onto")
    p.add_argument("-o", "--output", required=True, metavar="SOURCE.npy", help="output .npy")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    import numpy as np

    from ..data import gt_path_for, normalize_unit_cube, resample, write_ground_truth
    from ..errors import InputError
    from ..geometry import perturb, rotation_angle_deg
    from .common import load_cloud_arg

    out = Path(args.output)
    tmpl_out = Path(args.template_out) if args.template_out else None
    for p in (out, tmpl_out):
        if p is not None and p.suffix != ".npy":
            raise InputError(f"outputs must be .npy files, got {p.name}")
    points = load_cloud_arg(args.cloud)
    if args.normalize:
        points = normalize_unit_cube(points)
    if args.num_points is not None:
        points = resample(points, args.num_points, seed=args.seed)
    source, T_src_to_tmpl = perturb(points, args.angle, args.max_trans, seed=args.seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.save(out, source)
    if tmpl_out is not None:
        tmpl_out.parent.mkdir(parents=True, exist_ok=True)
        np.save(tmpl_out, points)
    gt = write_ground_truth(
        gt_path_for(out), T_src_to_tmpl, template=str(tmpl_out or args.cloud), cloud=str(args.cloud),
        source=str(out), angle_deg=args.angle, max_trans=args.max_trans, seed=args.seed,
        num_points=int(source.shape[0]), normalized=bool(args.normalize))
    t = -T_src_to_tmpl[:3, :3].T @ T_src_to_tmpl[:3, 3]
    print(f"perturbed {args.cloud} ({source.shape[0]} points): rotated "
          f"{rotation_angle_deg(T_src_to_tmpl[:3, :3]):.4g} deg, translated "
          f"[{', '.join(f'{v:.4f}' for v in t)}] -> {out}")
    if tmpl_out is not None:
        print(f"template (the cloud as perturbed) -> {tmpl_out}")
    print(f"ground truth (source -> {'template' if tmpl_out else 'cloud'}) -> {gt}")
    return 0
