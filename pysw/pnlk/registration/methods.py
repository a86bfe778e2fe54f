"""The registration methods, named once: what the command lines take and what the CSVs record.

A method is PointNetLK on a feature backend (``float``, ``torch``, ``fixed<W>``, ``rtl<W>``,
``pynq<W>``, or one of the integer backends in mixed formats, ``fixed-a27f15w18``), optionally
inside a pipeline (``+clean``, ``+starts<K>``, ``+refine``: :mod:`pnlk.registration.pipeline`),
or ICP (``icp`` = kd-tree, ``icp-brute``, ``icp-centered``, and ``icp-plane``, the fine stage
alone from the centroid alignment). ``pnlk eval``, ``pnlk bench`` and the plots all speak this
vocabulary; :attr:`Method.key` is the command-line name and :attr:`Method.name` the label in
every CSV.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import InputError
from ..geometry import translation
from ..quant import MAX_BITS, MIN_BITS, FixedPoint, parse_format
from .icp import icp
from .lk import JACOBIANS, PASSES, STOP_RULES, PointNetLK
from .pipeline import STAGES, Stages
from .result import RegistrationResult

#: What the command lines accept, for help texts.
KEYS_HELP = ("float, torch, fixed<W> (e.g. fixed32, fixed20), rtl<W> and pynq<W> (rtl = rtl32), "
             "fixed-<format>, rtl-<format>, pynq-<format> in mixed formats (e.g. fixed-a27f15w18), "
             "each optionally :JACOBIAN[:STOP[:PASSES]] (e.g. fixed32:analytic, float:central:resolution, "
             "fixed-a27f15w18:hybrid:resolution:winners) "
             "and +STAGE... (+clean, +starts<K>, +refine, e.g. float+clean+refine), "
             "icp (kd-tree), icp-brute, icp-centered, icp-plane")

#: The pipeline a user gets by default (``pnlk register``, ``pnlk board``): the stages that
#: measured best on the realistic protocols of the seen classes (docs/results.md).
DEFAULT_STAGES = Stages(clean=True, starts=7, refine=True)


@dataclass(frozen=True)
class Method:
    """One registration method."""

    key: str
    name: str
    kind: str                       # "lk" or "icp"
    backend: str | None = None
    bits: int | None = None
    nn: str | None = None
    centered: bool = False          # ICP: start from the centroid alignment
    jacobian: str = "backward"      # PointNetLK: one of JACOBIANS
    stop: str = "auto"              # PointNetLK: one of STOP_RULES
    passes: str = "all"             # PointNetLK: one of PASSES
    fmt: FixedPoint | None = None   # mixed formats (bits is then W_a); None: uniform W=bits
    stages: Stages = Stages()       # PointNetLK: the pipeline around it (none: PointNetLK alone)
    plane: bool = False             # ICP: the fine stage (robust point-to-plane) alone

    @property
    def label(self) -> str:
        """For plot legends and tables."""
        if self.kind == "icp":
            if self.plane:
                return "robust point-to-plane ICP (the fine stage alone, from the centroids)"
            return (f"ICP ({'kd-tree' if self.nn == 'kdtree' else 'brute force'}"
                    + (", centroids aligned first)" if self.centered else ")"))
        fmt = f"W={self.bits}" if self.fmt is None else self.fmt.spec
        if self.backend == "fixed":
            base = f"PointNetLK fixed {fmt}"
        elif self.backend == "rtl":
            base = f"PointNetLK RTL {fmt} (Verilator)"
        elif self.backend == "pynq":
            base = f"PointNetLK on the FPGA core {fmt} (PYNQ)"
        else:
            base = f"PointNetLK {self.backend}"
        extra = [f"{self.jacobian} J"] if self.jacobian != "backward" else []
        extra += [f"stop: {self.stop}"] if self.stop != "auto" else []
        extra += ["passes on the winners"] if self.passes == "winners" else []
        stages = " + " + " + ".join(self.stages.names) if self.stages.any else ""
        return base + (f", {', '.join(extra)}" if extra else "") + stages

    def with_options(self, jacobian: str = "backward", stop: str = "auto",
                     passes: str = "all") -> "Method":
        """This PointNetLK method with another Jacobian, stopping rule and passes; key and name
        carry them (``fixed32:analytic:xtol``, ``pointnetlk-fixed-w32-analytic-xtol``,
        ``fixed32:hybrid:resolution:winners``)."""
        if self.kind != "lk":
            raise InputError(f"method {self.key!r}: only PointNetLK methods have a Jacobian")
        if jacobian not in JACOBIANS or stop not in STOP_RULES or passes not in PASSES:
            raise InputError(f"method {self.key!r}: the Jacobian is one of {', '.join(JACOBIANS)}, "
                             f"the stopping rule one of {', '.join(STOP_RULES)} and the passes "
                             f"{' or '.join(PASSES)}")
        base = parse_method(self.key.split("+")[0].split(":")[0])
        more = passes != "all"
        suffix = [jacobian] if (jacobian != "backward" or stop != "auto" or more) else []
        suffix += [stop] if stop != "auto" or more else []
        suffix += [passes] if more else []
        m = Method(":".join([base.key] + suffix), "-".join([base.name] + suffix), "lk",
                   backend=base.backend, bits=base.bits, jacobian=jacobian, stop=stop,
                   fmt=base.fmt, passes=passes)
        return m.with_stages(self.stages)

    def with_stages(self, stages: Stages) -> "Method":
        """This PointNetLK method inside the pipeline ``stages``; key and name carry them
        (``float+clean+refine``, ``pointnetlk-float+clean+refine``)."""
        if self.kind != "lk":
            raise InputError(f"method {self.key!r}: only PointNetLK methods have pipeline stages")
        key, name = self.key.split("+")[0], self.name.split("+")[0]
        tail = "".join(f"+{s}" for s in stages.names)
        return Method(key + tail, name + tail, "lk", backend=self.backend, bits=self.bits,
                      jacobian=self.jacobian, stop=self.stop, fmt=self.fmt, stages=stages,
                      passes=self.passes)

    @property
    def backend_config(self) -> dict:
        """Options of :func:`pnlk.backends.create` for this method's backend."""
        if self.fmt is not None:
            return {"bits": self.fmt.bits, "frac": self.fmt.frac,
                    "weight_bits": self.fmt.weight_bits, "weight_frac": self.fmt.weight_frac}
        return {"bits": self.bits} if self.bits is not None else {}

    def create_backend(self, weights=None, **extra):
        """The feature backend of a PointNetLK method (close it when done)."""
        from .. import backends

        if self.kind != "lk":
            raise InputError(f"method {self.key!r} has no feature backend")
        return backends.create(self.backend, weights, **self.backend_config, **extra)

    def driver(self, extractor, **options) -> PointNetLK:
        """A :class:`PointNetLK` of this method on ``extractor``: keep it to register several
        sources against one template (it reuses the template's feature and Jacobian)."""
        if self.kind != "lk":
            raise InputError(f"method {self.key!r} is not PointNetLK")
        if extractor is None:
            raise InputError(f"method {self.key!r} needs its feature backend")
        return PointNetLK(extractor, **{"jacobian": self.jacobian, "stop": self.stop,
                                        "passes": self.passes, **options})

    def register(self, template, source, extractor=None, lk: PointNetLK | None = None,
                 **options) -> RegistrationResult:
        """Register ``source`` onto ``template``; ``extractor`` is the backend of a PointNetLK
        method, ``options`` go to :class:`PointNetLK` or :func:`icp` (max_iter, xtol, ...).
        ``lk``: a :meth:`driver` to register with instead (it keeps the template)."""
        if self.kind == "lk":
            lk = lk if lk is not None else self.driver(extractor, **options)
            if self.stages.any:
                from .pipeline import register

                return register(lk, template, source, self.stages)
            return lk.register(template, source)
        init = None
        if self.centered:
            import numpy as np

            init = translation(np.mean(template, axis=0) - np.mean(source, axis=0))
        if self.plane:
            from .refine import refine

            res = refine(template, source, init, self.stages.refine_options)
            res.method = "icp-point-to-plane"
            return res
        return icp(template, source, nn=self.nn, init=init, **options)


def parse_method(key: str) -> Method:
    """The Method of a command-line name (see :data:`KEYS_HELP`). ``icp-centered`` is kd-tree
    ICP started from the centroid alignment, the translation PointNetLK gets for free by centring
    both clouds. A PointNetLK name may add ``:JACOBIAN``, ``:STOP`` and ``:PASSES`` (see
    :meth:`Method.with_options`)."""
    k, *stages = str(key).strip().split("+")
    if stages:
        return parse_method(k).with_stages(parse_stages(stages, key))
    k, *opts = k.split(":")
    if opts:
        m = parse_method(k)
        if len(opts) > 3 or m.kind != "lk":
            raise InputError(f"method {key!r}: only PointNetLK methods take "
                             ":JACOBIAN[:STOP[:PASSES]]")
        return m.with_options(*opts)
    if k in ("float", "torch"):
        return Method(k, f"pointnetlk-{k}", "lk", backend=k)
    m = re.fullmatch(r"(fixed|rtl|pynq)(\d*)", k)
    if m and (m.group(2) or m.group(1) != "fixed"):
        bits = int(m.group(2) or 32)
        if not MIN_BITS <= bits <= MAX_BITS:
            raise InputError(f"method {k!r}: W must be in {MIN_BITS}..{MAX_BITS}")
        return Method(f"{m.group(1)}{bits}", f"pointnetlk-{m.group(1)}-w{bits}", "lk",
                      backend=m.group(1), bits=bits)
    m = re.fullmatch(r"(fixed|rtl|pynq)-(a[0-9a-z/.-]+)", k)
    if m:
        fmt = parse_format(m.group(2))
        return method_for(m.group(1), fmt)
    if k in ("icp", "icp-kdtree"):
        return Method("icp", "icp-kdtree", "icp", nn="kdtree")
    if k == "icp-brute":
        return Method(k, "icp-brute", "icp", nn="brute")
    if k == "icp-centered":
        return Method(k, "icp-kdtree-centered", "icp", nn="kdtree", centered=True)
    if k == "icp-plane":
        return Method(k, "icp-point-to-plane", "icp", nn="auto", centered=True, plane=True)
    raise InputError(f"unknown method {key!r}; choose from {KEYS_HELP}")


def parse_stages(names: list[str], key: str = "") -> Stages:
    """The :class:`Stages` of the ``+STAGE`` parts of a method key (``clean``, ``starts<K>``,
    ``refine``), each once."""
    clean = refine = False
    starts = 1
    seen = set()
    for n in names:
        m = re.fullmatch(r"(clean|refine|starts)(\d*)", n.strip())
        if not m or (m.group(1) != "starts") == bool(m.group(2)) or m.group(1) in seen:
            raise InputError(f"method {key!r}: pipeline stages are {', '.join(STAGES)} "
                             "(starts with a count, e.g. +starts4), each once")
        seen.add(m.group(1))
        clean |= m.group(1) == "clean"
        refine |= m.group(1) == "refine"
        if m.group(1) == "starts":
            starts = int(m.group(2))
    return Stages(clean=clean, starts=starts, refine=refine)


def method_for(backend: str, fmt: FixedPoint) -> Method:
    """PointNetLK on integer ``backend`` (fixed, rtl, pynq) in number format ``fmt``: the
    uniform ``fixed20`` (its F the paper's) or ``fixed-a27f15w18``."""
    if fmt.is_uniform and fmt == FixedPoint(fmt.bits):
        return parse_method(f"{backend}{fmt.bits}")
    if fmt.is_uniform:
        raise InputError(f"methods name uniform formats by W alone (F = W/2 - 1); {fmt} has "
                         f"F={fmt.frac}")
    return Method(f"{backend}-{fmt.spec}", f"pointnetlk-{backend}-{fmt.spec}", "lk",
                  backend=backend, bits=fmt.bits, fmt=fmt)


def parse_methods(text: str) -> list[Method]:
    """Comma-separated method names, each once."""
    methods = [parse_method(k) for k in str(text).split(",") if k.strip()]
    if not methods:
        raise InputError(f"no method given in {text!r}")
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise InputError(f"methods: repeated entries in {text!r}")
    return methods


def method_from_name(name: str) -> Method:
    """The Method of a CSV label (``pointnetlk-fixed-w20`` -> ``fixed20``)."""
    name, *stages = str(name).split("+")
    if stages:
        return method_from_name(name).with_stages(parse_stages(stages, name))
    key = {"icp-kdtree": "icp", "icp-kdtree-centered": "icp-centered",
           "icp-brute": "icp-brute", "icp-point-to-plane": "icp-plane"}.get(name)
    opts = []
    if key is None and name.startswith("pointnetlk-"):
        parts = name.removeprefix("pointnetlk-").split("-")
        while len(parts) > 1 and parts[-1] in JACOBIANS + STOP_RULES + PASSES[1:]:
            opts.insert(0, parts.pop())
        key = "-".join(parts)
        if not re.fullmatch(r"(fixed|rtl|pynq)-a.*", key):
            key = key.replace("-w", "")
    if key is None:
        raise InputError(f"unknown method label {name!r} in the CSV")
    return parse_method(":".join([key] + opts))
