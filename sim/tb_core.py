"""cocotb regression of ``pnlk_core``: registers, weight upload, bit-exact features, framing.

Configured by the JSON in ``PNLK_TB`` (written by pnlk.sim.regression): the core configuration,
the weights file, and where to put the summary. Every check compares integers exactly with
pnlk.quant, and the features also with the torch float model within a tolerance derived from W.
"""

from __future__ import annotations

import itertools
import json
import os
import random
import time

import numpy as np
from cocotb.triggers import ClockCycles, RisingEdge, with_timeout

import cocotb
from pnlk.hw import protocol
from pnlk.model import load_weights, random_weights
from pnlk.quant import QuantizedNet, SaturationStats, fit_weight_fractions, float_error_tolerance
from pnlk.hw.config import CoreConfig
from pnlk_tb import CoreBench

CFG = json.loads(os.environ.get("PNLK_TB", "{}"))
CORE = CoreConfig(**CFG["config"]) if "config" in CFG else None
SUMMARY = CFG.get("summary")
TEST_TIMEOUT_MS = 200


def _model():
    if CFG.get("weights"):
        return load_weights(CFG["weights"])
    w = random_weights(CORE.widths, seed=CFG.get("seed", 0))
    # a mixed core is built for its F_w,l: random layers scaled to them (exactly, by 2**k)
    return w if CORE.is_uniform else fit_weight_fractions(w, CORE.fmt)


WEIGHTS = _model() if CORE else None
QNET = QuantizedNet(WEIGHTS.fold(), CORE.fmt) if CORE else None
K = CORE.widths[-1] if CORE else 0


def record(key: str, value) -> None:
    """Add a figure to the summary file that pytest and `make sim` print."""
    if not SUMMARY:
        return
    data = {}
    if os.path.exists(SUMMARY):
        with open(SUMMARY) as f:
            data = json.load(f)
    data[key] = value
    with open(SUMMARY, "w") as f:
        json.dump(data, f, indent=1)


def weight_frame() -> np.ndarray:
    return protocol.pack_weights(QNET)


def cloud(rng: np.random.Generator, n: int, saturate: bool = False) -> np.ndarray:
    pts = rng.uniform(-0.5, 0.5, (n, 3))
    if saturate:  # one point far outside the W-bit range on two axes
        pts[0, :2] = [2.5 * CORE.fmt.max_real, -3.5 * CORE.fmt.max_real]
    return pts


def expected(points: np.ndarray) -> tuple[np.ndarray, SaturationStats]:
    stats = SaturationStats()
    return QNET.features(points, stats), stats


def upload_timeout() -> int:
    """Watchdog for one weight upload, from the configuration's cycle model."""
    return CORE.watchdog_cycles(CORE.upload_cycles())


def extraction_timeout(n: int) -> int:
    """Watchdog for one extraction of n points, from the configuration's cycle model."""
    return CORE.watchdog_cycles(CORE.extraction_cycles(n))


async def core_kind(tb: CoreBench) -> int:
    """VERSION.KIND of the core under test (1 RTL, 2 HLS), read without side effects if it can."""
    ver = await tb.read("VERSION")
    if ver == 0:  # an HLS core publishes its read-only registers after its first operation
        await tb.start(protocol.MODE_PROBE)
        await tb.wait_done()
        ver = await tb.read("VERSION")
    return tb.field("VERSION", "KIND", ver)


async def fresh(dut, upload: bool = True) -> CoreBench:
    tb = CoreBench(dut)
    await tb.reset()
    if upload:
        ack, st = await tb.upload(weight_frame(), timeout_cycles=upload_timeout())
        protocol.check_ack(ack, weight_frame())
        assert st["weights_valid"] == 1 and st["err"] == 0, st
    return tb


async def check_cloud(tb: CoreBench, points: np.ndarray, **kw) -> dict:
    want, stats = expected(points)
    pq = QNET.quantize_points(points)[0]
    reply, st = await tb.extract(protocol.pack_points(pq, CORE.bits), len(points), K,
                                 timeout_cycles=extraction_timeout(len(points)), **kw)
    got = protocol.unpack_features(reply, K, CORE.bits)
    assert st["err"] == 0, f"extraction of {len(points)} points: STATUS.ERR={st['err_name']}"
    assert st["points"] == len(points) and st["words"] == 3 * len(points), st
    mismatch = np.flatnonzero(got != want)
    assert mismatch.size == 0, (
        f"{mismatch.size} of {K} feature words differ from pnlk.quant (N={len(points)}); first at "
        f"{mismatch[0]}: rtl {got[mismatch[0]]} != model {want[mismatch[0]]}")
    return {"stats": stats, "got": got, "status": st}


# ------------------------------------------------------------------------------------------
# register map


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def registers_reset_and_access(dut):
    tb = await fresh(dut, upload=False)
    rm = tb.rm
    assert await tb.read("AP_CTRL") == 0x4, "after reset only AP_IDLE is set"
    for name in ("GIE", "IER", "ISR", "MODE", "NUM_POINTS", "STATUS", "WORDS", "POINTS", "CYCLES_LO"):
        assert await tb.read(name) == 0, f"{name} resets to 0"
    kind = await core_kind(tb)
    record("core_kind", kind)
    assert kind in (1, 2), f"VERSION.KIND = {kind}"
    assert await tb.read("CORE_ID") == rm.core_id
    ver = await tb.read("VERSION")
    assert (tb.field("VERSION", "MAJOR", ver), tb.field("VERSION", "MINOR", ver)) == rm.protocol_version
    fmt = await tb.read("CFG_FORMAT")
    assert (tb.field("CFG_FORMAT", "W", fmt), tb.field("CFG_FORMAT", "F", fmt),
            tb.field("CFG_FORMAT", "LAYERS", fmt), tb.field("CFG_FORMAT", "WW", fmt)) == \
        (CORE.bits, CORE.frac, CORE.num_layers, CORE.weight_bits)
    dims = [await tb.read("CFG_DIM", i) for i in range(rm["CFG_DIM"].count)]
    pars = [await tb.read("CFG_PAR", i) for i in range(rm["CFG_PAR"].count)]
    assert dims == list(CORE.widths) + [0] * (len(dims) - len(CORE.widths)), dims
    pad = [0] * (len(pars) - len(CORE.par))
    assert [tb.field("CFG_PAR", "B", v) for v in pars] == list(CORE.par) + pad, pars
    assert [tb.field("CFG_PAR", "FW", v) for v in pars] == list(CORE.weight_frac) + pad, pars
    assert all(v >> 24 == 0 for v in pars), pars
    # read/write registers keep what is written; byte strobes are honoured
    await tb.write("NUM_POINTS", 0x12345678)
    await tb.write("MODE", 0xA5A5_0001)
    assert await tb.read("NUM_POINTS") == 0x12345678 and await tb.read("MODE") == 0xA5A50001
    await tb.axil.write(tb.off("NUM_POINTS") + 1, b"\xff")
    assert await tb.read("NUM_POINTS") == 0x1234FF78
    await tb.write("MODE", 0)
    # writes to read-only and unmapped offsets are ignored (and, RTL only, flagged: sticky,
    # clear on read; an HLS-generated adapter has no such flag, hls/README.md)
    for off in rm.readonly_offsets()[:4] + [0xFC, 0x14]:
        await tb.axil.write_dword(off, 0xDEADBEEF)
    assert await tb.read("CORE_ID") == rm.core_id and await tb.read("WORDS") == 0
    if kind == 1:
        st = await tb.read("STATUS")
        assert tb.field("STATUS", "BAD_WRITE", st) == 1
        assert tb.field("STATUS", "BAD_WRITE", await tb.read("STATUS")) == 0, "BAD_WRITE clears on read"
    assert await tb.axil.read_dword(0xFC) == 0
    assert await tb.read("AP_CTRL") == 0x4


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def control_handshake_and_interrupt(dut):
    tb = await fresh(dut, upload=False)
    # a bad mode finishes at once: ap_done and ap_ready set, clear on read; ap_idle back
    await tb.start(7)
    ctrl = await tb.wait_done()
    assert tb.field("AP_CTRL", "AP_READY", ctrl) and tb.field("AP_CTRL", "AP_IDLE", ctrl)
    assert not tb.field("AP_CTRL", "AP_START", ctrl), "ap_start clears at the end"
    assert await tb.read("AP_CTRL") == 0x4, "ap_done and ap_ready clear on read"
    assert (await tb.status())["err_name"] == "BAD_MODE"
    # interrupt: GIE & ISR; ISR latches ap_done when IER.DONE; writing 1 toggles it
    assert int(dut.interrupt.value) == 0
    await tb.write("IER", 0x1)
    await tb.start(7)
    await tb.wait_done()
    assert await tb.read("ISR") == 0x1 and int(dut.interrupt.value) == 0, "GIE=0 masks the pin"
    await tb.write("GIE", 1)
    await ClockCycles(dut.ap_clk, 2)
    assert int(dut.interrupt.value) == 1
    await tb.write("ISR", 0x1)
    assert await tb.read("ISR") == 0 and int(dut.interrupt.value) == 0, "ISR toggles on write"
    await tb.write("IER", 0x2)  # ap_ready channel
    await tb.start(9)
    await with_timeout(RisingEdge(dut.interrupt), 2000, "ns")
    assert await tb.read("ISR") == 0x2
    await tb.write("ISR", 0x2)
    await tb.write("GIE", 0)
    await tb.write("IER", 0)
    # auto_restart: the core starts again after each operation until cleared
    await tb.write("MODE", 7)
    await tb.write("AP_CTRL", 0x81)
    await ClockCycles(dut.ap_clk, 40)
    ctrl = await tb.read("AP_CTRL")
    assert tb.field("AP_CTRL", "AUTO_RESTART", ctrl) and tb.field("AP_CTRL", "AP_START", ctrl)
    await tb.write("AP_CTRL", 0x00)
    await tb.wait_done()
    await ClockCycles(dut.ap_clk, 10)
    ctrl = await tb.read("AP_CTRL")
    assert ctrl & 0x85 == 0x04, f"stopped after auto_restart cleared: AP_CTRL=0x{ctrl:02X}"


# ------------------------------------------------------------------------------------------
# weight upload


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def weight_upload_ack(dut):
    tb = await fresh(dut, upload=False)
    frame = weight_frame()
    t0 = time.perf_counter()
    ack, st = await tb.upload(frame, timeout_cycles=upload_timeout())
    wall = time.perf_counter() - t0
    protocol.check_ack(ack, frame)
    assert st["err"] == 0 and st["weights_valid"] == 1
    assert st["words"] == len(frame) == CORE.weight_words
    assert st["crc"] == protocol.crc32_words(frame)
    dut._log.info("weight upload: %d words, ack 0x%08X (expected 0x%08X), %d cycles, %.2f s wall",
                  len(frame), ack, protocol.expected_ack(frame), st["cycles"], wall)
    record("ack", f"0x{ack:08X}")
    record("ack_ok", ack == protocol.expected_ack(frame))
    record("upload_words", len(frame))
    record("upload_cycles", st["cycles"])


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def bad_weight_uploads(dut):
    tb = await fresh(dut, upload=False)
    frame = weight_frame()
    n = len(frame)
    # short: TLAST early
    ack, st = await tb.upload(frame[: n // 2], timeout_cycles=upload_timeout())
    err, crc = protocol.decode_ack(ack)
    assert tb.rm.error_name(err) == "EARLY_TLAST" and st["words"] == n // 2
    assert crc == protocol.crc32_words(frame[: n // 2]) & protocol.ACK_CRC_MASK
    assert st["weights_valid"] == 0
    # long: the core stops after n words and leaves the rest, which the host flushes
    ack, st = await tb.upload(np.concatenate([frame, frame[:5]]), chunk=n, timeout_cycles=upload_timeout())
    assert tb.rm.error_name(protocol.decode_ack(ack)[0]) == "MISSING_TLAST" and st["words"] == n
    assert st["weights_valid"] == 0
    # missing TLAST on the last word
    ack, st = await tb.upload(frame, last=False, timeout_cycles=upload_timeout())
    assert tb.rm.error_name(protocol.decode_ack(ack)[0]) == "MISSING_TLAST"
    # corrupted word: no framing error, the CRC gives it away
    bad = frame.copy()
    bad[n // 3] ^= 0x10
    ack, st = await tb.upload(bad, timeout_cycles=upload_timeout())
    assert protocol.decode_ack(ack)[0] == 0 and ack != protocol.expected_ack(frame)
    try:
        protocol.check_ack(ack, frame)
        raise AssertionError("check_ack accepted a corrupted upload")
    except protocol.DeviceError as e:
        assert "CRC mismatch" in str(e)
    # and the core recovers without a reset
    ack, st = await tb.upload(frame, timeout_cycles=upload_timeout())
    protocol.check_ack(ack, frame)
    await check_cloud(tb, cloud(np.random.default_rng(1), 5))


# ------------------------------------------------------------------------------------------
# features


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def features_bit_exact(dut):
    """Random clouds back to back without re-init: exact vs pnlk.quant, close to torch."""
    import torch

    from pnlk.model.torch_net import PointNet

    tb = await fresh(dut)
    net = PointNet.from_weights(WEIGHTS, dtype=torch.float64)
    rng = np.random.default_rng(CFG.get("seed", 0) + 1)
    sizes = [1, 2, 7, 33]
    worst = 0.0
    worst_tol = 0.0
    for i, n in enumerate(sizes + [9]):
        saturate = i == len(sizes)  # the last cloud saturates the coordinates on purpose
        pts = cloud(rng, n, saturate=saturate)
        res = await check_cloud(tb, pts)
        if res["stats"].any():
            assert not saturate or res["stats"].inputs == 2
            dut._log.info("cloud %d (N=%d): bit-exact, saturating (%d coordinates, %d outputs)", i, n,
                          res["stats"].inputs, sum(res["stats"].outputs_high))
            continue
        with torch.no_grad():
            ref = net(torch.as_tensor(pts)).numpy()
        err = np.abs(CORE.fmt.to_real(res["got"]) - ref)
        tol = float_error_tolerance(WEIGHTS.fold(), CORE.fmt, pts)
        assert np.all(err <= tol), (
            f"N={n}: feature {int(np.argmax(err - tol))} differs from torch by "
            f"{err.max():.3g} > tolerance {tol[np.argmax(err - tol)]:.3g}")
        worst, worst_tol = max(worst, float(err.max())), max(worst_tol, float(tol.max()))
        dut._log.info("cloud %d (N=%d): bit-exact; max |rtl - torch| = %.3g <= tol %.3g (%s)",
                      i, n, err.max(), tol.max(), CORE.describe_format())
    record("bitexact_clouds", len(sizes) + 1)
    record("max_err_vs_torch", worst)
    record("tolerance_vs_torch", worst_tol)


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def extreme_values_bit_exact(dut):
    """Full-scale weights and coordinates: accumulators near 2**(W_a + W_w + log2 D),
    saturation."""
    global QNET
    fmt = CORE.fmt
    folded = WEIGHTS.fold()
    rng = np.random.default_rng(21)
    top = [fmt.weight_format(l, CORE.num_layers).max_real for l in range(CORE.num_layers)]
    big = type(folded)(
        weights=[np.clip(rng.normal(0, 1, w.shape) * t, -t, t)
                 for w, t in zip(folded.weights, top)],
        biases=[rng.uniform(-1, 1, b.shape) * fmt.max_real for b in folded.biases])
    saved, QNET = QNET, QuantizedNet(big, fmt)
    try:
        tb = await fresh(dut)
        pts = rng.uniform(-1, 1, (6, 3)) * fmt.max_real
        pts[0] = [fmt.max_real, -fmt.max_real, fmt.max_real]
        res = await check_cloud(tb, pts)
        assert sum(res["stats"].outputs_high) > 0, "the test is meant to saturate layer outputs"
    finally:
        QNET = saved


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def features_with_backpressure(dut):
    """Random pauses on both streams change nothing but the timing."""
    tb = await fresh(dut)
    rng = random.Random(7)
    tb.source.set_pause_generator(itertools.cycle([rng.random() < 0.3 for _ in range(97)]))
    tb.sink.set_pause_generator(itertools.cycle([rng.random() < 0.5 for _ in range(89)]))
    for n in (4, 11):
        await check_cloud(tb, cloud(np.random.default_rng(n), n), chunk=None)
    # sink stalled for a long stretch: the core holds its reply
    tb.sink.set_pause_generator(itertools.chain([1] * 300, itertools.repeat(0)))
    await check_cloud(tb, cloud(np.random.default_rng(3), 3))
    tb.source.clear_pause_generator()
    tb.sink.clear_pause_generator()


# ------------------------------------------------------------------------------------------
# framing errors


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def no_weights_and_zero_points(dut):
    tb = await fresh(dut, upload=False)
    pts = cloud(np.random.default_rng(4), 4)
    words = protocol.pack_points(QNET.quantize_points(pts)[0], CORE.bits)
    reply, st = await tb.extract(words, 4, K, timeout_cycles=extraction_timeout(4))
    assert st["err_name"] == "NO_WEIGHTS" and st["words"] == 12 and st["points"] == 0
    assert not np.any(reply), "without weights the reply is K zeros"
    await fresh_upload(tb)
    # N = 0: no input is read, K zeros
    reply, st = await tb.extract(np.zeros(0, dtype=np.uint32), 0, K, timeout_cycles=extraction_timeout(0))
    assert st["err_name"] == "ZERO_POINTS" and st["words"] == 0 and len(reply) == K and not np.any(reply)
    await check_cloud(tb, pts)


async def fresh_upload(tb: CoreBench) -> None:
    frame = weight_frame()
    ack, _ = await tb.upload(frame, timeout_cycles=upload_timeout())
    protocol.check_ack(ack, frame)


@cocotb.test(timeout_time=TEST_TIMEOUT_MS, timeout_unit="ms")
async def bad_framing(dut):
    tb = await fresh(dut)
    rng = np.random.default_rng(5)
    pts = cloud(rng, 6)
    pq = QNET.quantize_points(pts)[0]
    words = protocol.pack_points(pq, CORE.bits)
    # early TLAST in the middle of point 4: points 0..3 are pooled, the partial one dropped
    reply, st = await tb.extract(words[:14], 6, K, timeout_cycles=extraction_timeout(6))
    assert st["err_name"] == "EARLY_TLAST" and st["words"] == 14 and st["points"] == 4, st
    assert np.array_equal(protocol.unpack_features(reply, K, CORE.bits), QNET.forward_int(pq[:4]))
    # missing TLAST: all 3N words, TLAST never set
    reply, st = await tb.extract(words, 6, K, last=False, timeout_cycles=extraction_timeout(6))
    assert st["err_name"] == "MISSING_TLAST" and st["points"] == 6
    assert np.array_equal(protocol.unpack_features(reply, K, CORE.bits), QNET.forward_int(pq))
    # long frame: NUM_POINTS says 5, the frame has 6 points; the extra point is flushed
    reply, st = await tb.extract(words, 5, K, timeout_cycles=extraction_timeout(6))
    assert st["err_name"] == "MISSING_TLAST" and st["words"] == 15 and st["points"] == 5
    assert np.array_equal(protocol.unpack_features(reply, K, CORE.bits), QNET.forward_int(pq[:5]))
    # early TLAST on the very first word: no complete point, zero feature
    reply, st = await tb.extract(words[:1], 6, K, timeout_cycles=extraction_timeout(6))
    assert st["err_name"] == "EARLY_TLAST" and st["points"] == 0 and not np.any(reply)
    # ap_start while busy is ignored and flagged; the running extraction is unaffected
    n = 40
    big = cloud(rng, n)
    want, _ = expected(big)
    bw = protocol.pack_points(QNET.quantize_points(big)[0], CORE.bits)
    await tb.start(1, n)
    sender = cocotb.start_soon(tb.send(bw, chunk=3))
    await ClockCycles(dut.ap_clk, 50)
    await tb.write("NUM_POINTS", 1)  # a new N does not disturb the running operation either
    await tb.write("AP_CTRL", 1)
    reply = await tb.recv(extraction_timeout(n))
    await tb.wait_done()
    await sender
    st = await tb.status()
    assert st["err"] == 0 and st["points"] == n
    if await core_kind(tb) == 1:
        assert st["start_ignored"] == 1, "the RTL core flags an ignored ap_start"
    assert np.array_equal(protocol.unpack_features(reply, K, CORE.bits), want)
    assert tb.field("AP_CTRL", "AP_START", await tb.read("AP_CTRL")) == 0, "no second run queued"
    # and the core still works normally
    await check_cloud(tb, pts)


# ------------------------------------------------------------------------------------------
# performance


@cocotb.test(timeout_time=2000, timeout_unit="ms",
             skip=not CFG.get("perf_points"))
async def throughput(dut):
    """Steady-state cycles per point and co-simulation speed of an N-point extraction."""
    tb = await fresh(dut)
    n = int(CFG["perf_points"])
    n0 = max(8, n // 16)
    rng = np.random.default_rng(11)
    small = await check_cloud(tb, cloud(rng, n0))
    t0 = time.perf_counter()
    full = await check_cloud(tb, cloud(rng, n))
    wall = time.perf_counter() - t0
    # the core's own counter; an HLS core has none (0), so use the bench's view of the same span
    key = "cycles" if full["status"]["cycles"] else "sim_cycles"
    c0, c1 = small["status"][key], full["status"][key]
    per_point = (c1 - c0) / (n - n0)
    util = CORE.utilization(per_point)
    speed = c1 / wall
    dut._log.info("N=%d: %d cycles, %.2f cycles/point steady state (ideal %d), utilization %.1f%%, "
                  "%.0f simulated cycles/s (%.2f s wall)", n, c1, per_point, CORE.ideal_interval,
                  100 * util, speed, wall)
    record("perf_points", n)
    record("cycles_total", c1)
    record("cycles_per_point", per_point)
    record("ideal_interval", CORE.ideal_interval)
    record("utilization", util)
    record("sim_cycles_per_s", speed)
    record("extraction_wall_s", wall)
