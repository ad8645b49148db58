// Decoder of the FBA elementary stream, predictive mode (14496-2 FBA): start codes, the
// fba_object_plane header, the FAP and BAP I-frame headers with their masks and ranges, the
// arithmetic-coded segments and the reconstruction. It reads what mp4fba/fba/decoder.py reads
// and gives the same values, frame by frame; bad input throws FbaError with the bit offset.

import { AdaptiveModel, bitAt, decodePart } from "./arith.js";
import { FbaError } from "./errors.js";
import {
  NUM_BAPS, NUM_FAPS, DEFAULT_BAP_RANGE, bapScaler, expressionModels, fapScaler, rangeLimit,
  visemeModels,
} from "./tables.js";

export const FBA_OBJECT_START_CODE = 0x000001ba;
export const FBA_OBJECT_PLANE_START_CODE = 0x000001bb;
export const END_CODE = 0x000001b1;
const LEGACY_OBJECT_START_CODE = 0x00000101;
const LEGACY_PLANE_START_CODE = 0x00000103;
const PLANE_START_CODES = new Set([FBA_OBJECT_PLANE_START_CODE, LEGACY_PLANE_START_CODE]);
const OBJECT_START_CODES = new Set([FBA_OBJECT_START_CODE, LEGACY_OBJECT_START_CODE]);
const KNOWN_CODES = new Set([END_CODE, ...PLANE_START_CODES, ...OBJECT_START_CODES]);
const DEFAULT_FRAME_RATE = 30;
const RANGE_LISTS = ["i_max", "i_min", "p_max", "p_min"];
const INT_MIN = -2147483648;

const hex8 = (word) => "0x" + word.toString(16).toUpperCase().padStart(8, "0");

/** Decoder state of the FAP or the BAP part, set by its last I frame. */
class Part {
  constructor(ranges) {
    this.quant = -1;
    this.mask = null;
    this.coded = [];
    this.ranges = ranges; // {i_max, i_min, p_max, p_min}: Int32Array by parameter number
    this.viseme = null;
    this.expression = null;
    this.fixedViseme = 0;
    this.fixedExpression = [0, 0];
  }
}

/**
 * Decode a whole FBA stream. `tables` from loadTables(); `bapSteps` "std" or "visage" (the
 * stream does not say which step table its encoder used). Returns
 * { fps, frames: [FrameInfo], face: {mask, values, viseme, expression} | null, body | null,
 *   endBit, hasPlaneStartCodes } with one row of each array per plane.
 */
export function decodeFba(bytes, tables, { bapSteps = "std" } = {}) {
  if (!(bapSteps in tables.bapSteps)) {
    throw new Error(`unknown BAP step table '${bapSteps}': use std or visage`);
  }
  return new Decoder(bytes, tables, bapSteps).run();
}

class Decoder {
  constructor(bytes, tables, bapSteps) {
    this.data = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
    this.nbits = this.data.length * 8;
    this.t = tables;
    this.bapStepTable = tables.bapSteps[bapSteps];
    const fapRanges = {
      i_max: Int32Array.from(tables.defaultFapIRange), i_min: Int32Array.from(tables.defaultFapIRange),
      p_max: Int32Array.from(tables.defaultFapPRange), p_min: Int32Array.from(tables.defaultFapPRange),
    };
    const bapRanges = {};
    for (const key of RANGE_LISTS) bapRanges[key] = new Int32Array(NUM_BAPS + 1).fill(DEFAULT_BAP_RANGE);
    this.face = new Part(fapRanges);
    this.body = new Part(bapRanges);
    this.frameRate = [0, 0, 0];
    this.rateSent = false;
    this.trueRate = DEFAULT_FRAME_RATE;
    this.firstRate = null;
    this.refRate = DEFAULT_FRAME_RATE;
    this.clockMs = 0;
    this.refNext = 0;
    this.number = 0;
    this.hasFaps = false;
    this.hasBaps = false;
    this.suspect = null;
    this.faceRows = [];
    this.bodyRows = [];
  }

  // -- bits ---------------------------------------------------------------------------------
  bits(pos, n) {
    if (pos + n > this.nbits) throw new FbaError("the stream ends inside a plane", this.nbits);
    let value = 0;
    for (let i = 0; i < n; i++) value = value * 2 + bitAt(this.data, pos + i);
    return value;
  }

  word(byte) {
    const d = this.data;
    return ((d[byte] << 24) | (d[byte + 1] << 16) | (d[byte + 2] << 8) | d[byte + 3]) >>> 0;
  }

  marker(pos) {
    if (this.bits(pos, 1) !== 1) throw new FbaError("marker_bit is '0'; it must be '1'", pos);
    return pos + 1;
  }

  /** nextbits_bytealigned(): a start code after valid next_start_code() stuffing, if any. */
  alignedCode(pos) {
    let aligned = (pos + 7) & ~7;
    if (aligned === pos) {
      aligned = pos + 8; // already aligned: the stuffing is a whole byte 0x7F
      if (pos + 32 <= this.nbits && KNOWN_CODES.has(this.word(pos >> 3))) {
        throw new FbaError("a start code follows without next_start_code() stuffing " +
          "(a byte 0x7F must come first when the stream is byte-aligned)", pos,
        "14496-2 next_start_code");
      }
    }
    if (aligned + 32 > this.nbits) return [null, pos];
    const word = this.word(aligned >> 3);
    if (!KNOWN_CODES.has(word)) return [null, pos];
    const n = aligned - pos;
    const stuffing = this.bits(pos, n);
    if (stuffing !== 2 ** (n - 1) - 1) {
      this.suspect = new FbaError(`the ${n} bits before the start code ${hex8(word)} at bit ` +
        `${aligned} are ${stuffing.toString(2).padStart(n, "0")}, which is neither ` +
        "next_start_code() stuffing (a '0' then '1's up to the byte boundary) nor a plane", pos,
      "14496-2 next_start_code");
      return [null, pos];
    }
    return [word, aligned + 32];
  }

  // -- stream -------------------------------------------------------------------------------
  run() {
    if (this.nbits < 32) {
      throw new FbaError("the stream is shorter than its 32-bit start code", this.nbits);
    }
    const first = this.word(0);
    if (!OBJECT_START_CODES.has(first)) {
      throw new FbaError(`the stream starts with ${hex8(first)}, not with the ` +
        "fba_object_start_code 0x000001BA", 0);
    }
    let pos = 32;
    const frames = [];
    let hasStartCodes = false;
    let endBit;
    for (;;) {
      let startCodeAt = null;
      if (pos >= this.nbits) {
        throw new FbaError("the stream ends without the end code 0x000001B1", this.nbits);
      }
      const [code, after] = this.alignedCode(pos);
      if (code !== null) {
        if (code === END_CODE) {
          endBit = after - 32;
          break;
        }
        if (PLANE_START_CODES.has(code)) {
          startCodeAt = after - 32;
          hasStartCodes = true;
          pos = after;
        } else {
          throw new FbaError("a second fba_object_start_code inside the stream", after - 32);
        }
      }
      let info;
      if (this.suspect !== null) {
        const suspect = this.suspect;
        this.suspect = null;
        try {
          info = this.plane(pos, frames.length);
        } catch (error) {
          if (error instanceof FbaError) throw suspect;
          throw error;
        }
      } else {
        info = this.plane(pos, frames.length);
      }
      info.startCodeOffset = startCodeAt;
      frames.push(info);
      pos = info.bitOffset + info.bitLength;
    }
    if (frames.length === 0) throw new FbaError("the stream holds no fba_object_plane", 32);
    return {
      fps: this.firstRate ?? DEFAULT_FRAME_RATE,
      frames,
      face: this.hasFaps ? rowsToArrays(this.faceRows, NUM_FAPS, true) : null,
      body: this.hasBaps ? rowsToArrays(this.bodyRows, NUM_BAPS, false) : null,
      endBit,
      hasPlaneStartCodes: hasStartCodes,
    };
  }

  // -- plane --------------------------------------------------------------------------------
  plane(pos, index) {
    const header = this.planeHeader(pos);
    const { isIntra, paramset, skip } = header;
    if (paramset === 0) {
      throw new FbaError("fba_paramset_mask is 0: the plane carries neither FAPs nor BAPs",
        pos + 1);
    }
    const timeCode = isIntra ? this.temporal(header.temporal, pos) : null;
    const info = {
      index, number: this.number, isIntra, paramset, ptsMs: 0, refPts: 0, bitOffset: pos,
      bitLength: 0, startCodeOffset: null, fapQuant: -1, bapQuant: -1, frameRate: 0,
      seconds: 0, frequencyOffset: 0, skip, timeCode,
    };
    this.timestamps(info, paramset);
    this.number += 1 + skip;
    let p = header.next;
    if (paramset & 1) {
      p = this.fapPart(p, isIntra);
      this.hasFaps = true;
    }
    if (paramset & 2) {
      p = this.bapPart(p, isIntra);
      this.hasBaps = true;
    }
    this.rows(paramset);
    info.fapQuant = this.face.quant;
    info.bapQuant = this.body.quant;
    [info.frameRate, info.seconds, info.frequencyOffset] = this.frameRate;
    info.bitLength = p - pos;
    return info;
  }

  /** The fields of fba_object_plane_header, read before any of them is acted on. */
  planeHeader(pos) {
    let p = pos;
    const isIntra = this.bits(p, 1) === 1;
    const paramset = this.bits(p + 1, 2);
    p += 3;
    let temporal = null;
    if (isIntra) {
      temporal = { frameRate: null, timeCode: null };
      const isFrameRate = this.bits(p, 1);
      p += 1;
      if (isFrameRate) {
        temporal.frameRate = [this.bits(p, 8), this.bits(p + 8, 4), this.bits(p + 12, 1)];
        p += 13;
      }
      const isTimeCode = this.bits(p, 1);
      p += 1;
      if (isTimeCode) {
        const hours = this.bits(p, 5);
        const minutes = this.bits(p + 5, 6);
        this.marker(p + 11);
        temporal.timeCode = [hours, minutes, this.bits(p + 12, 6)];
        p += 18;
      }
    }
    const skipFrames = this.bits(p, 1);
    p += 1;
    let skip = 0;
    if (skipFrames) {
      for (;;) {
        const n = this.bits(p, 4);
        p += 4;
        skip += n;
        if (n !== 15) break;
      }
    }
    return { isIntra, paramset, temporal, skip, next: p };
  }

  /** Take the frame rate and time code of an I-frame header; returns the time code. */
  temporal({ frameRate, timeCode }, planeStart) {
    if (frameRate !== null) {
      const [rateField, seconds, offset] = frameRate;
      this.frameRate = frameRate;
      let rate = rateField + seconds / 16;
      if (offset) rate *= 1000 / 1001;
      if (rate <= 0) {
        throw new FbaError("frame_rate and seconds are both 0: a frame rate of 0",
          planeStart + 4);
      }
      this.trueRate = rate;
      if (this.firstRate === null) this.firstRate = rate;
      this.rateSent = true;
    } else if (!this.rateSent) {
      this.frameRate = [DEFAULT_FRAME_RATE, 0, 0];
    }
    if (timeCode === null) return null;
    const [hours, minutes, secs] = timeCode;
    if (minutes > 59 || secs > 59 || hours > 23) {
      throw new FbaError(`time code ${hours}:${minutes}:${secs} is not a time of day`,
        planeStart);
    }
    return timeCode;
  }

  /** Our pts (exact rate, time code) and the reference decoder's (docs/reference/standards.md). */
  timestamps(info, paramset) {
    if (info.isIntra) {
      const [r, c, o] = this.frameRate;
      const refRate = (paramset & 1 || this.hasFaps) ? (o ? 0 : r + c / 16) : r;
      this.refRate = this.rateSent ? refRate : DEFAULT_FRAME_RATE;
    }
    if (info.timeCode !== null) {
      const [h, m, s] = info.timeCode;
      this.clockMs = (3600 * h + 60 * m + s) * 1000;
      this.refNext = this.clockMs;
    }
    info.ptsMs = this.clockMs;
    info.refPts = cInt(this.refNext);
    this.clockMs += ((info.skip + 1) * 1000) / this.trueRate;
    this.refNext += (info.skip + 1) * (this.refRate ? 1000 / this.refRate : Infinity);
  }

  // -- I-frame part headers -----------------------------------------------------------------
  /** fap_quant or bap_quant, the group masks, gender and coding type, the range flags. */
  partHeader(p, groups, isFap) {
    const quant = this.bits(p, 5);
    p += 5;
    const count = isFap ? NUM_FAPS : NUM_BAPS;
    const mask = new Uint8Array(count);
    for (const group of groups) {
      p = this.marker(p);
      const typeAt = p;
      const type = this.bits(p, 2);
      p += 2;
      if (!isFap && type === 2) {
        throw new FbaError("bap_mask_type is 2, which is not allowed (0, 1 or 3 only)", typeAt);
      }
      if (type === 3) {
        for (const n of group) mask[n - 1] = 1;
      } else if (type === 1 || (isFap && type === 2)) {
        const bits = this.bits(p, group.length);
        p += group.length;
        group.forEach((n, j) => { mask[n - 1] = (bits >> (group.length - 1 - j)) & 1; });
      }
    }
    p += 1; // suggested_gender
    const codingType = this.bits(p, 1);
    p += 1;
    if (codingType === 1) {
      throw new FbaError("coding_type is 1 (DCT segments): the syntax of the DCT mode of " +
        "14496-2 is not available to this implementation, so the stream cannot be decoded; " +
        "only predictive (arithmetic-coded) mode is supported", p - 1, "14496-2 FBA coding_type");
    }
    const flags = [];
    for (let k = 0; k < 4; k++) flags.push(this.bits(p + k, 1));
    return { quant, mask, flags, next: p + 4 };
  }

  /** The new min/max range lists the flags announce (decode_new_minmax). */
  rangeLists(p, part, groups, mask, flags) {
    for (let k = 0; k < 4; k++) {
      if (!flags[k]) continue;
      const target = part.ranges[RANGE_LISTS[k]];
      let size = 0;
      for (const group of groups) {
        size += Math.ceil(group.length / 4) + 5 * group.filter((n) => mask[n - 1]).length;
      }
      if (p + size > this.nbits) throw new FbaError("the stream ends inside a plane", this.nbits);
      for (const group of groups) {
        for (let j = 0; j < group.length; j++) {
          if (j % 4 === 0) {
            if (this.bits(p, 1) !== 1) {
              throw new FbaError("marker_bit before a range value is '0'; it must be '1'", p);
            }
            p += 1;
          }
          if (mask[group[j] - 1]) {
            target[group[j]] = this.bits(p, 5);
            p += 5;
          }
        }
      }
    }
    return p;
  }

  fapPart(p, intra) {
    const part = this.face;
    if (intra) {
      const head = this.partHeader(p, this.t.fapGroups, true);
      p = this.rangeLists(head.next, part, this.t.fapRangeGroups, head.mask, head.flags);
      part.quant = head.quant;
      part.mask = head.mask;
      part.viseme = head.mask[0] ? [0, 0, 0] : null;
      part.expression = head.mask[1] ? [0, 0, 0, 0] : null;
      const coded = this.t.fapCodingOrder.filter((n) => head.mask[n - 1]);
      const steps = coded.map((n) => (this.t.fapStep[n - 1] * head.quant) || 1);
      this.setupModels(part, coded, fapScaler(head.quant), steps, true);
    } else if (part.mask === null) {
      throw new FbaError("a P plane carries FAPs before any I plane has sent them", p);
    }
    return this.partData(part, p, intra);
  }

  bapPart(p, intra) {
    const part = this.body;
    if (intra) {
      const head = this.partHeader(p, this.t.bapGroups, false);
      p = this.rangeLists(head.next, part, this.t.bapGroups, head.mask, head.flags);
      part.quant = head.quant;
      part.mask = head.mask;
      const coded = this.t.bapCodingOrder.filter((n) => head.mask[n - 1]);
      const scale = this.t.bapPredScale[head.quant];
      const steps = coded.map((n) => (this.bapStepTable[n - 1] * scale) || 1);
      this.setupModels(part, coded, bapScaler(this.t, head.quant), steps, false);
    } else if (part.mask === null) {
      throw new FbaError("a P plane carries BAPs before any I plane has sent them", p);
    }
    return this.partData(part, p, intra);
  }

  /** Models of an I frame and the P frames after it: viseme, expression, then low-level. */
  setupModels(part, coded, scaler, steps, isFap) {
    const r = part.ranges;
    const iMin = coded.map((n) => rangeLimit(r.i_min[n], scaler));
    const iMax = coded.map((n) => rangeLimit(r.i_max[n], scaler));
    const pMin = coded.map((n) => rangeLimit(r.p_min[n], scaler));
    const pMax = coded.map((n) => rangeLimit(r.p_max[n], scaler));
    const iSegments = [];
    const pSegments = [];
    const gaps = [];
    if (isFap) {
      const q = part.quant;
      if (part.viseme !== null) {
        const m = visemeModels(q);
        iSegments.push(m.iSizes.slice());
        pSegments.push(m.pSizes.map((n) => new AdaptiveModel(n)));
        gaps.push(1);
      }
      if (part.expression !== null) {
        const m = expressionModels(q);
        iSegments.push(m.iSizes.slice());
        pSegments.push(m.pSizes.map((n) => new AdaptiveModel(n)));
        gaps.push(2);
      }
    }
    iSegments.push(coded.map((_, k) => iMax[k] + iMin[k] + 1));
    pSegments.push(coded.map((_, k) => new AdaptiveModel(pMax[k] + pMin[k] + 1)));
    gaps.push(0);
    part.coded = coded;
    part.iSegments = iSegments;
    part.pSegments = pSegments;
    part.gaps = gaps;
    part.iOffsets = Int32Array.from(iMin);
    part.pOffsets = Int32Array.from(pMin);
    part.steps = Int32Array.from(steps);
    part.recon = new Int32Array(coded.length);
  }

  /** The coded data of a part: its segments and fixed bits, then the reconstruction. */
  partData(part, p, intra) {
    const { symbols, fixed, end } = decodePart(this.data, this.nbits, p,
      intra ? part.iSegments : part.pSegments, part.gaps);
    const q = part.quant;
    const mult = q || 1;
    let k = 0;
    let g = 0;
    if (part.viseme !== null) {
      const sym = symbols[k++];
      if (intra) {
        part.viseme = [sym[0], sym[1], sym[2] * mult];
      } else {
        const o = visemeModels(q).pOffsets;
        const v = part.viseme;
        part.viseme = [v[0] + sym[0] - o[0], v[1] + sym[1] - o[1], v[2] + (sym[2] - o[2]) * mult];
      }
      part.fixedViseme = fixed[g++];
    }
    if (part.expression !== null) {
      const sym = symbols[k++];
      if (intra) {
        part.expression = [sym[0], sym[1] * mult, sym[2], sym[3] * mult];
      } else {
        const o = expressionModels(q).pOffsets;
        const e = part.expression;
        part.expression = [e[0] + sym[0] - o[0], e[1] + (sym[1] - o[1]) * mult,
          e[2] + sym[2] - o[2], e[3] + (sym[3] - o[3]) * mult];
      }
      part.fixedExpression = [fixed[g], fixed[g + 1]];
    }
    const levels = symbols[k];
    const recon = part.recon;
    if (intra) {
      for (let j = 0; j < levels.length; j++) recon[j] = (levels[j] - part.iOffsets[j]) * part.steps[j];
    } else {
      for (let j = 0; j < levels.length; j++) recon[j] += (levels[j] - part.pOffsets[j]) * part.steps[j];
    }
    return end;
  }

  // -- output rows --------------------------------------------------------------------------
  rows(paramset) {
    const face = this.face;
    if (paramset & 1) {
      const values = new Int32Array(NUM_FAPS);
      face.coded.forEach((n, j) => { values[n - 1] = face.recon[j]; });
      const vis = face.viseme !== null ? [...face.viseme, face.fixedViseme] : [0, 0, 0, 0];
      const expr = face.expression !== null ? [...face.expression, ...face.fixedExpression]
        : [0, 0, 0, 0, 0, 0];
      this.faceRows.push([face.mask, values, vis, expr]);
    } else {
      this.faceRows.push(null);
    }
    const body = this.body;
    if (paramset & 2) {
      const values = new Int32Array(NUM_BAPS);
      body.coded.forEach((n, j) => { values[n - 1] = body.recon[j]; });
      this.bodyRows.push([body.mask, values]);
    } else {
      this.bodyRows.push(null);
    }
  }
}

/** Per-frame rows as one flat typed array per field (row i at i * width). */
function rowsToArrays(rows, width, isFace) {
  const n = rows.length;
  const mask = new Uint8Array(n * width);
  const values = new Int32Array(n * width);
  const viseme = isFace ? new Int32Array(n * 4) : null;
  const expression = isFace ? new Int32Array(n * 6) : null;
  rows.forEach((row, i) => {
    if (row === null) return;
    mask.set(row[0], i * width);
    values.set(row[1], i * width);
    if (isFace) {
      viseme.set(row[2], i * 4);
      expression.set(row[3], i * 6);
    }
  });
  const out = { frames: n, width, mask, values };
  if (isFace) Object.assign(out, { viseme, expression });
  return out;
}

/** C's (int) of a double on x86: truncation, and INT_MIN for inf, NaN or out of range. */
function cInt(x) {
  if (!Number.isFinite(x) || !(x > -2147483648 && x < 2147483648)) return INT_MIN;
  return Math.trunc(x);
}
