// Decode a radarcli MCAP output in TypeScript's ecosystem: @mcap/core, protobufjs from the
// embedded FileDescriptorSet, and @foxglove/schemas 2.1's JSON schemas (ajv).
const fs = require("fs");
const { McapStreamReader } = require("@mcap/core");
const fzstd = require("fzstd");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");
const Ajv2020 = require("ajv/dist/2020").default;
const Ajv = require("ajv").default;
const official = require("@foxglove/schemas/jsonschema");

const buf = fs.readFileSync(process.argv[2]);
const reader = new McapStreamReader({
  decompressHandlers: { zstd: (data, size) => fzstd.decompress(data, new Uint8Array(Number(size))) },
  validateCrcs: true,
});
reader.append(buf);
const schemas = new Map(), channels = new Map(), counts = {}, decoders = new Map();
const ajvOfficial = new Ajv({ strict: false }), ajvOwn = new Ajv2020({ strict: false });
let rec, errors = 0, pngs = 0;
while ((rec = reader.nextRecord())) {
  if (rec.type === "Schema") schemas.set(rec.id, rec);
  else if (rec.type === "Channel") channels.set(rec.id, rec);
  else if (rec.type === "Message") {
    const ch = channels.get(rec.channelId), sc = schemas.get(ch.schemaId);
    counts[ch.topic] = (counts[ch.topic] || 0) + 1;
    if (ch.messageEncoding === "protobuf") {
      let type = decoders.get(sc.id);
      if (!type) {
        const fds = descriptor.FileDescriptorSet.decode(sc.data);
        type = protobuf.Root.fromDescriptor(fds).lookupType(sc.name);
        decoders.set(sc.id, type);
      }
      const msg = type.decode(rec.data);
      if (sc.name === "foxglove.CompressedImage") {
        const magic = Buffer.from(msg.data.slice(0, 8)).toString("hex");
        if (msg.format !== "png" || magic !== "89504e470d0a1a0a") { errors++; console.log("bad png", magic); }
        pngs++;
      }
      if (sc.name === "foxglove.Grid") {
        const rs = msg.row_stride ?? msg.rowStride, cs = msg.cell_stride ?? msg.cellStride, cc = msg.column_count ?? msg.columnCount; const rows = msg.data.length / rs;
        if (!Number.isInteger(rows) || cs !== 1 || rs !== cc || msg.fields[0].name !== "level") { errors++; if (errors < 3) console.log("bad grid", JSON.stringify({rows, cellStride: msg.cellStride, rowStride: msg.rowStride, columnCount: msg.columnCount, fields: msg.fields, n: msg.data.length})); }
      }
    } else {
      const payload = JSON.parse(Buffer.from(rec.data).toString());
      const short = sc.name.replace("foxglove.", "");
      const validate = sc.name.startsWith("foxglove.")
        ? ajvOfficial.compile(official[short])
        : ajvOwn.compile(JSON.parse(Buffer.from(sc.data).toString()));
      if (!validate(payload)) { errors++; if (errors < 5) console.log(ch.topic, JSON.stringify(validate.errors)); }
    }
  }
}
console.log(JSON.stringify(counts), "pngs", pngs, "errors", errors, "done", reader.done());
process.exit(errors ? 1 : 0);
