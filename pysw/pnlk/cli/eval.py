"""``pnlk eval``: the paper's accuracy experiments, as CSV and PNG. The experiments live in
:mod:`pnlk.eval`; this module parses their options.

* ``pnlk eval accuracy``: rotation and translation error against theta per method on the same
  pairs (Sec. V-A, Fig. 7), for the seen or the unseen class half, under the paper's protocol or
  a realistic one (``--protocol resampled|noisy|partial``) (:mod:`pnlk.eval.accuracy`).
* ``pnlk eval quant``: the same against the word width W = 16..32 of the fixed backend (Fig. 11)
  and in mixed formats, with the saturation counts of each format (:mod:`pnlk.eval.quant`).
* ``pnlk eval variants``: PointNetLK's Jacobians and stopping rules on one backend
  (:mod:`pnlk.eval.variants`).
* ``pnlk eval scans``: the Stanford Bunny range-scan pairs against their bun.conf ground truth
  (:mod:`pnlk.eval.scans`).
"""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="reproduce the paper's accuracy figures (CSV + PNG)",
                       description="Evaluation on ModelNet40 pairs (Wu et al., CVPR 2015) made "
                                   "as in the paper's Sec. V-A. See docs/results.md.")
    esub = p.add_subparsers(dest="eval_command", metavar="EXPERIMENT")
    esub.required = True
    _accuracy_parser(esub)
    _scans_parser(esub)
    _quant_parser(esub)
    _variants_parser(esub)


def _accuracy_parser(esub) -> None:
    from ..eval.accuracy import DEFAULT_METHODS
    from ..registration.methods import KEYS_HELP

    a = esub.add_parser("accuracy", help="errors vs theta per method (Fig. 7)",
                        description="Register every (sample, theta) pair with each method and "
                                    "write one CSV row per pair and method, a summary and a plot "
                                    "of median and mean errors against theta.")
    _common(a)
    a.add_argument("--methods", default=DEFAULT_METHODS,
                   help=f"comma-separated, of {KEYS_HELP}; rtl with --rtl (default "
                        f"{DEFAULT_METHODS})")
    a.add_argument("--rtl", action="store_true",
                   help="also run PointNetLK on the rtl backend (Verilator; --rtl-method), on the "
                        "subset --rtl-pairs x --rtl-angles; fails with a message if it cannot start")
    a.add_argument("--rtl-method", default=None, metavar="KEY",
                   help="rtl: the method the rtl backend runs, rtl<W> or rtl-<format>, optionally "
                        ":JACOBIAN[:STOP] (e.g. rtl32:analytic:resolution); it is compared with "
                        "its fixed twin (fixed32:analytic:resolution) where --methods has it "
                        "(default rtl32)")
    a.add_argument("--rtl-pairs", default="2", metavar="K",
                   help="rtl: the first K samples, or 'all' (default 2); first repeat only")
    a.add_argument("--rtl-angles", default="10,30,50",
                   help="rtl: these angles, a subset of --angles, or 'all' (default 10,30,50)")
    a.add_argument("--resume", action="store_true",
                   help="go on with an interrupted run: pairs recorded in --out-dir's "
                        "accuracy_<split>.journal.jsonl are not run again")
    a.add_argument("--replot", action="store_true",
                   help="only redraw the PNG from the CSV and JSON already in --out-dir")
    a.set_defaults(func=run_accuracy)


def _scans_parser(esub) -> None:
    from ..eval.scans import DEFAULT_SCAN_METHODS

    sc = esub.add_parser("scans", help="register real range scans (Stanford Bunny) with bun.conf ground truth",
                         description="Register every ordered pair of the Stanford Bunny range scans "
                                     "bun000, bun045 and bun090 (Stanford 3D Scanning Repository) with "
                                     "each method, against the poses of bun.conf. Both clouds are put "
                                     "into the template's unit cube; errors are reported in degrees "
                                     "and millimetres.")
    sc.add_argument("--weights", metavar="FILE", default=None,
                    help="weights .npz or a PyTorch checkpoint .pth (default: the packaged model)")
    sc.add_argument("--data", metavar="DIR", default=None,
                    help="datasets directory holding bunny/data (default PNLK_DATA or ../shared/data)")
    sc.add_argument("--methods", default=DEFAULT_SCAN_METHODS,
                    help=f"comma-separated, as for accuracy (default {DEFAULT_SCAN_METHODS})")
    sc.add_argument("--num-points", type=int, default=1024, metavar="N", help="points per scan (default 1024)")
    sc.add_argument("--max-iter", type=int, default=20, help="most iterations (default 20)")
    sc.add_argument("--xtol", type=float, default=1e-7, help="stop when ||xi|| < xtol (default 1e-7)")
    sc.add_argument("--repeats", type=int, default=1, metavar="R",
                    help="samplings of each pair (default 1)")
    sc.add_argument("--seed", type=int, default=0, help="seed of the resampling (default 0)")
    sc.add_argument("--out-dir", default="build/eval", metavar="DIR",
                    help="where scans_bunny.csv, .png and .json go (default build/eval)")
    sc.set_defaults(func=run_scans)


def _quant_parser(esub) -> None:
    from ..eval.quant import DEFAULT_BITS, DEFAULT_MIXED

    q = esub.add_parser("quant", help="errors vs word width W of the fixed backend (Fig. 11)",
                        description="Register the pairs with the fixed backend at each W "
                                    "(F = W/2 - 1), in the mixed formats of --formats and with "
                                    "float, and count saturations per format.")
    _common(q, default_samples=6)
    q.add_argument("--bits", default=DEFAULT_BITS,
                   help=f"comma-separated uniform word widths, 16..32 (default {DEFAULT_BITS})")
    q.add_argument("--formats", default=",".join(DEFAULT_MIXED),
                   help="comma-separated mixed formats aWA[fFA]wWW[fF1-...-FL] (docs/"
                        f"fixed_point.md; default {','.join(DEFAULT_MIXED)}; '' for none)")
    q.add_argument("--no-float", action="store_true", help="leave out the float reference")
    q.set_defaults(func=run_quant)


def _variants_parser(esub) -> None:
    v = esub.add_parser("variants", help="Jacobian x stopping rule: extractions and errors",
                        description="Register the pairs with PointNetLK on one backend for every "
                                    "combination of --jacobians and --stops; print the errors, "
                                    "the extractions per registration and why each run stopped, "
                                    "and write variants_<split>.csv/.png/.json.")
    _common(v)
    v.add_argument("--backend", default="fixed32",
                   help="float, torch or fixed<W> (default fixed32)")
    v.add_argument("--jacobians", default="backward,central,analytic",
                   help="comma-separated: backward, central, analytic (default all three)")
    v.add_argument("--stops", default="xtol,resolution",
                   help="comma-separated stopping rules: xtol, resolution (default both)")
    v.add_argument("--variants", default=None, metavar="JAC:STOP[:PASSES],...",
                   help="instead of every combination of --jacobians and --stops, these "
                        "(e.g. backward:xtol,analytic:resolution,hybrid:resolution:winners; "
                        "PASSES all or winners, docs/registration.md)")
    v.add_argument("--name", default=None,
                   help="file stem in --out-dir (default variants_<split>, or _<backend> added "
                        "for a backend other than fixed32)")
    v.set_defaults(func=run_variants)


def _common(p: argparse.ArgumentParser, default_samples: int | None = None) -> None:
    _data_options(p, default_samples)
    _protocol_options(p)
    p.add_argument("--out-dir", default="build/eval", metavar="DIR",
                   help="where the CSV, PNG and JSON go (default build/eval)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="run the pairs as tasks on a local Dask cluster of N worker processes "
                        "(each with its own simulator for rtl); the CSV is the serial one")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the pairs on an existing Dask cluster, e.g. tcp://host:8786 "
                        "(`dask scheduler`, `dask worker ADDRESS`; see docs/results.md)")


def _data_options(p: argparse.ArgumentParser, default_samples: int | None) -> None:
    from ..eval.pairs import DEFAULT_ANGLES, SPLITS

    p.add_argument("--weights", metavar="FILE", default=None,
                   help="weights .npz or a PyTorch checkpoint .pth (default: the packaged model)")
    p.add_argument("--data", metavar="DIR", default=None,
                   help="datasets directory holding modelnet40/ (default PNLK_DATA or ../shared/data)")
    p.add_argument("--split", choices=SPLITS, default="unseen",
                   help="unseen: the class half the model was NOT trained on (generalisation); "
                        "seen: its training half (default unseen)")
    p.add_argument("--train-half", choices=("half1", "half2"), default=None,
                   help="the model's training half (default: from the weights file, else half1)")
    p.add_argument("--samples", type=int, default=default_samples, metavar="K",
                   help="use the first K shapes of the split, meshes first (default "
                        + ("all" if default_samples is None else str(default_samples)) + ")")
    p.add_argument("--angles", default=",".join(str(a) for a in DEFAULT_ANGLES),
                   help="initial rotation angles theta in degrees (default 0..90 by 10, and 45)")
    p.add_argument("--num-points", type=int, default=1024, metavar="N", help="points per cloud (default 1024)")
    p.add_argument("--max-iter", type=int, default=20, help="most iterations (default 20)")
    p.add_argument("--xtol", type=float, default=1e-7, help="stop when ||xi|| < xtol (default 1e-7)")
    p.add_argument("--seed", type=int, default=0, help="seed of the resampling and the perturbations")


def _protocol_options(p: argparse.ArgumentParser) -> None:
    from ..eval.pairs import PROTOCOLS, Protocol

    d = Protocol()
    p.add_argument("--protocol", choices=PROTOCOLS, default="same",
                   help="how the source is made: same (the template's points moved, the paper's "
                        "protocol), resampled (an independent sample of the shape), noisy "
                        "(resampled + Gaussian noise and outliers), partial (one side of the "
                        "shape, as a range scan sees it) (default same)")
    p.add_argument("--sigma", type=float, default=d.sigma, metavar="S",
                   help=f"noisy: noise standard deviation per axis, unit-cube units (default {d.sigma:g})")
    p.add_argument("--outliers", type=float, default=d.outliers, metavar="RATE",
                   help=f"noisy: share of source points replaced by outliers (default {d.outliers:g})")
    p.add_argument("--keep", type=float, default=d.keep, metavar="F",
                   help=f"partial: share of the surface the source keeps (default {d.keep:g})")
    p.add_argument("--repeats", type=int, default=1, metavar="R",
                   help="pairs per shape and angle, each with its own samples and perturbation (default 1)")


def run_accuracy(args) -> int:
    from ..eval import accuracy
    from ..eval.experiment import EvalSettings

    settings = EvalSettings.from_args(args)
    if args.replot:
        return accuracy.replot(settings)
    rtl = accuracy.RtlOptions(args.rtl, args.rtl_method, args.rtl_pairs, args.rtl_angles)
    return accuracy.run(settings, args.methods, rtl, resume=args.resume)


def run_quant(args) -> int:
    from ..eval import quant
    from ..eval.experiment import EvalSettings

    return quant.run(EvalSettings.from_args(args), args.bits, args.formats, not args.no_float)


def run_variants(args) -> int:
    from ..eval import variants
    from ..eval.experiment import EvalSettings

    return variants.run(EvalSettings.from_args(args), args.backend, args.jacobians, args.stops,
                        args.variants, args.name)


def run_scans(args) -> int:
    from ..eval import scans
    from ..eval.experiment import say

    return scans.run(args.weights, args.data, args.methods, args.num_points, args.max_iter,
                     args.xtol, args.repeats, args.seed, args.out_dir, log=say)
