// mech2ep report viewer: truth | prediction on the deforming heart, offline, WebGL points.
// Data files (viewer/<name>.js, written by mech2ep.analysis.viewer) call
// mech2epViewer.register(name, data); the page loads them on demand with a <script> tag,
// which works from file:// without a server. Drag to turn the heart, wheel to zoom.
(function () {
  "use strict";
  const registry = {};
  const state = { sim: null, frame: 0, yaw: 0.6, pitch: -0.35, zoom: 1.0, playing: null };
  let gl = null, program = null, buffers = null, wanted = null;

  function bytes(text) {
    const raw = atob(text);
    const out = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
    return out;
  }

  function decode(d) {
    return {
      label: d.label, n: d.n, frames: d.frames, time: d.time, mae: d.mae,
      lo: d.lo, span: d.span, spacing: d.spacing,
      positions: new Uint16Array(bytes(d.positions).buffer),
      truth: bytes(d.truth), prediction: bytes(d.prediction),
    };
  }

  const VERTEX = `
    attribute vec3 a_q; attribute float a_v;
    uniform vec3 u_lo, u_span, u_centre; uniform mat3 u_turn;
    uniform vec2 u_focal; uniform float u_distance, u_size;
    varying float v_v;
    void main() {  // camera on +z at u_distance, looking at the centre; near 0.05 d, far 3 d
      vec3 r = u_lo + u_span * a_q - u_centre;
      vec3 p = u_turn * vec3(r.x, r.z, -r.y);  // the heart's long axis (z, base up) upright
      float depth = u_distance - p.z, near = 0.05 * u_distance, far = 3.0 * u_distance;
      float z = ((depth - near) / (far - near) * 2.0 - 1.0) * depth;
      gl_Position = vec4(p.x * u_focal.x, p.y * u_focal.y, z, depth);
      gl_PointSize = max(1.5, u_size / depth);
      v_v = a_v;
    }`;
  const FRAGMENT = `
    precision mediump float;
    varying float v_v;
    vec3 colour(float v) {  // rest: dark blue, upstroke: red, plateau: pale yellow
      vec3 a = vec3(0.13, 0.17, 0.38), b = vec3(0.86, 0.27, 0.20), c = vec3(1.0, 0.93, 0.55);
      return v < 0.5 ? mix(a, b, v * 2.0) : mix(b, c, v * 2.0 - 1.0);
    }
    void main() {
      vec2 d = gl_PointCoord * 2.0 - 1.0;
      float r2 = dot(d, d);
      if (r2 > 1.0) discard;
      vec3 normal = vec3(d.x, -d.y, sqrt(1.0 - r2));
      float light = 0.35 + 0.65 * max(dot(normal, normalize(vec3(-0.4, 0.5, 0.8))), 0.0);
      vec3 base = v_v > 254.5 / 255.0 ? vec3(0.55) : colour(v_v * 255.0 / 254.0);
      gl_FragColor = vec4(base * light, 1.0);
    }`;

  function compile(kind, source) {
    const shader = gl.createShader(kind);
    gl.shaderSource(shader, source);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(shader));
    return shader;
  }

  function setUp(canvas) {
    gl = canvas.getContext("webgl", { preserveDrawingBuffer: true, antialias: true });
    if (!gl) throw new Error("this browser gives no WebGL context");
    program = gl.createProgram();
    gl.attachShader(program, compile(gl.VERTEX_SHADER, VERTEX));
    gl.attachShader(program, compile(gl.FRAGMENT_SHADER, FRAGMENT));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
    buffers = { q: gl.createBuffer(), truth: gl.createBuffer(), prediction: gl.createBuffer() };
    gl.enable(gl.DEPTH_TEST);
  }

  function turn() {  // rotation: yaw about the vertical axis, then pitch; column-major mat3
    const cy = Math.cos(state.yaw), sy = Math.sin(state.yaw);
    const cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
    return new Float32Array([cy, sy * sp, -sy * cp, 0, cp, sp, sy, -cy * sp, cy * cp]);
  }

  function draw() {
    const sim = state.sim;
    if (!gl || !sim) return;
    const canvas = gl.canvas, half = canvas.width / 2, n = sim.n, f = state.frame;
    gl.clearColor(1, 1, 1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.useProgram(program);
    const at = (name) => gl.getUniformLocation(program, name);
    const radius = 0.5 * Math.hypot(sim.span[0], sim.span[1], sim.span[2]);
    const distance = 3.2 * radius / state.zoom;
    const focal = 1.0 / Math.tan((17.5 * Math.PI) / 180);
    gl.uniform3fv(at("u_lo"), sim.lo);
    gl.uniform3fv(at("u_span"), sim.span);
    gl.uniform3fv(at("u_centre"), sim.lo.map((lo, i) => lo + 0.5 * sim.span[i]));
    gl.uniformMatrix3fv(at("u_turn"), false, turn());
    gl.uniform1f(at("u_distance"), distance);
    gl.uniform2f(at("u_focal"), focal * canvas.height / half, focal);
    gl.uniform1f(at("u_size"), 1.7 * sim.spacing * focal * 0.5 * canvas.height);
    gl.bindBuffer(gl.ARRAY_BUFFER, buffers.q);
    gl.bufferData(gl.ARRAY_BUFFER, sim.positions.subarray(3 * n * f, 3 * n * (f + 1)), gl.DYNAMIC_DRAW);
    const q = gl.getAttribLocation(program, "a_q"), v = gl.getAttribLocation(program, "a_v");
    gl.enableVertexAttribArray(q);
    gl.vertexAttribPointer(q, 3, gl.UNSIGNED_SHORT, true, 0, 0);
    [["truth", 0], ["prediction", half]].forEach(([name, x]) => {
      gl.bindBuffer(gl.ARRAY_BUFFER, buffers[name]);
      gl.bufferData(gl.ARRAY_BUFFER, sim[name].subarray(n * f, n * (f + 1)), gl.DYNAMIC_DRAW);
      gl.enableVertexAttribArray(v);
      gl.vertexAttribPointer(v, 1, gl.UNSIGNED_BYTE, true, 0, 0);
      gl.viewport(x, 0, half, canvas.height);
      gl.drawArrays(gl.POINTS, 0, n);
    });
    const info = document.getElementById("m2e-info");
    const mae = sim.mae[f];
    info.textContent = `t = ${sim.time[f].toFixed(0)} ms (frame ${f + 1} of ${sim.frames})` +
      (mae === null ? "" : `, MAE ${mae.toFixed(3)}`);
    document.body.dataset.viewerFrame = String(f);
  }

  function show(name) {
    const sim = registry[name];
    state.sim = sim;
    const slider = document.getElementById("m2e-frame");
    slider.max = String(sim.frames - 1);
    state.frame = Math.min(state.frame, sim.frames - 1);
    slider.value = String(state.frame);
    document.getElementById("m2e-label").textContent = sim.label;
    draw();
    document.body.dataset.viewerReady = name;
  }

  function select(name) {
    wanted = name;
    if (registry[name]) return show(name);
    const script = document.createElement("script");
    script.src = `viewer/${name}.js`;
    script.onerror = () => { document.getElementById("m2e-label").textContent = `${script.src} is missing`; };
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
      draw();
    }, 100);
  }

  function start() {
    const canvas = document.getElementById("m2e-canvas");
    if (!canvas) return;
    setUp(canvas);
    document.getElementById("m2e-frame").addEventListener("input", (e) => {
      state.frame = Number(e.target.value);
      draw();
    });
    document.getElementById("m2e-play").addEventListener("click", play);
    const chooser = document.getElementById("m2e-sim");
    chooser.addEventListener("change", () => select(chooser.value));
    let last = null;
    canvas.addEventListener("mousedown", (e) => { last = [e.clientX, e.clientY]; });
    window.addEventListener("mouseup", () => { last = null; });
    window.addEventListener("mousemove", (e) => {
      if (!last) return;
      state.yaw += 0.01 * (e.clientX - last[0]);
      state.pitch = Math.max(-1.5, Math.min(1.5, state.pitch + 0.01 * (e.clientY - last[1])));
      last = [e.clientX, e.clientY];
      draw();
    });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      state.zoom = Math.max(0.3, Math.min(6, state.zoom * Math.exp(-0.001 * e.deltaY)));
      draw();
    }, { passive: false });
    select(chooser.value);
  }

  window.mech2epViewer = {
    register(name, data) {
      registry[name] = decode(data);
      if (wanted === name) show(name);
    },
  };
  document.addEventListener("DOMContentLoaded", start);
})();
