// The page's BodyDefTable key weights are the compositor's: fixtures/key_weights.json holds
// what compositor/body.py key_weights gives (written by `python -m tests.web_key_weights`).
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";

import { bodyTableWeights, keyWeights, tableValues } from "../player/body_tables.js";

const fixture = JSON.parse(readFileSync(new URL("./fixtures/key_weights.json", import.meta.url)));

function frameOf(values) {
  const frame = new Float64Array(296);
  for (const [number, value] of Object.entries(values)) frame[Number(number) - 1] = value;
  return frame;
}

test("every case's key weights are the compositor's", () => {
  let checked = 0;
  for (const { what, baps, keys, frames } of fixture.cases) {
    for (const { frame, weights } of frames) {
      const got = keyWeights(keys, tableValues(baps, frameOf(frame)));
      assert.equal(got.length, weights.length, what);
      got.forEach((w, k) => assert.ok(Math.abs(w - weights[k]) < 1e-12,
        `${what}, frame ${JSON.stringify(frame)}: key ${k} weighs ${w}, not ${weights[k]}`));
      checked++;
    }
  }
  assert.ok(checked > 50);
});

test("a BAP the frame does not hold counts 0", () => {
  assert.deepEqual(tableValues([3, 300], [1, 2, 7]), [7, 0]);
});

test("the tables' weights land on their targets of the node, the other targets weigh 0", () => {
  const tables = [
    { node: 4, baps: [188], keys: [[0], [1000]], targets: [1, 2] },
    { node: 4, baps: [38], keys: [[0], [80000], [160000]], targets: [3, 4, 5] },
  ];
  const frame = new Float64Array(296);
  frame[187] = 250;
  frame[37] = 120000;
  const weights = bodyTableWeights(tables, frame, new Map([[4, 7]]));
  assert.deepEqual([...weights.keys()], [4]);
  assert.deepEqual(Array.from(weights.get(4)), [0, 0.75, 0.25, 0, 0.5, 0.5, 0]);
  assert.equal(bodyTableWeights(undefined, frame, new Map()).size, 0);
});
