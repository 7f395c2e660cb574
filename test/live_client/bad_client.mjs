// A client that does everything wrong, on the live view's socket for as long as it is up: garbage
// binary and text frames, JSON that is no operation, a subscription to a channel that does not
// exist, an unsubscribe of one never made, and a flood of subscribe/unsubscribe of every channel
// the server advertises. It prints one JSON line of what it sent when the server goes (or at
// TIMEOUT seconds).
//   node bad_client.mjs ws://127.0.0.1:8765 TIMEOUT
import WebSocket from "ws";

const [url, timeoutText] = process.argv.slice(2);
const deadline = Date.now() + Number(timeoutText) * 1000;
const sent = { connections: 0, garbage: 0, unknown: 0, flood: 0 };
let opened = false;

function finish() {
  console.log(JSON.stringify(sent));
  process.exit(0);
}

function connect() {
  const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
  let channels = [];
  let timer = null;
  ws.on("open", () => {
    opened = true;
    sent.connections += 1;
    timer = setInterval(() => {
      if (ws.readyState !== WebSocket.OPEN) return;
      ws.send(Buffer.from([0xff, 0x00, 0x13, 0x37, 0xa5, 0x5a]));
      ws.send("not json {");
      ws.send(JSON.stringify({ op: "no such op", x: 1 }));
      sent.garbage += 3;
      ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 7, channelId: 99999 }] }));
      ws.send(JSON.stringify({ op: "unsubscribe", subscriptionIds: [424242] }));
      sent.unknown += 2;
      for (let k = 0; k < 20; k++) {
        for (const [i, c] of channels.entries()) {
          ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 1000 + i, channelId: c }] }));
          ws.send(JSON.stringify({ op: "unsubscribe", subscriptionIds: [1000 + i] }));
          sent.flood += 2;
        }
      }
    }, 10);
  });
  ws.on("message", (data, binary) => {
    if (binary) return;
    const m = JSON.parse(String(data));
    if (m.op === "advertise") channels = channels.concat(m.channels.map((c) => c.id));
  });
  ws.on("error", (e) => {
    // refused after having been in: the server is gone, the run over
    if (opened && e.code === "ECONNREFUSED") finish();
  });
  ws.on("close", () => {
    if (timer) clearInterval(timer);
    // the server may drop a client that misbehaves: come back, until the run is over
    if (Date.now() > deadline) finish();
    else setTimeout(connect, 100);
  });
}

setTimeout(finish, Math.max(0, deadline - Date.now()));
connect();
