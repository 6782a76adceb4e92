#!/usr/bin/env node
// Minimal Foxglove WebSocket client used by the pytest suite to check a live
// Foxglove server (e.g. the Python foxglove-sdk server).
//
// Usage:
//   node client.mjs --url ws://127.0.0.1:PORT --topics /a,/b [--count N] [--timeout SECONDS] [--retry SECONDS]
//
// --retry: while no connection has opened, try again every 0.2 s for this long (default 0: once),
// for a server that is still starting.
// --all: subscribe to every advertised channel (then --topics only names those counted).
// --stall: a slow viewer: after the first message stop reading the socket (until --timeout).
//
// Prints one JSON object per line on stdout:
//   {"event":"serverInfo","name":..,"capabilities":[..],...}
//   {"event":"advertise","channels":[{"id","topic","encoding","schemaName","schemaEncoding"}]}
//   {"event":"time","ns":"<decimal>"}
//   {"event":"message","topic":..,"schemaName":..,"logTime":"<decimal ns>","message":{..}}
//   {"event":"status"|"unadvertise"|"error",...}
//   {"event":"done","got":{"/a":N,...}}
//
// Exit codes: 0 every requested topic delivered --count messages; 3 --timeout
// passed first (after printing done); 2 bad arguments or connection failed /
// closed early (clear message on stderr).

import process from "node:process";
import { parseArgs } from "node:util";

import { parse as parseMessageDefinition } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
// @foxglove/ws-protocol ships CommonJS only; Node exposes it as the default export.
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

// The Python foxglove-sdk (0.30) server only accepts "foxglove.sdk.v1"; the npm
// client's own default is "foxglove.websocket.v1". Offer both, preferred first.
const SUBPROTOCOLS = ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL];

const USAGE =
  "usage: node client.mjs --url ws://HOST:PORT --topics /a,/b [--count N] [--timeout SECONDS] [--retry SECONDS] " +
  "[--all] [--stall]";

function die(message, code = 2) {
  process.stderr.write(`client.mjs: ${message}\n`);
  process.exit(code);
}

function parseCli(argv) {
  let values;
  try {
    ({ values } = parseArgs({
      args: argv,
      options: {
        url: { type: "string" },
        topics: { type: "string" },
        count: { type: "string", default: "5" },
        timeout: { type: "string", default: "30" },
        retry: { type: "string", default: "0" },
        all: { type: "boolean", default: false },
        stall: { type: "boolean", default: false },
        help: { type: "boolean", short: "h", default: false },
      },
      strict: true,
      allowPositionals: false,
    }));
  } catch (err) {
    die(`${err.message}\n${USAGE}`);
  }
  if (values.help) {
    process.stdout.write(`${USAGE}\n`);
    process.exit(0);
  }
  if (!values.url) die(`--url is required\n${USAGE}`);
  let url;
  try {
    url = new URL(values.url);
  } catch {
    die(`--url is not a valid URL: ${values.url}`);
  }
  if (url.protocol !== "ws:" && url.protocol !== "wss:") {
    die(`--url must start with ws:// or wss://, got ${values.url}`);
  }
  if (!values.topics) die(`--topics is required\n${USAGE}`);
  const topics = [
    ...new Set(
      values.topics
        .split(",")
        .map((t) => t.trim())
        .filter((t) => t.length > 0),
    ),
  ];
  if (topics.length === 0) die(`--topics must name at least one topic\n${USAGE}`);
  if (!/^\d+$/.test(values.count) || Number(values.count) < 1) {
    die(`--count must be a positive integer, got ${values.count}`);
  }
  const timeout = Number(values.timeout);
  if (!/^\d+(\.\d+)?$/.test(values.timeout) || !(timeout > 0)) {
    die(`--timeout must be a positive number of seconds, got ${values.timeout}`);
  }
  const retry = Number(values.retry);
  if (!/^\d+(\.\d+)?$/.test(values.retry)) {
    die(`--retry must be a number of seconds >= 0, got ${values.retry}`);
  }
  return { url: values.url, topics, count: Number(values.count), timeoutS: timeout, retryS: retry,
    all: values.all, stall: values.stall };
}

/** Convert a decoded message into something JSON.stringify accepts losslessly. */
function jsonSafe(value) {
  if (typeof value === "bigint") return value.toString();
  if (value === null || typeof value !== "object") {
    if (typeof value === "number" && !Number.isFinite(value)) return String(value);
    return value;
  }
  if (ArrayBuffer.isView(value) && !(value instanceof DataView)) {
    return Array.from(value, jsonSafe);
  }
  if (value instanceof DataView) {
    return Array.from(new Uint8Array(value.buffer, value.byteOffset, value.byteLength));
  }
  if (Array.isArray(value)) return value.map(jsonSafe);
  if (value instanceof Map) return Object.fromEntries([...value].map(([k, v]) => [k, jsonSafe(v)]));
  const out = {};
  for (const [k, v] of Object.entries(value)) out[k] = jsonSafe(v);
  return out;
}

let outputClosed = false;

function emit(obj) {
  if (outputClosed) return;
  process.stdout.write(`${JSON.stringify(jsonSafe(obj))}\n`);
}

function errorText(err) {
  if (err instanceof Error) return err.message || String(err);
  return String(err);
}

const textDecoder = new TextDecoder();

/** Build a decoder (DataView -> object) for one advertised channel, or throw. */
function makeDecoder(channel) {
  if (channel.encoding === "cdr" && channel.schemaEncoding === "ros2msg") {
    const definitions = parseMessageDefinition(channel.schema, { ros2: true });
    const reader = new MessageReader(definitions);
    return (data) => reader.readMessage(data);
  }
  if (channel.encoding === "json") {
    return (data) => JSON.parse(textDecoder.decode(data));
  }
  throw new Error(
    `unsupported encoding ${channel.encoding}/${channel.schemaEncoding ?? "none"} on ${channel.topic}`,
  );
}

function main() {
  const args = parseCli(process.argv.slice(2));
  const wanted = new Set(args.topics);
  const got = Object.fromEntries(args.topics.map((t) => [t, 0]));
  /** subscriptionId -> {channel, decode} */
  const subscriptions = new Map();
  /** topics already subscribed (first advertised channel with the topic wins) */
  const subscribedTopics = new Set();
  let opened = false;
  let finished = false;
  let stalled = false;

  const retryUntil = Date.now() + args.retryS * 1000;
  let ws = null;

  const finish = (code, stderrMessage) => {
    if (finished) return;
    finished = true;
    clearTimeout(timer);
    emit({ event: "done", got });
    outputClosed = true;
    if (stderrMessage) process.stderr.write(`client.mjs: ${stderrMessage}\n`);
    try {
      ws?.close();
    } catch {
      // ignore
    }
    // Leave once stdout has drained (writes to a pipe are asynchronous: an exit before the
    // callback cuts the last lines), regardless of any lingering socket.
    process.exitCode = code;
    process.stdout.write("", () => process.exit(code));
    setTimeout(() => process.exit(code), 10000).unref();
  };

  const checkComplete = () => {
    if ([...wanted].every((t) => got[t] >= args.count)) finish(0);
  };

  const timer = setTimeout(() => {
    finish(3, `timeout after ${args.timeoutS}s; got ${JSON.stringify(got)}`);
  }, args.timeoutS * 1000);

  let retrying = false;
  const retryOrFail = (message) => {
    if (finished || retrying) return;
    if (!opened && Date.now() < retryUntil) {
      retrying = true;
      setTimeout(() => {
        retrying = false;
        connect();
      }, 200);
      return;
    }
    finish(2, message);
  };

  const connect = () => {
    ws = new WebSocket(args.url, SUBPROTOCOLS);
    const mine = ws; // events of an earlier, failed attempt are not this connection's
    const client = new FoxgloveClient({ ws });

    // ws emits "unexpected-response" (e.g. HTTP 4xx on subprotocol mismatch) before "error".
    ws.on("unexpected-response", (_req, res) => {
      emit({ event: "error", error: `unexpected HTTP response ${res.statusCode}` });
    });

    client.on("open", () => {
      opened = true;
      process.stderr.write(`client.mjs: connected to ${args.url} (subprotocol ${ws.protocol})\n`);
    });

    client.on("error", (err) => {
      if (ws !== mine) return;
      if (!opened && Date.now() < retryUntil) return retryOrFail("");
      emit({ event: "error", error: errorText(err) });
      if (!opened) retryOrFail(`connection to ${args.url} failed: ${errorText(err)}`);
    });

    client.on("close", (event) => {
      if (finished || ws !== mine) return;
      const reason = event?.reason ? ` reason=${event.reason}` : "";
      if (!opened) return retryOrFail(`could not connect to ${args.url} (code ${event?.code}${reason})`);
      finish(2, `connection closed early (code ${event?.code}${reason}); got ${JSON.stringify(got)}`);
    });

    client.on("serverInfo", (info) => {
      const { op: _op, ...rest } = info;
      emit({ event: "serverInfo", ...rest });
    });

    client.on("status", (status) => {
      const { op: _op, ...rest } = status;
      emit({ event: "status", ...rest });
    });

    client.on("time", (time) => {
      emit({ event: "time", ns: time.timestamp.toString() });
    });

    client.on("unadvertise", (channelIds) => {
      emit({ event: "unadvertise", channelIds });
      for (const [subId, sub] of subscriptions) {
        if (channelIds.includes(sub.channel.id)) {
          subscriptions.delete(subId);
          subscribedTopics.delete(sub.channel.topic);
        }
      }
    });

    client.on("advertise", (channels) => {
      emit({
        event: "advertise",
        channels: channels.map((c) => ({
          id: c.id,
          topic: c.topic,
          encoding: c.encoding,
          schemaName: c.schemaName,
          schemaEncoding: c.schemaEncoding,
        })),
      });
      for (const channel of channels) {
        if (!(args.all || wanted.has(channel.topic)) || subscribedTopics.has(channel.topic)) continue;
        let decode;
        try {
          decode = makeDecoder(channel);
        } catch (err) {
          emit({ event: "error", topic: channel.topic, error: errorText(err) });
          continue;
        }
        const subId = client.subscribe(channel.id);
        subscriptions.set(subId, { channel, decode });
        subscribedTopics.add(channel.topic);
      }
    });

    client.on("message", ({ subscriptionId, timestamp, data }) => {
      if (finished) return;
      const sub = subscriptions.get(subscriptionId);
      if (!sub) return;
      const { channel, decode } = sub;
      let message;
      try {
        message = decode(data);
      } catch (err) {
        emit({ event: "error", topic: channel.topic, error: `decode failed: ${errorText(err)}` });
        return;
      }
      if (args.stall) {
        // read nothing more: the server's queue for this client fills while the run goes on
        if (!stalled) emit({ event: "stalled", topic: channel.topic });
        stalled = true;
        ws._socket?.pause();
        return;
      }
      if (!wanted.has(channel.topic)) return;
      emit({
        event: "message",
        topic: channel.topic,
        schemaName: channel.schemaName,
        logTime: timestamp.toString(),
        message,
      });
      got[channel.topic] += 1;
      checkComplete();
    });
  };
  connect();
}

main();
