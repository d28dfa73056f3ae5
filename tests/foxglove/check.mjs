// Reads a pamrig recording the way Foxglove does: @mcap/core's reader (zstd chunks
// decompressed by fzstd), and each channel decoded by the decoder of its encoding:
// @foxglove/rosmsg and @foxglove/rosmsg2-serialization for ros2msg + CDR, JSON.parse
// for JSON. Nothing of pamrig's own is used.
//
//     node check.mjs FILE.mcap
//
// Fails unless every message of every channel decodes, with no bytes left over, and the
// recorder's last /recorder message counts what the file holds. Prints the messages per
// topic as a JSON object on stdout, for tests/mcap_check.py to compare with its own.

import { readFileSync } from "node:fs";
import { McapStreamReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { decompress } from "fzstd";

const COUNT_KEYS = {
  "/can/raw": "can_raw",
  "/posture": "posture",
  "/nodes": "nodes",
  "/estimates": "estimates",
  "/bus": "bus",
  "/recorder": "recorder",
};

function fail(message) {
  console.error(`FAIL: ${message}`);
  process.exit(1);
}

const path = process.argv[2];
if (!path || process.argv.length !== 3) {
  console.error("usage: node check.mjs FILE.mcap");
  process.exit(2);
}

const reader = new McapStreamReader({
  decompressHandlers: {
    zstd: (buffer, decompressedSize) => {
      const out = decompress(buffer, new Uint8Array(Number(decompressedSize)));
      if (BigInt(out.byteLength) !== decompressedSize) {
        throw new Error(`zstd chunk gave ${out.byteLength} bytes, not ${decompressedSize}`);
      }
      return out;
    },
  },
  validateCrcs: true,
});
reader.append(readFileSync(path));

const schemas = new Map();
const decoders = new Map(); // channel id -> { topic, decode }
const counts = {};
const encodings = {};
let lastRecorder;
let sawFooter = false;

function decoderFor(channel) {
  const schema = schemas.get(channel.schemaId);
  if (!schema) fail(`channel ${channel.topic} refers to schema ${channel.schemaId}, not defined`);
  const text = new TextDecoder().decode(schema.data);
  encodings[channel.topic] = `${schema.encoding}/${channel.messageEncoding}`;
  if (schema.encoding === "ros2msg" && channel.messageEncoding === "cdr") {
    const reader = new MessageReader(parse(text, { ros2: true }));
    return (data) => {
      const msg = reader.readMessage(data);
      if (reader.lastReadHadTrailingBytes()) {
        throw new Error(`${data.byteLength - reader.lastReadByteLength()} bytes left over`);
      }
      return msg;
    };
  }
  if (schema.encoding === "jsonschema" && channel.messageEncoding === "json") {
    JSON.parse(text); // the schema itself is JSON
    return (data) => JSON.parse(new TextDecoder().decode(data));
  }
  fail(`${channel.topic}: no decoder for ${schema.encoding} / ${channel.messageEncoding}`);
}

for (;;) {
  let record;
  try {
    record = reader.nextRecord();
  } catch (e) {
    fail(`the reader stopped: ${e.message}`);
  }
  if (record === undefined) break;
  switch (record.type) {
    case "Schema":
      schemas.set(record.id, record);
      break;
    case "Channel":
      if (!decoders.has(record.id)) {
        decoders.set(record.id, { topic: record.topic, decode: decoderFor(record) });
      }
      break;
    case "Message": {
      const channel = decoders.get(record.channelId);
      if (!channel) fail(`message ${record.sequence} on undefined channel ${record.channelId}`);
      let msg;
      try {
        msg = channel.decode(record.data);
      } catch (e) {
        fail(`${channel.topic} message ${record.sequence} does not decode: ${e.message}`);
      }
      counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
      if (channel.topic === "/nodes") {
        if (msg.nodes.length !== 3) fail(`/nodes message with ${msg.nodes.length} nodes`);
        for (const n of msg.nodes) {
          if (!(n.duty_cmd >= -1 && n.duty_cmd <= 1)) fail(`duty_cmd ${n.duty_cmd} out of -1..1`);
        }
      }
      if (channel.topic === "/recorder") lastRecorder = msg;
      break;
    }
    case "Footer":
      sawFooter = true;
      break;
    default:
      break;
  }
}
if (!reader.done()) fail("the file ends inside a record");
if (!sawFooter) fail("no footer: the file was not finished");
if (!lastRecorder) fail("no /recorder message");
for (const [topic, key] of Object.entries(COUNT_KEYS)) {
  const inFile = counts[topic] ?? 0;
  const said = Number(lastRecorder.messages[key]);
  if (inFile !== said) fail(`${topic}: ${inFile} messages in the file, /recorder says ${said}`);
}
for (const [topic, n] of Object.entries(counts).sort()) {
  console.error(`${topic.padEnd(12)} ${String(n).padStart(8)}  ${encodings[topic]}`);
}
console.log(JSON.stringify(Object.fromEntries(Object.entries(counts).sort())));
