// The `.dec.txt` listing of a decoded stream, character for character as the reference
// streams' decoder writes it (docs/reference/standards.md; mp4fba/fba/dectxt.py).

const HEADER =
  "# FRAME <n> intra=<0|1> set=<paramset> pts=<ms> fap_quant bap_quant frame_rate seconds " +
  "freq_offset skip\n" +
  "# FAPMASK <68>; FAP <n> <values: [v1 v2 blend def] [e1 i1 e2 i2 init def] llFAPs...>\n" +
  "# BAPMASK <296>; BAP <n> <values of masked BAPs in index order>\n";

/** The .dec.txt text of a decoded stream; `streamName` is the .fba file name it names. */
export function formatDecTxt(decoded, streamName) {
  const lines = [`# fbaref decode of ${streamName}\n`, HEADER];
  const { face, body } = decoded;
  decoded.frames.forEach((info, i) => {
    const n = info.number;
    lines.push(`FRAME ${n} intra=${info.isIntra ? 1 : 0} set=${info.paramset} ` +
      `pts=${info.refPts} fap_quant=${info.fapQuant} bap_quant=${info.bapQuant} ` +
      `frame_rate=${info.frameRate} seconds=${info.seconds} ` +
      `freq_offset=${info.frequencyOffset} skip=${info.skip}\n`);
    if (info.paramset & 1 && face !== null) {
      const mask = face.mask.subarray(i * 68, (i + 1) * 68);
      const row = face.values.subarray(i * 68, (i + 1) * 68);
      const values = [];
      if (mask[0]) values.push(...face.viseme.subarray(i * 4, i * 4 + 4));
      if (mask[1]) values.push(...face.expression.subarray(i * 6, i * 6 + 6));
      for (let k = 2; k < 68; k++) if (mask[k]) values.push(row[k]);
      lines.push(`FAPMASK ${Array.from(mask).join(" ")}\n`);
      lines.push(["FAP", n, ...values].join(" ") + "\n");
    }
    if (info.paramset & 2 && body !== null) {
      const mask = body.mask.subarray(i * 296, (i + 1) * 296);
      const row = body.values.subarray(i * 296, (i + 1) * 296);
      const values = [];
      for (let k = 0; k < 296; k++) if (mask[k]) values.push(row[k]);
      lines.push(`BAPMASK ${Array.from(mask).join(" ")}\n`);
      lines.push(["BAP", n, ...values].join(" ") + "\n");
    }
  });
  return lines.join("");
}
