// A client the project did not write: @foxglove/ws-protocol's FoxgloveClient, decoding with
// @foxglove/rosmsg2-serialization as the Foxglove app does. Connects (trying again until the
// server is up), subscribes to every channel whose topic is named, and when the server closes
// (the run ended) or after TIMEOUT seconds prints one JSON line: per topic, its schema name and
// encodings, how many messages came, how many failed to decode, and the last one decoded.
// With FJEDR_LIVE_DUMP=FILE it also writes every message decoded, a JSON line each (topic, the
// time it came in ms, the message): bench/live_view.py draws docs/figures/live_view.png from it.
//   node client.mjs ws://127.0.0.1:8765 TIMEOUT TOPIC [TOPIC ...]
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";
import fs from "node:fs";

const { FoxgloveClient } = wsProtocol;
const [url, timeoutText, ...topics] = process.argv.slice(2);
const deadline = Date.now() + Number(timeoutText) * 1000;
const seen = {};
const readers = new Map();        // channel id -> its channel and decoder
const subscriptions = new Map();  // subscription id -> the same
let opened = false;
const unadvertised = [];
const dump = process.env.FJEDR_LIVE_DUMP ? fs.openSync(process.env.FJEDR_LIVE_DUMP, "w") : null;

function plain(value) {
  return JSON.parse(JSON.stringify(value, (_, v) => {
    if (typeof v === "bigint") return v.toString();
    if (ArrayBuffer.isView(v)) return Array.from(v);
    return v;
  }));
}

// what decodes a channel's messages: ROS 2 CDR from its ros2msg schema, or protobuf from its
// FileDescriptorSet (the frames the live view computes are foxglove.FrameTransforms)
function decoder(channel) {
  if (channel.encoding === "cdr") {
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    return (bytes) => reader.readMessage(bytes);
  }
  if (channel.encoding === "protobuf") {
    const set = descriptor.FileDescriptorSet.decode(Buffer.from(channel.schema, "base64"));
    const type = protobuf.Root.fromDescriptor(set).lookupType(channel.schemaName);
    return (bytes) => type.toObject(type.decode(bytes), { longs: String, defaults: true });
  }
  throw new Error(`no decoder for ${channel.encoding}`);
}

function finish() {
  console.log(JSON.stringify({ connected: opened, topics: seen, unadvertised }));
  process.exit(0);
}

function connect() {
  // foxglove-sdk's server speaks the protocol as "foxglove.sdk.v1" (ws-protocol 0.8 names it
  // "foxglove.websocket.v1"): offer both, as the Foxglove app does
  const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  client.on("open", () => { opened = true; });
  client.on("error", () => {});
  client.on("close", () => {
    if (opened || Date.now() > deadline) finish();
    else setTimeout(connect, 200);
  });
  client.on("advertise", (channels) => {
    for (const channel of channels) {
      if (!topics.includes(channel.topic) || readers.has(channel.id)) continue;
      const entry = { channel, decode: decoder(channel) };
      readers.set(channel.id, entry);
      seen[channel.topic] = { schemaName: channel.schemaName, encoding: channel.encoding,
                              schemaEncoding: channel.schemaEncoding, count: 0, errors: 0, last: null };
      seen[channel.topic].channelId = channel.id;
      subscriptions.set(client.subscribe(channel.id), entry);
    }
  });
  client.on("unadvertise", (ids) => { unadvertised.push(...ids); });
  client.on("message", ({ subscriptionId, data }) => {
    const entry = subscriptions.get(subscriptionId);
    if (!entry) return;
    const s = seen[entry.channel.topic];
    try {
      s.last = plain(entry.decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength)));
      s.count += 1;
      if (dump !== null) fs.writeSync(dump, JSON.stringify({ topic: entry.channel.topic, t: Date.now(), msg: s.last }) + "\n");
    } catch (e) {
      s.errors += 1;
      s.error = String(e);
    }
  });
}

setTimeout(finish, Math.max(0, deadline - Date.now()));
connect();
