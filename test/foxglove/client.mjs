// A Foxglove WebSocket client for the viewer tests, built on Foxglove's own
// @foxglove/ws-protocol (FoxgloveClient) over the `ws` package.
//
//   node client.mjs --url ws://127.0.0.1:8765 --subscribe /odom,/controller/error
//                   [--count 50] [--timeout 60] [--mode normal|stall|garbage]
//
// Connects (retrying until the server is up), waits until every --subscribe topic is
// advertised, subscribes to them and prints one JSON object on stdout:
//   normal:  once every topic has --count messages: {channels, messages, times, lastTime}
//            (messages: topic -> [{logTime, data (base64 CDR)}])
//   stall:   prints {"stalled": true, ...} once subscribed, then stops reading from the
//            socket (it never reads again) until stdin closes or --timeout
//   garbage: after the first message, sends one bad thing (--garbage KIND: json, an invalid
//            JSON text; channel, a subscription to an unknown channel; unsubscribe, an
//            unsubscription of an unknown id; opcode, an unknown binary opcode; frame, bytes
//            that are no WebSocket frame), then reports once the server closed the
//            connection, or once --count more messages came (still served)
// Exit status 0, or 1 on timeout (the JSON then has "timeout": true).
import pkg from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = pkg;
// The foxglove-sdk server speaks the same protocol under the name "foxglove.sdk.v1".
const SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

function option(name, fallback) {
  const at = process.argv.indexOf(`--${name}`);
  return at >= 0 ? process.argv[at + 1] : fallback;
}

const url = option("url", "ws://127.0.0.1:8765");
const wanted = option("subscribe", "").split(",").filter((t) => t);
const count = Number(option("count", "50"));
const timeout = Number(option("timeout", "60"));
const mode = option("mode", "normal");
const garbage = option("garbage", "json");

const channels = new Map(); // id -> channel
const byTopic = new Map(); // topic -> channel
const messages = {}; // topic -> [{logTime, data}]
const subscriptions = new Map(); // subscription id -> topic
const statuses = [];
let times = 0;
let lastTime = null;
let subscribed = false;
let client = null;
let socket = null;
let garbageSent = false;
let afterGarbage = 0;
let closed = null;
let finished = false;

function finish(extra = {}, status = 0) {
  if (finished) return;
  finished = true;
  const out = {
    channels: [...channels.values()].map((c) => ({
      id: c.id, topic: c.topic, encoding: c.encoding, schemaName: c.schemaName,
      schemaEncoding: c.schemaEncoding, schema: c.schema,
    })),
    messages, times, lastTime, statuses, closed, afterGarbage, ...extra,
  };
  process.stdout.write(JSON.stringify(out) + "\n", () => process.exit(status));
}

function allHave(n) {
  return wanted.every((t) => (messages[t] || []).length >= n);
}

function subscribeAll() {
  if (subscribed || !wanted.every((t) => byTopic.has(t))) return;
  subscribed = true;
  for (const topic of wanted) {
    messages[topic] = [];
    subscriptions.set(client.subscribe(byTopic.get(topic).id), topic);
  }
  if (mode === "stall") {
    process.stdout.write(JSON.stringify({ stalled: true, subscribed: wanted }) + "\n");
    socket._socket.pause(); // never read again: the server's writes pile up
    process.stdin.on("end", () => process.exit(0));
    process.stdin.resume();
  }
}

const GARBAGE = {
  json: () => socket.send("{not json"),
  channel: () => socket.send(JSON.stringify({
    op: "subscribe", subscriptions: [{ id: 9001, channelId: 424242 }] })),
  unsubscribe: () => socket.send(JSON.stringify({ op: "unsubscribe", subscriptionIds: [31337] })),
  opcode: () => socket.send(Buffer.from([0x7f, 1, 2, 3])),
  // a complete frame header with the reserved bits set and a reserved opcode
  frame: () => socket._socket.write(Buffer.from([0xff, 0x80, 0, 0, 0, 0])),
};

if (!(garbage in GARBAGE)) {
  console.error(`--garbage: one of ${Object.keys(GARBAGE).join(", ")}, not ${garbage}`);
  process.exit(2);
}

function sendGarbage() {
  garbageSent = true;
  GARBAGE[garbage]();
}

function connect() {
  socket = new WebSocket(url, SUBPROTOCOLS);
  let opened = false;
  socket.on("open", () => { opened = true; });
  socket.on("error", () => {});
  client = new FoxgloveClient({ ws: socket });
  client.on("error", () => {});
  client.on("close", (event) => {
    if (!opened) { setTimeout(connect, 100); return; } // server not up yet: retry
    closed = { code: event.code, reason: String(event.reason || "") };
    if (mode === "garbage" && garbageSent) finish();
    else if (mode !== "stall") finish({ unexpectedClose: true }, 1);
  });
  client.on("status", (s) => statuses.push({ level: s.level, message: s.message }));
  client.on("advertise", (list) => {
    for (const c of list) { channels.set(c.id, c); byTopic.set(c.topic, c); }
    subscribeAll();
  });
  client.on("unadvertise", (ids) => {
    for (const id of ids) { byTopic.delete(channels.get(id)?.topic); channels.delete(id); }
  });
  client.on("time", (t) => { times += 1; lastTime = t.timestamp.toString(); });
  client.on("message", (m) => {
    const topic = subscriptions.get(m.subscriptionId);
    if (topic === undefined || finished) return;
    const data = Buffer.from(m.data.buffer, m.data.byteOffset, m.data.byteLength);
    messages[topic].push({ logTime: m.timestamp.toString(), data: data.toString("base64") });
    if (mode === "normal" && allHave(count)) { client.close(); finish(); }
    if (mode === "garbage") {
      if (!garbageSent) sendGarbage();
      else if (++afterGarbage === count) { client.close(); finish(); }
    }
  });
}

setTimeout(() => finish({ timeout: true }, mode === "stall" ? 0 : 1), timeout * 1000);
connect();
