"""Registration time against N (the paper's Fig. 9), its breakdown (Fig. 10), and the RTL
core's cycles projected to board time. ``pnlk bench registration`` and ``pnlk bench time`` are
:func:`measure`, then (``bench time``) :func:`project`, then their own report.

The projection: one extraction of N points on the core takes
:meth:`pnlk.hw.config.CoreConfig.extraction_cycles` cycles (N pipeline intervals, the fill, and
the K output words); a measured count from the rtl backend replaces the model where one is
taken. A registration makes as many extractions as the fixed backend does on the same pair (the
core returns the same integers). The AXI DMA (:class:`Interface`, PG021's throughput and
start-up) overlaps the core and adds its start-up and whatever it is slower. The host's share is
the registration's counted work (pnlk.registration.hostwork) priced on the board's Cortex-A53
(pnlk.eval.hostcpu), with the same share measured on *this* CPU beside it. A registration's
parts (:data:`PARTS`): the template and its Jacobian (1 extraction with the arg-max reply for
the analytic Jacobian, 4 for the hybrid one, 7 or 13 for finite differences, none when the
template is reused), the passes, and the LK loop's own host arithmetic.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InputError

COLUMNS = ("num_points", "method", "label", "kind", "time_s", "time_features_s", "time_other_s",
           "extractor_calls", "template_calls", "source_calls", "iterations", "rot_err_deg",
           "jacobian", "stop", "host_template_s", "template_s", "passes_s", "host_lk_s", "dma_s",
           "host_s", "host_x86_s", "host_flops", "host_bytes", "cycles_per_extraction",
           "cycle_source", "clock_mhz", "note")

#: The default cloud of the benchmarks (PNLK_DATA-relative): a 10,000-point ModelNet40 shape.
DEFAULT_CLOUD = "modelnet40/normal_resampled/chair/train/chair_0391.txt"
DEFAULT_SIZES = "128,256,512,1024,2048,4096"


def parse_sizes(text: str, what: str) -> list[int]:
    """Comma-separated point counts, each at least 3."""
    try:
        vals = [int(s) for s in str(text).split(",") if s.strip()]
    except ValueError:
        raise InputError(f"{what}: expected comma-separated integers, got {text!r}") from None
    if not vals or min(vals) < 3:
        raise InputError(f"{what}: every N must be at least 3")
    return vals


def bench_model(arg: str | None):
    """(Weights, description) of ``--weights``, else the packaged model, else the shared
    pretrained checkpoint."""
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


def bench_cloud(arg: str | None):
    """(cloud in the unit cube, description) of ``--cloud``, else the default ModelNet40 shape,
    else a synthetic one."""
    from .. import paths
    from ..data import normalize_unit_cube, read_cloud, synthetic_shape

    if arg is not None:
        return normalize_unit_cube(read_cloud(arg)), arg
    path = paths.data_dir() / DEFAULT_CLOUD
    if path.is_file():
        return normalize_unit_cube(read_cloud(path)), f"ModelNet40 {path.stem} (Wu et al., CVPR 2015)"
    return synthetic_shape("union", 8192, seed=0), "synthetic union shape (datasets not found)"


def measure(methods, weights, cloud, sizes, angle: float = 30.0, seed: int = 0, repeat: int = 3,
            log: Callable[[dict], None] | None = None) -> list[dict]:
    """Register, for each N, the resampled cloud and its seeded perturbation with each method;
    the fastest of ``repeat`` runs is one row (``COLUMNS``, kind "measured"). Each backend is
    built once and warmed up on a tiny cloud first, so imports and BLAS start-up stay out of
    the figures. ``log(row)`` is called as each row is ready."""
    from ..data import resample
    from ..geometry import perturb, registration_errors

    if repeat < 1:
        raise InputError("--repeat must be at least 1")
    bes = {m.name: m.create_backend(weights) for m in methods if m.kind == "lk"}
    rows: list[dict] = []
    try:
        warm = resample(cloud, 64, seed=seed)
        for m in methods:
            m.register(warm, warm, bes.get(m.name), max_iter=1)
        for n in sizes:
            tmpl = resample(cloud, n, seed=seed)
            src, T_gt = perturb(tmpl, angle, 0.3, seed=seed)
            for m in methods:
                t0 = time.perf_counter()
                best = None
                for _ in range(repeat):
                    r = m.register(tmpl, src, bes.get(m.name))
                    if best is None or r.time_s < best.time_s:
                        best = r
                lk = m.kind == "lk"
                row = {"num_points": n, "method": m.name, "label": m.label, "kind": "measured",
                       "time_s": best.time_s,
                       "time_features_s": best.time_features_s if lk else 0.0,
                       "time_other_s": best.time_other_s if lk else best.time_s,
                       "extractor_calls": best.extractor_calls, "iterations": best.iterations,
                       "template_calls": best.template_calls, "source_calls": best.source_calls,
                       "jacobian": m.jacobian if lk else None, "stop": best.stop,
                       "host_template_s": best.template_time_s - best.template_features_s,
                       "_host_calls": list(best.host_calls),
                       "_template_host_calls": list(best.template_host_calls),
                       "_extractions": list(best.extractions),
                       "rot_err_deg": registration_errors(best.transform, T_gt)[0],
                       "cycles_per_extraction": None, "cycle_source": "", "clock_mhz": None,
                       "note": "wall clock on this CPU", "_wall_s": time.perf_counter() - t0}
                rows.append(row)
                if log:
                    log(row)
    finally:
        for be in bes.values():
            be.close()
    return rows


@dataclass(frozen=True)
class Interface:
    """The AXI DMA between the host's memory and the core's streams (an AXI HP port).

    ``width_bits`` at ``clock_mhz`` moves ``width_bits / 32`` stream words per cycle (the paper's
    design: 32 bits), at the AXI DMA's measured share of that (PG021 v7.1, "Performance",
    default configuration at 100 MHz, 10,000 bytes: MM2S 99.76 %, S2MM 74.64 % of the
    theoretical throughput), after its start-up (the same tables: MM2S 6 clocks from the read
    address to the first stream word, S2MM 39 clocks from the first stream word to the write
    address). ``latency_us``: a further cost per extraction (DRAM latency, the completion
    interrupt), not in PG021 and not measured here: 0 unless given.
    """

    width_bits: int = 32
    clock_mhz: float = 100.0
    latency_us: float = 0.0
    mm2s_efficiency: float = 0.9976
    s2mm_efficiency: float = 0.7464
    mm2s_start_cycles: int = 6
    s2mm_start_cycles: int = 39

    def __post_init__(self) -> None:
        if self.width_bits < 32 or self.width_bits % 32:
            raise InputError(f"the DMA width must be a multiple of 32 bits, got {self.width_bits}")
        if not self.clock_mhz > 0 or self.latency_us < 0:
            raise InputError("the DMA clock must be positive and its latency >= 0")

    def words_s(self, words: int, efficiency: float = 1.0) -> float:
        """Seconds to move ``words`` 32-bit stream words at ``efficiency`` of the port."""
        return words * 32 / self.width_bits / (self.clock_mhz * 1e6) / efficiency

    def start_s(self) -> float:
        """The two channels' start-up: each adds to an extraction whatever the core does."""
        return (self.mm2s_start_cycles + self.s2mm_start_cycles) / (self.clock_mhz * 1e6)

    def describe(self) -> str:
        return (f"AXI DMA {self.width_bits}-bit at {self.clock_mhz:g} MHz (PG021: MM2S "
                f"{100 * self.mm2s_efficiency:.2f} %, S2MM {100 * self.s2mm_efficiency:.2f} % "
                f"of the port, start-up {self.mm2s_start_cycles} + {self.s2mm_start_cycles} "
                "clocks)" + (f", {self.latency_us:g} us more per extraction" if self.latency_us
                             else ""))


def extraction_s(core, num_points: int, clock_mhz: float, iface: Interface, argmax: bool = False,
                 cycles: int | None = None) -> tuple[float, float]:
    """(core seconds, DMA seconds beyond them) of one extraction on the board.

    The core reads its input stream while it computes (3 words per point, each interval) and
    sends the reply at one word per cycle; ``cycles`` (measured, else the cycle model) cover
    both. The DMA overlaps them: it adds its start-up on each channel and time only where it is
    slower than the core takes the words in or gives them out, plus ``iface.latency_us``.
    """
    reply = core.feature_dim * (2 if argmax else 1)
    cyc = int(cycles) if cycles is not None else core.extraction_cycles(num_points, argmax)
    f = clock_mhz * 1e6
    stream_s, out_s = (cyc - reply) / f, reply / f
    board = (max(stream_s, iface.words_s(3 * num_points, iface.mm2s_efficiency))
             + max(out_s, iface.words_s(reply, iface.s2mm_efficiency))
             + iface.start_s() + iface.latency_us * 1e-6)
    return cyc / f, board - cyc / f


def host_io_s(qnet, points, repeat: int = 5) -> float:
    """Seconds the host spends per extraction on the data (quantize, pack the 3N words, unpack
    the K-word reply), measured on this CPU: the fastest of ``repeat``."""
    from ..hw import protocol

    best = float("inf")
    words = np.zeros(qnet.feature_dim, dtype=np.uint32)
    for _ in range(repeat):
        t0 = time.perf_counter()
        pq, _ = qnet.quantize_points(points)
        protocol.pack_points(pq, qnet.fmt.bits)
        protocol.unpack_features(words, qnet.feature_dim, qnet.fmt.bits)
        best = min(best, time.perf_counter() - t0)
    return best


#: The parts of a projected registration, in report order.
PARTS = ("template", "passes", "host")
#: Kinds of host call that belong to an extraction (pnlk.registration.hostwork "extraction").
EXTRACTION_KINDS = ("quantize", "pack", "dma-copy", "unpack")


@dataclass
class Projection:
    """The board-time projection of one registration of N points (seconds).

    ``template_calls`` extractions for the template and its Jacobian (mode FEATURES_ARGMAX when
    ``argmax``), ``source_calls`` passes; each costs the core's cycles and the DMA beyond them.
    The host's share is priced on ``host_cpu`` from the counted work (``host_template``: the
    template's extractions' data work, the Jacobian and J+; ``host_passes``: the passes' data
    work; ``host_loop``: the LK loop's own arithmetic; each a pnlk.eval.hostcpu price, kind ->
    calls, flops, bytes, seconds) and measured on this CPU beside it (``io_s`` per extraction,
    ``host_template_s``, ``host_lk_s``). ``reused``: against a kept template (no template part).
    """

    num_points: int
    cycles_per_extraction: int
    template_cycles: int
    cycle_source: str
    template_calls: int
    source_calls: int
    argmax: bool
    clock_mhz: float
    iface: Interface
    io_s: float
    host_template_s: float
    host_lk_s: float
    host_cpu: object = None
    host_template: dict = field(default_factory=dict)
    host_passes: dict = field(default_factory=dict)
    host_loop: dict = field(default_factory=dict)
    core_s: float = 0.0
    dma_s: float = 0.0
    template_core_s: float = 0.0
    template_dma_s: float = 0.0
    #: (core, DMA) seconds of the template's and of the passes' extractions, summed over their
    #: sizes where the registration recorded them (passes="winners" extracts fewer points)
    template_sized: tuple | None = None
    source_sized: tuple | None = None

    @property
    def calls(self) -> int:
        return self.template_calls + self.source_calls

    def parts(self, reused: bool = False) -> dict[str, dict]:
        """Per part: calls, core, DMA and host seconds (the board's host, priced) and their
        total, and the host's share measured on this CPU (``host_x86_s``)."""
        def priced(d: dict) -> float:
            return sum(v["s"] for v in d.values())

        # the first template extraction carries the arg-max reply (analytic, hybrid); the
        # hybrid Jacobian's three translated ones are plain
        n_arg = 1 if self.argmax and self.template_calls else 0
        n_plain = self.template_calls - n_arg
        t_core, t_dma = self.template_sized or (n_arg * self.template_core_s + n_plain * self.core_s,
                                                n_arg * self.template_dma_s + n_plain * self.dma_s)
        p_core, p_dma = self.source_sized or (self.source_calls * self.core_s,
                                              self.source_calls * self.dma_s)
        t = {"calls": 0 if reused else self.template_calls,
             "core_s": 0.0 if reused else t_core,
             "dma_s": 0.0 if reused else t_dma,
             "host_s": 0.0 if reused else priced(self.host_template),
             "host_x86_s": 0.0 if reused else self.template_calls * self.io_s
             + self.host_template_s}
        p = {"calls": self.source_calls, "core_s": p_core,
             "dma_s": p_dma, "host_s": priced(self.host_passes),
             "host_x86_s": self.source_calls * self.io_s}
        h = {"calls": 0, "core_s": 0.0, "dma_s": 0.0, "host_s": priced(self.host_loop),
             "host_x86_s": self.host_lk_s}
        out = {"template": t, "passes": p, "host": h}
        for v in out.values():
            v["total_s"] = v["core_s"] + v["dma_s"] + v["host_s"]
        return out

    def total_s(self, reused: bool = False) -> float:
        return sum(v["total_s"] for v in self.parts(reused).values())

    def host_x86_s(self, reused: bool = False) -> float:
        return sum(v["host_x86_s"] for v in self.parts(reused).values())

    def features_s(self, reused: bool = False) -> float:
        """The extractions' share: core and DMA."""
        return sum(v["core_s"] + v["dma_s"] for v in self.parts(reused).values())

    def host_work(self, reused: bool = False) -> dict[str, dict]:
        """The board host's work per kind (calls, flops, bytes, seconds), all parts summed."""
        out: dict[str, dict] = {}
        for d in ([] if reused else [self.host_template]) + [self.host_passes, self.host_loop]:
            for kind, v in d.items():
                o = out.setdefault(kind, {"calls": 0, "flops": 0, "bytes": 0, "s": 0.0})
                for key in o:
                    o[key] += v[key]
        return out


def projection(core, ref: dict, clock_mhz: float, iface: Interface, io_s: float,
               cycles: int | None = None, template_cycles: int | None = None,
               host_cpu=None) -> Projection:
    """The projection of the measured registration ``ref`` (a :func:`measure` row of the fixed
    backend: the core returns the same integers, so it makes the same calls) onto ``core``, its
    host work (``ref["_host_calls"]``, ``ref["_template_host_calls"]``) priced on ``host_cpu``
    (default the Cortex-A53)."""
    from .hostcpu import CORTEX_A53

    host_cpu = host_cpu or CORTEX_A53
    n = int(ref["num_points"])
    argmax = ref.get("jacobian") in ("analytic", "hybrid")
    src = "measured (rtl backend, Verilator)" if cycles is not None else "cycle model (pnlk.hw.config)"
    cyc = int(cycles) if cycles is not None else core.extraction_cycles(n)
    tcyc = (int(template_cycles) if template_cycles is not None
            else (cyc + core.feature_dim if argmax else cyc))
    calls = list(ref.get("_host_calls", ()))
    pr = Projection(n, cyc, tcyc, src, int(ref["template_calls"]), int(ref["source_calls"]), argmax,
                    clock_mhz, iface, io_s, float(ref["host_template_s"]),
                    max(float(ref["time_other_s"]) - float(ref["host_template_s"]), 0.0),
                    host_cpu, host_cpu.price(ref.get("_template_host_calls", ())),
                    host_cpu.price([c for c in calls if c.kind in EXTRACTION_KINDS]),
                    host_cpu.price([c for c in calls if c.kind not in EXTRACTION_KINDS]))
    pr.core_s, pr.dma_s = extraction_s(core, n, clock_mhz, iface, cycles=cyc)
    pr.template_core_s, pr.template_dma_s = extraction_s(core, n, clock_mhz, iface, argmax, tcyc)
    sizes = list(ref.get("_extractions") or ())
    if sizes:
        known = {(n, False): cyc, (n, True): tcyc}      # measured where given, else the model
        pr.template_sized = sized_s(core, sizes[:pr.template_calls], clock_mhz, iface, known)
        pr.source_sized = sized_s(core, sizes[pr.template_calls:], clock_mhz, iface, known)
    return pr


def sized_s(core, sizes, clock_mhz: float, iface: Interface,
            known: dict | None = None) -> tuple[float, float]:
    """(core seconds, DMA seconds beyond them) of the extractions ``sizes`` ((points, arg-max)
    each); ``known`` maps a size to its measured cycles (else the cycle model)."""
    parts = [extraction_s(core, n, clock_mhz, iface, a, (known or {}).get((n, a)))
             for n, a in sizes]
    return sum(c for c, _ in parts), sum(d for _, d in parts)


def project(rows: list[dict], core, sizes, clock_mhz: float, refs: list[str],
            measured_cycles: dict[int, int] | None = None, iface: Interface | None = None,
            io_s: dict[int, float] | None = None,
            measured_argmax_cycles: dict[int, int] | None = None, host_cpu=None) -> list[dict]:
    """Projection rows (kind "projection") of PointNetLK on ``core`` for each N and each
    measured method in ``refs`` (fixed-backend rows: the same calls as the core): a registration
    with its template, and one against a reused template. Cycles from the rtl backend where
    measured for that N, else the cycle model; ``io_s[N]`` the host's data work per extraction."""
    measured_cycles = measured_cycles or {}
    iface = iface or Interface(clock_mhz=clock_mhz)
    out = []
    for ref_name in refs:
        for n in sizes:
            base = next((r for r in rows if r["method"] == ref_name and r["num_points"] == n), None)
            if base is None:
                continue
            pr = projection(core, base, clock_mhz, iface, (io_s or {}).get(n, 0.0),
                            measured_cycles.get(n), (measured_argmax_cycles or {}).get(n),
                            host_cpu)
            for reused in (False, True):
                tag = "reused" if reused else "fresh"
                parts = pr.parts(reused)
                out.append({
                    "num_points": n, "method": f"rtl-projected-{clock_mhz:g}MHz-{base['method']}-{tag}",
                    "label": (f"core ({core.name}) at {clock_mhz:g} MHz, {base['label']}"
                              + (", template reused" if reused else "")),
                    "kind": "projection", "time_s": pr.total_s(reused),
                    "time_features_s": pr.features_s(reused),
                    "time_other_s": pr.total_s(reused) - pr.features_s(reused),
                    "extractor_calls": pr.source_calls + (0 if reused else pr.template_calls),
                    "template_calls": 0 if reused else pr.template_calls,
                    "source_calls": pr.source_calls, "iterations": base["iterations"],
                    "rot_err_deg": base["rot_err_deg"], "jacobian": base.get("jacobian"),
                    "stop": base.get("stop"), "cycles_per_extraction": pr.cycles_per_extraction,
                    "cycle_source": pr.cycle_source, "clock_mhz": clock_mhz,
                    "template_s": parts["template"]["total_s"], "passes_s": parts["passes"]["total_s"],
                    "host_lk_s": parts["host"]["total_s"],
                    "dma_s": sum(v["dma_s"] for v in parts.values()),
                    "host_s": sum(v["host_s"] for v in parts.values()),
                    "host_x86_s": pr.host_x86_s(reused),
                    "host_flops": sum(v["flops"] for v in pr.host_work(reused).values()),
                    "host_bytes": sum(v["bytes"] for v in pr.host_work(reused).values()),
                    "note": (f"PROJECTION: core cycles at {clock_mhz:g} MHz, {iface.describe()}, "
                             f"host work of {base['method']} counted and priced on "
                             f"{pr.host_cpu.name} (host_x86_s: measured on this CPU)"),
                    "_projection": pr, "_reused": reused})
    return out


def project_pairs(csv_path, core, weights, clock_mhz: float, iface: Interface,
                  host_cpu=None) -> list[dict]:
    """Every PointNetLK registration of an eval CSV (``pnlk eval accuracy`` / ``variants``:
    template and source calls, stop, error per row) projected onto ``core`` with a new
    template: the extractions' cycles (the first with the arg-max reply for the analytic and
    hybrid Jacobians), the DMA, and the host work of those calls priced on ``host_cpu``. Where
    the CSV does not say, it takes the larger count: the analytic Jacobian's distinct arg-max
    points as min(N, K), a residual-rule test on every pass. Per method: pairs, registered
    (< 1 deg), mean extractions, mean / median / largest milliseconds, the host's mean share,
    and the same over theta <= 60 deg."""
    import csv
    import json
    from pathlib import Path

    from ..registration.methods import method_from_name
    from .hostcpu import CORTEX_A53

    host_cpu = host_cpu or CORTEX_A53
    path = Path(csv_path)
    if not path.is_file():
        raise InputError(f"--pairs: no CSV at {path}")
    meta = path.with_suffix(".json")
    n = int(json.loads(meta.read_text()).get("num_points", 1024)) if meta.is_file() else 1024
    k = core.feature_dim
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if r.get("method", "").startswith("pointnetlk-")]
    if not rows or "template_calls" not in rows[0]:
        raise InputError(f"--pairs: {path} has no PointNetLK rows with template_calls; give the "
                         "CSV of pnlk eval accuracy or pnlk eval variants")
    out = []
    for name in dict.fromkeys(r["method"] for r in rows):
        m = method_from_name(name)
        times, hosts, calls, ok, le60 = [], [], [], [], []
        for r in (x for x in rows if x["method"] == name):
            tc, sc = int(r["template_calls"]), int(r["source_calls"])
            core_s, host = pair_work(core, m, r, n, k, clock_mhz, iface, weights.widths)
            h = host_cpu.total_s(host)
            times.append(core_s + h)
            hosts.append(h)
            calls.append(tc + sc)
            ok.append(float(r["rot_err_deg"]) < 1.0)
            le60.append(float(r["angle_deg"]) <= 60.0)
        t, le = np.array(times), np.array(le60)
        out.append({"method": name, "pairs": len(t), "registered": int(sum(ok)),
                    "calls_mean": float(np.mean(calls)), "mean_ms": 1e3 * float(t.mean()),
                    "median_ms": 1e3 * float(np.median(t)), "max_ms": 1e3 * float(t.max()),
                    "host_mean_ms": 1e3 * float(np.mean(hosts)),
                    "pairs_le60": int(le.sum()),
                    "registered_le60": int(sum(o for o, l in zip(ok, le60) if l)),
                    "mean_le60_ms": 1e3 * float(t[le].mean()) if le.any() else float("nan")})
    return out


def pair_work(core, method, row: dict, n: int, k: int, clock_mhz: float, iface: Interface,
              widths) -> tuple[float, list]:
    """(core and DMA seconds, host calls) of one registration of an eval CSV ``row`` with a new
    template. With its ``extractions`` column (each extraction's points) the sizes are exact;
    without it (an older CSV), every extraction is N points and the first arg-max one for the
    analytic and hybrid Jacobians."""
    from ..registration.lk import loop_of, pass_host_calls, template_host_calls
    from ..registration.result import parse_extractions

    tc, sc = int(row["template_calls"]), int(row["source_calls"])
    updates = sc - (row["stop"] in ("xtol", "residual"))
    argmax = method.jacobian in ("analytic", "hybrid")
    sizes = parse_extractions(row.get("extractions") or "")
    if not sizes:
        sizes = [(n, argmax)] + [(n, False)] * (tc - 1 + sc)
    if len(sizes) != tc + sc:
        raise InputError(f"--pairs: a row of {row.get('method')} lists {len(sizes)} extractions "
                         f"for {tc} + {sc} calls")
    tmpl, passes = sizes[:tc], sizes[tc:]
    core_s = sum(sized_s(core, sizes, clock_mhz, iface))
    subset = method.jacobian == "hybrid" and len(tmpl) > 1 and tmpl[1][0] != n
    m = tmpl[1][0] if subset else min(n, k)
    host = list(template_host_calls(method.jacobian, n, k, True, m, widths, subset))
    shapes, checks = loop_of(passes, n, k)
    solves = len(passes) - checks                  # one per pass; a check is an extraction
    host += pass_host_calls(n, k, solves + checks, updates - checks, solves, sizes=passes,
                            selections=shapes)
    return core_s, host
