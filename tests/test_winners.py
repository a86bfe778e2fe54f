"""passes="winners": LK passes over the max-pool's selected points only (pnlk.registration.lk).

The invariants: over its selection, a cloud's features equal the whole cloud's, bit for bit;
the loop stops only where the rule holds on the whole cloud's features (a whole pass, or a
pass over the selection and one over the rest at the same pose); the counted host work and
the recorded extraction sizes follow the calls made; the projection prices each extraction at
its own size."""

from __future__ import annotations

import numpy as np
import pytest

from pnlk import backends
from pnlk.errors import InputError
from pnlk.geometry import perturb
from pnlk.registration import PointNetLK, lk
from pnlk.registration.hostwork import HostCall, tally
from pnlk.registration.methods import method_from_name, parse_method
from pnlk.registration.result import format_extractions, parse_extractions

from .opcount import counted, counting

N = 256


@pytest.fixture(scope="module")
def fixed():
    with backends.create("fixed", None, bits=27, frac=15, weight_bits=18) as be:
        yield be


def _cloud(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(N, 3)) * np.array([0.35, 0.25, 0.15])


def test_the_selection_has_the_whole_clouds_features(fixed):
    """max over the selected points = max over all points, in the core's integers: each
    feature's maximum is attained at its selected point, which the selection keeps; the rest
    is the other points."""
    for seed in range(3):
        q = _cloud(seed)
        phi, idx = fixed.features_argmax(q)
        sel = lk.Selection.of(q, idx)
        assert sel.index.size < N and np.array_equal(sel.points, q[sel.index])
        assert np.array_equal(np.sort(np.concatenate([sel.index, sel.rest])), np.arange(N))
        assert np.array_equal(sel.rest_points, q[sel.rest])
        assert np.array_equal(fixed.features(sel.points), phi)
        assert np.all(fixed.features(sel.rest_points) <= phi)
        # and it is its own selection: the same points win
        _, idx_sub = fixed.features_argmax(sel.points)
        assert np.array_equal(sel.index[idx_sub], idx)
        assert sel.shape == {"k": 1024, "m": sel.index.size, "n": N}


class _Recorder:
    """The fixed backend, keeping each extraction's points and features."""

    def __init__(self, be):
        self.be, self.feature_lsb, self.has_argmax = be, be.feature_lsb, True
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def features(self, p):
        f = self.be.features(p)
        self.calls.append((np.array(p), f))
        return f

    def features_argmax(self, p):
        f, idx = self.be.features_argmax(p)
        self.calls.append((np.array(p), f))
        return f, idx

    def describe(self):
        return self.be.describe()


@pytest.mark.parametrize("jacobian", ["hybrid", "backward"])
def test_the_loop_stops_only_on_a_whole_pass_where_the_rule_holds(fixed, jacobian):
    from pnlk.geometry import translation

    tmpl = _cloud(7)
    src, T_gt = perturb(tmpl, 30.0, 0.2, seed=3)
    rec = _Recorder(fixed)
    lk_w = PointNetLK(rec, jacobian=jacobian, stop="resolution", passes="winners")
    r = lk_w.register(tmpl, src)
    sizes = r.extractions
    assert len(sizes) == len(rec.calls) == r.extractor_calls == r.template_calls + r.source_calls
    assert [len(p) for p, _ in rec.calls] == [n for n, _ in sizes]
    passes = sizes[r.template_calls:]
    assert passes[0] == (N, True)                                  # a whole pass first
    assert any(n < N and not a for n, a in passes)                 # then the selection
    assert r.converged and r.stop in ("resolution", "predicted")
    if jacobian == "hybrid":
        assert sizes[0] == (N, True) and all(0 < n < N and not a for n, a in sizes[1:4])
    # the rule, checked from outside on the whole cloud's features at the last pose g_prev:
    # a whole pass, or the selection and the rest there (their max)
    (p_last, f_last), (p_prev, f_prev) = rec.calls[-1], rec.calls[-2]
    q_src = src - src.mean(axis=0)
    if len(p_last) == N:
        pts, f = p_last, f_last
    else:
        assert passes[-1][1] and len(p_last) + len(p_prev) == N
        pts, f = np.concatenate([p_prev, p_last]), np.maximum(f_prev, f_last)
    st = lk_w.prepare(tmpl)
    xi, _ = lk.lk_solve(st.J_pinv, lk.residual(f, st.phi)[0])
    ratio = r.steps[-1] / r.steps[-2] if r.stop == "predicted" else 1.0
    assert np.all(ratio * np.abs(xi) <= st.resolution)
    g = translation(-tmpl.mean(axis=0)) @ r.transform @ translation(src.mean(axis=0))
    whole = lk.warp(q_src, lk.exp_se3(-xi) @ g)
    order = np.lexsort(whole.T), np.lexsort(pts.T)
    assert np.abs(whole[order[0]] - pts[order[1]]).max() < 1e-9    # the whole cloud at g_prev
    # PointNetLK over all points registers the pair too
    r_all = PointNetLK(fixed, jacobian=jacobian, stop="resolution").register(tmpl, src)
    assert r_all.converged
    assert r.errors(T_gt)[0] < 1.0 and r_all.errors(T_gt)[0] < 1.0


def test_recorded_host_work_follows_the_calls(fixed):
    tmpl = _cloud(11)
    src, _ = perturb(tmpl, 40.0, 0.2, seed=5)
    r = PointNetLK(fixed, jacobian="hybrid", stop="resolution", passes="winners").register(tmpl, src)
    t = tally(r.template_host_calls + r.host_calls)
    for kind in ("quantize", "pack", "dma-copy", "unpack"):
        assert t[kind]["calls"] == r.extractor_calls
    points = sum(c.calls * c.dims["n"] for c in r.template_host_calls + r.host_calls
                 if c.kind == "quantize")
    assert points == sum(n for n, _ in r.extractions)
    words = sum(c.calls * c.dims["words"] for c in r.template_host_calls + r.host_calls
                if c.kind == "unpack")
    assert words == sum(2048 if a else 1024 for _, a in r.extractions)
    # one selection for the template's translated copies, and those of the loop
    passes = r.extractions[r.template_calls:]
    shapes, checks = lk.loop_of(passes, N, 1024)
    assert t["select"]["calls"] == 1 + len(shapes) and checks >= 1
    assert t["warp"]["calls"] == r.source_calls                    # one per extraction


def test_the_selection_kind_matches_a_direct_count():
    rng = np.random.default_rng(2)
    for n, k in ((50, 64), (300, 40)):
        pts = rng.normal(size=(n, 3))
        idx = rng.integers(0, n, size=k)
        m = np.unique(idx).size
        with counting() as c:
            lk.Selection.of(counted(pts), counted(idx))
        c_kind = HostCall.of("select", k=k, m=m, n=n)
        assert (c.flops, c.bytes) == (c_kind.flops(), c_kind.bytes())


def test_the_projection_prices_each_extraction_at_its_size(fixed):
    """An eval CSV row's extractions column gives the board projection the sizes; its host
    work then equals the registration's own record (bar the residual rule's tests, which the
    row does not record and the projection counts on every pass)."""
    from pnlk.eval.hostcpu import CORTEX_A53
    from pnlk.eval.timing import Interface, pair_work, sized_s
    from pnlk.hw.config import get_config

    core = get_config("zcu104-a27w18")
    tmpl = _cloud(13)
    src, _ = perturb(tmpl, 30.0, 0.2, seed=6)
    m = parse_method("fixed-a27f15w18:hybrid:resolution:winners")
    r = m.register(tmpl, src, fixed)
    row = {"method": m.name, "template_calls": r.template_calls, "source_calls": r.source_calls,
           "stop": r.stop, "extractions": format_extractions(r.extractions)}
    iface = Interface()
    core_s, host = pair_work(core, m, row, N, 1024, 100.0, iface, fixed.weights.widths)
    assert core_s == pytest.approx(sum(sized_s(core, r.extractions, 100.0, iface)))
    whole = sum(core.extraction_cycles(N, a) for _, a in r.extractions) / 100e6
    assert core_s < whole                         # the selections are cheaper than N points
    own = tally(r.template_host_calls + r.host_calls)
    projected = tally(host)
    # the row does not say which checks solved again, how many features a grown selection
    # took, or where the residual rule tested: the projection takes the larger count there
    for kind in ("residual", "lk-solve", "select", "noise-test", "se3-update"):
        assert projected.get(kind, {}).get("bytes", 0) >= own.get(kind, {}).get("bytes", 0)
        own.pop(kind, None)
        projected.pop(kind, None)
    assert projected == own
    assert CORTEX_A53.total_s(host) > 0
    # a row without the column: every extraction N points
    old = {k: v for k, v in row.items() if k != "extractions"}
    core_all, _ = pair_work(core, m, old, N, 1024, 100.0, iface, fixed.weights.widths)
    assert core_all == pytest.approx(sum(sized_s(
        core, [(N, True)] + [(N, False)] * (r.extractor_calls - 1), 100.0, iface)))
    with pytest.raises(InputError, match="lists 2 extractions"):
        pair_work(core, m, {**row, "extractions": "256a 181"}, N, 1024, 100.0, iface,
                  fixed.weights.widths)


def test_winners_needs_the_argmax_reply_and_a_known_name():
    with pytest.raises(InputError, match="passes='winners' needs a pnlk backend"):
        PointNetLK(lambda p: np.zeros(4), passes="winners")
    with pytest.raises(InputError, match="passes must be one of"):
        PointNetLK(lambda p: np.zeros(4), passes="some")
    m = parse_method("fixed-a27f15w18:hybrid:resolution:winners")
    assert m.passes == "winners" and m.name == "pointnetlk-fixed-a27f15w18-hybrid-resolution-winners"
    assert method_from_name(m.name) == m
    assert parse_method("fixed32:backward:auto:winners").key == "fixed32:backward:auto:winners"
    assert parse_method("fixed32:backward:auto:all").key == "fixed32"
    with pytest.raises(InputError, match="the passes"):
        parse_method("fixed32:hybrid:resolution:some")
    with pytest.raises(InputError, match=r"JACOBIAN\[:STOP\[:PASSES\]\]"):
        parse_method("fixed32:hybrid:resolution:winners:x")
    assert parse_extractions(format_extractions([(1024, True), (211, False)])) == \
        [(1024, True), (211, False)]
    with pytest.raises(InputError, match="point counts"):
        parse_extractions("1024a x")


def test_the_board_runs_winners_where_the_core_has_the_argmax_reply():
    from pnlk.board import board_passes

    assert board_passes("auto", True) == "winners"
    assert board_passes("auto", False) == "all"
    assert board_passes("all", True) == "all"
