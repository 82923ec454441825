#!/usr/bin/env node
// A Foxglove WebSocket client built on the protocol library the Foxglove app uses
// (@foxglove/ws-protocol with the `ws` package), for the bridge's graph tests and benchmark.
//
//   node client.js PLAN.json
//
// PLAN (every key optional but url):
//   url                ws://127.0.0.1:PORT
//   subprotocol        offered WebSocket subprotocol (default foxglove.sdk.v1, what
//                      foxglove-sdk's server accepts; the app offers it too)
//   subscribe          topics to subscribe to once advertised
//   wait_for_channels  topics whose advertisement is awaited before anything else (the
//                      subscribed topics are awaited too)
//   seconds            how long to collect after subscribing [s]
//   keep               messages kept per topic (bytes as hex and decoded), default 50
//   publish            {topic, schemaName, message, count, interval_ms} or a list of them, in
//                      turn: advertise a client channel, encode `message` with the ros2msg
//                      schema text of a channel the server advertises with the same schema
//                      name, send it count times
//   services           [{name, request}]: call each advertised service (CDR request)
//   get_parameters     names (empty list: all)
//   set_parameters     [{name, value}]
//   subscribe_parameters  names whose changes are collected in `parameterUpdates`
//   stall_after_s      stop reading the socket after this many seconds (a slow client)
//   stall_seconds      how long it stops reading (default: until the end)
//   record_all         topics of which every message is recorded: bytes as hex and the
//                      arrival time (ms since the epoch, sub-millisecond) in `all`
//
// Prints one JSON object on stdout: serverInfo, channels (with schema text), per topic the
// message count, the kept messages (hex bytes and decoded values), status messages, service
// results, parameter values. Exits in the write callback so a large result is not cut at the
// pipe buffer.
'use strict';

const fs = require('fs');
const WebSocket = require('ws');
const { FoxgloveClient } = require('@foxglove/ws-protocol');
const { parse } = require('@foxglove/rosmsg');
const { plain } = require('./plain');
const { MessageReader, MessageWriter } = require('@foxglove/rosmsg2-serialization');

const plan = JSON.parse(fs.readFileSync(process.argv[2], 'utf8'));
const keep = plan.keep ?? 50;
const result = {
  serverInfo: null, channels: [], counts: {}, messages: {}, statuses: [], services: [],
  parameters: null, parametersAfterSet: null, parameterUpdates: [], published: 0, errors: [],
  all: {},
};
const recordAll = new Set(plan.record_all ?? []);
const channelsById = new Map();
const channelsByTopic = new Map();
const readers = new Map();
const servicesByName = new Map();
const waiters = [];

function finish(code) {
  const text = JSON.stringify(result) + '\n';
  process.stdout.write(text, () => process.exit(code));
}

function until(predicate, timeoutMs, what) {
  return new Promise((resolve, reject) => {
    const deadline = Date.now() + timeoutMs;
    const check = () => {
      if (predicate()) return resolve();
      if (Date.now() > deadline) return reject(new Error(`timed out waiting for ${what}`));
      waiters.push(check);
      setTimeout(() => {
        const i = waiters.indexOf(check);
        if (i >= 0) { waiters.splice(i, 1); check(); }
      }, 50);
    };
    check();
  });
}

function sleep(ms) { return new Promise((resolve) => setTimeout(resolve, ms)); }

const ws = new WebSocket(plan.url, [plan.subprotocol ?? 'foxglove.sdk.v1']);
const client = new FoxgloveClient({ ws });

client.on('serverInfo', (info) => { result.serverInfo = info; });
client.on('status', (s) => { result.statuses.push({ level: s.level, message: s.message }); });
client.on('error', (e) => { result.errors.push(String(e && e.message ? e.message : e)); });
client.on('close', () => { result.closed = true; });
client.on('advertise', (channels) => {
  for (const ch of channels) {
    channelsById.set(ch.id, ch);
    channelsByTopic.set(ch.topic, ch);
    result.channels.push({ id: ch.id, topic: ch.topic, encoding: ch.encoding,
      schemaName: ch.schemaName, schemaEncoding: ch.schemaEncoding, schema: ch.schema });
  }
});
client.on('advertiseServices', (services) => {
  for (const s of services) servicesByName.set(s.name, s);
});
const subscriptions = new Map();
client.on('message', ({ subscriptionId, data }) => {
  const topic = subscriptions.get(subscriptionId);
  if (topic === undefined) return;
  result.counts[topic] = (result.counts[topic] ?? 0) + 1;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  if (recordAll.has(topic)) {
    const all = result.all[topic] ?? (result.all[topic] = { hex: [], arrivalMs: [] });
    all.hex.push(Buffer.from(bytes).toString('hex'));
    all.arrivalMs.push(performance.timeOrigin + performance.now());
  }
  const kept = result.messages[topic] ?? (result.messages[topic] = []);
  if (kept.length < keep) {
    let decoded = null;
    try {
      decoded = plain(readers.get(topic).readMessage(bytes));
    } catch (e) {
      result.errors.push(`${topic}: decode failed: ${e.message}`);
    }
    kept.push({ hex: Buffer.from(bytes).toString('hex'), decoded });
  }
});
let parameterWaiter = null;
client.on('parameterValues', ({ parameters, id }) => {
  if (id === undefined || id === null || id === '') {
    result.parameterUpdates.push(...parameters);       // a subscribed parameter changed
  } else if (parameterWaiter) {
    parameterWaiter({ parameters, id });
  }
});
const serviceAnswers = new Map();
client.on('serviceCallResponse', (r) => { serviceAnswers.set(r.callId, { data: r.data }); });
client.on('serviceCallFailure', (f) => { serviceAnswers.set(f.callId, { failure: f.message }); });

function readerFor(schemaText) {
  return new MessageReader(parse(schemaText, { ros2: true }));
}

function askParameters(send, id) {
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`no parameterValues for ${id}`)), 20000);
    parameterWaiter = (msg) => {
      if (msg.id !== id) return;
      clearTimeout(timer);
      parameterWaiter = null;
      resolve(msg.parameters);
    };
    send();
  });
}

async function run() {
  await until(() => result.serverInfo !== null, 20000, 'serverInfo');
  for (const topic of new Set([...(plan.wait_for_channels ?? []), ...(plan.subscribe ?? [])])) {
    await until(() => channelsByTopic.has(topic), 30000, `the channel ${topic}`);
  }
  for (const topic of plan.subscribe ?? []) {
    const ch = channelsByTopic.get(topic);
    readers.set(topic, readerFor(ch.schema));
    subscriptions.set(client.subscribe(ch.id), topic);
  }
  const started = Date.now();
  if (plan.stall_after_s !== undefined) {
    setTimeout(() => {
      ws._socket.pause();
      result.stalled = true;
      if (plan.stall_seconds !== undefined) {
        setTimeout(() => { ws._socket.resume(); result.resumed = true; },
          plan.stall_seconds * 1000);
      }
    }, plan.stall_after_s * 1000);
  }
  const publishes = plan.publish === undefined ? []
    : (Array.isArray(plan.publish) ? plan.publish : [plan.publish]);
  for (const p of publishes) {
    const source = result.channels.find((c) => c.schemaName === p.schemaName);
    if (!source) throw new Error(`no advertised channel with schema ${p.schemaName}`);
    const writer = new MessageWriter(parse(source.schema, { ros2: true }));
    const channelId = client.advertise({ topic: p.topic, encoding: 'cdr',
      schemaName: p.schemaName, schemaEncoding: 'ros2msg', schema: source.schema });
    await sleep(300);
    const data = writer.writeMessage(p.message);
    for (let i = 0; i < (p.count ?? 1); i += 1) {
      client.sendMessage(channelId, data);
      result.published += 1;
      await sleep(p.interval_ms ?? 20);
    }
  }
  for (const call of plan.services ?? []) {
    await until(() => servicesByName.has(call.name), 10000, `the service ${call.name}`)
      .catch(() => {});
    const service = servicesByName.get(call.name);
    if (!service) {
      result.services.push({ name: call.name, advertised: false });
      continue;
    }
    const reqSchema = service.request ? service.request.schema : service.requestSchema;
    const resSchema = service.response ? service.response.schema : service.responseSchema;
    const writer = new MessageWriter(parse(reqSchema, { ros2: true }));
    const callId = 1000 + result.services.length;
    client.sendServiceCallRequest({ serviceId: service.id, callId, encoding: 'cdr',
      data: writer.writeMessage(call.request ?? {}) });
    await until(() => serviceAnswers.has(callId), 20000, `the answer of ${call.name}`);
    const answer = serviceAnswers.get(callId);
    const entry = { name: call.name, advertised: true };
    if (answer.failure !== undefined) {
      entry.failure = answer.failure;
    } else {
      const bytes = new Uint8Array(answer.data.buffer, answer.data.byteOffset,
        answer.data.byteLength);
      entry.response = plain(readerFor(resSchema).readMessage(bytes));
    }
    result.services.push(entry);
  }
  if (plan.get_parameters) {
    result.parameters = await askParameters(
      () => client.getParameters(plan.get_parameters, 'get'), 'get');
  }
  if (plan.subscribe_parameters) {
    client.subscribeParameterUpdates(plan.subscribe_parameters);
    await sleep(300);
  }
  if (plan.set_parameters) {
    result.parametersAfterSet = await askParameters(
      () => client.setParameters(plan.set_parameters, 'set'), 'set');
    await sleep(300);           // status messages that follow the answer
  }
  const left = (plan.seconds ?? 0) * 1000 - (Date.now() - started);
  if (left > 0) await sleep(left);
  if (result.stalled && !result.resumed) ws._socket.resume();
  client.close();
}

ws.on('error', (e) => { result.errors.push(`socket: ${e.message}`); });
run().then(() => finish(0)).catch((e) => { result.errors.push(e.message); finish(1); });
