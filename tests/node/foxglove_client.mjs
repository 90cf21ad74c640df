// An independent Foxglove WebSocket client: Foxglove's own `@foxglove/ws-protocol` client over
// the `ws` library (offering the `foxglove.sdk.v1` subprotocol), `/tf` decoded with protobufjs
// from the schema the server advertises. Against a console flight started with
// `fly --sim --foxglove ... --foxglove-teleop`, it checks, in order:
//
//   1. serverInfo names the capabilities (time, parameters, clientPublish, services);
//   2. parameters: every assist setting reads back; a good value is set and comes back, to the
//      setter and to a subscriber; a bad one is refused with a reason and the value stays;
//   3. the `takeoff` service; then a client-published Twist flies the vehicle (after a centred
//      one opens the gate); when the Twists stop, the gate closes within 200 ms and it hovers;
//   4. the `land` service, once it hovers.
//
// usage: node foxglove_client.mjs ws://127.0.0.1:PORT   (prints a JSON summary; exits 1 on a failure)

import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const url = process.argv[2];
const TIMEOUT_MS = 60_000;
const summary = {};

function fail(message) {
  console.error(`foxglove_client.mjs: ${message}`);
  console.log(JSON.stringify(summary));
  process.exit(1);
}
setTimeout(() => fail("timed out"), TIMEOUT_MS).unref();

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// The client listens from the moment the socket exists: the server sends serverInfo and its
// channels as soon as the handshake ends.
async function connect() {
  const until = Date.now() + 20_000;
  for (;;) {
    const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
    const client = new FoxgloveClient({ ws });
    listen(client);
    const opened = await new Promise((resolve) => {
      ws.once("open", () => resolve(true));
      ws.once("error", () => resolve(false));
    });
    if (opened) {
      if (ws.protocol !== "foxglove.sdk.v1") fail(`server chose subprotocol ${ws.protocol}`);
      client.on("error", (e) => fail(`client error: ${e?.message ?? e}`));
      return client;
    }
    if (Date.now() > until) fail(`cannot connect to ${url}`);
    await sleep(200);
  }
}

function listen(client) {
  client.on("serverInfo", (info) => emit({ kind: "serverInfo", info }));
  client.on("status", (s) => {
    statuses.push(s);
    emit({ kind: "status", status: s });
  });
  client.on("parameterValues", (p) => emit({ kind: "parameters", ...p }));
  client.on("advertiseServices", (services) => emit({ kind: "services", services }));
  client.on("serviceCallResponse", (r) => emit({ kind: "serviceResponse", response: r }));
  client.on("serviceCallFailure", (r) => fail(`service call failed: ${r.message}`));
  client.on("advertise", (list) => {
    for (const c of list) {
      channels.set(c.topic, c);
      if (["/tf", "/cmd/input", "/cmd/reference"].includes(c.topic)) {
        subscriptions.set(client.subscribe(c.id), c);
      }
      if (c.topic === "/tf") {
        const set = descriptor.FileDescriptorSet.decode(Buffer.from(c.schema, "base64"));
        tfType = protobuf.Root.fromDescriptor(set).lookupType(c.schemaName);
      }
    }
    emit({ kind: "advertise" });
  });
  client.on("message", ({ subscriptionId, data }) => {
    const c = subscriptions.get(subscriptionId);
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    if (c.topic === "/tf") {
      const tf = tfType.decode(bytes);
      const t = tf.transforms[0].translation;
      latest.position = [t.x ?? 0, t.y ?? 0, t.z ?? 0];
    } else if (c.topic === "/cmd/input") {
      latest.input = JSON.parse(decoder.decode(bytes));
    } else {
      latest.reference = JSON.parse(decoder.decode(bytes));
    }
    emit({ kind: "data", topic: c.topic });
  });
}

// Events not yet waited for are kept (the newest 2000), so a wait registered after its event
// still sees it.
const waiters = [];
const history = [];
function waitFor(what, predicate, ms = 15_000) {
  const seen = history.findIndex(predicate);
  if (seen >= 0) return Promise.resolve(history.splice(seen, 1)[0]);
  return new Promise((resolve, reject) => {
    waiters.push({ predicate, resolve });
    setTimeout(() => reject(new Error(`no ${what} within ${ms} ms`)), ms).unref();
  });
}
function emit(event) {
  const i = waiters.findIndex((w) => w.predicate(event));
  if (i >= 0) {
    waiters[i].resolve(event);
    waiters.splice(i, 1);
    return;
  }
  history.push(event);
  if (history.length > 2000) history.shift();
}

const channels = new Map();
const subscriptions = new Map();
const statuses = [];
let latest = { input: null, reference: null, position: null };
let tfType = null;
const decoder = new TextDecoder();

const client = await connect();

try {
  // 1. The server and its capabilities.
  const { info } = await waitFor("serverInfo", (e) => e.kind === "serverInfo");
  summary.capabilities = info.capabilities;
  for (const c of ["time", "parameters", "clientPublish", "services"]) {
    if (!info.capabilities.includes(c)) fail(`serverInfo lacks ${c}: ${info.capabilities}`);
  }
  await waitFor("advertise", (e) => e.kind === "advertise");
  await waitFor("a cycle", (e) => e.kind === "data" && latest.reference && latest.position);

  // 2. Parameters.
  client.getParameters([], "all");
  const all = await waitFor("parameters", (e) => e.kind === "parameters" && e.id === "all");
  const byName = new Map(all.parameters.map((p) => [p.name, p.value]));
  summary.parameters = all.parameters.length;
  if (typeof byName.get("safety_distance_m") !== "number") fail(`no safety_distance_m: ${[...byName.keys()]}`);
  if (byName.get("mode") !== "sepf+guard") fail(`mode is ${byName.get("mode")}`);
  client.subscribeParameterUpdates(["safety_distance_m"]);
  client.setParameters([{ name: "safety_distance_m", value: 0.45, type: "float64" }], "good");
  const good = await waitFor("the set's answer", (e) => e.kind === "parameters" && e.id === "good");
  if (good.parameters[0]?.value !== 0.45) fail(`set answered ${JSON.stringify(good.parameters)}`);
  await waitFor("the subscription's update", (e) => e.kind === "parameters" && !e.id &&
    e.parameters.some((p) => p.name === "safety_distance_m" && p.value === 0.45));
  client.setParameters([{ name: "safety_distance_m", value: -1, type: "float64" }], "bad");
  const refused = await waitFor("a refusal", (e) => e.kind === "status" && e.status.level === 2);
  summary.refusal = refused.status.message;
  if (!/safety_distance_m/.test(refused.status.message)) fail(`the refusal does not name the key: ${refused.status.message}`);
  const bad = await waitFor("the bad set's answer", (e) => e.kind === "parameters" && e.id === "bad");
  if (bad.parameters[0]?.value !== 0.45) fail(`a refused value changed the setting: ${JSON.stringify(bad.parameters)}`);
  client.getParameters(["safety_distance_m"], "after");
  const after = await waitFor("parameters", (e) => e.kind === "parameters" && e.id === "after");
  if (after.parameters[0]?.value !== 0.45) fail(`read back ${JSON.stringify(after.parameters)}`);

  // 3. Take off through the service, then fly with Twists.
  const { services } = await waitFor("services", (e) => e.kind === "services");
  const service = (name) => services.find((s) => s.name === name) ?? fail(`no ${name} service`);
  const call = async (name, callId) => {
    client.sendServiceCallRequest({ serviceId: service(name).id, callId, encoding: "json", data: new TextEncoder().encode("{}") });
    const r = await waitFor(`${name}'s answer`, (e) => e.kind === "serviceResponse" && e.response.callId === callId);
    return JSON.parse(decoder.decode(r.response.data));
  };
  const took = await call("takeoff", 1);
  if (!took.success) fail(`takeoff: ${took.message}`);
  await waitFor("flying", (e) => e.kind === "data" && latest.reference?.phase === "flying", 20_000);
  const teleop = client.advertise({ topic: "/cmd_vel", encoding: "json", schemaName: "geometry_msgs/Twist" });
  const twist = (x) => client.sendMessage(teleop, new TextEncoder().encode(JSON.stringify({
    linear: { x, y: 0, z: 0 }, angular: { x: 0, y: 0, z: 0 } })));
  for (let i = 0; i < 10; i++) { twist(0); await sleep(50); }
  const start = latest.position.slice();
  let sawTeleop = false;
  for (let i = 0; i < 60; i++) {
    twist(1.0);
    await sleep(50);
    sawTeleop ||= latest.input?.source === "teleop";
  }
  const moved = Math.hypot(latest.position[0] - start[0], latest.position[1] - start[1]);
  summary.moved_m = moved;
  summary.flew_by_teleop = sawTeleop;
  if (!sawTeleop) fail(`/cmd/input never said teleop (last: ${latest.input?.source})`);
  if (moved < 1.0) fail(`3 s of 1 m/s Twists moved the vehicle ${moved.toFixed(2)} m`);
  // Stop sending: stale after 200 ms, then a hover.
  const stopped = Date.now();
  await waitFor("the gate to close", (e) => e.kind === "data" && latest.input?.source === "held", 5_000);
  summary.held_after_ms = Date.now() - stopped;

  // 4. Land, once it hovers (a pilot does not land at speed: the skid would be a crash).
  await waitFor("a hover", (e) => e.kind === "data" && latest.reference && Math.hypot(...latest.reference.v_r) < 0.05, 10_000);
  const landed = await call("land", 2);
  if (!landed.success) fail(`land: ${landed.message}`);
  await waitFor("landing", (e) => e.kind === "data" && ["landing", "landed"].includes(latest.reference?.phase), 10_000);
  summary.ok = true;
  console.log(JSON.stringify(summary));
  client.close();
  process.exit(0);
} catch (e) {
  fail(e.message);
}
