"""What the python-canopen checks of the vcan tier share.

`run_checks` opens the bus, adds the node from the EDS, waits for its
heartbeat and runs one script's checks, turning a failed check or a
CANopen error into one line and exit status 1.
"""

import pathlib
import sys

try:
    import canopen
except ImportError as e:
    sys.exit(f"{pathlib.Path(sys.argv[0]).name}: python-canopen is not installed ({e}): "
             "pip install canopen==2.4.1")

EDS = pathlib.Path(__file__).resolve().parents[2] / "protocol" / "pamrig_node.eds"

# An emulated machine answers slower than a board: 2 s per response.
RESPONSE_TIMEOUT_S = 2.0
HEARTBEAT_WAIT_S = 10.0


class Failure(Exception):
    """A check that did not hold."""


def add_node_arguments(parser):
    """The bus, node and EDS options every script takes."""
    parser.add_argument("--iface", default="vcan0")
    parser.add_argument("--node", type=int, default=2)
    parser.add_argument("--eds", default=str(EDS))


def run_checks(tool, args, checks, before_heartbeat=None):
    """Connects, waits for node `args.node` and calls `checks(network, node)`.

    `before_heartbeat(network, node)`, when given, runs once the node is
    added and before its heartbeat is awaited (to subscribe to its frames
    from the start). Exits with a message naming the first failure.
    """
    network = canopen.Network()
    try:
        network.connect(interface="socketcan", channel=args.iface)
    except Exception as e:  # python-can raises OSError or CanError, depending on the cause
        sys.exit(f"{tool}: cannot open {args.iface} with python-can's socketcan: {e}")
    try:
        node = canopen.RemoteNode(args.node, args.eds)
        network.add_node(node)
        node.sdo.RESPONSE_TIMEOUT = RESPONSE_TIMEOUT_S
        if before_heartbeat is not None:
            before_heartbeat(network, node)
        try:
            node.nmt.wait_for_heartbeat(HEARTBEAT_WAIT_S)
        except canopen.nmt.NmtError:
            sys.exit(f"{tool}: no heartbeat of node {args.node} on {args.iface} "
                     f"within {HEARTBEAT_WAIT_S:.0f} s")
        print(f"canopen {canopen.__version__}: node {args.node} on {args.iface}, {args.eds}")
        checks(network, node)
    except Failure as e:
        sys.exit(f"{tool}: FAILED: {e}")
    except (canopen.sdo.exceptions.SdoError, canopen.nmt.NmtError) as e:
        sys.exit(f"{tool}: FAILED: {type(e).__name__}: {e}")
    finally:
        network.disconnect()
    print(f"{tool}: all checks passed")
