#!/usr/bin/env node
// Reads an MCAP file of a bag with the libraries the Foxglove app uses (@mcap/core to read,
// @foxglove/wasm-zstd and -lz4 for compressed chunks, @foxglove/rosmsg to parse each ros2msg
// schema, @foxglove/rosmsg2-serialization to decode), as the app does when a bag is opened
// with "Open local file".
//
//   node read_bag.js FILE.mcap [KEEP]
//
// Prints one JSON object: per topic the schema name and encodings, the message count, the
// first KEEP (default 3) messages decoded and as hex, and any decode errors. Exits in the
// write callback so a large result is not cut at the pipe buffer.
'use strict';

const fs = require('fs');
const { McapStreamReader } = require('@mcap/core');
const { parse } = require('@foxglove/rosmsg');
const { plain } = require('./plain');
const { MessageReader } = require('@foxglove/rosmsg2-serialization');
const zstd = require('@foxglove/wasm-zstd');
const lz4 = require('@foxglove/wasm-lz4');

const keep = Number(process.argv[3] ?? 3);
const schemas = new Map();
const channels = new Map();
const readers = new Map();
const topics = {};
const errors = [];


async function main() {
  await Promise.all([zstd.isLoaded, lz4.isLoaded]);
  const reader = new McapStreamReader({
    validateCrcs: true,
    decompressHandlers: {
      zstd: (data, size) => zstd.decompress(data, Number(size)),
      lz4: (data, size) => lz4(data, Number(size)),
    },
  });
  reader.append(fs.readFileSync(process.argv[2]));
  for (let rec = reader.nextRecord(); rec !== undefined; rec = reader.nextRecord()) {
    if (rec.type === 'Schema' && !schemas.has(rec.id)) {
      schemas.set(rec.id, rec);
    } else if (rec.type === 'Channel' && !channels.has(rec.id)) {   // again in the summary
      const schema = schemas.get(rec.schemaId);
      channels.set(rec.id, rec);
      topics[rec.topic] = { schemaName: schema.name, schemaEncoding: schema.encoding,
        messageEncoding: rec.messageEncoding, count: 0, first: [] };
      try {
        readers.set(rec.id, new MessageReader(
          parse(new TextDecoder().decode(schema.data), { ros2: true })));
      } catch (e) {
        errors.push(`${rec.topic}: schema does not parse: ${e.message}`);
      }
    } else if (rec.type === 'Message') {
      const channel = channels.get(rec.channelId);
      const entry = topics[channel.topic];
      entry.count += 1;
      const r = readers.get(rec.channelId);
      try {
        const decoded = r ? plain(r.readMessage(rec.data)) : null;
        if (entry.first.length < keep) {
          entry.first.push({ hex: Buffer.from(rec.data).toString('hex'), decoded });
        }
      } catch (e) {
        if (errors.length < 20) errors.push(`${channel.topic}: decode failed: ${e.message}`);
      }
    }
  }
  const text = JSON.stringify({ done: reader.done(), topics, errors }) + '\n';
  process.stdout.write(text, () => process.exit(errors.length ? 1 : 0));
}

main();
