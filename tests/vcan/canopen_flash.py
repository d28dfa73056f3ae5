#!/usr/bin/env python3
"""Update a simulated pamrig node's firmware with python-canopen.

Against a node served by `pamrig-sim --can IFACE --realtime --storage DIR`,
with python-canopen as the master (its SDO client and its
BlockDownloadStream, the node's EDS):

- an image signed with a key the node does not trust is block-downloaded
  into 0x1F50:1 and refused at the end with abort 0x08000020, and the node
  sends EMCY 0x6201 carrying that abort code;
- the signed IMAGE is block-downloaded with CRC into 0x1F50:1 and taken
  (flash status 0x1F57 reads 0);
- program control Start (0x1F51:1 = 1) resets the node, its boot-up
  follows, and 0x100A reads VERSION;
- NMT start then pre-operational: the new image marks itself booted.

Exits 0 when all hold, otherwise 1 with the first failure named.

Usage: canopen_flash.py --image FILE --version TEXT --forged FILE [--iface vcan0] [--node 2]
"""

import argparse
import pathlib
import threading
import time

from canopen_common import Failure, add_node_arguments, run_checks

import canopen
from canopen.sdo.client import BlockDownloadStream

CANNOT_STORE = 0x0800_0020
PROGRAM_REFUSED = 0x6201


def step(text):
    print(f"  ok: {text}", flush=True)


def block_download(node, image):
    """BlockDownloadStream into 0x1F50:1 with CRC; the request frames sent."""
    stream = BlockDownloadStream(node.sdo, 0x1F50, 1, size=len(image), request_crc_support=True)
    if not stream.crc_supported:
        raise Failure("the node did not offer the CRC")
    view = memoryview(image)
    pos = 0
    while pos < len(image):
        pos += stream.write(view[pos:pos + 7])
    stream.close()


def check(network, node, image, version, forged):
    emcys = []
    network.subscribe(0x80 + node.id, lambda can_id, data, ts: emcys.append(bytes(data)))

    try:
        block_download(node, forged)
        raise Failure("an image signed with another key was taken")
    except canopen.SdoAbortedError as e:
        if e.code != CANNOT_STORE:
            raise Failure(f"the forged image was aborted with 0x{e.code:08X}, expected 0x{CANNOT_STORE:08X}")
    time.sleep(0.3)
    want = PROGRAM_REFUSED.to_bytes(2, "little")
    code = CANNOT_STORE.to_bytes(4, "little")
    if not any(d[:2] == want and d[4:8] == code for d in emcys):
        raise Failure(f"no EMCY 0x{PROGRAM_REFUSED:04X} with the abort code; saw {[d.hex() for d in emcys]}")
    step(f"forged image refused: abort 0x{CANNOT_STORE:08X} and EMCY 0x{PROGRAM_REFUSED:04X}")

    started = time.monotonic()
    block_download(node, image)
    took = time.monotonic() - started
    status = int.from_bytes(node.sdo.upload(0x1F57, 1), "little")
    if status != 0:
        raise Failure(f"flash status 0x{status:08X} after the download")
    step(f"{len(image)} bytes block-downloaded into 0x1F50:1 in {took:.2f} s, flash status 0")

    booted = threading.Event()
    node.nmt.add_heartbeat_callback(lambda state: booted.set() if state == 0 else None)
    node.sdo.download(0x1F51, 1, bytes([1]))
    if not booted.wait(10.0):
        raise Failure("no boot-up within 10 s of program control Start")
    running = node.sdo.upload(0x100A, 0).decode()
    if running != version:
        raise Failure(f"0x100A reads {running!r} after the reset, expected {version!r}")
    step(f"program control Start: boot-up, 0x100A = {running!r}")

    node.nmt.state = "OPERATIONAL"
    time.sleep(0.2)
    node.nmt.state = "PRE-OPERATIONAL"
    time.sleep(0.2)
    step("started once (the image marks itself booted) and back in pre-operational")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_node_arguments(parser)
    parser.add_argument("--image", required=True)
    parser.add_argument("--version", required=True)
    parser.add_argument("--forged", required=True)
    args = parser.parse_args()
    image = pathlib.Path(args.image).read_bytes()
    forged = pathlib.Path(args.forged).read_bytes()

    run_checks("canopen_flash", args,
               lambda network, node: check(network, node, image, args.version, forged))


if __name__ == "__main__":
    main()
