// mech2ep report viewer: truth | prediction on the lit surface of the deforming heart, drawn
// with three.js (vendored; viewer.py writes it into the page as an import map of data: URLs).
// Data files (viewer/<name>.js, written by mech2ep.analysis.viewer) call
// mech2epViewer.register(name, data); the page loads them on demand with a classic <script>
// tag, which works from file:// without a server. Drag to turn the hearts, wheel to zoom.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const config = JSON.parse(document.getElementById("m2e-viewer-config").textContent);
const MISSING = 255; // quantised level of "no value"
const VIEW_ANGLE = 25; // vertical field of view, degrees (as the PNGs' cameras)
const ELEVATION = (15 * Math.PI) / 180; // the PNGs' first view: from -y, 15 degrees up
// Shading as the PNGs' VTK actors: ambient 0.38, diffuse 0.68, specular 0.1 (power 20).
// three's physically based lights divide diffuse light by pi, hence the factor.
const AMBIENT = 0.38 * Math.PI;
const HEADLIGHT = 0.45 * Math.PI;
const KEY_LIGHT = 0.12 * Math.PI;

const registry = {};
const state = { sim: null, frame: 0, playing: null, wanted: null };
let view = null; // { renderer, scene, camera, controls, meshes, geometry }

function bytes(text) {
  const raw = atob(text);
  const out = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
  return out;
}

function decode(d) {
  return {
    label: d.label, vertices: d.vertices, frames: d.frames, time: d.time, mae: d.mae,
    lo: d.lo, span: d.span,
    faces: new Uint32Array(bytes(d.faces).buffer),
    positions: new Uint16Array(bytes(d.positions).buffer),
    truth: bytes(d.truth), prediction: bytes(d.prediction),
  };
}

// The colour map as a 256 x 1 texture: level q (0..254) of a voltage at texel q, the grey of
// a missing value at 255. Texture coordinates carry the level, so the GPU interpolates the
// voltage across a triangle and then looks its colour up, as VTK does for the PNGs.
function colourTexture() {
  const rgba = new Uint8Array(256 * 4);
  config.colours.forEach(([r, g, b], i) => rgba.set([r, g, b, 255], 4 * i));
  const texture = new THREE.DataTexture(rgba, 256, 1, THREE.RGBAFormat);
  texture.magFilter = THREE.LinearFilter;
  texture.minFilter = THREE.LinearFilter;
  texture.needsUpdate = true;
  return texture;
}

function setUp(canvas) {
  // Colours are lit as they are, without sRGB conversion, as VTK lights the PNGs' colours.
  THREE.ColorManagement.enabled = false;
  const renderer = new THREE.WebGLRenderer({
    canvas, antialias: true, preserveDrawingBuffer: true, // preserved for screenshots
  });
  renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(canvas.width, canvas.height);
  renderer.setScissorTest(true);
  const scene = new THREE.Scene();
  const aspect = canvas.width / 2 / canvas.height; // each view is half the canvas
  const camera = new THREE.PerspectiveCamera(VIEW_ANGLE, aspect, 1, 1e4);
  camera.up.set(0, 0, 1); // the heart's long axis (z, base up) upright
  // A headlight, slightly above and left of the eye, and a weaker key light from above; both
  // ride with the camera and point at the heart's centre, the origin of the scene.
  const head = new THREE.DirectionalLight(0xffffff, HEADLIGHT);
  head.position.set(-0.3, 0.4, 1);
  const key = new THREE.DirectionalLight(0xffffff, KEY_LIGHT);
  key.position.set(0.5, 1, 0.2);
  camera.add(head, key);
  scene.add(camera, new THREE.AmbientLight(0xffffff, AMBIENT));
  const controls = new OrbitControls(camera, canvas);
  controls.addEventListener("change", render);
  // Front faces only: the surface is closed and oriented outwards, and three would light a
  // back face with its normal flipped, which darkens grazing triangles near the outline.
  const material = new THREE.MeshPhongMaterial({
    map: colourTexture(), specular: 0x1a1a1a, shininess: 20,
  });
  const meshes = {
    truth: new THREE.Mesh(undefined, material),
    prediction: new THREE.Mesh(undefined, material),
  };
  scene.add(meshes.truth, meshes.prediction);
  return { renderer, scene, camera, controls, meshes, geometry: null };
}

// One geometry per voltage (they share the positions, normals and triangles), so each of the
// two viewports shows its own mesh.
function buildGeometry(sim) {
  const position = new THREE.BufferAttribute(new Float32Array(3 * sim.vertices), 3);
  const normal = new THREE.BufferAttribute(new Float32Array(3 * sim.vertices), 3);
  const index = new THREE.BufferAttribute(sim.faces, 1);
  const make = () => {
    const g = new THREE.BufferGeometry();
    g.setIndex(index);
    g.setAttribute("position", position);
    g.setAttribute("normal", normal);
    g.setAttribute("uv", new THREE.BufferAttribute(new Float32Array(2 * sim.vertices), 2));
    return g;
  };
  return { truth: make(), prediction: make(), position, normal };
}

// Frame f's positions (dequantised, centred on the motion's bounding box) and voltages.
function fillFrame(sim, geometry, f) {
  const n = sim.vertices, q = sim.positions, xyz = geometry.position.array;
  const offset = 3 * n * f;
  for (let i = 0; i < 3 * n; i++) {
    const axis = i % 3;
    xyz[i] = sim.span[axis] * (q[offset + i] / 65535 - 0.5);
  }
  geometry.position.needsUpdate = true;
  geometry.truth.computeVertexNormals(); // writes the shared normal attribute
  for (const name of ["truth", "prediction"]) {
    const levels = sim[name], uv = geometry[name].attributes.uv;
    for (let i = 0; i < n; i++) {
      uv.array[2 * i] = (levels[n * f + i] + 0.5) / 256; // the centre of texel "level"
      uv.array[2 * i + 1] = 0.5;
    }
    uv.needsUpdate = true;
  }
  geometry.truth.computeBoundingSphere();
  geometry.prediction.boundingSphere = geometry.truth.boundingSphere;
}

// The camera of the PNGs' first view (from -y, 15 degrees up), fitted as they fit theirs: the
// motion's bounding box, projected on the view's axes, fills the view with a 6 % margin.
function fitCamera(sim) {
  const { camera, controls } = view;
  const back = new THREE.Vector3(0, -Math.cos(ELEVATION), Math.sin(ELEVATION));
  const up = new THREE.Vector3(0, 0, 1).addScaledVector(back, -Math.sin(ELEVATION)).normalize();
  const right = new THREE.Vector3().crossVectors(up, back);
  let halfUp = 0, halfRight = 0, depth = 0;
  for (const sx of [-0.5, 0.5]) for (const sy of [-0.5, 0.5]) for (const sz of [-0.5, 0.5]) {
    const corner = new THREE.Vector3(sx * sim.span[0], sy * sim.span[1], sz * sim.span[2]);
    halfUp = Math.max(halfUp, Math.abs(corner.dot(up)));
    halfRight = Math.max(halfRight, Math.abs(corner.dot(right)));
    depth = Math.max(depth, Math.abs(corner.dot(back)));
  }
  const tan = Math.tan((VIEW_ANGLE * Math.PI) / 360);
  const distance = (1.06 * Math.max(halfUp, halfRight / camera.aspect)) / tan + depth;
  camera.position.copy(back).multiplyScalar(distance);
  camera.near = 0.02 * distance;
  camera.far = 4 * distance;
  camera.updateProjectionMatrix();
  controls.target.set(0, 0, 0);
  controls.update();
}

function render() {
  if (!view || !state.sim) return;
  const { renderer, scene, camera, meshes } = view;
  const width = renderer.domElement.clientWidth, height = renderer.domElement.clientHeight;
  const half = width / 2;
  renderer.setClearColor(0xffffff, 1);
  for (const [name, x] of [["truth", 0], ["prediction", half]]) {
    meshes.truth.visible = name === "truth";
    meshes.prediction.visible = name === "prediction";
    renderer.setViewport(x, 0, half, height);
    renderer.setScissor(x, 0, half, height);
    renderer.render(scene, camera);
  }
  // What was drawn, for the page's browser test: triangles of a lit surface, no points.
  document.body.dataset.viewerTriangles = String(renderer.info.render.triangles);
  document.body.dataset.viewerPoints = String(renderer.info.render.points);
}

function drawFrame() {
  const sim = state.sim, f = state.frame;
  fillFrame(sim, view.geometry, f);
  render();
  const mae = sim.mae[f];
  document.getElementById("m2e-info").textContent =
    `t = ${sim.time[f].toFixed(0)} ms (frame ${f + 1} of ${sim.frames})` +
    (mae === null ? "" : `, MAE ${mae.toFixed(3)}`);
  document.body.dataset.viewerFrame = String(f);
}

function show(name) {
  const sim = registry[name];
  if (view.geometry) {
    view.geometry.truth.dispose();
    view.geometry.prediction.dispose();
  }
  view.geometry = buildGeometry(sim);
  view.meshes.truth.geometry = view.geometry.truth;
  view.meshes.prediction.geometry = view.geometry.prediction;
  state.sim = sim;
  state.frame = Math.min(state.frame, sim.frames - 1);
  const slider = document.getElementById("m2e-frame");
  slider.max = String(sim.frames - 1);
  slider.value = String(state.frame);
  document.getElementById("m2e-label").textContent = sim.label;
  fitCamera(sim);
  drawFrame();
  document.body.dataset.viewerReady = name;
}

function select(name) {
  state.wanted = name;
  if (registry[name]) return show(name);
  const script = document.createElement("script");
  script.src = `viewer/${name}.js`;
  script.onerror = () => {
    document.getElementById("m2e-label").textContent = `${script.src} is missing`;
  };
  document.head.appendChild(script);
}

function play() {
  const button = document.getElementById("m2e-play");
  if (state.playing) {
    clearInterval(state.playing);
    state.playing = null;
    button.textContent = "play";
    return;
  }
  button.textContent = "pause";
  state.playing = setInterval(() => {
    if (!state.sim) return;
    state.frame = (state.frame + 1) % state.sim.frames;
    document.getElementById("m2e-frame").value = String(state.frame);
    drawFrame();
  }, 100);
}

// The colour bar below the hearts: the same colours and ticks as the PNGs' voltage bar, and
// the grey of "no prediction".
function drawColourBar() {
  const canvas = document.getElementById("m2e-colourbar");
  const ctx = canvas.getContext("2d");
  const left = 200, right = canvas.width - 200, top = 6, height = 14;
  const levels = MISSING; // 0..254
  for (let x = left; x < right; x++) {
    const level = Math.round(((x - left) / (right - left - 1)) * (levels - 1));
    const [r, g, b] = config.colours[level];
    ctx.fillStyle = `rgb(${r},${g},${b})`;
    ctx.fillRect(x, top, 1, height);
  }
  ctx.strokeStyle = "#444";
  ctx.strokeRect(left - 0.5, top - 0.5, right - left + 1, height + 1);
  ctx.fillStyle = "#222";
  ctx.font = "11px sans-serif";
  ctx.textAlign = "center";
  for (const tick of config.ticks) {
    const x = left + tick * (right - left);
    ctx.fillRect(Math.round(x), top + height, 1, 4);
    ctx.fillText(String(tick), x, top + height + 15);
  }
  ctx.fillText(config.colourLabel, (left + right) / 2, top + height + 30);
  const [r, g, b] = config.colours[MISSING];
  ctx.fillStyle = `rgb(${r},${g},${b})`;
  ctx.fillRect(right + 24, top, 14, height);
  ctx.fillStyle = "#222";
  ctx.textAlign = "left";
  ctx.fillText("no prediction", right + 44, top + 11);
}

function start() {
  const canvas = document.getElementById("m2e-canvas");
  try {
    view = setUp(canvas);
  } catch (error) {
    document.getElementById("m2e-label").textContent = `no 3-D view: ${error.message}`;
    return;
  }
  drawColourBar();
  document.getElementById("m2e-frame").addEventListener("input", (e) => {
    state.frame = Number(e.target.value);
    if (state.sim) drawFrame();
  });
  document.getElementById("m2e-play").addEventListener("click", play);
  const chooser = document.getElementById("m2e-sim");
  chooser.addEventListener("change", () => select(chooser.value));
  select(chooser.value);
}

window.mech2epViewer = {
  register(name, data) {
    registry[name] = decode(data);
    if (state.wanted === name && view) show(name);
  },
};
// A module runs after the document is parsed, so the page's elements are there.
start();
