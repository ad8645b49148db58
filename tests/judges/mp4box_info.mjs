// Prints what GPAC's JavaScript MP4Box (mp4box.js) reads from an MP4 file, as one JSON line:
// its parse error, if any, each track (type, codec, sample count, video size), the type of
// each track's first sample entry, and each track's samples from its sample tables (size,
// decoding time in media ticks, sync flag). Usage: node mp4box_info.mjs FILE.mp4
import { readFileSync } from "node:fs";
import * as MP4Box from "mp4box";

const data = readFileSync(process.argv[2]);
const buffer = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
buffer.fileStart = 0;
const file = MP4Box.createFile();
let info = null;
let error = null;
file.onReady = (found) => { info = found; };
file.onError = (message) => { error = String(message); };
file.appendBuffer(buffer);
file.flush();
const tracks = (info ? info.tracks : []).map((t) => ({
  id: t.id, type: t.type, codec: t.codec, samples: t.nb_samples, video: t.video || null,
}));
const entries = file.moov
  ? file.moov.traks.map((t) => t.mdia.minf.stbl.stsd.entries[0].type) : [];
const samples = file.moov
  ? file.moov.traks.map((t) => (t.samples || []).map((s) => [s.size, s.dts, s.is_sync])) : [];
console.log(JSON.stringify({ error, tracks, entries, samples }));
