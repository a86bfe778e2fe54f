"""The PointNetLK driver (Aoki et al., CVPR 2019): inverse-compositional Lucas-Kanade on PointNet
global features. numpy only; the feature extractor is any pnlk backend (float, torch, fixed, rtl,
pynq) or any object with ``features(points (N, 3)) -> (K,)``.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError, PnlkError
from ..geometry import exp_se3, translation
from .degenerate import degeneracy
from .hostwork import HostCall
from .jacobian import analytic_jacobian, lever_arm_jacobian
from .result import DEFAULT_MAX_ITER, RegistrationResult

JACOBIANS = ("backward", "central", "analytic", "hybrid")
#: Template extractions beyond the first, per Jacobian (the first is an arg-max extraction for
#: ``analytic`` and ``hybrid``).
EXTRA_TEMPLATE_CALLS = {"backward": 6, "central": 12, "analytic": 0, "hybrid": 3}
#: Stopping rules: ``xtol`` (||xi|| < xtol), ``resolution`` (the update is below what the
#: features resolve, or the residual stopped decreasing), ``auto`` (resolution on integer
#: backends, xtol on float ones).
STOP_RULES = ("auto", "xtol", "resolution")
#: Why the LK loop stopped (``RegistrationResult.stop``); ``rank``: J is zero, no pass ran. A
#: degenerate input or a rank-deficient J also makes ``converged`` False (``reason`` says so).
STOP_CODES = ("xtol", "resolution", "predicted", "residual", "max_iter", "rank")
#: Which points the passes extract: ``all`` (every pass, the whole source) or ``winners`` (a pass
#: with the arg-max reply over the whole source, then passes over only the points it selected;
#: a stop there is checked on the rest of the source at the same pose; the hybrid Jacobian's
#: translated templates likewise extract only the template's selected points).
PASSES = ("all", "winners")
#: Source extractions (passes) = iterations + this, per stop code: the xtol pass applies no
#: update, and a residual stop undoes the last update.
PASSES_BEYOND_UPDATES = {"xtol": 1, "resolution": 0, "predicted": 0, "residual": 2,
                         "max_iter": 0, "rank": 0}


class _CountingExtractor:
    """Calls the extractor, counts the calls and times them (the paper's feature share)."""

    def __init__(self, extractor):
        fn = getattr(extractor, "features", None)
        if fn is None:
            if not callable(extractor):
                raise InputError("the extractor must have features(points) -> (K,) (a pnlk backend)")
            fn = extractor
        self._fn = fn
        self._argmax = getattr(extractor, "features_argmax", None)
        self.time_s = 0.0
        self.dim: int | None = None
        #: per extraction: (points, with the arg-max reply)
        self.sizes: list[tuple[int, bool]] = []

    @property
    def calls(self) -> int:
        return len(self.sizes)

    def _check(self, phi) -> np.ndarray:
        phi = np.asarray(phi, dtype=np.float64)
        if phi.ndim != 1 or (self.dim is not None and phi.shape[0] != self.dim):
            raise PnlkError(f"the feature extractor returned shape {phi.shape}, expected "
                            f"({self.dim if self.dim is not None else 'K'},)")
        if not np.all(np.isfinite(phi)):
            raise PnlkError("the feature extractor returned non-finite values")
        self.dim = phi.shape[0]
        return phi

    def __call__(self, points: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        try:
            phi = self._fn(points)
        finally:
            self.sizes.append((len(points), False))
            self.time_s += time.perf_counter() - t0
        return self._check(phi)

    def argmax(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One extraction that also returns the max-pool's selected point per feature."""
        t0 = time.perf_counter()
        try:
            phi, idx = self._argmax(points)
        finally:
            self.sizes.append((len(points), True))
            self.time_s += time.perf_counter() - t0
        phi = self._check(phi)
        idx = np.asarray(idx)
        if idx.shape != phi.shape or not np.issubdtype(idx.dtype, np.integer):
            raise PnlkError(f"the arg-max reply has shape {idx.shape} ({idx.dtype}), expected "
                            f"({phi.shape[0]},) integers")
        return phi, idx.astype(np.int64)


@dataclass
class TemplateState:
    """What PointNetLK keeps of a template between registrations (:meth:`PointNetLK.prepare`).

    ``points`` (N, 3): the template, centred; ``mean`` (3,); ``phi`` (K,) its feature; ``J``
    (K, 6) and ``J_pinv`` (6, K) the Jacobian and its pseudo-inverse; ``singular_values`` (6,)
    and ``rank``; ``resolution`` (6,): per twist component, the largest update that a change
    of one LSB in every feature can cause through J+ (None where the features have no LSB);
    ``lsb``: that LSB; ``extractor_calls`` and ``time_s`` / ``time_features_s``: the cost of
    preparing it; ``key``: what it was prepared from (a digest of the array and the options);
    ``host_calls``: the host's work of preparing it (:class:`pnlk.registration.hostwork.HostCall`);
    ``sizes``: per extraction it made, (points, with the arg-max reply).
    """

    points: np.ndarray
    mean: np.ndarray
    phi: np.ndarray
    J: np.ndarray
    J_pinv: np.ndarray
    singular_values: np.ndarray
    rank: int
    resolution: np.ndarray | None
    lsb: float | None
    jacobian: str
    extractor_calls: int
    time_s: float
    time_features_s: float
    degenerate: str | None
    key: tuple
    host_calls: tuple = ()
    sizes: tuple = ()


def twist_resolution(J_pinv: np.ndarray, lsb: float) -> np.ndarray:
    """(6,): max over feature changes |dphi_k| <= lsb of |(J+ dphi)_i|, i.e. lsb * ||row_i(J+)||_1.

    The exact worst case of each twist component under a change of at most one LSB in every
    feature (attained by dphi = lsb * sign(row_i)). An update no larger than this in every
    component cannot be told apart from one LSB of feature noise.
    """
    return float(lsb) * np.abs(J_pinv).sum(axis=1)


class PointNetLK:
    """Register a source cloud onto a template by matching PointNet global features.

    Parameters
    ----------
    extractor
        A backend from :func:`pnlk.backends.create` (or anything with ``features``).
    max_iter
        Most LK updates (default 20, as the paper's driver).
    xtol
        Rule ``xtol``: stop when ``||xi|| < xtol`` (a twist, rotation first).
    stop
        ``"xtol"``, ``"resolution"`` or ``"auto"`` (default): ``resolution`` where the extractor
        has a fixed-point format (``fixed``, ``rtl``, ``pynq``), ``xtol`` otherwise.
        ``resolution`` stops when every component of the update is within the twist change
        that one LSB in every feature can cause through J+ (:func:`twist_resolution`), or when
        the updates contract so fast that the next one is predicted to be (the last update is
        applied either way, then the loop ends), or when the feature residual did not decrease
        although the last update moved the features by less than one LSB in RMS (the pose with
        the smaller residual is kept). See docs/registration.md.
    lsb
        Feature resolution for ``resolution``; default the extractor's ``feature_lsb``
        (2**-F), else the float format's epsilon times the template's largest feature.
    delta
        Finite-difference step of the Jacobian, in radians and template units (default 1e-2).
    jacobian
        ``"backward"`` (6 perturbed templates, the reference PointNetLK), ``"central"``
        (12, as in the authors' later PointLKCore) or ``"analytic"`` (one extraction that
        returns the max-pool's arg-max, then three forward-mode passes of the float network on
        the host; :mod:`pnlk.registration.jacobian`) or ``"hybrid"`` (the arg-max extraction and
        3 of the template translated by -delta along x, y, z: the translation columns by backward
        differences, the rotation columns from them by each feature's lever arm, no network on
        the host; :func:`pnlk.registration.jacobian.lever_arm_jacobian`).
    center
        Subtract each cloud's mean before registering, as the reference does; the centring is
        folded back into the returned transform.
    rank_rtol
        Singular values of J below ``rank_rtol * max`` count as zero: those directions are left
        out of the pseudo-inverse, and the result says J was rank-deficient.
    passes
        ``"all"`` (default): every pass extracts the whole source. ``"winners"``: a pass with the
        arg-max reply over the whole source, then passes over only the points it selected (the
        distinct arg-max points, a few hundred of N), whose features equal the whole cloud's
        while the selection holds. When the rule stops on such a pass, the rest of the source
        is extracted at the same pose: the whole cloud's features are the larger of the two, so
        the stop stands where the rest has no larger one, and else the rule decides again and
        the rest's winners join the selection. So the loop only stops on the whole cloud's
        features. With the hybrid Jacobian the three translated templates also extract only the
        template's selected points: their columns are the selected points' gradients either
        way. Needs the arg-max reply.
    reuse_template
        Keep the last template's state (feature, J, J+) and reuse it when the next registration
        has the same template array (same bytes) and options: the template then costs no
        extraction. :meth:`prepare` gives the state explicitly.

    A template or source whose points coincide or lie on one line does not determine every
    rigid motion. The driver still aligns what is determined and returns a finite transform,
    but reports ``converged=False`` with the reason. (Finite differences do not always make
    J exactly rank-deficient for a line, so the clouds' principal extents are checked too.)

    The algorithm (inverse compositional). With the centred template T and source S:

    1. phi_T = phi(T); for each basis twist e_i, ``J_i = (phi(exp(-delta e_i) T) - phi_T) / delta``
       (backward) or ``(phi(exp(-delta e_i) T) - phi(exp(+delta e_i) T)) / (2 delta)`` (central),
       or J analytic from phi_T's arg-max, or hybrid (translation differences and lever
       arms). J is (K, 6); its pseudo-inverse J+ (6, K) is taken
       once, by SVD.
    2. Repeat: ``xi = J+ (phi(g S) - phi_T)``; stop by the rule; else ``g <- exp(xi) g``.

    phi(g S) ~ phi(exp(-xi*) T) ~ phi_T + J xi* when exp(xi*) g S = T, so each step solves for
    the remaining motion. Extractor calls: 1 + 6 (or 12, 0 for analytic, 3 for hybrid) for the
    template,
    none when it is reused, and one per pass.
    """

    def __init__(self, extractor, max_iter: int = DEFAULT_MAX_ITER, xtol: float = 1e-7,
                 delta: float = 1e-2, jacobian: str = "backward", center: bool = True,
                 rank_rtol: float = 1e-6, stop: str = "auto", lsb: float | None = None,
                 reuse_template: bool = True, passes: str = "all"):
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
            raise InputError(f"max_iter must be a non-negative integer, got {max_iter!r}")
        for nm, v in (("xtol", xtol), ("delta", delta), ("rank_rtol", rank_rtol)):
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v >= 0):
                raise InputError(f"{nm} must be a finite number >= 0, got {v!r}")
        if not delta > 0:
            raise InputError(f"delta must be > 0, got {delta!r}")
        if jacobian not in JACOBIANS:
            raise InputError(f"jacobian must be one of {JACOBIANS}, got {jacobian!r}")
        if passes not in PASSES:
            raise InputError(f"passes must be one of {PASSES}, got {passes!r}")
        if stop not in STOP_RULES:
            raise InputError(f"stop must be one of {STOP_RULES}, got {stop!r}")
        if lsb is not None and not (isinstance(lsb, (int, float, np.floating)) and np.isfinite(lsb)
                                    and lsb > 0):
            raise InputError(f"lsb must be a finite number > 0, got {lsb!r}")
        self.extractor = extractor
        self.max_iter = int(max_iter)
        self.xtol = float(xtol)
        self.delta = float(delta)
        self.jacobian = jacobian
        self.center = bool(center)
        self.rank_rtol = float(rank_rtol)
        self.lsb = None if lsb is None else float(lsb)
        if stop == "auto":
            stop = "resolution" if getattr(extractor, "feature_lsb", None) else "xtol"
        self.stop = stop
        self.reuse_template = bool(reuse_template)
        self.passes = passes
        if jacobian in ("analytic", "hybrid") or passes == "winners":
            self._check_argmax()
        self._counter = _CountingExtractor(extractor)
        self._cached: TemplateState | None = None
        #: after register(): J (K, 6) and its singular values (6,), for inspection
        self.last_jacobian: np.ndarray | None = None
        self.last_singular_values: np.ndarray | None = None

    def _check_argmax(self) -> None:
        ex, jac = self.extractor, self.jacobian
        what = (f"jacobian={jac!r}" if jac in ("analytic", "hybrid") else "passes='winners'")
        alt = ("use backward or central" if jac in ("analytic", "hybrid") else "use passes='all'")
        needs = "features_argmax and the float weights" if jac == "analytic" else "features_argmax"
        if getattr(ex, "features_argmax", None) is None or \
                (jac == "analytic" and getattr(ex, "folded", None) is None):
            raise InputError(f"{what} needs a pnlk backend (an extractor with {needs}); "
                             f"{alt} for a plain function")
        if not getattr(ex, "has_argmax", True):
            raise InputError(f"{what}: {ex.describe()} has no arg-max reply (a core built "
                             f"without the index reply); {alt}")

    # -- the template ---------------------------------------------------------------------------

    def _key(self, tmpl: np.ndarray) -> tuple:
        digest = hashlib.blake2b(np.ascontiguousarray(tmpl).tobytes(), digest_size=16).hexdigest()
        return (tmpl.shape, digest, self.jacobian, self.delta, self.center, self.rank_rtol,
                self.lsb, self.passes, id(self.extractor))

    def prepare(self, template) -> TemplateState:
        """The template's feature, Jacobian and J+ (and its twist resolution), for reuse.

        ``template`` (N, 3). Pass the returned state to :meth:`register` in place of the
        template to register any number of sources against it without extracting it again.
        """
        tmpl = as_cloud(template, "template", min_points=3)
        key = self._key(tmpl)
        t_start = time.perf_counter()
        phi = self._counter
        calls0, tf0 = phi.calls, phi.time_s
        q, m = centred(tmpl, self.center)
        idx = None
        if self.jacobian == "analytic":
            phi_t, idx = phi.argmax(q)
            J = analytic_jacobian(self.extractor.folded, q, idx)
        elif self.jacobian == "hybrid":
            phi_t, idx = phi.argmax(q)
            # exp(-delta e_{3+j}) T = T - delta e_j: a pure translation, no rotation to apply;
            # with passes="winners" only the selected points, whose gradients the columns are
            sel = Selection.of(q, idx).points if self.passes == "winners" else q
            f_v = np.stack([phi(sel - self.delta * e) for e in np.eye(3)], axis=1)   # (K, 3)
            J = lever_arm_jacobian(q, idx, (f_v - phi_t[:, None]) / self.delta)
        else:
            phi_t = phi(q)
            J = self._fd_jacobian(phi, q, phi_t)
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        rank = int(np.count_nonzero(s > self.rank_rtol * s[0])) if s[0] > 0 else 0
        J_pinv = (Vt[:rank].T / s[:rank]) @ U[:, :rank].T          # (6, K), once
        lsb = self._feature_lsb(phi_t)
        state = TemplateState(
            points=q, mean=m, phi=phi_t, J=J, J_pinv=J_pinv, singular_values=s, rank=rank,
            resolution=twist_resolution(J_pinv, lsb) if lsb else None, lsb=lsb,
            jacobian=self.jacobian, extractor_calls=phi.calls - calls0,
            time_s=time.perf_counter() - t_start, time_features_s=phi.time_s - tf0,
            degenerate=degeneracy(tmpl, "template"), key=key,
            host_calls=self._template_host_calls(tmpl.shape[0], phi_t.shape[0], idx),
            sizes=tuple(phi.sizes[calls0:]))
        if self.reuse_template:
            self._cached = state
        return state

    def _template_host_calls(self, n: int, k: int, idx) -> tuple:
        subset = self.jacobian == "hybrid" and self.passes == "winners"
        m = int(np.unique(idx).size) if self.jacobian == "analytic" or subset else None
        widths = tuple(self.extractor.folded.widths) if self.jacobian == "analytic" else None
        return template_host_calls(self.jacobian, n, k, self.center, m, widths, subset)

    def _feature_lsb(self, phi_t: np.ndarray) -> float | None:
        if self.lsb is not None:
            return self.lsb
        lsb = getattr(self.extractor, "feature_lsb", None)
        if lsb:
            return float(lsb)
        if self.stop != "resolution":
            return None
        # a float format: one unit in the last place of the largest feature
        eps = float(np.finfo(getattr(self.extractor, "feature_dtype", np.float64)).eps)
        return eps * max(float(np.abs(phi_t).max()), np.finfo(np.float64).tiny)

    def _fd_jacobian(self, phi, q_tmpl: np.ndarray, phi_t: np.ndarray) -> np.ndarray:
        """(K, 6) derivative of phi(exp(-x) T) at x = 0, by finite differences."""
        d = self.delta
        minus = exp_se3(-d * np.eye(6))                          # (6, 4, 4)
        f_minus = np.stack([phi(warp(q_tmpl, D)) for D in minus], axis=1)
        if self.jacobian == "backward":
            return (f_minus - phi_t[:, None]) / d
        plus = exp_se3(d * np.eye(6))
        f_plus = np.stack([phi(warp(q_tmpl, D)) for D in plus], axis=1)
        return (f_minus - f_plus) / (2.0 * d)

    def _state_for(self, template) -> tuple[TemplateState, bool]:
        if isinstance(template, TemplateState):
            return template, True
        tmpl = as_cloud(template, "template", min_points=3)
        if self.reuse_template and self._cached is not None and self._cached.key == self._key(tmpl):
            return self._cached, True
        return self.prepare(tmpl), False

    # -- registration ---------------------------------------------------------------------------

    def register(self, template, source) -> RegistrationResult:
        """Align ``source`` (M, 3) onto ``template`` (N, 3, or a :meth:`prepare` state); returns
        ``T_src_to_tmpl`` and stats."""
        t_start = time.perf_counter()
        src = as_cloud(source, "source", min_points=3)
        phi = self._counter
        calls0, tf0 = phi.calls, phi.time_s
        st, reused = self._state_for(template)
        tmpl_calls = 0 if reused else st.extractor_calls
        self.last_jacobian, self.last_singular_values = st.J, st.singular_values

        q_src, m_src = centred(src, self.center)
        loop = self._iterate(st, q_src) if self.passes == "all" else self._iterate_winners(st, q_src)
        degenerate = st.degenerate or degeneracy(src, "source")
        converged = loop.stop in ("xtol", "resolution", "predicted", "residual")
        if st.rank == 0:
            loop.stop = "rank"                   # J is zero: no pass ran
        if degenerate or st.rank < 6:
            converged = False
        T = translation(st.mean) @ loop.g @ translation(-m_src)
        passes = len(loop.residuals)
        sizes = phi.sizes[calls0 + tmpl_calls:]
        host = pass_host_calls(src.shape[0], st.phi.shape[0], passes + loop.resolves,
                               passes - (loop.stop in ("xtol", "residual")), loop.noise_tests,
                               self.center, sizes=sizes, selections=loop.selections)
        total = time.perf_counter() - t_start
        feat = phi.time_s - tf0
        return RegistrationResult(
            transform=T, iterations=loop.iterations, converged=converged,
            reason=self._reason(st, loop, degenerate),
            method=f"pointnetlk-{st.jacobian}", extractor_calls=phi.calls - calls0,
            time_s=total, time_features_s=feat, time_other_s=total - feat,
            residuals=loop.residuals, stop=loop.stop, template_calls=tmpl_calls,
            source_calls=phi.calls - calls0 - tmpl_calls, template_reused=reused,
            steps=loop.steps, template_time_s=0.0 if reused else st.time_s,
            template_features_s=0.0 if reused else st.time_features_s,
            host_calls=list(host), template_host_calls=[] if reused else list(st.host_calls),
            extractions=([] if reused else list(st.sizes)) + list(sizes),
        )

    def _iterate(self, st: TemplateState, q_src: np.ndarray) -> "_Loop":
        """The LK loop on the centred source ``q_src`` (M, 3): ``g`` maps it onto the centred
        template. Each pass extracts phi(g S) once; no extraction follows the last update, so a
        run that hits max_iter makes exactly max_iter source extractions."""
        phi = self._counter
        loop = _Loop(np.eye(4))
        res_stop = self.stop == "resolution"
        prev_g, prev_r, prev_xi = None, np.inf, None
        for _ in range(self.max_iter if st.rank > 0 else 0):
            g = loop.g
            r, rn = residual(phi(warp(q_src, g)), st.phi)
            loop.residuals.append(rn)
            xi, loop.step = lk_solve(st.J_pinv, r)
            loop.steps.append(loop.step)
            if res_stop and self._noise(st, loop, rn, prev_r, prev_xi):
                loop.g, loop.stop = prev_g, "residual"
                loop.iterations -= 1
                break
            if self._stops(st, loop, xi):
                if res_stop:
                    # the update is known, so applying it is free; only checking it is not
                    loop.g = exp_se3(xi) @ g
                    loop.iterations += 1
                break
            prev_g, prev_r, prev_xi = g, rn, xi
            loop.g = exp_se3(xi) @ g
            loop.iterations += 1
        return loop


    def _iterate_winners(self, st: TemplateState, q_src: np.ndarray) -> "_Loop":
        """The LK loop with passes="winners": a pass over the whole source with the arg-max
        reply selects its points; the passes after it extract only those. When the rule stops
        on one, the rest of the source is extracted at the same pose (with the arg-max): the
        whole cloud's features are the larger of the two. If none of the rest is larger, the
        stop stands; else the rule decides again on the whole features, and the rest's larger
        points join the selection. The residual rule compares passes over one selection."""
        phi = self._counter
        loop = _Loop(np.eye(4))
        sel = None                                   # Selection, or None: a whole pass next
        prev_g, prev_r, prev_xi = None, np.inf, None
        for _ in range(self.max_iter if st.rank > 0 else 0):
            g = loop.g
            if sel is None:
                f, idx = phi.argmax(warp(q_src, g))
            else:
                f = phi(warp(sel.points, g))
            whole = sel is None or sel.rest.size == 0
            r, rn = residual(f, st.phi)
            loop.residuals.append(rn)
            xi, loop.step = lk_solve(st.J_pinv, r)
            loop.steps.append(loop.step)
            if self.stop == "resolution" and not whole and self._noise(st, loop, rn, prev_r,
                                                                         prev_xi):
                loop.g, loop.iterations, sel = prev_g, loop.iterations - 1, None
                continue                                 # decide on a whole pass at that pose
            stop = self._stops(st, loop, xi)
            if stop and not whole:
                xi, stop, sel = self._check_rest(st, loop, q_src, sel, f, g, xi)
                whole = True
            if stop and whole:
                if self.stop != "xtol":
                    loop.g, loop.iterations = exp_se3(xi) @ g, loop.iterations + 1
                break
            loop.stop = "max_iter"                      # a stop on the selection is not final
            loop.g, loop.iterations = exp_se3(xi) @ g, loop.iterations + 1
            # the next pass compares its residual with this one's only over the same points
            prev_g, prev_r, prev_xi = g, np.inf if whole else rn, xi
            if sel is None:
                sel = Selection.of(q_src, idx)
                loop.selections.append(sel.shape)
        return loop

    @staticmethod
    def _noise(st: TemplateState, loop: "_Loop", rn: float, prev_r: float, prev_xi) -> bool:
        """Rule ``resolution``: the residual did not drop although the last update moved the
        features by less than their resolution (||J xi|| <= LSB sqrt(K)), so it was noise and
        is undone. A large update that overshoots (large angles) does not count. Each
        evaluation of ||J xi_prev|| is counted (host work)."""
        tested = rn >= prev_r and st.lsb is not None
        loop.noise_tests += tested
        return bool(tested and float(np.linalg.norm(st.J @ prev_xi))
                    <= st.lsb * np.sqrt(st.phi.shape[0]))

    def _stops(self, st: TemplateState, loop: "_Loop", xi: np.ndarray) -> bool:
        """Whether the rule stops on update ``xi`` (sets ``loop.stop``)."""
        if self.stop == "resolution":
            return self._within_resolution(st, loop, xi)
        if loop.step < self.xtol:
            loop.stop = "xtol"
            return True
        return False

    def _check_rest(self, st, loop, q_src, sel: "Selection", f, g, xi):
        """A stop on the selection at pose ``g``: extract the rest there and decide on the
        whole cloud's features, max(f, f_rest). Returns (xi, stop, the selection to go on)."""
        f_rest, idx = self._counter.argmax(warp(sel.rest_points, g))
        over = f_rest > f
        if not over.any():
            return xi, True, sel
        r, rn = residual(np.maximum(f, f_rest), st.phi)
        xi, loop.step = lk_solve(st.J_pinv, r)
        loop.residuals[-1], loop.steps[-1], loop.stop = rn, loop.step, "max_iter"
        loop.resolves += 1
        if self._stops(st, loop, xi):
            return xi, True, sel
        grown = Selection.of(q_src, np.concatenate([sel.index, sel.rest[idx[over]]]))
        loop.selections.append(grown.shape)
        return xi, False, grown

    @staticmethod
    def _within_resolution(st: TemplateState, loop: "_Loop", xi: np.ndarray) -> bool:
        """Rule ``resolution``: the update is within the features' resolution, or the updates
        contract so that the next one (predicted rho * xi) is; sets ``loop.stop``."""
        if st.resolution is None:
            return False
        steps = loop.steps
        if np.all(np.abs(xi) <= st.resolution):
            loop.stop = "resolution"
        elif len(steps) > 1 and steps[-2] > 0 and steps[-1] < steps[-2]:
            if np.all(steps[-1] / steps[-2] * np.abs(xi) <= st.resolution):
                loop.stop = "predicted"
        return loop.stop != "max_iter"

    def _reason(self, st: TemplateState, loop: "_Loop", degenerate: str | None) -> str:
        steps, residuals, step = loop.steps, loop.residuals, loop.step
        if degenerate:
            return f"degenerate input: {degenerate}"
        if st.rank < 6:
            return (f"J is rank-deficient (rank {st.rank} of 6, singular values "
                    f"{np.array2string(st.singular_values, precision=3)}): the template does "
                    "not determine every rigid motion (collinear, planar-symmetric or "
                    "coincident points?)")
        if loop.stop == "xtol":
            return f"converged: ||xi|| = {step:.3g} < xtol = {self.xtol:g}"
        if loop.stop == "resolution":
            return (f"converged: the update (||xi|| = {step:.3g}) is within the features' "
                    f"resolution (one LSB = {st.lsb:.3g} through J+) in every component")
        if loop.stop == "predicted":
            return (f"converged: the updates contract by {steps[-1] / steps[-2]:.3g} per pass, so "
                    f"the next one (predicted from ||xi|| = {step:.3g}) is within the features' "
                    f"resolution (one LSB = {st.lsb:.3g} through J+); applied the last update")
        if loop.stop == "residual":
            return (f"converged: the feature residual stopped decreasing ({residuals[-1]:.4g} "
                    f">= {residuals[-2]:.4g}) after an update below the features' resolution; "
                    "kept the pose before that update")
        return f"reached max_iter = {self.max_iter} (last ||xi|| = {step:.3g})"


@dataclass
class _Loop:
    """The state of one LK loop: the pose ``g`` (4, 4) of the centred source, the updates
    applied, why it stopped, and per pass the residual norm and the update's norm."""

    g: np.ndarray
    iterations: int = 0
    stop: str = "max_iter"
    step: float = float("nan")
    noise_tests: int = 0
    residuals: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    selections: list = field(default_factory=list)     # passes="winners": Selection.shape
    resolves: int = 0                                   # updates solved again on a check


def centred(cloud: np.ndarray, center: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(the cloud (N, 3) less its mean, the mean (3,)); the mean is 0 without ``center``."""
    m = cloud.mean(axis=0) if center else np.zeros(3)
    return cloud - m, m


def warp(points: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``points`` (N, 3) under the rigid transform ``g`` (4, 4)."""
    return points @ g[:3, :3].T + g[:3, 3]


def residual(phi: np.ndarray, phi_t: np.ndarray) -> tuple[np.ndarray, float]:
    """The feature residual phi - phi_T (K,) and its norm."""
    r = phi - phi_t
    return r, float(np.linalg.norm(r))


def lk_solve(J_pinv: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, float]:
    """The LK update xi = J+ r (6,) and its norm."""
    xi = J_pinv @ r
    return xi, float(np.linalg.norm(xi))


@dataclass
class Selection:
    """What passes="winners" extracts: the distinct indices of ``k`` arg-max entries (``index``,
    M) and those points (M, 3), and the other points of the cloud (``rest``, ``rest_points``)."""

    index: np.ndarray
    points: np.ndarray
    rest: np.ndarray
    rest_points: np.ndarray
    k: int

    @classmethod
    def of(cls, points: np.ndarray, idx: np.ndarray) -> "Selection":
        sel = np.unique(idx)
        rest = np.setdiff1d(np.arange(len(points)), sel, assume_unique=True)
        return cls(sel, points[sel], rest, points[rest], len(idx))

    @property
    def shape(self) -> dict:
        """The shape of its host call (kind ``select``)."""
        return {"k": self.k, "m": int(self.index.size), "n": int(self.index.size + self.rest.size)}


def loop_of(sizes, n: int, k: int) -> tuple[list[dict], int]:
    """(the selections' shapes, the checks) of a passes="winners" loop on a source of ``n``
    points and ``k`` features, from its extraction sizes ((points, arg-max) each), for a record
    that keeps no more: a pass over fewer points after a whole arg-max pass selected them; an
    arg-max extraction of fewer than n points is a check of the rest, and a pass over more
    points after it grew the selection. The larger count where the sizes do not tell: each
    check solved again, and a grown selection took k more indices."""
    shapes, checks, m = [], 0, None
    for i, (pts, arg) in enumerate(sizes):
        nxt = sizes[i + 1][0] if i + 1 < len(sizes) else None
        if arg and pts == n and nxt is not None and nxt < n:
            m = nxt
            shapes.append({"k": k, "m": m, "n": n})
        elif arg and pts < n and m is not None:
            checks += 1
            if nxt is not None and nxt > m:
                shapes.append({"k": m + k, "m": nxt, "n": n})
                m = nxt
    return shapes, checks


def extraction_calls(n: int, k: int, calls: int, argmax: bool = False) -> list[HostCall]:
    """The host's side of ``calls`` extractions of ``n`` points (K features, with the arg-max
    words when ``argmax``): quantize, pack and copy into the DMA buffer, unpack the reply."""
    return [HostCall.of("quantize", calls, n=n), HostCall.of("pack", calls, n=n),
            HostCall.of("dma-copy", calls, n=n),
            HostCall.of("unpack", calls, k=k, words=2 * k if argmax else k)]


def template_host_calls(jacobian: str, n: int, k: int, center: bool = True, m: int | None = None,
                        widths=None, subset: bool = False) -> tuple[HostCall, ...]:
    """The host's work of preparing a template of ``n`` points (K features) with ``jacobian``,
    by kind; the analytic Jacobian needs ``m`` (distinct arg-max points, at most min(n, k)) and
    the network's ``widths``; ``subset``: the hybrid Jacobian's translated templates are the
    ``m`` selected points (passes="winners")."""
    extra = EXTRA_TEMPLATE_CALLS[jacobian]
    nt = int(m) if subset else n                  # points of each further extraction
    out = [HostCall.of("center", n=n)] if center else []
    out += extraction_calls(n, k, 1, argmax=jacobian in ("analytic", "hybrid"))
    out += [HostCall.of("select", k=k, m=nt, n=n)] if subset else []
    out += extraction_calls(nt, k, extra) if extra else []
    if jacobian in ("backward", "central"):
        out += [HostCall.of("warp", extra, n=n),
                HostCall.of("fd-columns", k=k, cols=6, stacks=extra // 6)]
    elif jacobian == "hybrid":
        out += [HostCall.of("translate", 3, n=nt),
                HostCall.of("fd-columns", k=k, cols=3, stacks=1), HostCall.of("lever-arm", k=k)]
    else:
        if m is None or widths is None:
            raise InputError("the analytic Jacobian's host work needs m and the widths")
        out += [HostCall.of("forward-mode", m=int(m), k=k, widths=tuple(widths)),
                HostCall.of("twist", k=k)]
    return tuple(out + [HostCall.of("svd", k=k)])


def pass_host_calls(n: int, k: int, passes: int, updates: int, tests: int = 0,
                    center: bool = True, sizes=None, selections=()) -> tuple[HostCall, ...]:
    """The host's work of the LK loop on a source of ``n`` points, by kind: per pass the warp,
    its extraction, the residual and the update (``passes`` solves); the ``updates`` applied;
    the residual rule's ``tests``; the source's centring. ``sizes``: per extraction (points,
    with the arg-max reply) where they differ from (n, no arg-max) (passes="winners"), and
    ``selections`` the shape of each selection it made (:attr:`Selection.shape`)."""
    out = [HostCall.of("center", n=n)] if center else []
    out += [HostCall.of("select", **shape) for shape in selections]
    groups: dict[tuple[int, bool], int] = {}
    for size in (sizes if sizes is not None else [(n, False)] * passes):
        groups[(int(size[0]), bool(size[1]))] = groups.get((int(size[0]), bool(size[1])), 0) + 1
    for (pts, arg), c in groups.items():
        out += [HostCall.of("warp", c, n=pts), *extraction_calls(pts, k, c, arg)]
    if passes:
        out += [HostCall.of("residual", passes, k=k), HostCall.of("lk-solve", passes, k=k)]
    out += [HostCall.of("se3-update", updates)] if updates else []
    out += [HostCall.of("noise-test", tests, k=k)] if tests else []
    return tuple(out)


def pointnetlk(template, source, extractor, **options) -> RegistrationResult:
    """One-shot :class:`PointNetLK` registration; ``options`` are its parameters."""
    return PointNetLK(extractor, **options).register(template, source)
