"""``pnlk eval variants``: PointNetLK's Jacobians (backward, central, analytic) and stopping rules
(xtol, resolution) on one backend: the extractions per registration (a histogram), why each
run stopped, and the errors.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..registration.methods import Method, parse_method
from .experiment import (EvalSettings, Log, build_set, describe, json_summary, print_table, say,
                         shapes)


def variant_methods(backend: str, jacobians: str = "backward,central,analytic",
                    stops: str = "xtol,resolution", variants: str | None = None) -> list[Method]:
    """The methods of ``backend`` with every Jacobian x stopping rule, or the ``variants``
    given as ``JACOBIAN:STOP,...``."""
    from ..registration import JACOBIANS
    from ..registration.lk import PASSES, STOP_RULES

    base = parse_method(backend)
    if base.kind != "lk" or base.backend == "rtl":
        raise InputError(f"--backend must be float, torch or fixed<W>, got {backend!r}")
    if variants:
        combos = [tuple(v.strip().split(":")) for v in variants.split(",") if v.strip()]
        if any(len(v) not in (2, 3) for v in combos):
            raise InputError(f"--variants: expected JACOBIAN:STOP[:PASSES],..., got {variants!r}")
        jacs, stop_list = [v[0] for v in combos], [v[1] for v in combos]
        bad = [v[2] for v in combos if len(v) == 3 and v[2] not in PASSES]
        if bad:
            raise InputError(f"--variants: the passes are {' or '.join(PASSES)}, got {bad}")
    else:
        jacs = [j.strip() for j in jacobians.split(",") if j.strip()]
        stop_list = [x.strip() for x in stops.split(",") if x.strip()]
        combos = [(j, x) for j in jacs for x in stop_list]
    bad = [j for j in jacs if j not in JACOBIANS] + [x for x in stop_list if x not in STOP_RULES]
    if bad or not jacs or not stop_list:
        raise InputError(f"--jacobians/--stops: unknown {bad or 'none given'}; choose from "
                         f"{', '.join(JACOBIANS)} and {', '.join(STOP_RULES)}")
    return [base.with_options(*c) for c in combos]


def variant_stats(rows: list[dict], methods: list[Method]) -> list[dict]:
    """Per variant over all pairs: registered (< 1 deg), median error, extractions (mean and
    histogram), template extractions and why the loop stopped."""
    from ..registration.lk import STOP_CODES

    stats = []
    for m in methods:
        rs = [r for r in rows if r["method"] == m.name]
        calls = np.array([r["extractor_calls"] for r in rs])
        tcalls = np.array([r["template_calls"] for r in rs])
        why = {c: sum(r["stop"] == c for r in rs) for c in STOP_CODES}
        hist = np.bincount(calls, minlength=int(calls.max()) + 1)
        stats.append({"method": m.name, "key": m.key,
                      "registered": sum(r["rot_err_deg"] < 1.0 for r in rs), "pairs": len(rs),
                      "rot_median": float(np.median([r["rot_err_deg"] for r in rs])),
                      "calls_mean": float(calls.mean()), "template_calls": int(tcalls.max()),
                      "passes_mean": float((calls - tcalls).mean()),
                      "stop": {c: n for c, n in why.items() if n},
                      "histogram": {int(k): int(n) for k, n in enumerate(hist) if n}})
    return stats


def print_variant_stats(stats: list[dict], log: Log = say) -> None:
    w = max(len(x["key"]) for x in stats) + 2
    log("\nper variant, over all pairs: registered (< 1 deg), median error [deg], extractions "
        "per registration (template + passes), why the loop stopped")
    for x in stats:
        log(f"{x['key']:<{w}} {x['registered']:3d}/{x['pairs']}  {x['rot_median']:.3g}  calls "
            f"{x['calls_mean']:5.2f} (template {x['template_calls']}, passes "
            f"{x['passes_mean']:.2f})  stop: " + ", ".join(f"{c} {n}" for c, n in x["stop"].items()))
    log("\nhistogram of extractions per registration:")
    top = max(max(x["histogram"]) for x in stats)
    lo = min(min(x["histogram"]) for x in stats)
    log(f"{'calls':>{w}} " + "".join(f"{c:>4d}" for c in range(lo, top + 1)))
    for x in stats:
        log(f"{x['key']:>{w}} " + "".join(f"{x['histogram'].get(c, 0):>4d}"
                                          for c in range(lo, top + 1)))


def run(s: EvalSettings, backend: str = "fixed32", jacobians: str = "backward,central,analytic",
        stops: str = "xtol,resolution", variants: str | None = None, name: str | None = None,
        log: Log = say) -> int:
    """Register the pairs with every variant, report and write ``variants_<split>.*``."""
    from .plots import plot_variants
    from .runner import Runner, run_all, summarize, write_csv

    methods = variant_methods(backend, jacobians, stops, variants)
    es = build_set(s)
    log(describe(s, es))
    log(f"backend {backend}; variants: {', '.join(m.key for m in methods)}")
    short = {m.name: m.key.split(":", 1)[1] for m in methods}
    with Runner(methods, es.weights, max_iter=s.max_iter, xtol=s.xtol) as runner:
        runner.open()
        rows = run_all(es.pairs, runner, s.split, log=log, short=short)
    stem = name or (f"variants_{s.split}" + ("" if backend == "fixed32" else f"_{backend}"))
    out = Path(s.out_dir)
    csv_path = write_csv(rows, out / f"{stem}.csv")
    summary = summarize(rows)
    log("")
    print_table(summary, methods, es.angles, "rot_median", "median rotation error [deg]", log=log)
    print_table(summary, methods, es.angles, "ok_1deg", "share of pairs with rotation error < 1 deg",
                log=log)
    stats = variant_stats(rows, methods)
    print_variant_stats(stats, log)
    title = (f"PointNetLK variants on {backend}: ModelNet40 {s.split} classes "
             f"({shapes(es.samples)}, N = {s.num_points}, theta = "
             f"{', '.join(f'{a:g}' for a in es.angles)} deg); trained on {es.half}")
    png = plot_variants(rows, methods, out / f"{stem}.png", title)
    (out / f"{stem}.json").write_text(json.dumps(
        {"model": es.model, "split": s.split, "train_half": es.half, "backend": backend,
         "samples": [x.name for x in es.samples], "angles": es.angles, "max_iter": s.max_iter,
         "xtol": s.xtol, "seed": s.seed, "num_points": s.num_points,
         "variants": stats, "summary": json_summary(summary)}, indent=1))
    log(f"wrote {csv_path}, {png} and {out / (stem + '.json')}")
    return 0


__all__ = ["print_variant_stats", "run", "variant_methods", "variant_stats"]
