"""The cocotb bench around ``pnlk_core``: clock, reset, bus models and protocol-level helpers.

Shared by the regression (tb_core.py) and by the simulator server of the ``rtl`` backend. Python
sleeps while the core computes. On the simulation top (sim/pnlk_sim_top.v) the input stream goes
through the feeder, the bench's model of a DMA channel: a cocotbext-axi source hands it
FEED_WORDS words per beat, only as many beats as its buffer has room for, and the feeder presents
them to the core's port word by word with the AXI4-Stream handshake; Python wakes once per beat,
never while the buffer drains. Without the feeder (a bare core), or while a pause generator runs
on the 32-bit source, the words go to the core's port from the 32-bit source, one chunk (a
point) at a time when the core raises TREADY, so a back-pressured source never wakes Python on
every clock either. Pause generators (idle cycles on the input, back-pressure on the output) run
only while a frame moves on their stream, for the same reason: a cocotbext-axi pause generator
wakes Python every clock.
"""

from __future__ import annotations

import logging

import numpy as np
from cocotb.clock import Clock
from cocotb.triggers import (ClockCycles, Event, FallingEdge, ReadOnly, RisingEdge,
                             SimTimeoutError, with_timeout)
from cocotbext.axi import (AxiLiteBus, AxiLiteMaster, AxiStreamBus, AxiStreamFrame,
                           AxiStreamSink, AxiStreamSource)

import cocotb
from cocotb.simtime import get_sim_time
from pnlk.hw import protocol, register_map

CLK_NS = 10  # 100 MHz, the paper's clock


class BenchTimeout(AssertionError):
    """A wait on the core ran past its watchdog; the message says where it stuck."""


class CoreBench:
    def __init__(self, dut, quiet: bool = True):
        self.dut = dut
        self.rm = register_map()
        top = dut._name
        if quiet:  # cocotbext-axi logs every frame at INFO: big frames flood the log
            for bus in ("s_axis", "m_axis", "s_axi_control"):
                logging.getLogger(f"cocotb.{top}.{bus}").setLevel(logging.WARNING)
        cocotb.start_soon(Clock(dut.ap_clk, CLK_NS, unit="ns").start())
        in_bus = AxiStreamBus.from_prefix(dut, "s_axis")
        # TLAST is driven here, not by the source, so a frame can be fed in chunks
        self.tlast = dut.s_axis_TLAST
        del in_bus.tlast
        self.tlast.value = 0
        self.source = AxiStreamSource(in_bus, dut.ap_clk, dut.ap_rst_n, reset_active_level=False)
        self.sink = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis"), dut.ap_clk,
                                  dut.ap_rst_n, reset_active_level=False)
        self.axil = AxiLiteMaster(AxiLiteBus.from_prefix(dut, "s_axi_control"), dut.ap_clk,
                                  dut.ap_rst_n, reset_active_level=False)
        self.feeder = Feeder(dut, quiet) if hasattr(dut, "s_feed_TDATA") else None
        #: send frames through the feeder when there is one (False: always word by word)
        self.use_feeder = self.feeder is not None
        self.words_sent = 0
        self.idle = None                     # pause generator of the input stream while it moves
        self.backpressure = None             # ... of the output stream while a reply moves

    # -- basics ---------------------------------------------------------------------------

    async def reset(self) -> None:
        self.dut.ap_rst_n.value = 0
        await ClockCycles(self.dut.ap_clk, 4)
        self.dut.ap_rst_n.value = 1
        await ClockCycles(self.dut.ap_clk, 2)

    def off(self, name: str, index: int = 0) -> int:
        return self.rm[name].at(index)

    async def read(self, name: str, index: int = 0) -> int:
        return await self.axil.read_dword(self.off(name, index))

    async def write(self, name: str, value: int, index: int = 0) -> None:
        await self.axil.write_dword(self.off(name, index), value & 0xFFFFFFFF)

    def field(self, reg: str, field: str, value: int) -> int:
        return self.rm[reg].field(field).get(value)

    # -- streams --------------------------------------------------------------------------

    def set_pauses(self, idle=None, backpressure=None) -> None:
        """Pause generators (iterables of bools, true = pause that cycle) for the input stream
        (idle cycles between words) and the output stream (TREADY low). Each is resumed where it
        stopped when the next frame moves; with ``backpressure``, TREADY also stays low until
        the reply's first word waits, so that word is paused like every other."""
        self.idle = iter(idle) if idle is not None else None
        self.backpressure = iter(backpressure) if backpressure is not None else None
        self.source.clear_pause_generator()
        self.source.pause = False
        self.sink.clear_pause_generator()
        self.sink.pause = self.backpressure is not None

    async def _wait_ready(self) -> None:
        """Return in a writable phase once the core accepts input (TREADY high)."""
        await ReadOnly()
        if int(self.dut.s_axis_TREADY.value):
            await FallingEdge(self.dut.ap_clk)
        else:
            await RisingEdge(self.dut.s_axis_TREADY)

    async def _push(self, words: np.ndarray, wait: bool = True) -> None:
        if wait:
            await self._wait_ready()
        if self.idle is not None:
            self.source.set_pause_generator(self.idle)
        await self.source.send(AxiStreamFrame(np.asarray(words, dtype="<u4").tobytes()))
        await self.source.wait()
        if self.idle is not None:
            self.source.clear_pause_generator()
            self.source.pause = False
        self.words_sent += len(words)

    async def _push_final(self, words: np.ndarray, wait: bool = True) -> None:
        """Push the last chunk of a frame and raise TLAST exactly with its last word.

        The rest of the chunk and the last word go to the source as two frames queued together,
        so they follow each other without a gap; the source reports when it puts the last word
        on the bus, in the same clock cycle, and TLAST goes up then.
        """
        if wait:
            await self._wait_ready()
        if self.idle is not None:
            self.source.set_pause_generator(self.idle)
        on_bus = Event()
        words = np.asarray(words, dtype="<u4")
        if len(words) > 1:
            await self.source.send(AxiStreamFrame(words[:-1].tobytes()))
        await self.source.send(AxiStreamFrame(words[-1:].tobytes(), tx_complete=lambda _: on_bus.set()))
        await on_bus.wait()
        self.tlast.value = 1
        await self.source.wait()
        self.tlast.value = 0
        if self.idle is not None:
            self.source.clear_pause_generator()
            self.source.pause = False
        self.words_sent += len(words)

    def _feeding(self) -> bool:
        """Whether the next frame goes through the feeder: there is one, it is wanted, and no
        pause generator runs on the 32-bit source (pauses are cycles at the core's own port)."""
        return (self.use_feeder and self.source._pause_generator is None
                and getattr(self, "idle", None) is None)

    def input_idle(self) -> bool:
        """True once the core has taken every word handed to the input (none left queued)."""
        return self.source.idle() and (self.feeder is None or self.feeder.empty())

    async def send(self, words, last: bool = True, chunk: int | None = None,
                   preload: bool = False) -> None:
        """Send ``words`` as one frame, TLAST on the last word if ``last``; word by word ``chunk``
        at a time, or through the feeder (which takes care of the pacing itself).

        ``preload``: present the first chunk at once, without waiting for TREADY (started before
        AP_START, the stream then holds its first word ready, as a DMA transfer started first;
        the feeder always does).
        """
        words = np.asarray(words, dtype=np.uint32)
        if self.feeder is not None:
            feeding = self._feeding()
            await self.feeder.select(feeding)
            if feeding:
                await self.feeder.send(words, last)
                self.words_sent += len(words)
                return
        n = len(words)
        chunk = chunk or max(n, 1)
        pos = 0
        while pos < n:
            end = min(pos + chunk, n)
            wait = not (preload and pos == 0)
            if last and end == n:
                await self._push_final(words[pos:end], wait=wait)
            else:
                await self._push(words[pos:end], wait=wait)
            pos = end

    def flush(self) -> None:
        """Drop unsent input words (the host's DMA channel reset after a long frame).

        Clears the queue and, if a frame is part-way out, pulses the source's own reset
        (cocotbext-axi's ``assert_reset()``: the model drops its current frame and restarts, the
        core is not reset), so nothing of the old frame reaches the core.
        """
        self.source.clear()
        if self.source.current_frame is not None or self.source.active:
            # the source logs the whole dropped frame as a warning: 148,992 words of a long upload
            level = self.source.log.level
            self.source.log.setLevel(logging.ERROR)
            try:
                self.source.assert_reset()
            finally:
                self.source.log.setLevel(level)
        self.tlast.value = 0
        if self.feeder is not None:
            self.feeder.flush()

    async def recv(self, timeout_cycles: int, what: str = "reply") -> np.ndarray:
        t_end = get_sim_time("ns") + timeout_cycles * CLK_NS
        try:
            if self.backpressure is not None:
                if not int(self.dut.m_axis_TVALID.value):
                    await with_timeout(RisingEdge(self.dut.m_axis_TVALID), timeout_cycles * CLK_NS, "ns")
                self.sink.set_pause_generator(self.backpressure)
            left = max(1, round(t_end - get_sim_time("ns")))
            frame = await with_timeout(self.sink.recv(), left, "ns")
        except SimTimeoutError:
            raise BenchTimeout(await self.describe_stuck(f"waiting {timeout_cycles} cycles for the {what}")) from None
        finally:
            if self.backpressure is not None:
                self.sink.clear_pause_generator()
                self.sink.pause = True
        return np.frombuffer(bytes(frame.tdata), dtype="<u4").copy()

    async def describe_stuck(self, where: str) -> str:
        d = self.dut
        ctrl = await self.read("AP_CTRL")
        status = await self.read("STATUS")
        words = await self.read("WORDS")
        return (f"watchdog: stuck {where}: AP_CTRL=0x{ctrl:02X} STATUS=0x{status:03X} "
                f"WORDS={words} sent={self.words_sent} s_axis TVALID={int(d.s_axis_TVALID.value)} "
                f"TREADY={int(d.s_axis_TREADY.value)} m_axis TVALID={int(d.m_axis_TVALID.value)} "
                f"TREADY={int(d.m_axis_TREADY.value)}")

    async def wait_done(self, timeout_cycles: int = 10_000) -> int:
        """Poll AP_CTRL until AP_DONE (clear on read); returns the AP_CTRL value seen."""
        for _ in range(max(1, timeout_cycles // 8)):
            ctrl = await self.read("AP_CTRL")
            if self.field("AP_CTRL", "AP_DONE", ctrl):
                return ctrl
            await ClockCycles(self.dut.ap_clk, 4)
        raise BenchTimeout(await self.describe_stuck(f"waiting {timeout_cycles} cycles for ap_done"))

    async def start(self, mode: int, num_points: int = 0) -> None:
        await self.write("MODE", mode)
        await self.write("NUM_POINTS", num_points)
        await self.write("AP_CTRL", 1)

    async def status(self) -> dict:
        """What the core says about its last operation (reading STATUS clears its sticky bits),
        with the raw STATUS word as ``status_word``."""
        values = [await self.read(r) for r in protocol.STATUS_REGISTERS]
        st = protocol.decode_status(*values)
        st["status_word"] = values[0]
        return st

    async def _start_edge(self) -> int:
        """The sim time (ns) of the clock edge that accepts the next AXI4-Lite write's data."""
        clk = RisingEdge(self.dut.ap_clk)
        d = self.dut
        while True:
            await clk  # sampled as the bus models sample: the values before the edge
            if int(d.s_axi_control_WVALID.value) and int(d.s_axi_control_WREADY.value):
                return get_sim_time("ns")

    async def operation(self, mode: int, words, num_points: int = 0, reply_words: int = 1,
                        last: bool = True, chunk: int | None = None, timeout_cycles: int | None = None,
                        preload: bool = False, busy_action=None):
        """Start an operation, stream ``words``, return (reply words, status dict).

        Words the core leaves unread (a long frame) are flushed, as the driver does.
        ``preload``: the stream presents its first word before AP_START is written, so the
        core's CYCLES include no wait for the host (docs/core.md, "Cycle counts").
        ``busy_action``: a coroutine function run once the operation has started (while the
        core is busy), e.g. register accesses. With GIE and IER.DONE set, the status also holds
        ``irq_cycles``: clock edges from the one that accepts the AP_CTRL write to the one that
        raises the interrupt, counted by the bench itself.
        """
        timeout_cycles = timeout_cycles or 1_000_000
        self.words_sent = 0
        t0 = get_sim_time("ns")
        await self.write("MODE", mode)
        await self.write("NUM_POINTS", num_points)
        sender = None
        if preload and len(words):
            sender = cocotb.start_soon(self.send(words, last=last, chunk=chunk, preload=True))
        watch = cocotb.start_soon(self._start_edge())
        irq = cocotb.start_soon(self._irq_edge()) if int(self.dut.interrupt.value) == 0 else None
        await self.write("AP_CTRL", 1)
        if sender is None and len(words):
            sender = cocotb.start_soon(self.send(words, last=last, chunk=chunk))
        if busy_action is not None:
            await busy_action()
        reply = await self.recv(timeout_cycles, what=f"mode {mode} reply") if reply_words else None
        sim_cycles = round((get_sim_time("ns") - t0) / CLK_NS)
        done_ctrl = await self.wait_done()
        t_start = await watch
        irq_cycles = None
        if irq is not None:
            if irq.done():
                irq_cycles = round((irq.result() - t_start) / CLK_NS)
            else:
                irq.cancel()
        if sender is not None and not (sender.done() and self.input_idle()):
            sender.cancel()
            self.flush()
        st = await self.status()
        st["sim_cycles"] = sim_cycles  # MODE write to last reply word, as the bench saw it
        st["irq_cycles"] = irq_cycles
        st["done_ctrl"] = done_ctrl  # the AP_CTRL read that saw AP_DONE
        return reply, st

    async def _irq_edge(self) -> int:
        await RisingEdge(self.dut.interrupt)
        return get_sim_time("ns")

    async def upload(self, words, **kw):
        reply, st = await self.operation(protocol.MODE_WEIGHTS, words, reply_words=1, **kw)
        assert reply is not None and len(reply) == 1, f"ack reply has {None if reply is None else len(reply)} words"
        return int(reply[0]), st

    async def extract(self, point_words, n: int, k: int, chunk: int = 3, **kw):
        return await self.operation(protocol.MODE_FEATURES, point_words, num_points=n,
                                    reply_words=k, chunk=chunk, **kw)


class Feeder:
    """The feeder of sim/pnlk_sim_top.v: a cocotbext-axi source on its wide port, fed as many
    beats as the buffer has room for, then asleep until half the buffer is free again."""

    def __init__(self, dut, quiet: bool = True):
        self.dut = dut
        self.lanes = len(dut.s_feed_TKEEP)
        if quiet:
            logging.getLogger(f"cocotb.{dut._name}.s_feed").setLevel(logging.WARNING)
        self.source = AxiStreamSource(AxiStreamBus.from_prefix(dut, "s_feed"), dut.ap_clk,
                                      dut.ap_rst_n, reset_active_level=False)
        dut.feed_sel.value = 1
        dut.feed_flush.value = 0
        self.selected = True
        self._flushing = False

    def empty(self) -> bool:
        """No word waits in the source or in the buffer (the core took them all)."""
        return self.source.idle() and int(self.dut.feed_free.value) == 1 << (len(self.dut.feed_free) - 1)

    async def select(self, on: bool) -> None:
        """Route the feeder (True) or the 32-bit port (False) to the core, ending a flush."""
        if self._flushing:  # the flush must have been seen by one clock edge
            await RisingEdge(self.dut.ap_clk)
            self.dut.feed_flush.value = 0
            self._flushing = False
        if on != self.selected:
            self.dut.feed_sel.value = int(on)
            self.selected = on

    async def _room(self) -> int:
        """Wait, in a writable phase, until half the buffer is free; returns the free words."""
        await ReadOnly()
        if int(self.dut.feed_half.value):
            await FallingEdge(self.dut.ap_clk)
        else:
            await RisingEdge(self.dut.feed_half)
        return int(self.dut.feed_free.value)

    async def send(self, words: np.ndarray, last: bool) -> None:
        """Queue ``words`` into the buffer, whole beats at a time; TLAST on the last if ``last``.

        Returns when the last word is in the buffer (the core may not have taken it yet).
        """
        n, pos = len(words), 0
        while pos < n:
            free = await self._room()
            take = min(n - pos, free // self.lanes * self.lanes)
            user = [0] * take
            if last and pos + take == n:
                user[-1] = 1  # TUSER of the beat that holds the frame's last word
            await self.source.send(AxiStreamFrame(words[pos:pos + take].tolist(), tuser=user))
            await self.source.wait()
            pos += take

    def flush(self) -> None:
        """Drop every word not yet taken (the source's queue and the buffer)."""
        self.source.clear()
        if self.source.current_frame is not None or self.source.active:
            self.source.assert_reset()
        self.dut.feed_flush.value = 1
        self._flushing = True
