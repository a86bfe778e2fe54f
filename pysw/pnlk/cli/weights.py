"""``pnlk weights``: import checkpoints and inspect weights files."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("weights", help="import or inspect weights files")
    wsub = p.add_subparsers(dest="weights_command", metavar="ACTION")
    wsub.required = True
    imp = wsub.add_parser("import", help="convert a PyTorch checkpoint to a pnlk .npz",
                          description="Detect the layout of a PyTorch PointNet checkpoint and "
                                      "write its raw per-layer parameters as a pnlk weights file.")
    imp.add_argument("checkpoint", help=".pth checkpoint (e.g. PointNetLK_Revisited)")
    imp.add_argument("-o", "--output", required=True, metavar="MODEL.npz")
    imp.set_defaults(func=run_import)
    info = wsub.add_parser("info", help="print the widths and parameter ranges of a weights file")
    info.add_argument("weights", help="weights .npz")
    info.set_defaults(func=run_info)


def run_import(args) -> int:
    from ..model.checkpoint import import_checkpoint

    w = import_checkpoint(args.checkpoint)
    path = w.save(args.output)
    print(f"imported {args.checkpoint} ({w.meta.get('layout')} layout): widths "
          f"{'-'.join(map(str, w.widths))}, {w.num_layers} layers -> {path}")
    return 0


def run_info(args) -> int:
    import numpy as np

    from ..model import load_weights

    w = load_weights(args.weights)
    f = w.fold()
    print(f"{args.weights}: widths {'-'.join(map(str, w.widths))} ({w.num_layers} layers)")
    for i, (lw, lb) in enumerate(zip(f.weights, f.biases), start=1):
        print(f"  layer {i}: folded |W'| max {np.abs(lw).max():.4g}, |b'| max {np.abs(lb).max():.4g}")
    if w.meta:
        print(f"  meta: {w.meta}")
    return 0
