#!/usr/bin/env node
// node mp4fba/web/player/pose_cli.js AVATAR.glb STREAM.fba [--bap-steps T] [FRAME...]
// Prints JSON: per decoded frame the 68 FAP amplitudes and 296 BAP values the page shows, and
// for the FRAMEs asked the morph weights per node (face targets, the Body's BodyDefTable
// targets) and rotations per node (tests compare them
// with the compositor's).
import { readFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

import { decodeFba, loadTables } from "../fba/index.js";
import { bodyTableWeights } from "./body_tables.js";
import { glbJson, restTransforms, targetCounts } from "./glbjson.js";
import { bodyPose, facePose } from "./rig.js";
import { bodyValues, faceAmplitudes, parseHighLevel } from "./timeline.js";

const PACKAGE = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const args = process.argv.slice(2);
const [glbPath, fbaPath] = args;
let bapSteps = "std";
const frames = [];
for (let i = 2; i < args.length; i++) {
  if (args[i] === "--bap-steps") bapSteps = args[++i];
  else frames.push(Number(args[i]));
}
const tables = await loadTables(async (n) => readFileSync(join(PACKAGE, "params", n), "utf8"));
const highLevel = parseHighLevel(
  readFileSync(join(PACKAGE, "compositor", "data", "highlevel.tsv"), "utf8"),
  readFileSync(join(PACKAGE, "tts", "viseme_poses.tsv"), "utf8"));
const gltf = glbJson(readFileSync(glbPath));
const map = gltf.extras.mp4fba;
const decoded = decodeFba(readFileSync(fbaPath), tables, { bapSteps });
const amplitudes = decoded.face ? faceAmplitudes(decoded.face, highLevel) : null;
const baps = decoded.body ? bodyValues(decoded.body) : null;
const rest = restTransforms(gltf);
const counts = targetCounts(gltf);
const poses = {};
for (const k of frames) {
  const pose = { weights: {}, rotations: {}, translations: {} };
  if (amplitudes && map.face) {
    const face = facePose(map.face, amplitudes.subarray(k * 68, (k + 1) * 68), rest, counts);
    for (const [node, w] of face.weights) pose.weights[node] = Array.from(w);
    for (const [node, t] of face.nodes) pose.rotations[node] = t.rotation;
  }
  if (baps && map.body) {
    const frame = baps.subarray(k * 296, (k + 1) * 296);
    for (const [node, w] of bodyTableWeights(map.body.bodyDefTables, frame, counts)) {
      pose.weights[node] = Array.from(w);
    }
    for (const [node, t] of bodyPose(map.body, frame, rest)) {
      pose.rotations[node] = t.rotation;
      pose.translations[node] = t.translation;
    }
  }
  poses[k] = pose;
}
const rows = (array, width) => array
  ? Array.from({ length: array.length / width }, (_, i) => Array.from(array.subarray(i * width, (i + 1) * width)))
  : null;
process.stdout.write(JSON.stringify({ fps: decoded.fps, amplitudes: rows(amplitudes, 68),
  baps: rows(baps, 296), poses }));
