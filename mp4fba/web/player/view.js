// The picture: the exported avatar in three.js, lit and shaded as the reference compositor
// shades it (mp4fba/compositor/render.py: key, fill and rim lights, a specular highlight, a
// gamma of 1.15, sRGB vertex colours, back faces culled), seen by the compositor's camera.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

import { glbJson, restTransforms, targetCounts } from "./glbjson.js";
import { bodyPose, facePose } from "./rig.js";

THREE.ColorManagement.enabled = false; // colours go to the screen as the compositor writes them
export const BACKGROUND = [0.80, 0.84, 0.88];

const VERTEX = `
#include <common>
#include <color_pars_vertex>
#include <morphtarget_pars_vertex>
#include <skinning_pars_vertex>
varying vec3 vNormalW;
varying vec3 vPositionW;
void main() {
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
void main() {
  vec3 n = normalize(vNormalW);
  vec3 view = normalize(eye - vPositionW);
  vec3 key = normalize(vec3(0.45, 0.55, 0.75));
  vec3 fill = normalize(vec3(-0.6, 0.1, 0.5));
  vec3 rim = normalize(vec3(0.0, 0.4, -0.9));
  float diffuse = 0.72 * max(dot(n, key), 0.0) + 0.28 * max(dot(n, fill), 0.0)
                + 0.25 * max(dot(n, rim), 0.0);
  float spec = pow(max(dot(n, normalize(key + view)), 0.0), 40.0) * 0.18;
  vec3 color = vColor.rgb * (0.30 + diffuse) + vec3(spec);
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
    this.camera = new THREE.PerspectiveCamera(24, canvas.width / canvas.height, 0.01, 100);
    this.material = new THREE.ShaderMaterial({
      vertexShader: VERTEX, fragmentShader: FRAGMENT, vertexColors: true,
      side: THREE.FrontSide, uniforms: { eye: { value: new THREE.Vector3() } },
    });
    this.avatar = null;
  }

  /** Load the avatar (a .glb as ArrayBuffer) and give every mesh the compositor's shading. */
  async loadAvatar(buffer) {
    const json = glbJson(buffer);
    const gltf = await new GLTFLoader().parseAsync(buffer, "");
    if (this.avatar) this.scene.remove(this.avatar.root);
    const nodes = await gltf.parser.getDependencies("node");
    const morphed = new Map(); // mesh object -> its CPU morph state
    const converted = new WeakSet();
    gltf.scene.traverse((object) => {
      if (object.isMesh) {
        object.material = this.material;
        srgbColours(object.geometry, converted);
        object.frustumCulled = false;
        const morph = cpuMorph(object);
        if (morph) morphed.set(object, morph);
      }
    });
    this.scene.add(gltf.scene);
    this.avatar = { root: gltf.scene, nodes, morphed, map: json.extras?.mp4fba ?? null,
      rest: restTransforms(json), targets: targetCounts(json) };
    return this.avatar;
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

  /** Pose the avatar: 68 FAP amplitudes and 296 BAP values (either may be null). */
  pose(amplitudes, baps) {
    const avatar = this.avatar;
    if (!avatar || !avatar.map) return;
    const { map, nodes, rest, targets } = avatar;
    if (map.face && amplitudes) {
      const face = facePose(map.face, amplitudes, rest, targets);
      for (const [node, weights] of face.weights) {
        nodes[node].traverse((object) => {
          const morph = avatar.morphed.get(object);
          if (morph) morph.apply(weights);
        });
      }
      for (const [node, t] of face.nodes) applyTransform(nodes[node], t);
    }
    if (map.body && baps) {
      for (const [node, t] of bodyPose(map.body, baps, rest)) applyTransform(nodes[node], t);
    }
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
  geometry.morphAttributes = {};
  mesh.morphTargetInfluences = undefined;
  mesh.morphTargetDictionary = undefined;
  let last = null;
  return {
    apply(weights) {
      if (last !== null && last.every((w, i) => w === weights[i])) return;
      last = Array.from(weights);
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
      geometry.computeVertexNormals();
    },
  };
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

function applyTransform(object, { rotation, translation, scale }) {
  if (rotation) object.quaternion.set(...rotation);
  if (translation) object.position.set(...translation);
  if (scale) object.scale.set(...scale);
}
