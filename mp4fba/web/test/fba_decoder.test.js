// The JavaScript FBA decoder against the reference streams: every .fba in ../shared/refstreams
// decodes to its .dec.txt character for character; broken streams fail with a bit offset.
import { test } from "node:test";
import assert from "node:assert/strict";
import { existsSync, readdirSync, readFileSync } from "node:fs";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";

import { decodeFba, FbaError, formatDecTxt, loadTables } from "../fba/index.js";

const REPO = resolve(dirname(fileURLToPath(import.meta.url)), "../../..");
const SHARED = process.env.MP4FBA_SHARED ?? join(REPO, "..", "shared");
const REFSTREAMS = join(SHARED, "refstreams");
const PARAMS = join(REPO, "mp4fba", "params");

const tables = await loadTables(async (name) => readFileSync(join(PARAMS, name), "utf8"));

function sharedMissing() {
  if (existsSync(REFSTREAMS)) return false;
  if (process.env.MP4FBA_REQUIRE_SHARED) {
    throw new Error(`${REFSTREAMS} is missing, and CI needs ../shared/ for this test`);
  }
  return "needs ../shared/refstreams, which only a project checkout has";
}

const skip = sharedMissing();
const streams = skip ? [] : readdirSync(REFSTREAMS).filter((n) => n.endsWith(".fba")).sort();

test("there are reference streams to decode", { skip }, () => {
  assert.ok(streams.length >= 31, `only ${streams.length} streams in ${REFSTREAMS}`);
});

for (const name of streams) {
  // a BAP stream without __std was made with the visage step table (the reference streams' README)
  const bapSteps = name.includes("__bq") && !name.includes("__std") ? "visage" : "std";
  test(`${name} decodes to its .dec.txt`, () => {
    const decoded = decodeFba(readFileSync(join(REFSTREAMS, name)), tables, { bapSteps });
    const expected = readFileSync(join(REFSTREAMS, name.replace(/\.fba$/, ".dec.txt")), "utf8");
    assert.equal(formatDecTxt(decoded, name), expected);
  });
}

test("every truncation of a stream fails with an FbaError that names a bit", { skip }, () => {
  const data = readFileSync(join(REFSTREAMS, "xface_joy__fq04.fba"));
  for (let length = 0; length < data.length; length += 7) {
    assert.throws(() => decodeFba(data.subarray(0, length), tables), (error) => {
      assert.ok(error instanceof FbaError, `${length} bytes: ${error}`);
      assert.ok(Number.isInteger(error.bit) && error.bit >= 0 && error.bit <= length * 8);
      assert.match(error.message, /^bit \d+ \(byte \d+, bit \d\): .+ \[.+\]$/);
      return true;
    });
  }
});

test("flipped bits decode or fail only with an FbaError", { skip }, () => {
  const data = readFileSync(join(REFSTREAMS, "vreng_hi__bq04.fba"));
  let failures = 0;
  for (let bit = 32; bit < data.length * 8; bit += 13) {
    const copy = Uint8Array.from(data);
    copy[bit >> 3] ^= 0x80 >> (bit & 7);
    try {
      decodeFba(copy, tables, { bapSteps: "visage" });
    } catch (error) {
      assert.ok(error instanceof FbaError, `bit ${bit}: ${error.stack}`);
      failures += 1;
    }
  }
  assert.ok(failures > 0);
});

test("a stream that does not start with the object start code is refused at bit 0", () => {
  assert.throws(() => decodeFba(new Uint8Array([0, 0, 1, 0xb6, 0, 0, 0, 0]), tables),
    (error) => error instanceof FbaError && error.bit === 0 &&
      /starts with 0x000001B6/.test(error.sentence));
  assert.throws(() => decodeFba(new Uint8Array([0, 0, 1]), tables),
    (error) => error instanceof FbaError && /shorter than its 32-bit start code/.test(error.message));
});
