#!/usr/bin/env python3
"""Configure a pamrig node with python-canopen, an independent CANopen master.

Loads protocol/pamrig_node.eds into a canopen.RemoteNode, connects a
canopen.Network on SocketCAN and, against a node served by
`pamrig-sim --can IFACE --realtime` (boot-up and heartbeats on their own,
as a board sends them), checks:

- an expedited upload (pressure_loop.k3, its EDS default) and download;
- a segmented upload (device_name, longer than 4 bytes);
- a segmented download (pressure_loop.k3s, 4 bytes sent in a segment: no
  entry the node lets a client write is longer than 4 bytes), and two
  segmented downloads the node refuses (to the read-only device_name, and
  5 bytes to the 4-byte k3);
- an out-of-range value (k3 = 600 > 100) refused with abort 0x06090031 and
  the entry left as it was;
- a store (0x1010:1 "save"), a value written after it, an NMT reset node,
  the boot-up that follows, and the stored values read back (the one
  written after the store is gone).

Every response frame is watched, so "expedited" and "segmented" are what
went over the bus, not what the library was asked for. Exits 0 when all
hold, otherwise 1 with the first failure named.

Usage: canopen_check.py [--iface vcan0] [--node 2] [--eds FILE]
"""

import argparse
import math
import struct
import threading
import time

from canopen_common import Failure, add_node_arguments, run_checks

import canopen

# CiA 301 abort codes the checks expect.
VALUE_TOO_HIGH = 0x0609_0031
READ_ONLY = 0x0601_0002
LENGTH_TOO_HIGH = 0x0607_0012

K3 = 7.5
K3_AFTER_STORE = 9.0
K3S = 12_500.0


class Responses:
    """Every frame the node sends on its SDO response identifier."""

    def __init__(self):
        self.lock = threading.Lock()
        self.frames = []

    def __call__(self, can_id, data, timestamp):
        with self.lock:
            self.frames.append(bytes(data))

    def take(self):
        with self.lock:
            frames, self.frames = self.frames, []
        return frames


def scs(frame):
    """The server command specifier of a response frame."""
    return frame[0] >> 5


def expect_expedited_upload(frames, what):
    if len(frames) != 1 or scs(frames[0]) != 2 or not frames[0][0] & 0x02:
        raise Failure(f"{what}: not one expedited upload response: {hexes(frames)}")


def expect_segmented_upload(frames, what, length):
    segments = math.ceil(length / 7)
    ok = (
        len(frames) == 1 + segments
        and scs(frames[0]) == 2
        and not frames[0][0] & 0x02
        and all(scs(f) == 0 for f in frames[1:])
        and frames[-1][0] & 0x01
    )
    if not ok:
        raise Failure(f"{what}: not a segmented upload of {segments} segments: {hexes(frames)}")


def expect_expedited_download(frames, what):
    if len(frames) != 1 or scs(frames[0]) != 3:
        raise Failure(f"{what}: not one expedited download response: {hexes(frames)}")


def expect_segmented_download(frames, what):
    ok = len(frames) >= 2 and scs(frames[0]) == 3 and all(scs(f) == 1 for f in frames[1:])
    if not ok:
        raise Failure(f"{what}: not a segmented download: {hexes(frames)}")


def hexes(frames):
    return [f.hex(" ") for f in frames] or "no response"


def expect_abort(what, code, action):
    try:
        action()
    except canopen.SdoAbortedError as e:
        if e.code != code:
            raise Failure(f"{what}: abort 0x{e.code:08X} ({e}), expected 0x{code:08X}") from e
        return
    raise Failure(f"{what}: accepted, expected abort 0x{code:08X}")


def close(a, b):
    return abs(a - b) <= 1e-6 * max(1.0, abs(b))


def check(node, responses):
    """The checks, in order; prints one line each."""
    started = time.monotonic()

    def step(text):
        print(f"  {time.monotonic() - started:6.3f} s  {text}", flush=True)

    k3 = node.sdo["pressure_loop"]["k3"]
    k3s = node.sdo["pressure_loop"]["k3s"]
    device_name = node.sdo["device_name"]

    responses.take()
    value = k3.raw
    expect_expedited_upload(responses.take(), "upload of pressure_loop.k3")
    if not close(value, k3.od.default):
        raise Failure(f"pressure_loop.k3 = {value}, the EDS's default is {k3.od.default}")
    step(f"expedited upload: pressure_loop.k3 = {value} (the EDS's default)")

    name = device_name.raw
    expect_segmented_upload(responses.take(), "upload of device_name", len(name))
    if name != device_name.od.default:
        raise Failure(f"device_name = {name!r}, the EDS says {device_name.od.default!r}")
    step(f"segmented upload: device_name = {name!r} ({len(name)} bytes)")

    k3.raw = K3
    expect_expedited_download(responses.take(), "download of pressure_loop.k3")
    if not close(k3.raw, K3):
        raise Failure(f"pressure_loop.k3 reads {k3.raw} after writing {K3}")
    responses.take()
    step(f"expedited download: pressure_loop.k3 = {K3}, read back")

    node.sdo.download(0x2000, 2, struct.pack("<f", K3S), force_segment=True)
    expect_segmented_download(responses.take(), "download of pressure_loop.k3s")
    if not close(k3s.raw, K3S):
        raise Failure(f"pressure_loop.k3s reads {k3s.raw} after writing {K3S}")
    responses.take()
    step(f"segmented download: pressure_loop.k3s = {K3S}, read back")

    expect_abort(
        "segmented download to the read-only device_name",
        READ_ONLY,
        lambda: node.sdo.download(0x1008, 0, b"another name", force_segment=True),
    )
    expect_abort(
        "segmented download of 5 bytes to pressure_loop.k3",
        LENGTH_TOO_HIGH,
        lambda: node.sdo.download(0x2000, 1, b"\0\0\0\0\0", force_segment=True),
    )
    step("segmented downloads refused: read-only 0x06010002, length too high 0x06070012")

    # canopen logs a warning (the EDS's HighLimit is 100) but sends the
    # value: the refusal is the node's.
    expect_abort("pressure_loop.k3 = 600", VALUE_TOO_HIGH, lambda: setattr(k3, "raw", 600.0))
    if not close(k3.raw, K3):
        raise Failure(f"pressure_loop.k3 reads {k3.raw} after a refused write, expected {K3}")
    responses.take()
    step(f"out of range: pressure_loop.k3 = 600 refused with 0x06090031, still {K3}")

    node.store()
    expect_expedited_download(responses.take(), "store (1010:1)")
    k3.raw = K3_AFTER_STORE
    responses.take()
    step(f"stored (1010:1 \"save\"), then pressure_loop.k3 = {K3_AFTER_STORE} (not stored)")

    booted = threading.Event()
    node.nmt.add_heartbeat_callback(lambda state: booted.set() if state == 0 else None)
    reset_at = time.monotonic()
    node.nmt.state = "RESET"
    if not booted.wait(10.0):
        raise Failure("no boot-up within 10 s of NMT reset node")
    step(f"NMT reset node: boot-up after {1e3 * (time.monotonic() - reset_at):.0f} ms")

    got = (k3.raw, k3s.raw)
    if not (close(got[0], K3) and close(got[1], K3S)):
        raise Failure(f"after the reset k3, k3s = {got}, stored were {(K3, K3S)}")
    step(f"read back after the reset: pressure_loop.k3 = {got[0]}, k3s = {got[1]} (the stored values)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_node_arguments(parser)
    args = parser.parse_args()

    responses = Responses()
    run_checks("canopen_check", args, lambda network, node: check(node, responses),
               before_heartbeat=lambda network, node: network.subscribe(0x580 + node.id, responses))


if __name__ == "__main__":
    main()
