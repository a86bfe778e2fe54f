"""The result type shared by PointNetLK and the ICP baselines."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import registration_errors, transform_points

#: Iteration limit shared by PointNetLK and ICP (the PointNetLK driver's default).
DEFAULT_MAX_ITER = 20


@dataclass
class RegistrationResult:
    """What a registration returns.

    * ``transform``: (4, 4) ``T_src_to_tmpl``, maps the original source onto the original template.
    * ``iterations``: updates applied (LK steps or ICP steps).
    * ``converged``: a stopping rule ended it before ``max_iter``; ``reason`` says why it
      stopped either way (and names a degenerate input), ``stop`` why the loop ended, as a
      code: ``xtol``, ``resolution``, ``predicted``, ``residual`` (PointNetLK's format-aware
      rule), ``max_iter`` or ``rank`` (PointNetLK's J is zero).
    * ``extractor_calls``: feature extractions (PointNetLK; 0 for ICP), of which
      ``template_calls`` for the template and its Jacobian (0 when ``template_reused``) and
      ``source_calls`` one per pass; ``extractions``: per extraction, template first, (points,
      with the arg-max reply). ``template_time_s`` / ``template_features_s``: the wall
      time of preparing the template (its extractions, the Jacobian and J+), and the
      extractions' share of it; 0 when reused.
    * ``host_calls``: the host's work of the registration proper, as
      :class:`pnlk.registration.hostwork.HostCall` entries (a kind, its number of calls, its
      shape), and ``template_host_calls`` that of preparing the template (empty when reused);
      ``hostwork.tally`` sums their flops and bytes. Counted from shapes and calls, not timed; a
      later stage (a fine registration, say) appends its own kinds to ``host_calls``.
    * ``time_s`` = ``time_features_s`` + ``time_other_s``: wall time, split into the feature
      extractor (the accelerator's share) and everything else (the paper's breakdown).
    * ``residuals``: per iteration, ``||phi(S) - phi(T)||`` (PointNetLK) or the RMS
      nearest-neighbour distance (ICP), before that iteration's update; for debugging.
      ``steps``: per pass, the norm of the update it computed.
    * ``ops``: the host work around PointNetLK (the pipeline's cleaning, the fine stage's
      normals, neighbour searches and solves, the fits), per kind of call
      (:class:`pnlk.registration.refine.CallOps`); empty for PointNetLK alone.
    * ``stages``: the pipeline's candidates (where each started, its fit, which was kept);
      ``fine_iterations``: the fine stage's passes over all candidates;
      ``outliers_removed``: source points the pipeline's cleaning dropped.
    """

    transform: np.ndarray
    iterations: int
    converged: bool
    reason: str
    method: str
    extractor_calls: int = 0
    time_s: float = 0.0
    time_features_s: float = 0.0
    time_other_s: float = 0.0
    residuals: list[float] = field(default_factory=list)
    stop: str = ""
    template_calls: int = 0
    source_calls: int = 0
    template_reused: bool = False
    steps: list[float] = field(default_factory=list)
    template_time_s: float = 0.0
    template_features_s: float = 0.0
    host_calls: list = field(default_factory=list)
    template_host_calls: list = field(default_factory=list)
    ops: dict = field(default_factory=dict)
    stages: list = field(default_factory=list)
    fine_iterations: int = 0
    outliers_removed: int = 0
    extractions: list = field(default_factory=list)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation of :attr:`transform`."""
        return self.transform[:3, :3]

    @property
    def translation(self) -> np.ndarray:
        """(3,) translation of :attr:`transform`."""
        return self.transform[:3, 3]

    def apply(self, source) -> np.ndarray:
        """The source (N, 3) mapped onto the template frame."""
        return transform_points(self.transform, source)

    def errors(self, T_gt_src_to_tmpl) -> tuple[float, float]:
        """(rotation error in degrees, translation error) against a ground-truth (4, 4)."""
        return registration_errors(self.transform, T_gt_src_to_tmpl)

    def to_dict(self) -> dict:
        """JSON-ready fields (the transform as a nested 4x4 list)."""
        return {
            "method": self.method,
            "transform": self.transform.tolist(),
            "iterations": self.iterations,
            "converged": self.converged,
            "reason": self.reason,
            "extractor_calls": self.extractor_calls,
            "time_s": self.time_s,
            "time_features_s": self.time_features_s,
            "time_other_s": self.time_other_s,
            "residuals": [float(r) for r in self.residuals],
            "stop": self.stop,
            "template_calls": self.template_calls,
            "source_calls": self.source_calls,
            "template_reused": self.template_reused,
            "steps": [float(s) for s in self.steps],
            "template_time_s": self.template_time_s,
            "template_features_s": self.template_features_s,
            "host_calls": [c.to_dict() for c in self.host_calls],
            "template_host_calls": [c.to_dict() for c in self.template_host_calls],
            "ops": {k: v.to_dict() for k, v in self.ops.items()},
            "stages": self.stages,
            "fine_iterations": self.fine_iterations,
            "outliers_removed": self.outliers_removed,
            "extractions": format_extractions(self.extractions),
        }


def format_extractions(sizes) -> str:
    """``(points, arg-max)`` per extraction as text, e.g. ``"1024a 211 211 211 1024a 211"``
    (``a``: the reply carried the arg-max indices); the CSVs' ``extractions`` column."""
    return " ".join(f"{int(n)}{'a' if a else ''}" for n, a in sizes)


def parse_extractions(text: str) -> list[tuple[int, bool]]:
    """The inverse of :func:`format_extractions`."""
    from ..errors import InputError

    out = []
    for tok in str(text or "").split():
        arg = tok.endswith("a")
        num = tok[:-1] if arg else tok
        if not num.isdigit():
            raise InputError(f"extractions: expected point counts like '1024a 211', got {tok!r}")
        out.append((int(num), arg))
    return out
