"""The registration methods, named once: what the command lines take and what the CSVs record.

A method is PointNetLK on a feature backend (``float``, ``torch``, ``fixed<W>``, ``rtl<W>``,
``pynq<W>``, or one of the integer backends in mixed formats, ``fixed-a27f15w18``) or ICP
(``icp`` = kd-tree, ``icp-brute``, ``icp-centered``). ``pnlk eval``, ``pnlk bench`` and the
plots all speak this vocabulary; :attr:`Method.key` is the command-line name and
:attr:`Method.name` the label in every CSV.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import InputError
from ..geometry import translation
from ..quant import MAX_BITS, MIN_BITS, FixedPoint, parse_format
from .icp import icp
from .lk import JACOBIANS, STOP_RULES, PointNetLK
from .result import RegistrationResult

#: What the command lines accept, for help texts.
KEYS_HELP = ("float, torch, fixed<W> (e.g. fixed32, fixed20), rtl<W> and pynq<W> (rtl = rtl32), "
             "fixed-<format>, rtl-<format>, pynq-<format> in mixed formats (e.g. fixed-a27f15w18), "
             "each optionally :JACOBIAN[:STOP] (e.g. fixed32:analytic, float:central:resolution), "
             "icp (kd-tree), icp-brute, icp-centered")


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
    fmt: FixedPoint | None = None   # mixed formats (bits is then W_a); None: uniform W=bits

    @property
    def label(self) -> str:
        """For plot legends and tables."""
        if self.kind == "icp":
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
        return base + (f", {', '.join(extra)}" if extra else "")

    def with_options(self, jacobian: str = "backward", stop: str = "auto") -> "Method":
        """This PointNetLK method with another Jacobian and stopping rule; key and name carry
        them (``fixed32:analytic:xtol``, ``pointnetlk-fixed-w32-analytic-xtol``)."""
        if self.kind != "lk":
            raise InputError(f"method {self.key!r}: only PointNetLK methods have a Jacobian")
        if jacobian not in JACOBIANS or stop not in STOP_RULES:
            raise InputError(f"method {self.key!r}: the Jacobian is one of {', '.join(JACOBIANS)} "
                             f"and the stopping rule one of {', '.join(STOP_RULES)}")
        base = parse_method(self.key.split(":")[0])
        suffix = [jacobian] if (jacobian != "backward" or stop != "auto") else []
        suffix += [stop] if stop != "auto" else []
        return Method(":".join([base.key] + suffix), "-".join([base.name] + suffix), "lk",
                      backend=base.backend, bits=base.bits, jacobian=jacobian, stop=stop,
                      fmt=base.fmt)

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
        return PointNetLK(extractor, **{"jacobian": self.jacobian, "stop": self.stop, **options})

    def register(self, template, source, extractor=None, lk: PointNetLK | None = None,
                 **options) -> RegistrationResult:
        """Register ``source`` onto ``template``; ``extractor`` is the backend of a PointNetLK
        method, ``options`` go to :class:`PointNetLK` or :func:`icp` (max_iter, xtol, ...).
        ``lk``: a :meth:`driver` to register with instead (it keeps the template)."""
        if self.kind == "lk":
            if lk is not None:
                return lk.register(template, source)
            return self.driver(extractor, **options).register(template, source)
        init = None
        if self.centered:
            import numpy as np

            init = translation(np.mean(template, axis=0) - np.mean(source, axis=0))
        return icp(template, source, nn=self.nn, init=init, **options)


def parse_method(key: str) -> Method:
    """The Method of a command-line name (see :data:`KEYS_HELP`). ``icp-centered`` is kd-tree
    ICP started from the centroid alignment, the translation PointNetLK gets for free by centring
    both clouds. A PointNetLK name may add ``:JACOBIAN`` and ``:STOP`` (see :meth:`Method.with_options`)."""
    k, *opts = str(key).strip().split(":")
    if opts:
        m = parse_method(k)
        if len(opts) > 2 or m.kind != "lk":
            raise InputError(f"method {key!r}: only PointNetLK methods take :JACOBIAN[:STOP]")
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
    raise InputError(f"unknown method {key!r}; choose from {KEYS_HELP}")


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
    key = {"icp-kdtree": "icp", "icp-kdtree-centered": "icp-centered",
           "icp-brute": "icp-brute"}.get(name)
    opts = []
    if key is None and name.startswith("pointnetlk-"):
        parts = name.removeprefix("pointnetlk-").split("-")
        while len(parts) > 1 and parts[-1] in JACOBIANS + STOP_RULES:
            opts.insert(0, parts.pop())
        key = "-".join(parts)
        if not re.fullmatch(r"(fixed|rtl|pynq)-a.*", key):
            key = key.replace("-w", "")
    if key is None:
        raise InputError(f"unknown method label {name!r} in the CSV")
    return parse_method(":".join([key] + opts))
