#!/usr/bin/env python3
"""Load protocol/pamrig_node.eds with python-canopen, an independent EDS reader.

Every object the file lists must load with its data type, access, default
and limits; the manufacturer entries must be reachable by name, as a
CANopen tool would address them (node.sdo["pressure_loop"]["k3"]).

Usage: eds_check.py
"""

import pathlib
import sys

import canopen

EDS = pathlib.Path(__file__).resolve().parent.parent / "protocol" / "pamrig_node.eds"


def main():
    od = canopen.import_od(str(EDS), node_id=1)
    entries = 0
    for obj in od.values():
        subs = obj.values() if hasattr(obj, "values") else [obj]
        for var in subs:
            entries += 1
            if var.data_type is None:
                sys.exit(f"{obj.name}.{var.name}: no data type")
    expect = {
        # canopen reads limits as integers only: a REAL32's fractional
        # LowLimit is dropped, so only the integer entries' limits are checked.
        ("pressure_loop", "k3"): (canopen.objectdictionary.REAL32, "rw", 5.0, None, 100),
        ("watchdog", "cycles"): (canopen.objectdictionary.UNSIGNED8, "rw", 10, 1, 100),
        ("heartbeat_time", None): (canopen.objectdictionary.UNSIGNED16, "rw", 100, 10, 10000),
        ("live", "pressure"): (canopen.objectdictionary.REAL32, "ro", 0.0, None, None),
        # CiA 302-3 program download: a block download into 0x1F50 sub 1.
        ("program_data", "program_1"): (canopen.objectdictionary.DOMAIN, "rw", b"", None, None),
        ("program_control", "program_1"): (canopen.objectdictionary.UNSIGNED8, "rw", 1, 0, 3),
        ("program_software_id", "program_1"): (canopen.objectdictionary.UNSIGNED32, "ro", 0, None, None),
        ("flash_status", "program_1"): (canopen.objectdictionary.UNSIGNED32, "ro", 0, None, None),
    }
    for (name, member), (dtype, access, default, lo, hi) in expect.items():
        var = od[name] if member is None else od[name][member]
        got = (var.data_type, var.access_type, var.default, var.min, var.max)
        if got != (dtype, access, default, lo, hi):
            sys.exit(f"{name}.{member}: {got}, expected {(dtype, access, default, lo, hi)}")
    if od["device_name"].default != "pamrig muscle driver node":
        sys.exit(f"device_name: {od['device_name'].default!r}")
    for index in (0x1F50, 0x1F51, 0x1F56, 0x1F57):
        if od[index][1].index != index:
            sys.exit(f"0x{index:04X} sub 1 is not where CiA 302-3 puts it")
    if od[0x1018][3].default != 2:
        sys.exit("identity.revision is not the protocol version")
    print(f"{EDS.name}: {len(od)} objects, {entries} entries load with canopen {canopen.__version__}")


if __name__ == "__main__":
    main()
