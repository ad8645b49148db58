// Where the page's time goes: each shown frame's script time split into stages with
// performance.now(), summed until someone reads and resets them (the benchmark does), and the
// frames/s the page prints. Laps instead of callbacks, so a frame allocates nothing.

export const STAGES = ["timeline", "face weights", "morph", "skeleton", "render", "page text"];

export class FrameStats {
  constructor(stages = STAGES) {
    this.stages = stages;
    this.reset();
    this.stamps = new Float64Array(256); // rAF times of the last frames, a ring (to 256/s)
    this.head = 0;
    this.count = 0;
  }

  /** Forget the sums (not the frames/s window). */
  reset() {
    this.totals = new Float64Array(this.stages.length);
    this.frames = 0;
    this.mark = 0;
  }

  /** A shown frame starts. */
  begin() {
    this.frames += 1;
    this.mark = performance.now();
  }

  /** The time since the last mark goes to `stage` (an index into STAGES). */
  lap(stage) {
    const now = performance.now();
    this.totals[stage] += now - this.mark;
    this.mark = now;
  }

  /** [stage name, milliseconds per frame] of each stage since the last reset. */
  perFrame() {
    return this.stages.map((name, i) => [name, this.frames ? this.totals[i] / this.frames : 0]);
  }

  /** Note a frame shown at rAF time `now`; the frames shown in the second up to it. */
  shown(now) {
    this.stamps[this.head] = now;
    this.head = (this.head + 1) % this.stamps.length;
    this.count = Math.min(this.count + 1, this.stamps.length);
    let n = 0;
    for (let k = 1; k <= this.count; k++) {
      const at = this.stamps[(this.head - k + this.stamps.length) % this.stamps.length];
      if (now - at >= 1000) break;
      n += 1;
    }
    return n;
  }
}

export const TIMELINE = 0;
export const FACE_WEIGHTS = 1;
export const MORPH = 2;
export const SKELETON = 3;
export const RENDER = 4;
export const PAGE_TEXT = 5;
