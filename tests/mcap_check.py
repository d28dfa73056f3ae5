#!/usr/bin/env python3
"""Reads a pamrig recording with PyPI's `mcap` package, as a user's script would.

    python3 tests/mcap_check.py FILE.mcap EXPECTED_CAN_RAW_COUNT

Counts the messages per topic, decodes every /can/raw message (CDR) and every JSON
message, checks the schemas and the "run" metadata, that every /nodes entry carries
the node's duty command `duty_cmd` (protocol version 2 on) in -1..1, and fails unless
/can/raw holds EXPECTED_CAN_RAW_COUNT messages and the recorder's own counts agree
with the file.
"""

import json
import struct
import sys
from collections import Counter

from mcap.reader import make_reader

EXPECTED = {
    "/can/raw": ("pamrig_msgs/msg/CanFrame", "ros2msg", "cdr"),
    "/posture": ("pamrig.Posture", "jsonschema", "json"),
    "/nodes": ("pamrig.Nodes", "jsonschema", "json"),
    "/estimates": ("pamrig.Estimates", "jsonschema", "json"),
    "/bus": ("pamrig.Bus", "jsonschema", "json"),
    "/recorder": ("pamrig.Recorder", "jsonschema", "json"),
}


def decode_can_frame(data: bytes) -> dict:
    """The CDR layout of pamrig_msgs/msg/CanFrame, read independently of the Rust code."""
    if data[:2] != b"\x00\x01":
        raise ValueError("not little-endian CDR")
    body = data[4:]
    pos = 0

    def take(fmt: str, align: int):
        nonlocal pos
        pos = (pos + align - 1) // align * align
        size = struct.calcsize(fmt)
        if pos + size > len(body):
            raise ValueError("message too short")
        (value,) = struct.unpack_from(fmt, body, pos)
        pos += size
        return value

    frame = {"timestamp_ns": take("<Q", 8), "direction": take("<B", 1)}
    n = take("<I", 4)
    name = body[pos : pos + n]
    pos += n
    if not name.endswith(b"\x00"):
        raise ValueError("interface name without NUL")
    frame["interface"] = name[:-1].decode()
    frame["id"] = take("<I", 4)
    for flag in ("extended", "fd", "brs", "esi", "rtr", "error"):
        frame[flag] = take("<B", 1)
    frame["dlc"] = take("<B", 1)
    n = take("<I", 4)
    frame["data"] = body[pos : pos + n]
    if len(frame["data"]) != n or pos + n != len(body):
        raise ValueError("data length does not match the message")
    return frame


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    path, expected_frames = sys.argv[1], int(sys.argv[2])
    counts: Counter = Counter()
    last_recorder = None
    failures = []
    nodes_schema_has_duty_cmd = None
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            counts[topic] += 1
            want = EXPECTED.get(topic)
            got = (schema.name, schema.encoding, channel.message_encoding)
            if want != got:
                failures.append(f"{topic}: schema {got}, expected {want}")
                continue
            if topic == "/can/raw":
                frame = decode_can_frame(message.data)
                if frame["timestamp_ns"] != message.log_time:
                    failures.append(f"/can/raw {message.sequence}: timestamp != log time")
            else:
                value = json.loads(message.data)
                if topic == "/recorder":
                    last_recorder = value
                if topic == "/nodes":
                    if nodes_schema_has_duty_cmd is None:
                        props = json.loads(schema.data)["properties"]["nodes"]["items"]["properties"]
                        nodes_schema_has_duty_cmd = "duty_cmd" in props and "duty" not in props
                    for node in value["nodes"]:
                        u = node.get("duty_cmd", "missing")
                        if "duty" in node or not (u is None or (isinstance(u, (int, float)) and -1 <= u <= 1)):
                            failures.append(f"/nodes {message.sequence}: node {node.get('node')} duty_cmd {u!r}")
                            break
        run = {m.name: m.metadata for m in reader.iter_metadata()}
    for topic in sorted(counts):
        print(f"{topic:12} {counts[topic]:8}")
    ok = 0

    def check(cond: bool, what: str) -> None:
        nonlocal ok
        if cond:
            ok += 1
        else:
            failures.append(what)

    check(counts["/can/raw"] == expected_frames,
          f"/can/raw has {counts['/can/raw']} messages, expected {expected_frames}")
    check("run" in run and "sync_period_s" in run["run"], "no run metadata with sync_period_s")
    check("recorder" in run, "no recorder metadata")
    check("run" in run and run["run"].get("recorder_mode") in ("lossless", "realtime"),
          "run metadata has no recorder_mode (lossless or realtime)")
    check("run" in run and int(run["run"].get("protocol_version", "0")) >= 2,
          "run metadata has no protocol_version of 2 or later (whose /nodes carry duty_cmd)")
    check(counts["/nodes"] == 0 or nodes_schema_has_duty_cmd is True,
          "the /nodes schema does not describe duty_cmd (or still describes duty)")
    if "recorder" in run:
        for topic in EXPECTED:
            written = int(run["recorder"].get(f"messages {topic}", -1))
            check(written == counts[topic],
                  f"recorder metadata says {written} on {topic}, file has {counts[topic]}")
    check(last_recorder is not None and last_recorder["frames_written"] == counts["/can/raw"],
          "last /recorder message does not count the frames in the file")
    for failure in failures:
        print(f"FAIL: {failure}", file=sys.stderr)
    print(f"{ok} passed, {len(failures)} failed")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
