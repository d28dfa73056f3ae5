#!/usr/bin/env python3
"""Find the pamrig nodes that wait for a node id with python-canopen's LSS master.

Against nodes served by `pamrig-sim --can IFACE --unconfigured`, runs
python-canopen's own fastscan (`LssMaster.fast_scan`) until it finds no
more: each scan leaves the node it found in the configuration state, where
it takes no part in the next one. The first node found is also asked for
its node id (0xFF: none) and its serial by "inquire" while it alone is in
the configuration state, and the serial must be the one the scan found.
Then every node is switched back to waiting.

Prints one JSON line: {"found": [[vendor, product, revision, serial], ...]}.
Exits 0 when at least one node was found and the inquiries agree,
otherwise 1 with the failure named.

Usage: lss_check.py [--iface vcan0] [--timeout-s 0.05]
"""

import argparse
import json
import sys

try:
    import canopen
    from canopen.lss import CS_INQUIRE_SERIAL_NUMBER
except ImportError as e:
    sys.exit(f"lss_check: python-canopen is not installed ({e}): pip install canopen==2.4.1")

MAX_NODES = 16
UNCONFIGURED = 0xFF


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iface", default="vcan0")
    ap.add_argument("--timeout-s", type=float, default=0.05,
                    help="how long the master waits for an answer (python-canopen's default is 0.5 s)")
    args = ap.parse_args()
    network = canopen.Network()
    network.connect(interface="socketcan", channel=args.iface)
    lss = network.lss
    lss.RESPONSE_TIMEOUT = args.timeout_s
    found = []
    try:
        while len(found) < MAX_NODES:
            ok, address = lss.fast_scan()
            if not ok:
                break
            found.append(address)
            if len(found) == 1:
                node_id = lss.inquire_node_id()
                if node_id != UNCONFIGURED:
                    print(f"lss_check: the node found has id {node_id}, not none", file=sys.stderr)
                    return 1
                serial = lss.inquire_lss_address(CS_INQUIRE_SERIAL_NUMBER)
                if serial != address[3]:
                    print(f"lss_check: inquired serial {serial:#010x}, scanned {address[3]:#010x}",
                          file=sys.stderr)
                    return 1
    finally:
        lss.send_switch_state_global(lss.WAITING_STATE)
        network.disconnect()
    print(json.dumps({"found": found}))
    if not found:
        print("lss_check: no node answered the fastscan", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
