"""The registration pipeline: host-side cleaning of the source, PointNetLK (the coarse stage, on
any backend: the core computes exactly what the fixed-point model does), and the fine stage,
robust point-to-plane ICP (:mod:`pnlk.registration.refine`) from each candidate pose, the
candidate whose refined pose fits the template best kept.

The candidates: PointNetLK's pose, and the centroid alignment alone (the pose a local method
starts from without PointNetLK); where neither fits well, PointNetLK again from the source
turned by each extra starting rotation (``starts``). Each is refined, and the fit of a refined
pose is the mean over the source points of the squared distance to the nearest template point,
truncated at ``tau^2``, ``tau`` the side of a cube that holds one template point on average
(:func:`pnlk.registration.neighbours.cell_size`, about three median point spacings of a
surface sample: a truncated least-squares cost, where a point without a counterpart, an
outlier or a part the template lacks, costs the same wherever it lands). The cleaning feeds PointNetLK only: its max-pool is moved
by every stray point, while the fine stage weighs its own. It treats both clouds alike, so a
source made of the template's own points loses the same points as the template. numpy only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError
from ..geometry import exp_so3, make_transform, transform_points, translation
from .hostwork import CallKind, HostCall, register_call_kind
from .neighbours import Neighbours, cell_size, pair_cost
from .refine import CallOps, RefineOptions, refine, template_normals
from .result import RegistrationResult

#: The stages a pipeline can have, in the order they run (``Method`` keys spell them
#: ``float+clean+refine``).
STAGES = ("clean", "starts", "refine")


@dataclass(frozen=True)
class Stages:
    """Which stages run around PointNetLK.

    ``clean``: drop the points whose mean distance to their ``clean_k`` nearest neighbours is
    far above their cloud's (:func:`remove_outliers`) from the source and, by the same rule,
    from the template before PointNetLK sees them;
    ``refine``: the fine stage from PointNetLK's pose and from the centroid alignment for
    ``screen`` passes each, then the better fit refined to the end (a refinement is its pose
    alone, so that is the same as refining it in one go); ``starts``: with the fine stage,
    when neither fits well (above :data:`RETRY_FIT`), PointNetLK again from ``starts - 1``
    more starting rotations (quarter turns about the axes, :func:`start_rotations`), each
    screened the same way.
    """

    clean: bool = False
    starts: int = 1
    refine: bool = False
    clean_k: int = 8
    clean_alpha: float = 5.0
    screen: int = 8
    refine_options: RefineOptions = field(default_factory=RefineOptions)

    def __post_init__(self):
        if isinstance(self.starts, bool) or not isinstance(self.starts, (int, np.integer)) \
                or not 1 <= self.starts <= len(_START_AXES) + 1:
            raise InputError(f"starts must be an integer in 1..{len(_START_AXES) + 1}, "
                             f"got {self.starts!r}")
        if self.starts > 1 and not self.refine:
            raise InputError("starts need the fine stage (+refine): the fit of each refined "
                             "pose chooses among them (PointNetLK's feature residual chose "
                             "worse than a single start)")

    @property
    def any(self) -> bool:
        return self.clean or self.refine or self.starts > 1

    @property
    def names(self) -> list[str]:
        """The stage names, as a method key spells them (``clean``, ``starts7``, ``refine``)."""
        return (["clean"] if self.clean else []) + \
            ([f"starts{self.starts}"] if self.starts > 1 else []) + (["refine"] if self.refine else [])


# quarter turns about x, y, z, each way
_START_AXES = [(i, s) for i in range(3) for s in (1.0, -1.0)]


def start_rotations(n: int) -> list[np.ndarray]:
    """``n`` starting rotations (3, 3): the identity, then quarter turns about x, -x, y, ..."""
    return [np.eye(3)] + [exp_so3(s * np.pi / 2 * np.eye(3)[i]) for i, s in _START_AXES[:n - 1]]


def remove_outliers(points: np.ndarray, k: int = 8, alpha: float = 5.0,
                    ops: dict | None = None) -> np.ndarray:
    """The points (M', 3) of ``points`` (M, 3) whose mean distance to their ``k`` nearest
    neighbours is at most median + ``alpha`` * 1.4826 * MAD of those means (statistical outlier
    removal with a robust threshold: stray returns lie far from every surface point)."""
    pts = as_cloud(points, "source", min_points=3)
    m = pts.shape[0]
    k = min(int(k), m - 1)
    nn = Neighbours(pts)
    d2, _ = nn.query(pts, k + 1)
    md = np.sqrt(d2[:, 1:]).mean(axis=1)
    med = float(np.median(md))
    mad = 1.4826 * float(np.median(np.abs(md - med)))
    keep = md <= med + alpha * mad
    if ops is not None:
        cost = pair_cost(nn.pairs)
        ops.setdefault("clean", CallOps()).add(points=m, nn_queries=m,
                                               flops=cost["flops"] + m * (k + 4),
                                               compares=cost["compares"] + 2 * m,
                                               bytes=cost["bytes"] + 8 * m * (k + 3))
    return pts[keep] if keep.sum() >= 3 else pts


@dataclass
class Candidate:
    """One starting pose of the fine stage: where it came from, PointNetLK's result (None for
    the centroid alignment), the refined result and its fit."""

    label: str
    coarse: RegistrationResult | None
    init: np.ndarray
    fine: RegistrationResult | None = None
    fit: float = float("inf")


def fit_cost(nn: Neighbours, moved: np.ndarray, tau2: float, ops: dict | None = None) -> float:
    """Mean over ``moved`` (M, 3) of min(squared distance to the nearest template point, tau2)."""
    pairs0 = nn.pairs
    d2, _ = nn.query(moved)
    if ops is not None:
        cost = pair_cost(nn.pairs - pairs0)
        ops.setdefault("fit", CallOps()).add(points=len(moved), nn_queries=len(moved),
                                             flops=cost["flops"] + 2 * len(moved),
                                             compares=cost["compares"] + len(moved),
                                             bytes=cost["bytes"])
    return float(np.mean(np.minimum(d2, tau2)))


def register(lk, template, source, stages: Stages, search: str = "auto") -> RegistrationResult:
    """Register ``source`` (M, 3) onto ``template`` (N, 3) with PointNetLK ``lk`` (a
    :class:`pnlk.registration.PointNetLK`) inside the pipeline ``stages``; see the module
    docstring. The result sums the extractions of every PointNetLK run, carries the host work
    of the stages around it in ``ops`` and the candidates in ``stages``."""
    t_start = time.perf_counter()
    tmpl = as_cloud(template, "template", min_points=3)
    src = as_cloud(source, "source", min_points=3)
    ops: dict[str, CallOps] = {}
    # the same rule on both clouds: the same points of one cloud are dropped from both
    coarse_t, cleaned = ((remove_outliers(tmpl, stages.clean_k, stages.clean_alpha, ops),
                          remove_outliers(src, stages.clean_k, stages.clean_alpha, ops))
                         if stages.clean else (tmpl, src))
    cands = [_from_start(lk, coarse_t, cleaned, 0)]
    if not stages.refine:
        return _result(cands, cands[0], stages, ops, src, cleaned, time.perf_counter() - t_start)
    fine = _FineStage(tmpl, stages.refine_options, search, ops, stages.screen)
    cands.append(Candidate("centroids", None, translation(tmpl.mean(axis=0) - src.mean(axis=0))))
    for c in cands:
        fine.run(c, src)
    if stages.starts > 1 and min(c.fit for c in cands) > RETRY_FIT * fine.tau2:
        for k in range(1, stages.starts):
            cands.append(fine.run(_from_start(lk, coarse_t, cleaned, k), src))
    best = fine.finish(min(cands, key=lambda c: c.fit), src)
    return _result(cands, best, stages, ops, src, cleaned, time.perf_counter() - t_start)


#: The extra starts run when the best fit so far is above this share of its truncation
#: (tau^2): with tau three median spacings, correct poses of the realistic protocols fit at
#: 0.12-0.38 tau^2 on the seen classes, wrong basins at 0.34-0.5 (and rotationally symmetric
#: shapes, whose rotation about the axis no fit determines, at 0.12-0.2). Below it the starts
#: would cost their extractions for nothing; the threshold moves the cost, not the choice.
RETRY_FIT = 0.3


def _from_start(lk, tmpl: np.ndarray, src: np.ndarray, k: int) -> Candidate:
    """PointNetLK from the k-th starting rotation (about the source's centroid)."""
    c = src.mean(axis=0)
    T0 = translation(c) @ make_transform(start_rotations(k + 1)[k]) @ translation(-c)
    res = lk.register(tmpl, src if k == 0 else transform_points(T0, src))
    T = res.transform if k == 0 else res.transform @ T0
    return Candidate("pointnetlk" if k == 0 else f"pointnetlk from start {k}", res, T)


class _FineStage:
    """The fine stage of one registration: the template's normals, its neighbour search and
    spacing, computed once; :meth:`run` refines a candidate for the first ``screen`` passes and
    scores its fit, :meth:`finish` refines the one kept to the end."""

    def __init__(self, tmpl: np.ndarray, opt: RefineOptions, search: str, ops: dict,
                 screen: int):
        self.tmpl, self.opt, self.search, self.ops = tmpl, opt, search, ops
        self.screen = min(int(screen), opt.max_iter)
        self.normals = template_normals(tmpl, opt.neighbours, search, ops)
        self.nn = Neighbours(tmpl, search)
        self.tau2 = cell_size(tmpl) ** 2

    def _refine(self, init: np.ndarray, src: np.ndarray, passes: int) -> RegistrationResult:
        res = refine(self.tmpl, src, init, replace(self.opt, max_iter=passes),
                     search=self.search, normals=self.normals)
        for kind, o in res.ops.items():
            self.ops.setdefault(kind, CallOps()).add(calls=o.calls, points=o.points,
                                                     nn_queries=o.nn_queries, flops=o.flops,
                                                     compares=o.compares, bytes=o.bytes)
        return res

    def run(self, cand: Candidate, src: np.ndarray) -> Candidate:
        """The first passes of ``cand`` on the whole source (the fine stage weighs its own
        outliers), and the fit where they end."""
        cand.fine = self._refine(cand.init, src, self.screen)
        cand.fit = fit_cost(self.nn, transform_points(cand.fine.transform, src), self.tau2,
                            self.ops)
        return cand

    def finish(self, cand: Candidate, src: np.ndarray) -> Candidate:
        """The remaining passes of the candidate kept (none when its first passes converged)."""
        left = self.opt.max_iter - cand.fine.iterations
        if cand.fine.stop == "max_iter" and left > 0:
            more = self._refine(cand.fine.transform, src, left)
            more.iterations += cand.fine.iterations
            more.fine_iterations = more.iterations
            cand.fine = more
            cand.fit = fit_cost(self.nn, transform_points(more.transform, src), self.tau2,
                                self.ops)
        return cand


#: The stages' host work as kinds of host call (pnlk.registration.hostwork), so a board
#: projection prices it with PointNetLK's own: each stage counts its flops (comparisons
#: included, hostwork's rule) and bytes as it runs, and one HostCall per kind carries the totals.
STAGE_CALL_KINDS = {
    name: register_call_kind(CallKind(
        f"stage-{name}", what, lambda s: int(s["flops"]), lambda s: int(s["bytes"])))
    for name, what in (
        ("clean", "the cleaning: each cloud's 9-neighbour search and the MAD rule"),
        ("normals", "the template's normals: 20 neighbours, covariances, eigenvectors"),
        ("nn", "the fine stage's nearest-neighbour queries, one per source point and pass"),
        ("solve", "the fine stage's residuals, weights and 6x6 system, per pass"),
        ("fit", "scoring a candidate: one query per source point"))}


def stage_host_calls(ops: dict) -> list[HostCall]:
    """One :class:`HostCall` per kind of stage work in ``ops`` (a dict of CallOps)."""
    return [HostCall.of(f"stage-{kind}", 1, flops=o.flops + o.compares, bytes=o.bytes)
            for kind, o in ops.items()]


def _result(cands: list[Candidate], best: Candidate, stages: Stages, ops: dict,
            src: np.ndarray, cleaned: np.ndarray, elapsed: float) -> RegistrationResult:
    """PointNetLK's counts and reason (of the candidate kept, or of the first run when the
    centroid alignment is kept), the final pose and its convergence, the candidates."""
    lk_runs = [c.coarse for c in cands if c.coarse is not None]
    head = best.coarse if best.coarse is not None else lk_runs[0]
    final = best.fine if best.fine is not None else best.coarse
    feat = sum(r.time_features_s for r in lk_runs)
    return RegistrationResult(
        transform=final.transform, iterations=head.iterations, converged=final.converged,
        reason=head.reason, method="pointnetlk+" + "+".join(stages.names),
        extractor_calls=sum(r.extractor_calls for r in lk_runs), time_s=elapsed,
        time_features_s=feat, time_other_s=elapsed - feat, residuals=head.residuals,
        stop=head.stop, template_calls=sum(r.template_calls for r in lk_runs),
        source_calls=sum(r.source_calls for r in lk_runs),
        template_reused=all(r.template_reused for r in lk_runs), steps=head.steps,
        template_time_s=sum(r.template_time_s for r in lk_runs),
        template_features_s=sum(r.template_features_s for r in lk_runs), ops=ops,
        host_calls=[c for r in lk_runs for c in r.host_calls] + stage_host_calls(ops),
        template_host_calls=[c for r in lk_runs for c in r.template_host_calls],
        extractions=[e for r in lk_runs for e in r.extractions],
        fine_iterations=sum(c.fine.iterations for c in cands if c.fine is not None),
        outliers_removed=len(src) - len(cleaned),
        stages=[{"candidate": c.label, "chosen": c is best, "fit": c.fit,
                 "coarse_transform": None if c.coarse is None else c.coarse.transform.tolist(),
                 "transform": (c.fine or c.coarse).transform.tolist(),
                 "fine_iterations": None if c.fine is None else c.fine.iterations,
                 "fine_reason": None if c.fine is None else c.fine.reason} for c in cands])


__all__ = ["RETRY_FIT", "STAGES", "Candidate", "Stages", "fit_cost", "register",
           "remove_outliers", "start_rotations"]
