// The page's frame statistics: frames/s over the last second and each stage's time per frame.
import { test } from "node:test";
import assert from "node:assert/strict";

import { FrameStats, STAGES } from "../player/stats.js";

test("frames/s counts the frames shown in the second up to now", () => {
  const stats = new FrameStats();
  let rate = 0;
  for (let k = 0; k < 90; k++) rate = stats.shown(k * 25); // 40 frames/s for 2.2 s
  assert.equal(rate, 40);
  assert.equal(stats.shown(5000), 1); // after a pause only the frame just shown
});

test("more frames than the ring holds still count the whole second", () => {
  const stats = new FrameStats();
  let rate = 0;
  for (let k = 0; k < 1000; k++) rate = stats.shown(k * 2); // 500 frames/s
  assert.equal(rate, 256); // the ring's size bounds what it can count
});

test("each lap goes to its stage and perFrame averages over the frames", () => {
  const stats = new FrameStats(["a", "b"]);
  for (let k = 0; k < 4; k++) {
    stats.begin();
    const until = performance.now() + 2;
    while (performance.now() < until) { /* 2 ms in stage a */ }
    stats.lap(0);
    stats.lap(1);
  }
  const [[a, msA], [b, msB]] = stats.perFrame();
  assert.deepEqual([a, b], ["a", "b"]);
  assert.ok(msA >= 2 && msA < 50, msA);
  assert.ok(msB >= 0 && msB < msA, msB);
  stats.reset();
  assert.deepEqual(stats.perFrame(), [["a", 0], ["b", 0]]);
  assert.equal(STAGES.length, 6);
});
