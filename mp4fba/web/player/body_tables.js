// BodyDefTables as morph weights of the exported `Body` mesh (docs/gltf.md, extras.mp4fba.body
// .bodyDefTables): each table's keys are a polyline in the space of its BAPs' values, and a
// frame's values weigh the two keys of the piece nearest them, as the compositor's
// compositor/body.py key_weights does. Pure math over plain arrays, checked in node against
// values the Python function computed (test/fixtures/key_weights.json).

/**
 * The weight of each key of a table (they sum to 1) for the table's BAP values `values`:
 * the values go to the nearest point of the polyline `keys` (the first piece of equally near
 * ones), at t along that piece; its two keys weigh 1 - t and t, the others 0 (a table has
 * two keys or more).
 */
export function keyWeights(keys, values) {
  const weights = new Float64Array(keys.length);
  let piece = 0;
  let pieceT = 0;
  let nearest = Infinity;
  for (let k = 0; k + 1 < keys.length; k++) {
    const start = keys[k];
    const end = keys[k + 1];
    let length = 0;
    let dot = 0;
    for (let i = 0; i < values.length; i++) {
      const step = end[i] - start[i];
      length += step * step;
      dot += (values[i] - start[i]) * step;
    }
    const t = Math.min(Math.max(dot / (length > 0 ? length : 1), 0), 1);
    let distance = 0;
    for (let i = 0; i < values.length; i++) {
      const off = start[i] + t * (end[i] - start[i]) - values[i];
      distance += off * off;
    }
    distance = Math.sqrt(distance);
    if (distance < nearest) {
      nearest = distance;
      piece = k;
      pieceT = t;
    }
  }
  weights[piece] = 1 - pieceT;
  weights[piece + 1] = pieceT;
  return weights;
}

/** A table's BAP values in a frame of 296 BAP values (a BAP past the frame counts 0). */
export function tableValues(baps, frame) {
  return baps.map((number) => (number >= 1 && number <= frame.length ? frame[number - 1] : 0));
}

/**
 * The morph weights the BodyDefTables give for one frame of 296 BAP values:
 * Map(node -> Float64Array of its targetCounts.get(node) weights); targets no table names
 * weigh 0.
 */
export function bodyTableWeights(tables, frame, targetCounts) {
  const weights = new Map();
  for (const table of tables ?? []) {
    if (!weights.has(table.node)) weights.set(table.node, new Float64Array(targetCounts.get(table.node)));
    const out = weights.get(table.node);
    const w = keyWeights(table.keys, tableValues(table.baps, frame));
    table.targets.forEach((target, k) => { out[target] += w[k]; });
  }
  return weights;
}
