"""``pnlk eval``: the paper's accuracy experiments, as CSV and PNG.

* ``pnlk eval accuracy``: rotation and translation error against theta for PointNetLK on several
  backends and ICP, on the same pairs (Sec. V-A, Fig. 7), for the seen or the unseen class half,
  under the paper's protocol or a realistic one (``--protocol resampled|noisy|partial``).
* ``pnlk eval quant``: the same against the word width W = 16..32 of the fixed backend (Fig. 11)
  and in mixed formats (activations W_a, weights W_w: a27f15w18, ...), with the saturation counts
  of each format.
* ``pnlk eval variants``: PointNetLK's Jacobians (backward, central, analytic) and stopping rules
  (xtol, resolution) on one backend: extractions per registration (a histogram), why each run
  stopped, and the errors.
* ``pnlk eval scans``: the Stanford Bunny range-scan pairs against their bun.conf ground truth.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="reproduce the paper's accuracy figures (CSV + PNG)",
                       description="Evaluation on ModelNet40 pairs (Wu et al., CVPR 2015) made "
                                   "as in the paper's Sec. V-A. See docs/results.md.")
    esub = p.add_subparsers(dest="eval_command", metavar="EXPERIMENT")
    esub.required = True

    a = esub.add_parser("accuracy", help="errors vs theta per method (Fig. 7)",
                        description="Register every (sample, theta) pair with each method and "
                                    "write one CSV row per pair and method, a summary and a plot "
                                    "of median and mean errors against theta.")
    _common(a)
    a.add_argument("--methods", default="float,fixed32,fixed20,icp,icp-centered",
                   help="comma-separated, of float, torch, fixed<W> (fixed32, fixed20, ...), icp "
                        "(kd-tree), icp-brute, icp-centered (kd-tree ICP from the centroid "
                        "alignment); rtl with --rtl (default float,fixed32,fixed20,icp,icp-centered)")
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
    sc.add_argument("--methods", default="float,fixed32,icp,icp-centered",
                    help="comma-separated, as for accuracy (default float,fixed32,icp,icp-centered)")
    sc.add_argument("--num-points", type=int, default=1024, metavar="N", help="points per scan (default 1024)")
    sc.add_argument("--max-iter", type=int, default=20, help="most iterations (default 20)")
    sc.add_argument("--xtol", type=float, default=1e-7, help="stop when ||xi|| < xtol (default 1e-7)")
    sc.add_argument("--repeats", type=int, default=1, metavar="R",
                    help="samplings of each pair (default 1)")
    sc.add_argument("--seed", type=int, default=0, help="seed of the resampling (default 0)")
    sc.add_argument("--out-dir", default="build/eval", metavar="DIR",
                    help="where scans_bunny.csv, .png and .json go (default build/eval)")
    sc.set_defaults(func=run_scans)

    q = esub.add_parser("quant", help="errors vs word width W of the fixed backend (Fig. 11)",
                        description="Register the pairs with the fixed backend at each W "
                                    "(F = W/2 - 1), in the mixed formats of --formats and with "
                                    "float, and count saturations per format.")
    _common(q, default_samples=6)
    q.add_argument("--bits", default="16,20,24,28,32",
                   help="comma-separated uniform word widths, 16..32 (default 16,20,24,28,32)")
    q.add_argument("--formats", default=",".join(DEFAULT_MIXED),
                   help="comma-separated mixed formats aWA[fFA]wWW[fF1-...-FL] (docs/"
                        f"fixed_point.md; default {','.join(DEFAULT_MIXED)}; '' for none)")
    q.add_argument("--no-float", action="store_true", help="leave out the float reference")
    q.set_defaults(func=run_quant)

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
    v.add_argument("--variants", default=None, metavar="JAC:STOP,...",
                   help="instead of every combination of --jacobians and --stops, these "
                        "(e.g. backward:xtol,backward:resolution,analytic:resolution)")
    v.add_argument("--name", default=None,
                   help="file stem in --out-dir (default variants_<split>, or _<backend> added "
                        "for a backend other than fixed32)")
    v.set_defaults(func=run_variants)


#: The mixed formats of `pnlk eval quant`: a27 keeps W=32's F=15, a24 and a20 the activation
#: formats of the uniform W=24 and W=20; weights in 18 bits (one DSP48E2 per product).
DEFAULT_MIXED = ("a27f15w18", "a24f11w18", "a20f9w18")


def _common(p: argparse.ArgumentParser, default_samples: int | None = None) -> None:
    from ..eval.pairs import DEFAULT_ANGLES, PROTOCOLS, SPLITS, Protocol

    d = Protocol()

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
    p.add_argument("--out-dir", default="build/eval", metavar="DIR",
                   help="where the CSV, PNG and JSON go (default build/eval)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="run the pairs as tasks on a local Dask cluster of N worker processes "
                        "(each with its own simulator for rtl); the CSV is the serial one")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the pairs on an existing Dask cluster, e.g. tcp://host:8786 "
                        "(`dask scheduler`, `dask worker ADDRESS`; see docs/results.md)")


def _model(arg: str | None):
    from ..errors import WeightsError
    from ..model import default_weights_path, load_weights
    from ..model.checkpoint import import_checkpoint

    if arg is None:
        if not default_weights_path().is_file():
            raise WeightsError("no packaged default model is installed; pass --weights FILE "
                               "(made by `pnlk train` or `pnlk weights import`)")
        return load_weights(None), "packaged default model"
    p = Path(arg)
    return (import_checkpoint(p) if p.suffix in (".pth", ".pt") else load_weights(p)), str(p)


def _setup(args):
    from ..errors import InputError
    from ..eval import load_samples, make_pairs, parse_angles

    angles = parse_angles(args.angles)
    if args.num_points < 3:
        raise InputError(f"--num-points must be at least 3, got {args.num_points}")
    if args.max_iter < 0:
        raise InputError(f"--max-iter must be >= 0, got {args.max_iter}")
    from .. import paths

    mn = (Path(args.data) if args.data else paths.data_dir()) / "modelnet40"
    if not mn.is_dir():
        raise InputError(f"ModelNet40 not found: {mn} is not a directory (set --data or PNLK_DATA)")
    protocol = _protocol(args)
    if args.repeats < 1:
        raise InputError(f"--repeats must be at least 1, got {args.repeats}")
    weights, desc = _model(args.weights)
    half = args.train_half or (weights.meta.get("config") or {}).get("half") or "half1"
    samples = load_samples(args.split, half, args.data, args.num_points, args.samples, seed=args.seed)
    pairs = make_pairs(samples, angles, seed=args.seed, protocol=protocol, repeats=args.repeats)
    model = (f"{desc} ({'-'.join(map(str, weights.widths))}, {weights.meta.get('source', '?')}); "
             f"trained on ModelNet40 {half}")
    return weights, model, half, angles, samples, pairs


def _protocol(args):
    from ..eval.pairs import Protocol

    return Protocol(args.protocol, sigma=args.sigma, outliers=args.outliers, keep=args.keep)


def _stem(kind: str, args) -> str:
    """``accuracy_unseen`` for the paper's protocol, ``accuracy_unseen_resampled`` for another."""
    return f"{kind}_{args.split}" + ("" if args.protocol == "same" else f"_{args.protocol}")


def _describe(args, model, half, samples, angles) -> str:
    kinds = sorted({s.layout for s in samples})
    reps = f", {args.repeats} pairs per shape and angle" if args.repeats > 1 else ""
    return (f"model: {model}\n"
            f"protocol: {_protocol(args).describe()}{reps}\n"
            f"split: {args.split} ({'the training half' if args.split == 'seen' else 'the other half'}), "
            f"{len(samples)} ModelNet40 train-split shapes ({', '.join(kinds)}; Wu et al., CVPR 2015), "
            f"N = {args.num_points}, unit cube\n"
            f"perturbation: rotation about a random axis by theta = {', '.join(f'{a:g}' for a in angles)} "
            f"deg, translation U[0, 0.3)^3; max {args.max_iter} iterations, xtol {args.xtol:g}; "
            f"seed {args.seed}")


def _run_pairs(args, methods, weights, pairs, subsets=None, short=None, journal=None):
    """The rows of every pair (serially, or as Dask tasks with --workers/--scheduler) and, per
    fixed-point method, its saturation counts and extractions."""
    from ..errors import InputError
    from ..eval import Runner, run_all

    log = lambda s: print(s, flush=True)  # noqa: E731
    runner = Runner(methods, weights, max_iter=args.max_iter, xtol=args.xtol)
    if args.workers is not None or args.scheduler:
        from ..eval.distributed import client_for, run_all_distributed

        if args.workers is not None and args.scheduler:
            raise InputError("give either --workers (a local cluster) or --scheduler, not both")
        client, cluster = client_for(args.workers, args.scheduler, log)
        try:
            return run_all_distributed(pairs, runner, client, args.split, subsets, log=log,
                                       short=short, journal=journal)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    with runner:
        runner.open(log=log)
        rows = run_all(pairs, runner, args.split, subsets, log=log, short=short, journal=journal)
        counts = {m.name: {"stats": runner.backends[m.name].total_stats,
                           "calls": runner.backends[m.name].calls,
                           "fmt": runner.backends[m.name].fmt}
                  for m in methods if hasattr(runner.backends.get(m.name), "total_stats")}
    return rows, counts


def _fixed_twin(rtl):
    """The fixed-point method that computes what the rtl method ``rtl`` computes, bit for bit:
    the same format, Jacobian and stopping rule on the C++-free model of the core."""
    from ..eval import parse_method

    return parse_method("fixed" + rtl.key[len("rtl"):])


def _shapes(samples) -> str:
    return f"{len(samples)} shape{'' if len(samples) == 1 else 's'}"


def _print_table(summary, methods, angles, stat: str = "rot_median", title: str = "") -> None:
    print(title)
    w = max(14, max(len(m.key) for m in methods) + 2)
    print(f"{'theta':>6} " + "".join(f"{m.key:>{w}}" for m in methods))
    for a in angles:
        cells = []
        for m in methods:
            v = summary.get((m.name, a))
            cells.append(f"{v[stat]:>{w}.4g}" if v else f"{'-':>{w}}")
        print(f"{a:6g} " + "".join(cells))


def _json_summary(summary) -> list[dict]:
    return [{"method": k[0], "angle_deg": k[1], **v} for k, v in sorted(summary.items())]


def _protocol_note(protocol: str = "same", settings: dict | None = None) -> str:
    """How the sources were made, for a plot title: nothing for the paper's protocol."""
    return {"same": "", "resampled": ", sources resampled"}.get(
        protocol, f", {protocol} sources ({', '.join(f'{k} {v:g}' for k, v in (settings or {}).items())})")


def _accuracy_title(split: str, n_samples: int, num_points: int, half: str,
                    protocol: str = "same", settings: dict | None = None) -> str:
    how = _protocol_note(protocol, settings)
    return (f"PointNetLK vs ICP on ModelNet40, {split} classes ({n_samples} "
            f"shape{'' if n_samples == 1 else 's'}, N = {num_points}{how}); trained on {half}")


def _replot_accuracy(args) -> int:
    from ..errors import InputError
    from ..eval import summarize
    from ..eval.plots import plot_errors_vs_angle
    from ..eval.runner import method_from_name, read_csv

    out = Path(args.out_dir)
    stem = _stem("accuracy", args)
    rows = read_csv(out / f"{stem}.csv")
    try:
        meta = json.loads((out / f"{stem}.json").read_text())
    except (OSError, ValueError) as e:
        raise InputError(f"no results to redraw: {out / (stem + '.json')} ({e})") from None
    methods = [method_from_name(n) for n in dict.fromkeys(r["method"] for r in rows)]
    title = _accuracy_title(args.split, len(meta["samples"]), meta["num_points"], meta["train_half"],
                            meta.get("protocol", "same"), meta.get("protocol_settings"))
    png = plot_errors_vs_angle(summarize(rows), methods, out / f"{stem}.png", title,
                               shares=meta.get("protocol", "same") != "same")
    print(f"redrew {png} from {out / (stem + '.csv')}")
    return 0


def run_accuracy(args) -> int:
    from ..errors import InputError
    from ..eval import compare_transforms, parse_angles, parse_methods, summarize, write_csv
    from ..eval.runner import Journal
    from ..eval.plots import plot_errors_vs_angle

    if args.replot:
        return _replot_accuracy(args)
    methods = parse_methods(args.methods)
    if any(m.backend == "rtl" for m in methods):
        raise InputError("give the rtl backend with --rtl (it runs on a subset: --rtl-pairs, --rtl-angles)")
    if args.rtl_method is not None and not args.rtl:
        raise InputError("--rtl-method needs --rtl")
    rtl_pairs = None  # all
    if args.rtl and args.rtl_pairs != "all":
        try:
            rtl_pairs = int(args.rtl_pairs)
        except ValueError:
            raise InputError(f"--rtl-pairs: a number or 'all', got {args.rtl_pairs!r}") from None
        if rtl_pairs < 1:
            raise InputError(f"--rtl-pairs must be at least 1, got {args.rtl_pairs}")
    rtl_angles = parse_angles(args.rtl_angles) if args.rtl and args.rtl_angles != "all" else []
    weights, model, half, angles, samples, pairs = _setup(args)
    if args.rtl:
        rtl_pairs = len(samples) if rtl_pairs is None else rtl_pairs
        rtl_angles = rtl_angles or list(angles)
        missing = [a for a in rtl_angles if a not in angles]
        if missing:
            raise InputError(f"--rtl-angles {missing} are not among --angles")
    subsets = {}
    if args.rtl:
        from ..eval import parse_method

        rtl = parse_method(args.rtl_method or "rtl32")
        if rtl.backend != "rtl":
            raise InputError(f"--rtl-method: an rtl method (rtl32, rtl32:analytic:resolution, "
                             f"rtl-<format>), got {args.rtl_method!r}")
        methods.append(rtl)
        keep = {s.name for s in samples[:rtl_pairs]}
        subsets[rtl.name] = lambda p: p.sample.name in keep and p.angle in rtl_angles and p.repeat == 0
    print(_describe(args, model, half, samples, angles))
    print(f"methods: {', '.join(m.key for m in methods)}"
          + (f" (rtl on {min(rtl_pairs, len(samples))} sample(s) x {len(rtl_angles)} angle(s))"
             if args.rtl else ""), flush=True)
    out = Path(args.out_dir)
    stem = _stem("accuracy", args)
    journal = Journal(out / f"{stem}.journal.jsonl", resume=args.resume, settings={
        "model": model, "split": args.split, "train_half": half, "num_points": args.num_points,
        "max_iter": args.max_iter, "xtol": args.xtol, "seed": args.seed,
        "samples": [s.name for s in samples], "protocol": args.protocol,
        "protocol_settings": _protocol(args).settings(), "repeats": args.repeats})
    if len(journal):
        print(f"resuming: {len(journal)} pair(s) recorded in {journal.path}", flush=True)
    rows, _ = _run_pairs(args, methods, weights, pairs, subsets, journal=journal)
    csv_path = write_csv(rows, out / f"{stem}.csv")
    summary = summarize(rows)
    print()
    _print_table(summary, methods, angles, "rot_median", "median rotation error [deg]")
    _print_table(summary, methods, angles, "trans_median", "median translation error [unit cube]")
    _print_table(summary, methods, angles, "ok_1deg", "share of pairs with rotation error < 1 deg")
    _print_table(summary, methods, angles, "ok_2deg", "share of pairs with rotation error < 2 deg")
    extra = {}
    lk = [m for m in methods if m.backend == "float"] or [m for m in methods if m.kind == "lk"]
    icp = [m for m in methods if m.kind == "icp"]
    if lk and icp:
        ahead = [a for a in angles if (lk[0].name, a) in summary and (icp[0].name, a) in summary
                 and summary[(lk[0].name, a)]["rot_median"] < summary[(icp[0].name, a)]["rot_median"]]
        print(f"{lk[0].key} has the lower median rotation error than {icp[0].key} at theta = "
              f"{', '.join(f'{a:g}' for a in ahead) or 'none'}")
    twin = _fixed_twin(rtl) if args.rtl else None
    for a_, b_ in (*([(twin.name, rtl.name)] if twin else []),
                   ("pointnetlk-fixed-w32", "pointnetlk-fixed-w20"),
                   ("pointnetlk-float", "pointnetlk-fixed-w32")):
        c = compare_transforms(rows, a_, b_)
        if c:
            if b_ == "pointnetlk-fixed-w20":
                c["up_to_50"] = compare_transforms([r for r in rows if r["angle_deg"] <= 50], a_, b_)
            extra[f"{a_} vs {b_}"] = c
            print(f"{b_} vs {a_}: {c['identical']}/{c['pairs']} identical transforms, same iterations "
                  f"{c['iterations_equal']}/{c['pairs']}, max |d rot err| {c['max_d_rot']:.3g} deg, "
                  f"max |d trans err| {c['max_d_trans']:.3g}")
    if args.rtl and f"{twin.name} vs {rtl.name}" not in extra:
        print(f"{rtl.key} vs {twin.key}: not compared (add {twin.key} to --methods)")
    protocol = _protocol(args)
    title = _accuracy_title(args.split, len(samples), args.num_points, half, protocol.name,
                            protocol.settings())
    png = plot_errors_vs_angle(summary, methods, out / f"{stem}.png", title,
                               shares=protocol.name != "same")
    (out / f"{stem}.json").write_text(json.dumps(
        {"model": model, "split": args.split, "train_half": half, "samples": [s.name for s in samples],
         "angles": angles, "max_iter": args.max_iter, "xtol": args.xtol, "seed": args.seed,
         "num_points": args.num_points, "protocol": protocol.name,
         "protocol_settings": protocol.settings(), "repeats": args.repeats,
         "summary": _json_summary(summary), "comparisons": extra},
        indent=1))
    journal.remove()
    print(f"wrote {csv_path}, {png} and {out / (stem + '.json')}")
    return 0


def run_quant(args) -> int:
    from ..errors import InputError
    from ..eval import parse_method, summarize, write_csv
    from ..eval.plots import plot_errors_vs_bits
    from ..eval.runner import compare_registrations
    from ..quant import parse_format
    from ..registration.methods import method_for

    try:
        bits = sorted({int(b) for b in args.bits.split(",") if b.strip()})
    except ValueError:
        raise InputError(f"--bits: expected comma-separated integers, got {args.bits!r}") from None
    formats = [parse_format(f) for f in args.formats.split(",") if f.strip()]
    if not bits and not formats:
        raise InputError("--bits/--formats: no number format given")
    uniform = [f for f in formats if f.is_uniform]
    if uniform:
        raise InputError(f"--formats: {uniform[0].spec} is a uniform format; give it in --bits")
    methods = [parse_method(f"fixed{b}") for b in bits]
    mixed = [method_for("fixed", f) for f in formats]
    methods += mixed
    if len({m.name for m in methods}) != len(methods):
        raise InputError("--formats: a format is given twice")
    if not args.no_float:
        methods.append(parse_method("float"))
    weights, model, half, angles, samples, pairs = _setup(args)
    print(_describe(args, model, half, samples, angles))
    print(f"word widths: {', '.join(map(str, bits)) or 'none'} (F = W/2 - 1); mixed formats: "
          f"{', '.join(f.spec for f in formats) or 'none'}", flush=True)
    short = {m.name: (m.fmt.spec if m.fmt is not None else f"W{m.bits}" if m.bits else m.key)
             for m in methods}
    rows, counts = _run_pairs(args, methods, weights, pairs, short=short)
    sat_rows = []
    n_layers = len(weights.layers)
    for m in methods:
        if m.bits is None or m.name not in counts:  # (no pair of this method ran here)
            continue
        st, calls, fmt = counts[m.name]["stats"], counts[m.name]["calls"], counts[m.name]["fmt"]
        sat_rows.append({"format": fmt.spec, "bits": fmt.bits, "frac": fmt.frac,
                         "weight_bits": fmt.weight_bits,
                         "weight_frac": "/".join(map(str, fmt.weight_fracs(n_layers))),
                         "extractions": calls,
                         "inputs_saturated": st.inputs, "input_values": st.input_count,
                         "weights_saturated": sum(st.weights), "biases_saturated": sum(st.biases),
                         "outputs_high": sum(st.outputs_high), "outputs_low": sum(st.outputs_low),
                         "outputs": sum(st.outputs),
                         "per_layer_high": "/".join(map(str, st.outputs_high)),
                         "per_layer_low": "/".join(map(str, st.outputs_low))})
    out = Path(args.out_dir)
    stem = _stem("quant", args)
    csv_path = write_csv(rows, out / f"{stem}.csv")
    sat_cols = list(sat_rows[0]) if sat_rows else []
    sat_path = write_csv(sat_rows, out / f"{stem}_saturation.csv", columns=sat_cols)
    summary = summarize(rows)
    print()
    _print_table(summary, methods, angles, "rot_median", "median rotation error [deg]")
    _print_table(summary, methods, angles, "trans_median", "median translation error [unit cube]")
    _print_table(summary, methods, angles, "ok_1deg", "share of pairs with rotation error < 1 deg")
    print("saturation over all extractions (outputs clipped at the top / bottom of the W_a-bit "
          "range, before ReLU; parameters clipped when quantized):")
    print(f"{'format':>24} {'F_w,l':>16} {'extractions':>11} {'inputs':>7} {'weights':>7} "
          f"{'biases':>6} {'out>max':>9} {'out<min':>9} {'outputs':>12}  per layer out>max")
    for r in sat_rows:
        print(f"{r['format']:>24} {r['weight_frac']:>16} {r['extractions']:11d} "
              f"{r['inputs_saturated']:7d} {r['weights_saturated']:7d} {r['biases_saturated']:6d} "
              f"{r['outputs_high']:9d} {r['outputs_low']:9d} {r['outputs']:12d}  "
              f"{r['per_layer_high']}")
    comparisons = {}
    names = {m.name for m in methods}
    if "pointnetlk-fixed-w32" in names:
        print("\nagainst fixed W=32 on the pairs with theta <= 50 deg (registered: rotation error "
              "< 1 deg; median rotation error over those pairs):")
        for m in methods:
            if m.kind != "lk" or m.name == "pointnetlk-fixed-w32":
                continue
            c = compare_registrations(rows, "pointnetlk-fixed-w32", m.name)
            if not c:
                continue
            comparisons[m.name] = c
            w20 = compare_registrations(rows, "pointnetlk-fixed-w20", m.name) \
                if "pointnetlk-fixed-w20" in names else None
            vs20 = (f", {w20['median_ref'] / w20['median']:.3g}x below W=20's"
                    if w20 and w20["median"] > 0 else "")
            print(f"  {short[m.name]:>12}: registers {c['registered']}/{c['pairs']} "
                  f"(W=32 {c['registered_ref']}), {'the same pairs' if c['same_pairs'] else 'OTHER pairs'}"
                  f"; median {c['median']:.3g} deg = {c['ratio']:.3g}x W=32's "
                  f"{c['median_ref']:.3g}{vs20}")
    title = (f"PointNetLK fixed point vs number format, ModelNet40 {args.split} classes "
             f"({_shapes(samples)}, N = {args.num_points}"
             f"{_protocol_note(args.protocol, _protocol(args).settings())}); trained on {half}")
    sel = [a for a in angles if a in (10, 30, 45, 50, 60, 70, 90)] or angles
    png = plot_errors_vs_bits(summary, bits, sel, None if args.no_float else "pointnetlk-float",
                              out / f"{stem}.png", title,
                              mixed=[(m.name, short[m.name], m.fmt.bits) for m in mixed])
    (out / f"{stem}.json").write_text(json.dumps(
        {"model": model, "split": args.split, "train_half": half, "samples": [s.name for s in samples],
         "angles": angles, "bits": bits, "formats": [f.spec for f in formats],
         "protocol": args.protocol, "protocol_settings": _protocol(args).settings(),
         "repeats": args.repeats,
         "summary": _json_summary(summary), "saturation": sat_rows,
         "vs_w32": {k: {**v, "per_angle_medians": {str(a): m for a, m in v["per_angle_medians"].items()}}
                    for k, v in comparisons.items()}},
        indent=1, default=list))
    print(f"wrote {csv_path}, {sat_path}, {png} and {out / (stem + '.json')}")
    return 0


def run_variants(args) -> int:
    import numpy as np

    from ..errors import InputError
    from ..eval import Runner, parse_method, run_all, summarize, write_csv
    from ..eval.plots import plot_variants
    from ..registration import JACOBIANS
    from ..registration.lk import STOP_CODES, STOP_RULES

    base = parse_method(args.backend)
    if base.kind != "lk" or base.backend == "rtl":
        raise InputError(f"--backend must be float, torch or fixed<W>, got {args.backend!r}")
    if args.variants:
        pairs_ = [v.strip().split(":") for v in args.variants.split(",") if v.strip()]
        if any(len(v) != 2 for v in pairs_):
            raise InputError(f"--variants: expected JACOBIAN:STOP,..., got {args.variants!r}")
        jacs, stops = [v[0] for v in pairs_], [v[1] for v in pairs_]
        combos = [tuple(v) for v in pairs_]
    else:
        jacs = [j.strip() for j in args.jacobians.split(",") if j.strip()]
        stops = [x.strip() for x in args.stops.split(",") if x.strip()]
        combos = [(j, x) for j in jacs for x in stops]
    bad = [j for j in jacs if j not in JACOBIANS] + [x for x in stops if x not in STOP_RULES]
    if bad or not jacs or not stops:
        raise InputError(f"--jacobians/--stops: unknown {bad or 'none given'}; choose from "
                         f"{', '.join(JACOBIANS)} and {', '.join(STOP_RULES)}")
    methods = [base.with_options(j, x) for j, x in combos]
    weights, model, half, angles, samples, pairs = _setup(args)
    print(_describe(args, model, half, samples, angles))
    print(f"backend {args.backend}; variants: {', '.join(m.key for m in methods)}", flush=True)
    short = {m.name: m.key.split(":", 1)[1] for m in methods}
    with Runner(methods, weights, max_iter=args.max_iter, xtol=args.xtol) as runner:
        runner.open()
        rows = run_all(pairs, runner, args.split, log=lambda s: print(s, flush=True), short=short)
    stem = args.name or (f"variants_{args.split}" + ("" if args.backend == "fixed32"
                                                     else f"_{args.backend}"))
    out = Path(args.out_dir)
    csv_path = write_csv(rows, out / f"{stem}.csv")
    summary = summarize(rows)
    print()
    _print_table(summary, methods, angles, "rot_median", "median rotation error [deg]")
    _print_table(summary, methods, angles, "ok_1deg", "share of pairs with rotation error < 1 deg")
    w = max(len(m.key) for m in methods) + 2
    print("\nper variant, over all pairs: registered (< 1 deg), median error [deg], extractions "
          "per registration (template + passes), why the loop stopped")
    stats = []
    for m in methods:
        rs = [r for r in rows if r["method"] == m.name]
        calls = np.array([r["extractor_calls"] for r in rs])
        tcalls = np.array([r["template_calls"] for r in rs])
        ok = sum(r["rot_err_deg"] < 1.0 for r in rs)
        why = {c: sum(r["stop"] == c for r in rs) for c in STOP_CODES}
        hist = np.bincount(calls, minlength=int(calls.max()) + 1)
        stats.append({"method": m.name, "key": m.key, "registered": ok, "pairs": len(rs),
                      "rot_median": float(np.median([r["rot_err_deg"] for r in rs])),
                      "calls_mean": float(calls.mean()), "template_calls": int(tcalls.max()),
                      "passes_mean": float((calls - tcalls).mean()),
                      "stop": {c: n for c, n in why.items() if n},
                      "histogram": {int(k): int(n) for k, n in enumerate(hist) if n}})
        print(f"{m.key:<{w}} {ok:3d}/{len(rs)}  {stats[-1]['rot_median']:.3g}  calls "
              f"{calls.mean():5.2f} (template {int(tcalls.max())}, passes "
              f"{stats[-1]['passes_mean']:.2f})  stop: "
              + ", ".join(f"{c} {n}" for c, n in stats[-1]["stop"].items()))
    print("\nhistogram of extractions per registration:")
    top = max(max(s_["histogram"]) for s_ in stats)
    lo = min(min(s_["histogram"]) for s_ in stats)
    print(f"{'calls':>{w}} " + "".join(f"{c:>4d}" for c in range(lo, top + 1)))
    for s_ in stats:
        print(f"{s_['key']:>{w}} " + "".join(f"{s_['histogram'].get(c, 0):>4d}"
                                             for c in range(lo, top + 1)))
    title = (f"PointNetLK variants on {args.backend}: ModelNet40 {args.split} classes "
             f"({_shapes(samples)}, N = {args.num_points}, theta = "
             f"{', '.join(f'{a:g}' for a in angles)} deg); trained on {half}")
    png = plot_variants(rows, methods, out / f"{stem}.png", title)
    (out / f"{stem}.json").write_text(json.dumps(
        {"model": model, "split": args.split, "train_half": half, "backend": args.backend,
         "samples": [s_.name for s_ in samples], "angles": angles, "max_iter": args.max_iter,
         "xtol": args.xtol, "seed": args.seed, "num_points": args.num_points,
         "variants": stats, "summary": _json_summary(summary)}, indent=1))
    print(f"wrote {csv_path}, {png} and {out / (stem + '.json')}")
def run_scans(args) -> int:
    import numpy as np

    from ..errors import InputError
    from ..eval import Runner, parse_methods, run_all, write_csv
    from ..eval.plots import plot_scans
    from ..eval.runner import COLUMNS
    from ..eval.scans import scan_pairs, scan_rows_mm

    methods = parse_methods(args.methods)
    if any(m.backend == "rtl" for m in methods):
        raise InputError("the scans run float and fixed-point backends and ICP; leave out rtl")
    if args.max_iter < 0:
        raise InputError(f"--max-iter must be >= 0, got {args.max_iter}")
    from .. import paths

    scan_dir = (Path(args.data) if args.data else paths.data_dir()) / "bunny" / "data"
    pairs = scan_pairs(scan_dir, args.num_points, args.seed, repeats=args.repeats)
    weights, desc = _model(args.weights)
    print(f"model: {desc} ({'-'.join(map(str, weights.widths))}, {weights.meta.get('source', '?')})")
    print(f"Stanford Bunny range scans (Stanford Computer Graphics Laboratory, 3D Scanning Repository), "
          f"ground truth bun.conf; N = {args.num_points} per scan, both in the template's unit cube; "
          f"max {args.max_iter} iterations, xtol {args.xtol:g}")
    print(f"methods: {', '.join(m.key for m in methods)}", flush=True)
    with Runner(methods, weights, max_iter=args.max_iter, xtol=args.xtol) as runner:
        runner.open(log=lambda s: print(s, flush=True))
        rows = run_all([p.pair for p in pairs], runner, "scans", log=lambda s: print(s, flush=True))
    rows = scan_rows_mm(rows, pairs)
    out = Path(args.out_dir)
    csv_path = write_csv(rows, out / "scans_bunny.csv", columns=COLUMNS + ("trans_err_mm",))
    print()
    print("rotation error [deg] / translation error [mm] (converged: *)")
    names = list(dict.fromkeys(p.pair.sample.name for p in pairs))
    w = max(16, max(len(m.key) for m in methods) + 4)
    print(f"{'pair':<16}{'start':>14}" + "".join(f"{m.key:>{w}}" for m in methods))
    summary = []
    for name in names:
        sp = next(p for p in pairs if p.pair.sample.name == name)
        r0, t0 = sp.initial_errors
        cells = []
        rec = {"pair": name, "gt_angle_deg": sp.pair.angle, "initial_trans_mm": t0, "methods": {}}
        for m in methods:
            rs = [r for r in rows if r["sample"] == name and r["method"] == m.name]
            rot = float(np.median([r["rot_err_deg"] for r in rs]))
            mm = float(np.median([r["trans_err_mm"] for r in rs]))
            conv = sum(r["converged"] for r in rs)
            star = "*" if conv == len(rs) else ("~" if conv else " ")
            cells.append(f"{f'{rot:.3g} / {mm:.3g}{star}':>{w}}")
            rec["methods"][m.name] = {"rot_err_deg": rot, "trans_err_mm": mm, "converged": conv,
                                      "runs": len(rs)}
        summary.append(rec)
        print(f"{name:<16}{f'{r0:.1f} / {t0:.0f}':>14}" + "".join(cells))
    if args.repeats > 1:
        print(f"(medians over {args.repeats} samplings per pair; * all converged, ~ some)")
    png = plot_scans(summary, methods, out / "scans_bunny.png",
                     f"Stanford Bunny range scans, every ordered pair (N = {args.num_points}, "
                     f"max {args.max_iter} iterations"
                     + (f", medians of {args.repeats} samplings)" if args.repeats > 1 else ")"))
    (out / "scans_bunny.json").write_text(json.dumps(
        {"model": desc, "num_points": args.num_points, "max_iter": args.max_iter, "xtol": args.xtol,
         "repeats": args.repeats, "seed": args.seed, "pairs": summary}, indent=1))
    print(f"wrote {csv_path}, {png} and {out / 'scans_bunny.json'}")
    return 0
