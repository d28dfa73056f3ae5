#!/usr/bin/env python3
"""Reads a pamrig recording with PyPI's `mcap` and `mcap-ros2-support`, as a user's script would.

    python3 tests/mcap_check.py FILE.mcap EXPECTED_CAN_RAW_COUNT [--same-counts-as COUNTS.json]

Counts the messages per topic and decodes every message: the ROS 2 ones (ros2msg + CDR,
every topic of a new recording) with mcap-ros2-support's decoder, the JSON ones (the decoded
topics of an older recording, or of `--log-encoding json`) with `json`; /can/raw is also
decoded by hand from the layout the docs give. Checks the schemas, the "run" metadata, that
every /nodes entry carries the node's duty command `duty_cmd` (protocol version 2 on) in
-1..1, and fails unless /can/raw holds EXPECTED_CAN_RAW_COUNT messages and the recorder's
own counts agree with the file. With --same-counts-as, also fails unless the counts per
topic are those of COUNTS.json (what tests/foxglove/check.mjs printed for the same file).
"""

import json
import math
import struct
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

TOPICS = ("/can/raw", "/posture", "/nodes", "/estimates", "/bus", "/recorder")
CAN_RAW = ("pamrig_msgs/msg/CanFrame", "ros2msg", "cdr")
# Schema name, schema encoding and message encoding of the decoded topics, per encoding.
EXPECTED = {
    "cdr": {t: (f"pamrig_msgs/msg/{t[1:].capitalize()}", "ros2msg", "cdr") for t in TOPICS[1:]},
    "json": {t: (f"pamrig.{t[1:].capitalize()}", "jsonschema", "json") for t in TOPICS[1:]},
}


def as_dict(value):
    """A decoded ROS 2 message (or a JSON object) as plain dicts and lists."""
    if isinstance(value, (list, tuple)):
        return [as_dict(v) for v in value]
    if hasattr(value, "__slots__"):
        return {k: as_dict(getattr(value, k)) for k in value.__slots__}
    return value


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
    args = sys.argv[1:]
    same_as = None
    if len(args) == 4 and args[2] == "--same-counts-as":
        same_as = args[3]
        args = args[:2]
    if len(args) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    path, expected_frames = args[0], int(args[1])
    counts: Counter = Counter()
    last_recorder = None
    failures = []
    nodes_schema_has_duty_cmd = None
    encodings = set()
    ros2 = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            counts[topic] += 1
            got = (schema.name, schema.encoding, channel.message_encoding)
            if topic == "/can/raw":
                want = CAN_RAW
            else:
                encoding = "json" if channel.message_encoding == "json" else "cdr"
                encodings.add(encoding)
                want = EXPECTED[encoding].get(topic)
            if want != got:
                failures.append(f"{topic}: schema {got}, expected {want}")
                continue
            if channel.message_encoding == "cdr":
                if schema.id not in decoders:
                    decoders[schema.id] = ros2.decoder_for("cdr", schema)
                try:
                    value = as_dict(decoders[schema.id](message.data))
                except Exception as e:  # noqa: BLE001 - any failure to decode is the finding
                    failures.append(f"{topic} {message.sequence}: does not decode: {e!r}")
                    continue
            else:
                value = json.loads(message.data)
            if topic == "/can/raw":
                frame = decode_can_frame(message.data)
                if frame["timestamp_ns"] != message.log_time:
                    failures.append(f"/can/raw {message.sequence}: timestamp != log time")
                if frame["id"] != value["id"] or frame["data"] != bytes(value["data"]):
                    failures.append(f"/can/raw {message.sequence}: the two decoders disagree")
            if topic == "/recorder":
                last_recorder = value
            if topic == "/nodes":
                if nodes_schema_has_duty_cmd is None:
                    if schema.encoding == "ros2msg":
                        fields = {
                            line.split()[1]
                            for line in schema.data.decode().splitlines()
                            if len(line.split()) > 1 and not line.startswith(("#", "MSG:", "="))
                        }
                        nodes_schema_has_duty_cmd = "duty_cmd" in fields and "duty" not in fields
                    else:
                        props = json.loads(schema.data)["properties"]["nodes"]["items"]["properties"]
                        nodes_schema_has_duty_cmd = "duty_cmd" in props and "duty" not in props
                for node in value["nodes"]:
                    u = node.get("duty_cmd", "missing")
                    if isinstance(u, float) and math.isnan(u):
                        u = None  # CDR holds a NaN where JSON writes null
                    if "duty" in node or not (u is None or (isinstance(u, (int, float)) and -1 <= u <= 1)):
                        failures.append(f"/nodes {message.sequence}: node {node.get('node')} duty_cmd {u!r}")
                        break
        run = {m.name: m.metadata for m in reader.iter_metadata()}
    for topic in sorted(counts):
        print(f"{topic:12} {counts[topic]:8}")
    print(f"decoded topics in {', '.join(sorted(encodings)) or 'no encoding'}")
    ok = 0

    def check(cond: bool, what: str) -> None:
        nonlocal ok
        if cond:
            ok += 1
        else:
            failures.append(what)

    check(len(encodings) <= 1, f"the decoded topics mix encodings: {sorted(encodings)}")
    if same_as is not None:
        with open(same_as, encoding="utf-8") as f:
            theirs = json.load(f)
        check(theirs == dict(counts), f"counts per topic {dict(sorted(counts.items()))}, "
              f"{same_as} says {theirs}")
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
        for topic in TOPICS:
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
