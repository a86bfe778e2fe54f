"""Registration time against N (the paper's Fig. 9), its breakdown (Fig. 10), and the RTL
core's cycles projected to board time. ``pnlk bench registration`` and ``pnlk bench time`` are
:func:`measure`, then (``bench time``) :func:`project`, then their own report.

The projection: one extraction of N points on the core takes
:meth:`pnlk.hw.config.CoreConfig.extraction_cycles` cycles (N pipeline intervals, the fill, and
the K output words); a measured count from the rtl backend replaces the model where one is
taken. A registration makes as many extractions as the fixed backend does on the same pair (the
core returns the same integers), so its projected feature time is calls * cycles / clock. The
rest is the host's share, measured on *this* CPU for the fixed backend: a board's ARM cores would
take longer.

The transfers: the core reads its input stream as it computes and writes its reply at one word
per cycle, so a DMA at the interface's width and clock (:class:`Interface`, the paper's 32-bit HP
port by default) overlaps the core and only adds time where it is slower; a start-up latency per
extraction is a parameter, not a measurement. A registration's parts (:data:`PARTS`): the
template and its Jacobian (1 extraction with the arg-max reply for the analytic Jacobian, 7 or 13
for finite differences, none when the template is reused), the passes, and the host's share
(measured on this CPU: the per-extraction data work, the Jacobian and J+, the LK updates).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InputError

COLUMNS = ("num_points", "method", "label", "kind", "time_s", "time_features_s", "time_other_s",
           "extractor_calls", "template_calls", "source_calls", "iterations", "rot_err_deg",
           "jacobian", "stop", "host_template_s", "template_s", "passes_s", "host_lk_s", "dma_s",
           "host_s", "cycles_per_extraction", "cycle_source", "clock_mhz", "note")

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
    """The DMA path between the host's memory and the core's streams (an AXI HP port).

    ``width_bits`` at ``clock_mhz`` moves ``width_bits / 32`` stream words per cycle; the paper's
    design uses a 32-bit port. ``latency_us``: a fixed start-up cost per extraction (descriptor
    writes, the first DRAM burst, the completion interrupt), not measured here: 0 unless given.
    """

    width_bits: int = 32
    clock_mhz: float = 100.0
    latency_us: float = 0.0

    def __post_init__(self) -> None:
        if self.width_bits < 32 or self.width_bits % 32:
            raise InputError(f"the DMA width must be a multiple of 32 bits, got {self.width_bits}")
        if not self.clock_mhz > 0 or self.latency_us < 0:
            raise InputError("the DMA clock must be positive and its latency >= 0")

    def words_s(self, words: int) -> float:
        """Seconds to move ``words`` 32-bit stream words."""
        return words * 32 / self.width_bits / (self.clock_mhz * 1e6)

    def describe(self) -> str:
        return (f"DMA {self.width_bits}-bit at {self.clock_mhz:g} MHz"
                + (f", {self.latency_us:g} us start-up per extraction" if self.latency_us else
                   ", start-up latency not modelled"))


def extraction_s(core, num_points: int, clock_mhz: float, iface: Interface, argmax: bool = False,
                 cycles: int | None = None) -> tuple[float, float]:
    """(core seconds, DMA seconds beyond them) of one extraction on the board.

    The core reads its input stream while it computes (3 words per point, each interval) and
    sends the reply at one word per cycle; ``cycles`` (measured, else the cycle model) cover
    both. The DMA overlaps them: it only adds time where it is slower than the core takes the
    words in or gives them out, plus ``iface.latency_us``.
    """
    reply = core.feature_dim * (2 if argmax else 1)
    cyc = int(cycles) if cycles is not None else core.extraction_cycles(num_points, argmax)
    f = clock_mhz * 1e6
    stream_s, out_s = (cyc - reply) / f, reply / f
    board = (max(stream_s, iface.words_s(3 * num_points)) + max(out_s, iface.words_s(reply))
             + iface.latency_us * 1e-6)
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


@dataclass
class Projection:
    """The board-time projection of one registration of N points (seconds).

    ``template_calls`` extractions for the template and its Jacobian (mode FEATURES_ARGMAX when
    ``argmax``), ``source_calls`` passes; each costs the core's cycles, the DMA beyond them, and
    ``io_s`` of host data work. ``host_template_s``: the host's Jacobian and J+ (measured on this
    CPU), ``host_lk_s``: its LK updates. ``reused``: the same registration against a kept
    template (no template part at all).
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
    core_s: float = 0.0
    dma_s: float = 0.0
    template_core_s: float = 0.0
    template_dma_s: float = 0.0

    @property
    def calls(self) -> int:
        return self.template_calls + self.source_calls

    def parts(self, reused: bool = False) -> dict[str, dict]:
        """Per part: calls, core, DMA and host seconds and their total."""
        t = {"calls": 0 if reused else self.template_calls,
             "core_s": 0.0 if reused else self.template_calls * self.template_core_s,
             "dma_s": 0.0 if reused else self.template_calls * self.template_dma_s,
             "host_s": 0.0 if reused else self.template_calls * self.io_s + self.host_template_s}
        p = {"calls": self.source_calls, "core_s": self.source_calls * self.core_s,
             "dma_s": self.source_calls * self.dma_s, "host_s": self.source_calls * self.io_s}
        h = {"calls": 0, "core_s": 0.0, "dma_s": 0.0, "host_s": self.host_lk_s}
        out = {"template": t, "passes": p, "host": h}
        for v in out.values():
            v["total_s"] = v["core_s"] + v["dma_s"] + v["host_s"]
        return out

    def total_s(self, reused: bool = False) -> float:
        return sum(v["total_s"] for v in self.parts(reused).values())

    def features_s(self, reused: bool = False) -> float:
        """The extractions' share: core and DMA."""
        return sum(v["core_s"] + v["dma_s"] for v in self.parts(reused).values())


def projection(core, ref: dict, clock_mhz: float, iface: Interface, io_s: float,
               cycles: int | None = None, template_cycles: int | None = None) -> Projection:
    """The projection of the measured registration ``ref`` (a :func:`measure` row of the fixed
    backend: the core returns the same integers, so it makes the same calls) onto ``core``."""
    n = int(ref["num_points"])
    argmax = ref.get("jacobian") == "analytic"
    src = "measured (rtl backend, Verilator)" if cycles is not None else "cycle model (pnlk.hw.config)"
    cyc = int(cycles) if cycles is not None else core.extraction_cycles(n)
    tcyc = (int(template_cycles) if template_cycles is not None
            else (cyc + core.feature_dim if argmax else cyc))
    pr = Projection(n, cyc, tcyc, src, int(ref["template_calls"]), int(ref["source_calls"]), argmax,
                    clock_mhz, iface, io_s, float(ref["host_template_s"]),
                    max(float(ref["time_other_s"]) - float(ref["host_template_s"]), 0.0))
    pr.core_s, pr.dma_s = extraction_s(core, n, clock_mhz, iface, cycles=cyc)
    pr.template_core_s, pr.template_dma_s = extraction_s(core, n, clock_mhz, iface, argmax, tcyc)
    return pr


def project(rows: list[dict], core, sizes, clock_mhz: float, refs: list[str],
            measured_cycles: dict[int, int] | None = None, iface: Interface | None = None,
            io_s: dict[int, float] | None = None,
            measured_argmax_cycles: dict[int, int] | None = None) -> list[dict]:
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
                            measured_cycles.get(n), (measured_argmax_cycles or {}).get(n))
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
                    "note": (f"PROJECTION: core cycles at {clock_mhz:g} MHz, {iface.describe()}, "
                             f"host share measured for {base['method']} on this CPU"),
                    "_projection": pr, "_reused": reused})
    return out
