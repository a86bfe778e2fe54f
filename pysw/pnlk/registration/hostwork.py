"""The host's work of a registration, counted in operations per kind of call (no timers).

A registration records how often it made each kind of host call and at what shape
(:class:`HostCall`, ``RegistrationResult.host_calls``); :data:`CALL_KINDS` holds one formula per
kind for its floating-point operations and bytes moved, so a board projection
(:mod:`pnlk.eval.hostcpu`) can price the work on a CPU it does not run on. A new kind of host
call (a fine stage, say) is one :func:`register_call_kind` entry and one ``HostCall`` in the
result. Pure Python, no numpy: the formulas are read off the code of each call.

The counting rules (the tests check them against a direct count of the array operations):

* a flop is one floating-point arithmetic operation or comparison on one element (add,
  subtract, multiply, divide, compare, rint, clip counts two); a product of an (m, k) and a
  (k, n) matrix is 2mkn flops, an ``einsum`` 2 flops per term; integer, bitwise, select
  (``where``), gather and copy operations are 0 flops;
* the bytes of an array operation are its operands read plus its result written, once each
  (float64 and int64 8 bytes, bool 1, stream words 4): the traffic with no cache reuse between
  operations, an upper bound of what a cache lets through to memory.

Shapes: ``n`` points of a cloud, ``k`` features, ``cols`` Jacobian columns from differences,
``m`` distinct arg-max points, ``widths`` the network's D_0..D_L, ``words`` a reply's words.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

from ..errors import InputError

Shape = Mapping[str, object]


@dataclass(frozen=True)
class CallKind:
    """One kind of host call: what it is, and its flops and bytes per call from its shape.

    ``where``: ``"extraction"`` for the host side of one extraction (prepare and pack the
    points, unpack the reply), ``"solve"`` for the registration's own arithmetic (a category for
    reports only).
    """

    name: str
    what: str
    flops: Callable[[Shape], int]
    bytes: Callable[[Shape], int]
    where: str = "solve"


@dataclass(frozen=True)
class HostCall:
    """``calls`` calls of kind ``kind`` at ``shape`` (keyword values, e.g. ``n=1024``)."""

    kind: str
    calls: int
    shape: tuple = field(default=())

    @classmethod
    def of(cls, kind: str, calls: int = 1, **shape) -> "HostCall":
        if kind not in CALL_KINDS:
            raise InputError(f"unknown host call kind {kind!r}; known: {', '.join(CALL_KINDS)}")
        return cls(kind, int(calls), tuple(sorted(shape.items())))

    @property
    def dims(self) -> dict:
        return dict(self.shape)

    def flops(self) -> int:
        return self.calls * int(CALL_KINDS[self.kind].flops(self.dims))

    def bytes(self) -> int:
        return self.calls * int(CALL_KINDS[self.kind].bytes(self.dims))

    def to_dict(self) -> dict:
        return {"kind": self.kind, "calls": self.calls, **self.dims}


#: Every kind of host call, by name (:func:`register_call_kind` adds one).
CALL_KINDS: dict[str, CallKind] = {}


def register_call_kind(kind: CallKind) -> CallKind:
    """Add (or replace) a kind of host call; returns it."""
    CALL_KINDS[kind.name] = kind
    return kind


def tally(calls: Iterable[HostCall]) -> dict[str, dict]:
    """Per kind, in first-seen order: ``calls``, ``flops``, ``bytes`` summed over ``calls``."""
    out: dict[str, dict] = {}
    for c in calls:
        t = out.setdefault(c.kind, {"calls": 0, "flops": 0, "bytes": 0})
        t["calls"] += c.calls
        t["flops"] += c.flops()
        t["bytes"] += c.bytes()
    return out


# -- the formulas ---------------------------------------------------------------------------------

def _n(s: Shape) -> int:
    return int(s["n"])


def _k(s: Shape) -> int:
    return int(s["k"])


def _forward_mode_flops(s: Shape) -> int:
    """point_gradients: per hidden layer over m points the primal FC (2 m Din Dout + m Dout bias),
    the ReLU test (m Dout), three tangent FCs (6 m Din Dout; none in layer 1, whose tangents are
    W's columns) and their masks (3 m Dout); the last layer as k dot products at each feature's
    own point (2 k D + k, and 6 k D for the tangents), its test (k) and mask (3 k)."""
    m, k, w = int(s["m"]), _k(s), tuple(int(d) for d in s["widths"])
    hidden = sum((2 if l == 0 else 8) * m * a * b + 5 * m * b
                 for l, (a, b) in enumerate(zip(w[:-2], w[1:-1])))
    return hidden + 8 * k * w[-2] + 5 * k


def _forward_mode_bytes(s: Shape) -> int:
    """The same operations' operands and results (see the module's rules)."""
    m, k, w = int(s["m"]), _k(s), tuple(int(d) for d in s["widths"])
    out = 32 * k + 56 * m                     # index checks, unique, the selected points
    for l, (a, b) in enumerate(zip(w[:-2], w[1:-1])):
        if l == 0:
            out += 24 * m + 56 * b + 75 * m * b
        else:
            out += 32 * m * a + 16 * a * b + 8 * b + 123 * m * b
    return out + 112 * k * w[-2] + 114 * k


def _fd_bytes(s: Shape) -> int:
    k, cols = _k(s), int(s["cols"])
    return 72 * k * cols if int(s.get("stacks", 1)) == 2 else 48 * k * cols + 8 * k


_KINDS = [
    CallKind("center", "subtract a cloud's mean (template and source, once each)",
             lambda s: 6 * _n(s), lambda s: 72 * _n(s) + 96),
    CallKind("warp", "apply a rigid transform to a cloud (p @ R.T + t): each pass, and each "
             "finite-difference template", lambda s: 21 * _n(s), lambda s: 96 * _n(s) + 96),
    CallKind("translate", "translate a cloud (the hybrid Jacobian's templates)",
             lambda s: 3 * _n(s), lambda s: 48 * _n(s) + 24),
    CallKind("quantize", "check the points and quantize them to the core's format (as_cloud, "
             "pnlk.quant.quantize)", lambda s: 18 * _n(s), lambda s: 318 * _n(s) + 17,
             where="extraction"),
    CallKind("pack", "integers to stream words (pnlk.hw.protocol.pack_points)",
             lambda s: 0, lambda s: 132 * _n(s), where="extraction"),
    CallKind("dma-copy", "the words into the DMA buffer (a copy, 12 n bytes each way) and the "
             "cache clean of those 12 n bytes before the transfer", lambda s: 0,
             lambda s: 36 * _n(s), where="extraction"),
    CallKind("unpack", "reply words to features (from_words, the checks, to_real), with the "
             "arg-max words where the reply has them",
             lambda s: _k(s), lambda s: 90 * _k(s) + 20 * int(s["words"]), where="extraction"),
    CallKind("residual", "the feature residual phi(g S) - phi_T and its norm",
             lambda s: 3 * _k(s), lambda s: 32 * _k(s) + 8),
    CallKind("lk-solve", "the LK update xi = J+ r and its norm", lambda s: 12 * _k(s) + 12,
             lambda s: 56 * _k(s) + 104),
    CallKind("noise-test", "the residual rule's check ||J xi_prev|| against the LSB",
             lambda s: 14 * _k(s), lambda s: 64 * _k(s) + 56),
    CallKind("se3-update", "g <- exp(xi) g (4 x 4)", lambda s: 275, lambda s: 2573),
    CallKind("fd-columns", "Jacobian columns from differences of extractions, (f - phi) / delta "
             "(stacks=2: central, (f- - f+) / 2 delta)",
             lambda s: 2 * _k(s) * int(s["cols"]), _fd_bytes),
    CallKind("svd", "thin SVD of J (k x 6, the R-SVD's 6 k n^2 + 11 n^3 flops, Golub & Van "
             "Loan, Matrix Computations, Fig. 8.6.1), J+ and the twist resolution",
             lambda s: 300 * _k(s) + 2376, lambda s: 384 * _k(s)),
    CallKind("forward-mode", "the analytic Jacobian's three forward-mode passes of the float "
             "network over the m distinct arg-max points", _forward_mode_flops,
             _forward_mode_bytes),
    CallKind("twist", "the analytic rows g_k^T [hat(p*), -I] from the point gradients "
             "(twist_jacobian)", lambda s: 24 * _k(s), lambda s: 648 * _k(s)),
    CallKind("select", "passes=\"winners\": the m distinct of k arg-max indices (np.unique), the "
             "other n - m indices (np.setdiff1d) and the gathers of both sets of points",
             lambda s: 0, lambda s: 8 * _k(s) + 8 * int(s["m"]) + 64 * _n(s)),
    CallKind("lever-arm", "the hybrid rows from the translation columns: g = -J_v, then "
             "g_k^T hat(p*) (lever_arm_jacobian)", lambda s: 27 * _k(s),
             lambda s: 712 * _k(s)),
]
for _kind in _KINDS:
    register_call_kind(_kind)
