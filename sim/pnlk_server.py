"""cocotb test that serves bus transactions to a host process: the simulator side of the `rtl`
backend and of the simulated PYNQ board (pnlk.sim.process.SimulatorProcess is the client).

The host connects through the Unix socket in ``PNLK_SIM_SOCKET`` and sends requests, one message
each: ``{"op": name, ...fields}`` plus an optional payload of stream words. ``Server.HANDLERS``
maps each request name to its coroutine; the client has one method per entry. While the host is
away the simulation does not advance, so the core sees an infinitely fast host; while a request
waits for the core, Python sleeps until the core answers.
"""

from __future__ import annotations

import os
import socket

import numpy as np
from cocotb.simtime import get_sim_time
from cocotb.triggers import ClockCycles, SimTimeoutError, with_timeout

import cocotb
from pnlk.hw.protocol import MODE_FEATURES
from pnlk.sim.rpc import recv_msg, send_msg
from pnlk_tb import CLK_NS, BenchTimeout, CoreBench


class Server:
    """The simulation state one host drives: the bench, the MODE last written, the sender task."""

    def __init__(self, dut, bench: CoreBench):
        self.dut = dut
        self.bench = bench
        self.mode_offset = bench.rm["MODE"].offset
        self.mode = 0              # last value the host wrote to MODE
        self.sender = None         # the task streaming the current frame

    # Each handler takes (message, payload) and returns (reply fields, reply payload).

    async def reg_read(self, msg, payload):
        return {"value": await self.bench.axil.read_dword(int(msg["offset"]))}, b""

    async def reg_write(self, msg, payload):
        offset, value = int(msg["offset"]), int(msg["value"]) & 0xFFFFFFFF
        await self.bench.axil.write_dword(offset, value)
        if offset == self.mode_offset:
            self.mode = value
        return {}, b""

    async def send(self, msg, payload):
        """Start streaming one frame (returns at once); a point at a time in mode 1, so Python
        sleeps while the core computes."""
        if self.sender is not None and not self.sender.done():
            raise RuntimeError("a frame is still being sent: flush the channel first")
        words = np.frombuffer(payload, dtype="<u4")
        chunk = 3 if self.mode == MODE_FEATURES else None
        self.bench.words_sent = 0
        self.sender = cocotb.start_soon(self.bench.send(words, chunk=chunk)) if len(words) else None
        return {}, b""

    async def send_done(self, msg, payload):
        return {"done": self.sender is None or (self.sender.done() and self.bench.input_idle())}, b""

    async def recv(self, msg, payload):
        """Wait for one reply frame, at most ``max_cycles``; a timeout is an error."""
        words = await self.bench.recv(int(msg["max_cycles"]))
        return {}, words.astype("<u4").tobytes()

    async def recv_poll(self, msg, payload):
        """Run until a reply frame is there or ``max_cycles`` passed; says which (keeps it)."""
        sink = self.bench.sink
        if sink.empty():
            try:
                await with_timeout(sink.wait(), int(msg["max_cycles"]) * CLK_NS, "ns")
            except SimTimeoutError:
                pass
        return {"ready": not sink.empty()}, b""

    async def recv_take(self, msg, payload):
        """The reply frame ``recv_poll`` found (an error if there is none)."""
        if self.bench.sink.empty():
            raise RuntimeError("no reply frame to take")
        return {}, bytes(self.bench.sink.recv_nowait().tdata)

    async def flush(self, msg, payload):
        """Drop what is left of the frame being sent (the host's DMA reset)."""
        if self.sender is not None and not self.sender.done():
            self.sender.cancel()
        self.bench.flush()
        self.sender = None
        return {}, b""

    async def run(self, msg, payload):
        await ClockCycles(self.dut.ap_clk, int(msg["cycles"]))
        return {}, b""

    #: request name -> handler; the client (pnlk.sim.process.SimulatorProcess) has a method each
    HANDLERS = {"reg_read": reg_read, "reg_write": reg_write, "send": send,
                "send_done": send_done, "recv": recv, "recv_poll": recv_poll,
                "recv_take": recv_take, "flush": flush, "run": run}


@cocotb.test(timeout_time=None)
async def serve(dut):
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(os.environ["PNLK_SIM_SOCKET"])
    bench = CoreBench(dut)
    bench.use_feeder = bench.use_feeder and os.environ.get("PNLK_SIM_FEEDER", "1") != "0"
    await bench.reset()
    server = Server(dut, bench)
    send_msg(sock, {"ready": True, "clock_ns": CLK_NS, "requests": sorted(Server.HANDLERS)})
    while True:
        got = recv_msg(sock)
        if got is None:            # the host went away: end the simulation
            break
        msg, payload = got
        op = msg.get("op")
        if op == "shutdown":
            send_msg(sock, {"ok": True})
            break
        handler = Server.HANDLERS.get(op)
        try:
            if handler is None:
                raise RuntimeError(f"unknown request {op!r}")
            reply, out = await handler(server, msg, payload)
        except BenchTimeout as e:
            reply, out = {"error": str(e), "kind": "timeout"}, b""
        except Exception as e:  # reported to the host, which raises a DeviceError
            reply, out = {"error": f"{type(e).__name__}: {e}", "kind": "error"}, b""
        reply["sim_ns"] = int(get_sim_time("ns"))
        send_msg(sock, reply, out)
    sock.close()
