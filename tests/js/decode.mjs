// Decode every message of an MCAP log with the parsers the Foxglove app uses.
// Usage: node decode.mjs LOG.mcap  ->  JSON on stdout:
//   {schemas: {name: "ok" | error}, topics: {topic: {count, failed, first_ns, last_ns, stamps_sorted}}, errors: [...]}
// A schema that @foxglove/rosmsg rejects makes every message of its channels count as failed.
import { readFile } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import * as zstd from "@foxglove/wasm-zstd";

const path = process.argv[2];
const bytes = await readFile(path);
await zstd.isLoaded;
const readable = {
  size: async () => BigInt(bytes.byteLength),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (buffer, size) => zstd.decompress(buffer, Number(size)) },
});

const out = { schemas: {}, topics: {}, errors: [] };
const readers = new Map(); // channel id -> MessageReader | null
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  out.topics[channel.topic] = { count: 0, failed: 0, first_ns: null, last_ns: null, header_stamps: [] };
  try {
    const text = new TextDecoder().decode(schema.data);
    readers.set(id, new MessageReader(parse(text, { ros2: true })));
    out.schemas[schema.name] = "ok";
  } catch (err) {
    readers.set(id, null);
    out.schemas[schema.name] = String(err.message ?? err);
  }
}
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const entry = out.topics[channel.topic];
  const msgReader = readers.get(message.channelId);
  try {
    if (msgReader == null) throw new Error("schema not parsed");
    const msg = msgReader.readMessage(message.data);
    // a header stamp (or the clock's / first transform's) to compare with the other readers
    const stamp = msg.header?.stamp ?? msg.clock ?? msg.transforms?.[0]?.header?.stamp ?? msg.markers?.[0]?.header?.stamp;
    if (stamp != null) entry.header_stamps.push(stamp.sec * 1e9 + stamp.nanosec);
    entry.count += 1;
  } catch (err) {
    entry.failed += 1;
    if (out.errors.length < 10) out.errors.push(`${channel.topic}: ${err.message ?? err}`);
  }
  const t = Number(message.logTime);
  entry.first_ns ??= t;
  entry.last_ns = t;
}
process.stdout.write(JSON.stringify(out));
