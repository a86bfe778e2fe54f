"""cocotb test that serves bus transactions to a host process: the simulator side of the `rtl`
backend and of the simulated PYNQ overlay.

The host connects through the Unix socket in ``PNLK_SIM_SOCKET`` and sends requests (see
pnlk.sim.process). While the host is away the simulation does not advance, so the core sees an
infinitely fast host; while a request waits for the core, Python sleeps until the core answers.
"""

from __future__ import annotations

import os
import socket

import numpy as np
from cocotb.triggers import ClockCycles, SimTimeoutError, with_timeout
from cocotb.simtime import get_sim_time

import cocotb
from pnlk.hw.protocol import MODE_FEATURES
from pnlk.sim.rpc import recv_msg, send_msg
from pnlk_tb import CLK_NS, BenchTimeout, CoreBench


@cocotb.test(timeout_time=None)
async def serve(dut):
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(os.environ["PNLK_SIM_SOCKET"])
    bench = CoreBench(dut)
    await bench.reset()
    rm = bench.rm
    mode = 0                       # last value the host wrote to MODE
    sender = None                  # the task streaming the current frame
    send_msg(sock, {"ready": True, "clock_ns": CLK_NS})
    while True:
        got = recv_msg(sock)
        if got is None:            # the host went away: end the simulation
            break
        msg, payload = got
        op = msg.get("op")
        reply: dict = {}
        out = b""
        try:
            if op == "reg_read":
                reply["value"] = await bench.axil.read_dword(int(msg["offset"]))
            elif op == "reg_write":
                offset, value = int(msg["offset"]), int(msg["value"]) & 0xFFFFFFFF
                await bench.axil.write_dword(offset, value)
                if offset == rm["MODE"].offset:
                    mode = value
            elif op == "send":
                if sender is not None and not sender.done():
                    raise RuntimeError("a frame is still being sent: flush the channel first")
                words = np.frombuffer(payload, dtype="<u4")
                # a point at a time in mode 1, so Python sleeps while the core computes
                chunk = 3 if mode == MODE_FEATURES else None
                bench.words_sent = 0
                sender = cocotb.start_soon(bench.send(words, chunk=chunk)) if len(words) else None
            elif op == "send_done":
                reply["done"] = sender is None or sender.done()
            elif op == "recv":
                # wait for one reply frame, at most max_cycles
                words = await bench.recv(int(msg["max_cycles"]), what=msg.get("what", "reply"))
                out = words.astype("<u4").tobytes()
            elif op == "recv_poll":
                # wait up to max_cycles; answer whether a reply frame is there (without taking it)
                if bench.sink.empty():
                    try:
                        await with_timeout(bench.sink.wait(), int(msg["max_cycles"]) * CLK_NS, "ns")
                    except SimTimeoutError:
                        pass
                reply["ready"] = not bench.sink.empty()
            elif op == "recv_take":
                frame = bench.sink.recv_nowait()
                out = bytes(frame.tdata)
            elif op == "flush":
                if sender is not None and not sender.done():
                    sender.cancel()
                bench.flush()
                sender = None
            elif op == "run":
                await ClockCycles(dut.ap_clk, int(msg["cycles"]))
            elif op == "shutdown":
                send_msg(sock, {"ok": True})
                break
            else:
                raise RuntimeError(f"unknown request {op!r}")
        except BenchTimeout as e:
            reply = {"error": str(e), "kind": "timeout"}
        except Exception as e:  # reported to the host, which raises a DeviceError
            reply = {"error": f"{type(e).__name__}: {e}", "kind": "error"}
        reply["sim_ns"] = int(get_sim_time("ns"))
        send_msg(sock, reply, out)
    sock.close()
