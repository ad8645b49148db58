// The picture: the exported avatar in three.js, lit and shaded as the reference compositor
// shades it (mp4fba/compositor/render.py: key, fill and rim lights, a specular highlight, a
// gamma of 1.15, sRGB vertex colours, a textured mesh's texel in place of its colour, back
// faces culled), seen by the compositor's camera.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { MeshoptSimplifier } from "meshoptimizer/meshopt_simplifier.js";

import { glbJson, restTransforms, targetCounts } from "./glbjson.js";
import { bodyTableWeights } from "./body_tables.js";
import { bodyPose, facePose } from "./rig.js";
import { FACE_WEIGHTS, MORPH, SKELETON } from "./stats.js";

THREE.ColorManagement.enabled = false; // colours go to the screen as the compositor writes them
export const BACKGROUND = [0.80, 0.84, 0.88];
// A mesh is drawn with the triangles of a simplified index (its own vertices, moved as always)
// whose surface stays within this many pixels of the full mesh's, seen from the camera:
// software WebGL pays for every triangle, and the head has many smaller than a pixel.
export const LOD_PIXELS = 0.5;

const VERTEX = `
#include <common>
#include <color_pars_vertex>
#include <morphtarget_pars_vertex>
#include <skinning_pars_vertex>
varying vec3 vNormalW;
varying vec3 vPositionW;
#ifdef TEXTURED
varying vec2 vUv;
#endif
void main() {
  #ifdef TEXTURED
  vUv = uv;
  #endif
  #include <color_vertex>
  #include <beginnormal_vertex>
  #include <morphnormal_vertex>
  #include <skinbase_vertex>
  #include <skinnormal_vertex>
  #include <begin_vertex>
  #include <morphtarget_vertex>
  #include <skinning_vertex>
  vec4 world = modelMatrix * vec4(transformed, 1.0);
  vPositionW = world.xyz;
  vNormalW = mat3(modelMatrix) * objectNormal;
  gl_Position = projectionMatrix * viewMatrix * world;
}`;

const FRAGMENT = `
#include <color_pars_fragment>
uniform vec3 eye;
varying vec3 vNormalW;
varying vec3 vPositionW;
#ifdef TEXTURED
uniform sampler2D image;
varying vec2 vUv;
#endif
void main() {
  #ifdef TEXTURED
  vec3 base = vColor.rgb * texture2D(image, vUv).rgb; // COLOR_0 is white: the texel alone
  #else
  vec3 base = vColor.rgb;
  #endif
  vec3 n = normalize(vNormalW);
  vec3 view = normalize(eye - vPositionW);
  vec3 key = normalize(vec3(0.45, 0.55, 0.75));
  vec3 fill = normalize(vec3(-0.6, 0.1, 0.5));
  vec3 rim = normalize(vec3(0.0, 0.4, -0.9));
  float diffuse = 0.72 * max(dot(n, key), 0.0) + 0.28 * max(dot(n, fill), 0.0)
                + 0.25 * max(dot(n, rim), 0.0);
  float spec = pow(max(dot(n, normalize(key + view)), 0.0), 40.0) * 0.18;
  vec3 color = base * (0.30 + diffuse) + vec3(spec);
  gl_FragColor = vec4(pow(clamp(color, 0.0, 1.0), vec3(1.0 / 1.15)), 1.0);
}`;

export class View {
  constructor(canvas) {
    // an opaque canvas whose buffer the browser may discard after showing it: the cheapest to
    // composite (the tests read it with toDataURL in the task that drew it)
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: false, alpha: false,
      preserveDrawingBuffer: false });
    this.renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
    this.renderer.setClearColor(new THREE.Color(...BACKGROUND), 1);
    this.scene = new THREE.Scene();
    this.scene.matrixWorldAutoUpdate = false; // pose() updates the matrices, once a frame
    this.camera = new THREE.PerspectiveCamera(24, canvas.width / canvas.height, 0.01, 100);
    this.material = new THREE.ShaderMaterial({
      vertexShader: VERTEX, fragmentShader: FRAGMENT, vertexColors: true,
      side: THREE.FrontSide, uniforms: { eye: { value: new THREE.Vector3() } },
    });
    this.texturedMaterials = new Map(); // a glTF baseColorTexture -> the material that samples it
    this.avatar = null;
  }

  /** The compositor's shading for a mesh: its texture's texels (when it has one) lit in place
   * of its vertex colours. The texels are used as stored, sRGB values, as the compositor does. */
  materialFor(texture) {
    if (!texture) return this.material;
    let material = this.texturedMaterials.get(texture);
    if (!material) {
      texture.colorSpace = THREE.NoColorSpace; // no sRGB decoding: the compositor samples bytes
      texture.needsUpdate = true;
      material = this.material.clone();
      material.defines = { TEXTURED: "" };
      material.uniforms = { eye: this.material.uniforms.eye, image: { value: texture } };
      this.texturedMaterials.set(texture, material);
    }
    return material;
  }

  /** Load the avatar (a .glb as ArrayBuffer) and give every mesh the compositor's shading. */
  async loadAvatar(buffer) {
    const json = glbJson(buffer);
    const gltf = await new GLTFLoader().parseAsync(buffer, "");
    if (this.avatar) this.scene.remove(this.avatar.root);
    for (const material of this.texturedMaterials.values()) material.dispose();
    this.texturedMaterials.clear();
    const nodes = await gltf.parser.getDependencies("node");
    const morphed = new Map(); // mesh object -> its CPU morph state
    const converted = new WeakSet();
    gltf.scene.traverse((object) => {
      if (object.isMesh) {
        object.material = this.materialFor(object.material.map ?? null);
        srgbColours(object.geometry, converted);
        object.frustumCulled = false;
        const morph = cpuMorph(object);
        if (morph) morphed.set(object, morph);
      }
    });
    this.scene.add(gltf.scene);
    this.scene.updateMatrixWorld();
    this.avatar = { root: gltf.scene, nodes, morphed, map: json.extras?.mp4fba ?? null,
      rest: restTransforms(json), targets: targetCounts(json) };
    return this.avatar;
  }

  /** Draw every mesh of the avatar with the fewest triangles that stay within LOD_PIXELS
   * of it from the camera (the full index still gives the morphed normals). */
  async simplify() {
    if (!this.avatar || !MeshoptSimplifier.supported) return;
    await MeshoptSimplifier.ready;
    const camera = this.camera;
    const height = this.renderer.domElement.height;
    const pixel = (2 * Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2)) / height; // at 1 m
    const errors = new Map(); // geometry -> the error (its own units) all its meshes allow
    const centre = new THREE.Vector3();
    this.avatar.root.traverse((mesh) => {
      const geometry = mesh.geometry;
      if (!mesh.isMesh || !geometry.index) return;
      geometry.userData.fullIndex ??= geometry.index;
      geometry.computeBoundingSphere();
      const { center, radius } = geometry.boundingSphere;
      const scale = mesh.matrixWorld.getMaxScaleOnAxis();
      centre.copy(center).applyMatrix4(mesh.matrixWorld);
      const nearest = Math.max(centre.distanceTo(camera.position) - radius * scale, camera.near);
      const error = (LOD_PIXELS * pixel * nearest) / scale;
      errors.set(geometry, Math.min(errors.get(geometry) ?? Infinity, error));
    });
    for (const [geometry, error] of errors) {
      // normals and colours count as much as positions: the shading stays as it was; a
      // texture coordinate counts as the distance one unit of it spans on the mesh (its size)
      const full = geometry.userData.fullIndex;
      const positions = Float32Array.from(geometry.attributes.position.array);
      const count = geometry.attributes.position.count;
      const uv = geometry.attributes.uv;
      const width = uv ? 8 : 6;
      const attributes = new Float32Array(count * width);
      for (let i = 0; i < count; i++) {
        for (let k = 0; k < 3; k++) {
          attributes[i * width + k] = geometry.attributes.normal?.getComponent(i, k) ?? 0;
          attributes[i * width + 3 + k] = geometry.attributes.color?.getComponent(i, k) ?? 0;
        }
        if (uv) {
          attributes[i * width + 6] = uv.getX(i);
          attributes[i * width + 7] = uv.getY(i);
        }
      }
      const size = 2 * geometry.boundingSphere.radius;
      const weights = uv ? [1, 1, 1, 1, 1, 1, size, size] : [1, 1, 1, 1, 1, 1];
      const [index] = MeshoptSimplifier.simplifyWithAttributes(Uint32Array.from(full.array),
        positions, 3, attributes, width, weights, geometry.userData.moved ?? null,
        0, error, ["LockBorder", "ErrorAbsolute"]);
      const kept = full.array.constructor === Uint16Array ? Uint16Array.from(index) : index;
      geometry.setIndex(new THREE.BufferAttribute(kept, 1));
    }
  }

  /** The compositor's camera: where it is, what it looks at, its vertical field of view. */
  setCamera({ eye, target, fovY }) {
    const distance = Math.hypot(eye[0] - target[0], eye[1] - target[1], eye[2] - target[2]);
    const camera = this.camera;
    camera.fov = fovY;
    camera.near = distance * 0.1;
    camera.far = distance * 4;
    camera.aspect = this.renderer.domElement.width / this.renderer.domElement.height;
    camera.position.set(...eye);
    camera.up.set(0, 1, 0);
    camera.lookAt(new THREE.Vector3(...target));
    camera.updateProjectionMatrix();
    this.material.uniforms.eye.value.set(...eye);
  }

  /**
   * Pose the avatar: 68 FAP amplitudes and 296 BAP values (either may be null; the BAPs turn
   * the joints and weigh the Body mesh's BodyDefTable targets); `stats`, a
   * FrameStats, gets the time of each stage when given.
   */
  pose(amplitudes, baps, stats = null) {
    const avatar = this.avatar;
    if (!avatar || !avatar.map) return;
    const { map, nodes, rest, targets } = avatar;
    if (map.face && amplitudes) {
      const face = facePose(map.face, amplitudes, rest, targets);
      stats?.lap(FACE_WEIGHTS);
      for (const [node, weights] of face.weights) {
        for (const morph of morphsUnder(avatar, node)) morph.apply(weights);
      }
      for (const [node, t] of face.nodes) applyTransform(nodes[node], t);
      stats?.lap(MORPH);
    }
    if (map.body && baps) {
      for (const [node, weights] of bodyTableWeights(map.body.bodyDefTables, baps, targets)) {
        for (const morph of morphsUnder(avatar, node)) morph.apply(weights);
      }
      for (const [node, t] of bodyPose(map.body, baps, rest)) applyTransform(nodes[node], t);
    }
    this.scene.updateMatrixWorld();
    stats?.lap(SKELETON);
  }

  render() {
    this.renderer.render(this.scene, this.camera);
  }
}

/**
 * Morph targets applied on the CPU, as the compositor deforms the face: each target kept as
 * the vertices it moves and by how much; a frame adds the weighted deltas of its non-zero
 * weights to the rest positions and recomputes the normals (area-weighted, as the compositor's).
 * The GPU then draws a plain mesh, which software WebGL does many times faster.
 */
function cpuMorph(mesh) {
  const geometry = mesh.geometry;
  const targets = geometry.morphAttributes.position;
  if (!targets || targets.length === 0) return null;
  const position = geometry.attributes.position;
  const rest = Float32Array.from(position.array);
  const triangles = geometry.index ? geometry.index.array // all of them, as drawn or not
    : Uint32Array.from({ length: position.count }, (_, i) => i);
  if (!geometry.attributes.normal) {
    geometry.setAttribute("normal", new THREE.BufferAttribute(new Float32Array(rest.length), 3));
  }
  const normal = geometry.attributes.normal;
  const sparse = targets.map((target) => {
    const values = target.array;
    const index = [];
    for (let v = 0; v < values.length; v += 3) {
      if (values[v] !== 0 || values[v + 1] !== 0 || values[v + 2] !== 0) index.push(v);
    }
    const delta = new Float32Array(index.length * 3);
    index.forEach((v, k) => delta.set(values.subarray(v, v + 3), k * 3));
    return { index: Int32Array.from(index), delta };
  });
  const moved = new Uint8Array(position.count); // the vertices some target moves
  for (const { index } of sparse) for (const v of index) moved[v / 3] = 1;
  geometry.userData.moved = moved;
  geometry.morphAttributes = {};
  mesh.morphTargetInfluences = undefined;
  mesh.morphTargetDictionary = undefined;
  const last = new Float64Array(targets.length).fill(NaN); // the weights shown now
  return {
    apply(weights) {
      if (last.every((w, i) => w === weights[i])) return;
      last.set(weights);
      const out = position.array;
      out.set(rest);
      for (let t = 0; t < sparse.length; t++) {
        const w = weights[t];
        if (!w) continue;
        const { index, delta } = sparse[t];
        for (let k = 0; k < index.length; k++) {
          const v = index[k];
          out[v] += w * delta[3 * k];
          out[v + 1] += w * delta[3 * k + 1];
          out[v + 2] += w * delta[3 * k + 2];
        }
      }
      position.needsUpdate = true;
      vertexNormals(out, triangles, normal.array);
      normal.needsUpdate = true;
    },
  };
}

/** Area-weighted vertex normals of a triangle mesh into `out`, as the compositor's, in plain
 * typed-array loops (a frame of the face allocates nothing). */
function vertexNormals(points, triangles, out) {
  out.fill(0);
  for (let i = 0; i < triangles.length; i += 3) {
    const a = 3 * triangles[i];
    const b = 3 * triangles[i + 1];
    const c = 3 * triangles[i + 2];
    const abx = points[b] - points[a];
    const aby = points[b + 1] - points[a + 1];
    const abz = points[b + 2] - points[a + 2];
    const acx = points[c] - points[a];
    const acy = points[c + 1] - points[a + 1];
    const acz = points[c + 2] - points[a + 2];
    const nx = aby * acz - abz * acy;
    const ny = abz * acx - abx * acz;
    const nz = abx * acy - aby * acx;
    out[a] += nx; out[a + 1] += ny; out[a + 2] += nz;
    out[b] += nx; out[b + 1] += ny; out[b + 2] += nz;
    out[c] += nx; out[c + 1] += ny; out[c + 2] += nz;
  }
  for (let v = 0; v < out.length; v += 3) {
    const scale = 1 / Math.max(Math.sqrt(out[v] ** 2 + out[v + 1] ** 2 + out[v + 2] ** 2), 1e-12);
    out[v] *= scale;
    out[v + 1] *= scale;
    out[v + 2] *= scale;
  }
}

/**
 * COLOR_0 back to the sRGB values the compositor interpolates and lights (the exporter wrote
 * them linear, as glTF wants), once per geometry instead of per pixel.
 */
function srgbColours(geometry, converted) {
  const colour = geometry.attributes.color;
  if (!colour || converted.has(geometry)) return;
  converted.add(geometry);
  const size = colour.itemSize;
  const out = new Float32Array(colour.count * size);
  for (let i = 0; i < colour.count; i++) {
    for (let k = 0; k < size; k++) {
      const c = colour.getComponent(i, k);
      out[i * size + k] = k === 3 ? c : c < 0.0031308 ? c * 12.92 : 1.055 * c ** (1 / 2.4) - 0.055;
    }
  }
  geometry.setAttribute("color", new THREE.BufferAttribute(out, size));
}

/** The CPU morph states of the meshes under glTF node `node` (found once, then kept). */
function morphsUnder(avatar, node) {
  avatar.morphsOf ??= new Map();
  let list = avatar.morphsOf.get(node);
  if (!list) {
    list = [];
    avatar.nodes[node].traverse((object) => {
      const morph = avatar.morphed.get(object);
      if (morph) list.push(morph);
    });
    avatar.morphsOf.set(node, list);
  }
  return list;
}

function applyTransform(object, { rotation, translation, scale }) {
  if (rotation) object.quaternion.set(...rotation);
  if (translation) object.position.set(...translation);
  if (scale) object.scale.set(...scale);
}
