"""pnlk eval accuracy / quant and pnlk bench time: tiny real runs on the shared ModelNet40 data
with the packaged model, their CSV and PNG, the same pairs for every method, and bad input."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from pnlk.backends.fixed import FixedBackend
from pnlk.eval import COLUMNS, load_samples, make_pairs, parse_angles
from pnlk.eval.timing import COLUMNS as TIME_COLUMNS
from pnlk.geometry import invert, rotation_angle_deg
from pnlk.registration.lk import PASSES_BEYOND_UPDATES

from .helpers import assert_clean_error, pnlk

pytest.importorskip("matplotlib", reason="the plots need matplotlib")


def read_csv(path):
    with open(path, newline="") as f:
        rd = csv.DictReader(f)
        return rd.fieldnames, list(rd)


def png_ok(path, min_w=800, min_h=500):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    assert img.shape[0] >= min_h and img.shape[1] >= min_w, img.shape
    assert float(img[..., :3].std()) > 0.05        # something is drawn
    return img


def test_pairs_follow_the_protocol_and_do_not_depend_on_the_selection(data_dir):
    samples = load_samples("unseen", "half1", data_dir, num_points=256, max_samples=3)
    assert [s.layout for s in samples] == ["off", "off", "normal_resampled"]     # meshes first
    assert all(s.points.shape == (256, 3) for s in samples)
    ext = np.ptp(samples[0].points, axis=0)
    assert ext.max() == pytest.approx(1.0)                                     # unit cube
    pairs = make_pairs(samples, [10, 30, 45])
    alone = make_pairs(samples[1:2], [30])[0]
    same = [p for p in pairs if p.sample.name == alone.sample.name and p.angle == 30][0]
    np.testing.assert_array_equal(same.source, alone.source)
    for p in pairs:
        T_tmpl_to_src = invert(p.T_gt)
        assert rotation_angle_deg(T_tmpl_to_src[:3, :3]) == pytest.approx(p.angle, abs=1e-9)
        t = T_tmpl_to_src[:3, 3]
        assert np.all((t >= 0) & (t < 0.3))
        np.testing.assert_allclose(p.source, p.template @ T_tmpl_to_src[:3, :3].T + t)


def test_splits_are_the_two_halves(data_dir):
    from pnlk.data import class_half

    unseen = load_samples("unseen", "half1", data_dir, num_points=64)
    seen = load_samples("seen", "half1", data_dir, num_points=64)
    assert {s.class_name for s in unseen} <= set(class_half(2))
    assert {s.class_name for s in seen} <= set(class_half(1))
    assert len(unseen) >= 10 and len(seen) >= 10
    flipped = load_samples("unseen", "half2", data_dir, num_points=64)
    assert [s.name for s in flipped] == [s.name for s in seen]


def test_eval_accuracy_writes_csv_png_and_summary(tmp_path, data_dir):
    r = pnlk("eval", "accuracy", "--samples", "2", "--angles", "0,30", "--num-points", "512",
             "--methods", "float,fixed20,icp,icp-centered", "--out-dir", tmp_path)
    print(r.stdout)
    assert "median rotation error [deg]" in r.stdout and "[4/4]" in r.stdout
    cols, rows = read_csv(tmp_path / "accuracy_unseen.csv")
    assert tuple(cols) == COLUMNS
    assert len(rows) == 2 * 2 * 4
    assert {r["method"] for r in rows} == {"pointnetlk-float", "pointnetlk-fixed-w20",
                                           "icp-kdtree", "icp-kdtree-centered"}
    assert {r["angle_deg"] for r in rows} == {"0", "30"}
    assert {r["split"] for r in rows} == {"unseen"}
    for row in rows:
        assert float(row["rot_err_deg"]) >= 0 and float(row["trans_err"]) >= 0
        assert row["converged"] in ("true", "false") and 0 <= int(row["iterations"]) <= 20
        assert float(row["time_s"]) > 0
        if row["method"].startswith("pointnetlk"):
            beyond = PASSES_BEYOND_UPDATES[row["stop"]]
            assert int(row["template_calls"]) == 7
            assert int(row["source_calls"]) == int(row["iterations"]) + beyond
            assert int(row["extractor_calls"]) == 7 + int(row["source_calls"])
            # float keeps xtol; fixed point stops by its resolution rule
            assert row["stop"] in (("xtol", "max_iter") if "float" in row["method"] else
                                   ("resolution", "predicted", "residual", "max_iter"))
    # the model registers the unseen shapes at 30 deg in float (the must-show, in small)
    lk30 = [float(r["rot_err_deg"]) for r in rows if r["method"] == "pointnetlk-float" and r["angle_deg"] == "30"]
    assert max(lk30) < 1.0, lk30
    png_ok(tmp_path / "accuracy_unseen.png")
    js = json.loads((tmp_path / "accuracy_unseen.json").read_text())
    assert js["split"] == "unseen" and js["train_half"] == "half1" and len(js["summary"]) == 8
    (tmp_path / "accuracy_unseen.png").unlink()
    r = pnlk("eval", "accuracy", "--replot", "--out-dir", tmp_path)        # redraw from the CSV
    assert "redrew" in r.stdout
    png_ok(tmp_path / "accuracy_unseen.png")


def test_eval_accuracy_seen_split(tmp_path, data_dir):
    r = pnlk("eval", "accuracy", "--split", "seen", "--samples", "1", "--angles", "10",
             "--num-points", "256", "--methods", "float,icp", "--out-dir", tmp_path)
    assert "split: seen (the training half)" in r.stdout
    _, rows = read_csv(tmp_path / "accuracy_seen.csv")
    assert len(rows) == 2 and rows[0]["class"] == "airplane"


def test_eval_quant_writes_errors_and_saturation(tmp_path, data_dir):
    r = pnlk("eval", "quant", "--samples", "1", "--angles", "10,50", "--bits", "16,32",
             "--formats", "a27f15w18", "--num-points", "512", "--out-dir", tmp_path)
    print(r.stdout)
    assert "saturation over all extractions" in r.stdout
    assert "against fixed W=32 on the pairs with theta <= 50 deg" in r.stdout
    cols, rows = read_csv(tmp_path / "quant_unseen.csv")
    assert tuple(cols) == COLUMNS and len(rows) == 1 * 2 * 4
    assert {r["method"] for r in rows} == {"pointnetlk-fixed-w16", "pointnetlk-fixed-w32",
                                           "pointnetlk-fixed-a27f15w18", "pointnetlk-float"}
    scols, sat = read_csv(tmp_path / "quant_unseen_saturation.csv")
    assert [s["format"] for s in sat][:2] == ["16", "32"]
    assert [int(s["bits"]) for s in sat] == [16, 32, 27] and [int(s["frac"]) for s in sat] == [7, 15, 15]
    assert [int(s["weight_bits"]) for s in sat] == [16, 32, 18]
    # the mixed format's F_w,l are those the default rule gives the model
    from pnlk import FixedPoint
    from pnlk.model import load_weights

    fw = FixedPoint(27, 15, 18).resolve(load_weights(None).fold()).weight_fracs(5)
    assert sat[2]["weight_frac"] == "/".join(map(str, fw)) and sat[2]["format"].startswith("a27f15w18f")
    for s, name in zip(sat, ("w16", "w32", "a27f15w18")):
        calls = sum(int(r["extractor_calls"]) for r in rows if r["method"] == f"pointnetlk-fixed-{name}")
        assert int(s["extractions"]) == calls
        assert int(s["outputs"]) == calls * 512 * (64 + 64 + 64 + 128 + 1024)
        assert int(s["input_values"]) == calls * 512 * 3
    meta = json.loads((tmp_path / "quant_unseen.json").read_text())
    c = meta["vs_w32"]["pointnetlk-fixed-a27f15w18"]
    assert c["pairs"] == 2 and c["registered_ref"] <= 2 and "ratio" in c
    png_ok(tmp_path / "quant_unseen.png")


class StandInRtl(FixedBackend):
    """A bit-exact stand-in for the rtl backend (the fixed model with a cycle counter), so the
    rtl rows' plumbing is tested without a simulator; test_eval_rtl_backend runs the real one."""

    name = "rtl"

    def __init__(self, weights=None, bits=32, frac=None, **config):
        super().__init__(weights, bits=bits, frac=frac)
        self.cycles = 0

    def _features_raw(self, points):
        self.cycles += 1000 + len(points)
        return super()._features_raw(points)


def test_eval_rtl_rows_on_their_subset(tmp_path, data_dir, monkeypatch, capsys):
    from pnlk import backends
    from pnlk.cli import main

    monkeypatch.setitem(backends._REGISTRY, "rtl", f"{__name__}:StandInRtl")
    rc = main(["eval", "accuracy", "--samples", "2", "--angles", "10,30", "--num-points", "128",
               "--methods", "fixed32", "--rtl", "--rtl-pairs", "1", "--rtl-angles", "30",
               "--max-iter", "5", "--out-dir", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    _, rows = read_csv(tmp_path / "accuracy_unseen.csv")
    rtl = [r for r in rows if r["method"] == "pointnetlk-rtl-w32"]
    assert len(rtl) == 1 and rtl[0]["angle_deg"] == "30" and rtl[0]["sample"] == rows[0]["sample"]
    assert int(rtl[0]["core_cycles"]) == int(rtl[0]["extractor_calls"]) * (1000 + 128)
    assert "pointnetlk-rtl-w32 vs pointnetlk-fixed-w32: 1/1 identical transforms" in out


def test_eval_rtl_method_is_compared_with_its_fixed_twin(tmp_path, data_dir, monkeypatch, capsys):
    """--rtl-method picks the rtl method's Jacobian and stopping rule; the rtl rows are compared
    with the fixed method of the same options, not with plain fixed32."""
    from pnlk import backends
    from pnlk.cli import main

    monkeypatch.setitem(backends._REGISTRY, "rtl", f"{__name__}:StandInRtl")
    rc = main(["eval", "accuracy", "--samples", "2", "--angles", "10,30", "--num-points", "128",
               "--methods", "fixed32,fixed32:analytic:resolution", "--rtl",
               "--rtl-method", "rtl32:analytic:resolution", "--rtl-pairs", "2", "--rtl-angles", "30",
               "--max-iter", "5", "--out-dir", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    _, rows = read_csv(tmp_path / "accuracy_unseen.csv")
    rtl = [r for r in rows if r["method"] == "pointnetlk-rtl-w32-analytic-resolution"]
    assert len(rtl) == 2 and {r["angle_deg"] for r in rtl} == {"30"}
    assert all(r["template_calls"] == "1" for r in rtl)            # the analytic Jacobian
    assert ("pointnetlk-rtl-w32-analytic-resolution vs pointnetlk-fixed-w32-analytic-resolution: "
            "2/2 identical transforms") in out
    assert "pointnetlk-rtl-w32-analytic-resolution vs pointnetlk-fixed-w32: " not in out
    rc = main(["eval", "accuracy", "--samples", "1", "--angles", "30", "--num-points", "128",
               "--methods", "fixed32", "--rtl", "--rtl-method", "rtl32:analytic:resolution",
               "--rtl-pairs", "1", "--rtl-angles", "30", "--max-iter", "5", "--out-dir", str(tmp_path / "b")])
    assert rc == 0
    assert ("rtl32:analytic:resolution vs fixed32:analytic:resolution: not compared (add "
            "fixed32:analytic:resolution to --methods)") in capsys.readouterr().out


def test_eval_rtl_pipeline_is_its_fixed_twin(tmp_path, data_dir, monkeypatch, capsys):
    """The default pipeline around the core gives exactly the fixed model's pipeline: its
    host-side stages see the same integers."""
    from pnlk import backends
    from pnlk.cli import main
    from pnlk.registration.methods import DEFAULT_STAGES, parse_method

    monkeypatch.setitem(backends._REGISTRY, "rtl", f"{__name__}:StandInRtl")
    fixed = parse_method("fixed32").with_stages(DEFAULT_STAGES)
    rtl = parse_method("rtl32").with_stages(DEFAULT_STAGES)
    rc = main(["eval", "accuracy", "--samples", "2", "--angles", "10,60", "--num-points", "128",
               "--protocol", "noisy", "--methods", f"fixed32,{fixed.key}", "--rtl",
               "--rtl-method", rtl.key, "--rtl-pairs", "2", "--rtl-angles", "10,60",
               "--max-iter", "5", "--out-dir", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    assert f"{rtl.name} vs {fixed.name}: 4/4 identical transforms" in out, out
    _, rows = read_csv(tmp_path / "accuracy_unseen_noisy.csv")
    staged = [r for r in rows if r["method"] == fixed.name]
    assert all(r["kept"] and int(r["fine_iterations"]) > 0 and int(r["host_flops"]) > 0
               for r in staged)


@pytest.mark.sim
@pytest.mark.slow
def test_eval_rtl_backend(tmp_path, data_dir):
    """The real rtl backend (Verilator) on one small pair gives the fixed W=32 transform."""
    pytest.importorskip("cocotb", reason="the rtl backend needs cocotb")
    r = pnlk("eval", "accuracy", "--samples", "1", "--angles", "30", "--num-points", "64",
             "--methods", "fixed32", "--rtl", "--rtl-pairs", "1", "--rtl-angles", "30",
             "--out-dir", tmp_path, check=False)
    if r.returncode == 2 and "rtl backend is unavailable" in r.stderr:
        pytest.skip(r.stderr.strip())
    assert r.returncode == 0, r.stderr
    assert "pointnetlk-rtl-w32 vs pointnetlk-fixed-w32: 1/1 identical transforms" in r.stdout
    _, rows = read_csv(tmp_path / "accuracy_unseen.csv")
    rtl = [x for x in rows if x["method"] == "pointnetlk-rtl-w32"][0]
    from pnlk.hw.config import get_config

    per = int(rtl["core_cycles"]) / int(rtl["extractor_calls"])
    assert per == pytest.approx(get_config("paper-w32").extraction_cycles(64), rel=0.02)
    # the default pipeline on the core: the fixed model's pipeline, transform for transform
    r = pnlk("eval", "accuracy", "--samples", "1", "--angles", "30", "--num-points", "64",
             "--methods", "fixed32+clean+starts7+refine", "--rtl", "--rtl-pairs", "1",
             "--rtl-angles", "30", "--rtl-method", "rtl32+clean+starts7+refine",
             "--out-dir", tmp_path / "pipeline")
    assert ("pointnetlk-rtl-w32+clean+starts7+refine vs pointnetlk-fixed-w32+clean+starts7+refine: "
            "1/1 identical transforms") in r.stdout


def test_bench_time_measures_and_projects(tmp_path, data_dir):
    r = pnlk("bench", "time", "--sizes", "64,128", "--repeat", "1", "--breakdown-n", "128",
             "--out-dir", tmp_path)
    print(r.stdout)
    assert "PROJECTION (not measured on a board)" in r.stdout
    assert "per kind of call, priced on Cortex-A53" in r.stdout
    assert "AXI DMA 32-bit at 100 MHz (PG021" in r.stdout
    cols, rows = read_csv(tmp_path / "bench_time.csv")
    assert tuple(cols) == TIME_COLUMNS
    measured = [x for x in rows if x["kind"] == "measured"]
    proj = [x for x in rows if x["kind"] == "projection"]
    fixed_names = {"pointnetlk-fixed-w32", "pointnetlk-fixed-w32-analytic"}
    assert {x["method"] for x in measured} == {"pointnetlk-float", "pointnetlk-torch",
                                               "icp-brute", "icp-kdtree"} | fixed_names
    # each fixed-point method at each N, with its template and with the template reused
    assert len(measured) == 12 and len(proj) == 2 * 2 * 2
    for p in proj:
        assert "PROJECTION" in p["note"]
        n = int(p["num_points"])
        # the longest name that fits: pointnetlk-fixed-w32 is also part of the analytic one's
        name = max((f for f in fixed_names if f"-{f}-" in p["method"]), key=len)
        fixed = [x for x in measured if x["method"] == name and int(x["num_points"]) == n][0]
        reused = p["method"].endswith("-reused")
        assert int(p["source_calls"]) == int(fixed["source_calls"])
        assert int(p["template_calls"]) == (0 if reused else int(fixed["template_calls"]))
        assert int(p["template_calls"]) in ((0,) if reused else (1,) if "analytic" in name else (7,))
        assert int(p["cycles_per_extraction"]) == n * 512 + 1728 + 1024 + 69   # the latencies
        # the extractions cost their cycles and the DMA beyond them
        argmax_words = 1024 if "analytic" in name and not reused else 0
        want = (int(p["extractor_calls"]) * int(p["cycles_per_extraction"]) + argmax_words) / 100e6
        assert float(p["time_features_s"]) == pytest.approx(want + float(p["dma_s"]), rel=1e-5)
        assert float(p["dma_s"]) > 0          # PG021's start-up and S2MM rate
        assert float(p["host_s"]) > 0 and float(p["host_x86_s"]) > 0
        assert float(p["time_s"]) == pytest.approx(float(p["template_s"]) + float(p["passes_s"])
                                                   + float(p["host_lk_s"]), rel=1e-4)
    for x in measured:
        assert float(x["time_s"]) == pytest.approx(float(x["time_features_s"]) + float(x["time_other_s"]), rel=1e-4)
    png_ok(tmp_path / "bench_time.png")


def test_latency_model_dma_and_parts():
    """The DMA (PG021's throughput and start-up) overlaps the core and adds its start-up and
    where it is slower; the host's counted work is priced on the Cortex-A53; the parts add up."""
    from pnlk.eval.hostcpu import CORTEX_A53
    from pnlk.eval.timing import Interface, extraction_s, projection
    from pnlk.hw.config import custom_config, get_config
    from pnlk.registration.lk import pass_host_calls, template_host_calls

    paper = get_config("paper-w32")
    iface = Interface()
    core_s, extra = extraction_s(paper, 1024, 100.0, iface)
    assert core_s == paper.extraction_cycles(1024) / 100e6
    # the input keeps ahead of a 512-cycle interval; S2MM at 74.64 % is slower than the core's
    # one reply word per cycle; both channels' start-up adds
    assert extra == pytest.approx((1024 / 0.7464 - 1024 + 6 + 39) / 100e6)
    # a core that takes a point every 4 cycles outruns a 32-bit DMA at a quarter of its clock
    fast = custom_config((3, 8, 16, 32), 16, par=(1, 2, 8))
    assert fast.ideal_interval == 64
    slow_dma = Interface(32, 10.0)
    core_s, extra = extraction_s(fast, 1000, 100.0, slow_dma)
    stream = (fast.extraction_cycles(1000) - 32) / 100e6
    assert extra == pytest.approx(max(3000 / 0.9976 / 10e6, stream) + 32 / 0.7464 / 10e6
                                  + 45 / 10e6 - core_s)
    # a wider port halves the transfer; a start-up latency adds once per extraction
    assert Interface(64, 10.0).words_s(3000) == slow_dma.words_s(3000) / 2
    _, lat = extraction_s(paper, 1024, 100.0, Interface(latency_us=5.0))
    assert lat == pytest.approx((1024 / 0.7464 - 1024 + 45) / 100e6 + 5e-6)
    tmpl = template_host_calls("hybrid", 1024, 1024)
    loop = pass_host_calls(1024, 1024, 6, 6)
    ref = {"num_points": 1024, "jacobian": "hybrid", "template_calls": 4, "source_calls": 6,
           "host_template_s": 0.002, "time_other_s": 0.003, "_template_host_calls": tmpl,
           "_host_calls": loop}
    pr = projection(paper, ref, 100.0, iface, io_s=1e-4)
    assert pr.template_cycles == paper.extraction_cycles(1024, argmax=True)
    parts = pr.parts()
    assert parts["template"]["calls"] == 4 and parts["passes"]["calls"] == 6
    assert parts["host"]["host_x86_s"] == pytest.approx(0.001)
    host = CORTEX_A53.total_s(list(tmpl) + list(loop))
    assert sum(v["host_s"] for v in parts.values()) == pytest.approx(host)
    board = sum(extraction_s(paper, 1024, 100.0, iface, argmax=True)) + \
        9 * sum(extraction_s(paper, 1024, 100.0, iface))
    assert pr.features_s() == pytest.approx(board)
    assert pr.total_s() == pytest.approx(board + host)
    assert pr.total_s(reused=True) == pytest.approx(pr.total_s() - parts["template"]["total_s"])
    with pytest.raises(Exception, match="multiple of 32"):
        Interface(16)


def test_cycle_model_of_the_paper_core():
    """fill + N x interval + K + the latencies: the paper-w32 core's 512-cycle interval at
    N = 1024 (527,109 cycles, as the regression measures)."""
    from pnlk.hw.config import get_config

    cfg = get_config("paper-w32")
    assert cfg.ideal_interval == 512
    assert cfg.extraction_cycles(1024) == 1024 * 512 + (192 + 4 * 512 - 512) + 1024 + 69
    assert cfg.extraction_cycles(1024, argmax=True) == cfg.extraction_cycles(1024) + 1024


@pytest.mark.parametrize("args, message", [
    (["eval", "accuracy", "--methods", "float,sift"], "unknown method 'sift'"),
    (["eval", "accuracy", "--methods", "fixed12"], "W must be in 16..32"),
    (["eval", "accuracy", "--methods", "rtl"], "give the rtl backend with --rtl"),
    (["eval", "accuracy", "--angles", "10,abc"], "expected comma-separated numbers"),
    (["eval", "accuracy", "--angles", "10,200"], "angles must be in [0, 180]"),
    (["eval", "accuracy", "--angles", "10,10"], "repeated values"),
    (["eval", "accuracy", "--angles", "10", "--rtl", "--rtl-angles", "30"], "are not among --angles"),
    (["eval", "accuracy", "--rtl-method", "rtl32"], "--rtl-method needs --rtl"),
    (["eval", "accuracy", "--rtl", "--rtl-method", "fixed32"], "--rtl-method: an rtl method"),
    (["eval", "quant", "--bits", "12,32"], "method 'fixed12': W must be in 16..32"),
    (["eval", "quant", "--bits", "x"], "expected comma-separated integers"),
    (["eval", "accuracy", "--samples", "0"], "at least 1"),
    (["bench", "time", "--sizes", "64", "--breakdown-n", "1024"], "not among --sizes"),
    (["bench", "time", "--clock-mhz", "0"], "--clock-mhz must be a positive number"),
    (["bench", "time", "--methods", "lk-gpu"], "unknown method 'lk-gpu'"),
    (["bench", "time", "--methods", "float,icp"], "needs a fixed-point method"),
    (["bench", "time", "--dma-width", "48"], "multiple of 32 bits"),
    (["eval", "variants", "--backend", "icp"], "--backend must be float, torch or fixed<W>"),
    (["eval", "variants", "--stops", "never"], "unknown ['never']"),
    (["eval", "variants", "--variants", "hybrid"], "expected JACOBIAN:STOP[:PASSES]"),
    (["eval", "variants", "--variants", "hybrid:resolution:some"],
     "the passes are all or winners, got ['some']"),
])
def test_bad_input(args, message, data_dir):
    assert_clean_error(pnlk(*args, check=False), message)


def test_replot_without_results(tmp_path):
    assert_clean_error(pnlk("eval", "accuracy", "--replot", "--out-dir", tmp_path, check=False),
                       "no results to redraw")


def test_missing_data_dir(tmp_path):
    r = pnlk("eval", "accuracy", "--data", tmp_path / "nowhere", "--samples", "1", check=False)
    assert_clean_error(r, "ModelNet40 not found")
    r = pnlk("eval", "quant", "--data", tmp_path / "nowhere", check=False)
    assert_clean_error(r, "ModelNet40 not found")


def test_parse_angles_default_includes_45():
    from pnlk.eval import DEFAULT_ANGLES

    assert parse_angles(",".join(map(str, DEFAULT_ANGLES))) == [0, 10, 20, 30, 40, 45, 50, 60, 70, 80, 90]


def test_runner_gives_each_number_format_its_own_backend():
    # fixed24 and fixed-a24f11w18 have the same W_a (and F_a): they must not share a backend,
    # while a PointNetLK variant of one format does share its backend
    from pnlk.eval import Runner
    from pnlk.model import load_weights
    from pnlk.quant import parse_format
    from pnlk.registration.methods import method_for, parse_method

    methods = [parse_method("fixed24"), method_for("fixed", parse_format("a24f11w18")),
               parse_method("fixed24:analytic"), parse_method("fixed20"),
               method_for("fixed", parse_format("a20f9w18")), parse_method("float")]
    with Runner(methods, load_weights(None)) as runner:
        runner.open(log=lambda s: None)
        be = {m.key: runner.backends[m.name] for m in methods}
        assert be["fixed24"] is be["fixed24:analytic"]
        assert len({id(b) for b in be.values()}) == 5
        assert be["fixed24"].fmt.is_uniform and be["fixed20"].fmt.is_uniform
        for key, wa, fa in (("fixed-a24f11w18", 24, 11), ("fixed-a20f9w18", 20, 9)):
            fmt = be[key].fmt
            assert (fmt.bits, fmt.frac, fmt.weight_bits) == (wa, fa, 18) and not fmt.is_uniform
