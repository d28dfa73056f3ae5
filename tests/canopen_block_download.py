#!/usr/bin/env python3
"""python-canopen's block download against the node's SDO server.

Runs `cargo run -p pamrig-node-fw --example sdo_pipe` and drives
canopen's BlockDownloadStream through it (its SDO client's frames go over
the pipe instead of a CAN interface): an image into 0x1F50 sub 1 with
CRC, then checks the node kept it byte-exact. A second download loses one
segment on the way, so the node acknowledges short and canopen repeats.

Usage: canopen_block_download.py [SIZE]
"""

import pathlib
import subprocess
import sys

import canopen
from canopen.sdo.client import BlockDownloadStream
from canopen.sdo.base import CrcXmodem

ROOT = pathlib.Path(__file__).resolve().parent.parent


class PipeClient:
    """What BlockDownloadStream needs of an SdoClient, over the pipe."""

    crc_cls = CrcXmodem

    def __init__(self, proc, lose=()):
        self.proc = proc
        self.lose = set(lose)
        self.sent = 0

    def send_request(self, request):
        self.sent += 1
        if self.sent in self.lose:
            return
        self.proc.stdin.write(bytes(request).hex().upper() + "\n")
        self.proc.stdin.flush()

    def read_response(self):
        line = self.proc.stdout.readline()
        if not line:
            raise canopen.SdoCommunicationError("no response")
        response = bytes.fromhex(line.strip())
        if response[0] == 0x80:
            code = int.from_bytes(response[4:8], "little")
            raise canopen.SdoAbortedError(code)
        return response

    def request_response(self, request):
        self.send_request(request)
        return self.read_response()

    def abort(self, code=0x08000000):
        self.send_request(bytes([0x80, 0x50, 0x1F, 1]) + code.to_bytes(4, "little"))


def download(image, lose=()):
    proc = subprocess.Popen(
        ["cargo", "run", "-q", "--locked", "-p", "pamrig-node-fw", "--example", "sdo_pipe"],
        cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    client = PipeClient(proc, lose)
    stream = BlockDownloadStream(client, 0x1F50, 1, size=len(image), request_crc_support=True)
    if not stream.crc_supported:
        sys.exit("the node did not offer the CRC")
    view = memoryview(image)
    pos = 0
    while pos < len(image):
        pos += stream.write(view[pos:pos + 7])
    stream.close()
    proc.stdin.close()
    err = proc.stderr.read()
    proc.wait()
    crc = CrcXmodem()
    crc.process(image)
    expect = f"image {len(image)} bytes, CRC-16 0x{crc.final():04X}"
    if expect not in err:
        sys.exit(f"node kept {err.strip()!r}, expected {expect!r}")
    return client.sent


def main():
    size = int(sys.argv[1]) if len(sys.argv) > 1 else 100 * 1024
    image = bytes((i * 7 + i // 256) % 256 for i in range(size))
    frames = download(image)
    print(f"canopen {canopen.__version__}: {size} bytes block-downloaded into 0x1F50:1, {frames} request frames")
    # Frame 5 is the 4th segment of the first sub-block.
    frames = download(image, lose=(5,))
    print(f"with one segment lost: {frames} request frames (the rest of the sub-block repeated)")


if __name__ == "__main__":
    main()
