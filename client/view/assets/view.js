// sphctl view's page: draws the frames sphctl sends over /ws with three.js, one point per
// particle, coloured by a field; a 2D canvas on top holds the colour bar and the run's numbers
// (and goes into the PNG). The frame message is described in client/view/view_frame.h.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const TEST = new URLSearchParams(location.search).has('test');  // pixel statistics for tests
// The access token of a view that listens beyond this machine (sphctl prints it in the URL): sent
// with every request and the socket (sphctl also sets it as a cookie for the page's scripts).
const TOKEN = new URLSearchParams(location.search).get('token');
const withToken = (path) => (TOKEN ? `${path}?token=${encodeURIComponent(TOKEN)}` : path);
const BACKGROUND = 0x15171c;
// viridis (matplotlib), 11 stops from 0 to 1.
const VIRIDIS = [
  [0.267, 0.005, 0.329], [0.283, 0.141, 0.458], [0.254, 0.265, 0.530], [0.207, 0.372, 0.553],
  [0.164, 0.471, 0.558], [0.128, 0.567, 0.551], [0.135, 0.659, 0.518], [0.267, 0.749, 0.441],
  [0.478, 0.821, 0.318], [0.741, 0.873, 0.150], [0.993, 0.906, 0.144]];
const SOLID_GREY = 0.5;

const glCanvas = document.getElementById('gl');
const overlay = document.getElementById('overlay');
const playButton = document.getElementById('play');
const colorSelect = document.getElementById('color');
const holdBox = document.getElementById('hold');
const solidsBox = document.getElementById('solids');
const particlesBox = document.getElementById('particles');
const surfaceBox = document.getElementById('surface');
const messageLine = document.getElementById('message');

const info = await (await fetch(withToken('/api/info'))).json();
const dim = info.dimension;
surfaceBox.checked = !!info.surface;
document.title = `sphctl view: ${info.session}`;

// ---- the scene: points, the domain's outline, the obstacles -------------------------------
const renderer = new THREE.WebGLRenderer({ canvas: glCanvas, antialias: false });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setClearColor(BACKGROUND);
const scene = new THREE.Scene();
const lo = new THREE.Vector3(...info.domain_lo), hi = new THREE.Vector3(...info.domain_hi);
const centre = lo.clone().add(hi).multiplyScalar(0.5);
const extent = hi.clone().sub(lo);
const spacing = info.particle_spacing > 0 ? info.particle_spacing : extent.length() / 200;

const material = new THREE.ShaderMaterial({
  uniforms: {
    lo: { value: 0 }, hi: { value: 1 }, size: { value: spacing }, scale: { value: 1 },
    perspective: { value: dim === 3 }, hasValue: { value: true }, shade: { value: dim === 3 },
    alpha: { value: 1 }, roundAbove: { value: dim === 3 ? 3.5 : 6 }, stops: { value: VIRIDIS.map((c) => new THREE.Vector3(...c)) },
  },
  vertexShader: `
    attribute float value;
    attribute float kind;
    uniform float lo, hi, size, scale, roundAbove;
    uniform bool perspective, hasValue;
    uniform vec3 stops[11];
    varying vec3 vColor;
    varying float vRound;
    vec3 colormap(float t) {
      t = clamp(t, 0.0, 1.0) * 10.0;
      vec3 c = stops[0];
      for (int i = 0; i < 10; ++i) {
        if (t >= float(i)) c = mix(stops[i], stops[i + 1], clamp(t - float(i), 0.0, 1.0));
      }
      return c;
    }
    void main() {
      vec4 mv = modelViewMatrix * vec4(position, 1.0);
      gl_Position = projectionMatrix * mv;
      // A point as wide as the particle spacing. Below roundAbove pixels a whole-pixel square a
      // little wider, so neighbours on a lattice touch and show no moire; round (a sphere in 3D)
      // above.
      float px = perspective ? size * scale / max(-mv.z, 1e-6) : size * scale;
      vRound = px >= roundAbove ? 1.0 : 0.0;
      gl_PointSize = px >= roundAbove ? min(px, 96.0) : max(ceil(px * 1.05), 1.0);
      if (kind > 0.5) vColor = vec3(${SOLID_GREY});
      else if (!hasValue) vColor = vec3(0.35, 0.62, 0.92);
      else vColor = colormap((value - lo) / (hi - lo));
    }`,
  fragmentShader: `
    uniform bool shade;
    uniform float alpha;
    varying vec3 vColor;
    varying float vRound;
    void main() {
      vec2 c = gl_PointCoord * 2.0 - 1.0;
      float r2 = vRound > 0.5 ? dot(c, c) : 0.0;
      if (r2 > 1.0) discard;
      vec3 col = vColor;
      if (shade && vRound > 0.5) {  // a lit sphere
        vec3 n = vec3(c.x, -c.y, sqrt(1.0 - r2));
        col *= 0.35 + 0.75 * max(dot(n, normalize(vec3(0.4, 0.6, 0.7))), 0.0);
      }
      gl_FragColor = vec4(col, alpha);
    }`,
});
// Solids: the same points, grey; in 3D small and faint, so the walls in front hide no fluid.
const solidMaterial = material.clone();
solidMaterial.uniforms = THREE.UniformsUtils.clone(material.uniforms);
if (dim === 3) {
  solidMaterial.transparent = true;
  solidMaterial.depthWrite = false;
  solidMaterial.uniforms.alpha.value = 0.14;
  solidMaterial.uniforms.size.value = 0.6 * spacing;
}
// Fluid particles come first in a frame, solids after: two geometries share the arrays and
// draw their own ranges of them.
const geometry = new THREE.BufferGeometry(), solidGeometry = new THREE.BufferGeometry();
let capacity = 0;
function ensureCapacity(n) {
  if (n <= capacity) return;
  capacity = Math.max(n, Math.ceil(capacity * 1.5));
  geometry.dispose();  // the old GPU buffers
  solidGeometry.dispose();
  for (const [name, size] of [['position', 3], ['value', 1], ['kind', 1]]) {
    const a = new THREE.BufferAttribute(new Float32Array(size * capacity), size);
    geometry.setAttribute(name, a);
    solidGeometry.setAttribute(name, a);
  }
}
const points = new THREE.Points(geometry, material);
const solidPoints = new THREE.Points(solidGeometry, solidMaterial);
for (const p of [points, solidPoints]) {
  p.frustumCulled = false;
  scene.add(p);
}
solidPoints.renderOrder = 1;  // after the fluid, which writes depth

// The surface sphd made (flag 8 of a message): in 3D a lit, opaque mesh over the particles; in 2D the outline as line segments in front of them.
const surfaceGeometry = new THREE.BufferGeometry();
const surfaceMaterial = dim === 3
  ? new THREE.MeshPhongMaterial({ color: 0x4f9fe8, specular: 0x333333, shininess: 40,
                                  side: THREE.DoubleSide })
  : new THREE.LineBasicMaterial({ color: 0xf2f6ff });
const surface = dim === 3 ? new THREE.Mesh(surfaceGeometry, surfaceMaterial)
                          : new THREE.LineSegments(surfaceGeometry, surfaceMaterial);
surface.frustumCulled = false;
surface.visible = false;
surface.renderOrder = 2;
if (dim === 2) surface.position.z = spacing;  // in front of the particles
scene.add(surface);
if (dim === 3) {
  scene.add(new THREE.AmbientLight(0xffffff, 0.45));
  const sun = new THREE.DirectionalLight(0xffffff, 1.1);
  scene.add(sun);
  scene.add(sun.target);
  // Lit from above and a little from the camera's side, wherever the camera is.
  sun.userData.follow = true;
  surface.userData.sun = sun;
}
const surfaceCounts = { vertices: 0, faces: 0 };

function applySurface(v, buffer, at) {
  const nv = v.getUint32(at, true), nf = v.getUint32(at + 4, true);
  at += 8;
  const positions = new Float32Array(buffer.slice(at, at + 12 * nv));
  at += 12 * nv;
  const indices = new Uint32Array(buffer.slice(at, at + 4 * dim * nf));
  surfaceGeometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  surfaceGeometry.setIndex(new THREE.BufferAttribute(indices, 1));
  if (dim === 3 && nf > 0) surfaceGeometry.computeVertexNormals();
  surfaceCounts.vertices = nv;
  surfaceCounts.faces = nf;
}

const edgeMaterial = new THREE.LineBasicMaterial({ color: 0x8a92a0 });
function boxEdges(a, b, mat) {
  const size = b.clone().sub(a);
  const g = new THREE.BoxGeometry(Math.max(size.x, 1e-9), Math.max(size.y, 1e-9),
                                  Math.max(size.z, 1e-9));
  const e = new THREE.LineSegments(new THREE.EdgesGeometry(g), mat);
  e.position.copy(a.clone().add(b).multiplyScalar(0.5));
  return e;
}
scene.add(boxEdges(lo, hi, edgeMaterial));
const obstacleMaterial = new THREE.MeshBasicMaterial({
  color: 0x7b818c, transparent: true, opacity: dim === 3 ? 0.35 : 0.6, depthWrite: false });
for (const o of info.obstacles) {
  const a = new THREE.Vector3(...o.lo), b = new THREE.Vector3(...o.hi);
  const size = b.clone().sub(a);
  const g = dim === 3 ? new THREE.BoxGeometry(size.x, size.y, size.z)
                      : new THREE.PlaneGeometry(size.x, size.y);
  const mesh = new THREE.Mesh(g, obstacleMaterial);
  mesh.position.copy(a.clone().add(b).multiplyScalar(0.5));
  if (dim === 2) mesh.position.z = -spacing;  // behind the particles
  scene.add(mesh);
  scene.add(boxEdges(a, b, new THREE.LineBasicMaterial({ color: 0xb0b6c0 })));
}

// ---- the camera: orthographic from +z in 2D (pan and zoom), perspective orbit in 3D ---------
let camera;
if (dim === 2) {
  camera = new THREE.OrthographicCamera(-1, 1, 1, -1, -1e3, 1e3);
} else {
  camera = new THREE.PerspectiveCamera(35, 1, extent.length() / 1e3, extent.length() * 20);
  const g = new THREE.Vector3(...(info.gravity || [0, 0, 0]));
  if (g.lengthSq() > 0) camera.up.copy(g.clone().negate().normalize());
}
const controls = new OrbitControls(camera, glCanvas);
if (dim === 2) {
  controls.enableRotate = false;
  controls.screenSpacePanning = true;
  controls.mouseButtons = { LEFT: THREE.MOUSE.PAN, MIDDLE: THREE.MOUSE.DOLLY, RIGHT: THREE.MOUSE.PAN };
  controls.touches = { ONE: THREE.TOUCH.PAN, TWO: THREE.TOUCH.DOLLY_PAN };
}
controls.addEventListener('change', () => { needsRender = true; });

function home() {
  const w = window.innerWidth, h = window.innerHeight;
  controls.target.copy(centre);
  if (dim === 2) {
    camera.position.set(centre.x, centre.y, 10);
    camera.zoom = 1;
  } else {
    // From the front, a little above and to the side, far enough for the whole domain.
    const up = camera.up.clone();
    const side = Math.abs(up.z) > 0.9 ? new THREE.Vector3(0, -1, 0) : new THREE.Vector3(0, 0, 1);
    const across = new THREE.Vector3().crossVectors(up, side).normalize();
    const dir = side.clone().multiplyScalar(1).add(up.clone().multiplyScalar(0.45))
                    .add(across.multiplyScalar(0.35)).normalize();
    const fov = THREE.MathUtils.degToRad(camera.fov);
    const distance = 0.6 * extent.length() / Math.tan(fov / 2) / Math.min(1, w / h);
    camera.position.copy(centre).addScaledVector(dir, distance);
  }
  resize();
  controls.update();
}

function resize() {
  const w = window.innerWidth, h = window.innerHeight;
  renderer.setSize(w, h, false);
  const dpr = renderer.getPixelRatio();
  overlay.width = Math.round(w * dpr);
  overlay.height = Math.round(h * dpr);
  // The domain fits the window left of the colour bar and above the buttons.
  const left = 16, right = w > 500 ? 190 : 16, top = 110, bottom = 64;
  if (dim === 2) {
    const ppu = Math.max(1e-9, Math.min((w - left - right) / (extent.x * 1.04),
                                        (h - top - bottom) / (extent.y * 1.04)));
    const cx = left + (w - left - right) / 2, cy = top + (h - top - bottom) / 2;
    camera.left = -cx / ppu; camera.right = (w - cx) / ppu;
    camera.top = cy / ppu; camera.bottom = -(h - cy) / ppu;
  } else {
    camera.aspect = w / h;
    camera.setViewOffset(w, h, (right - left) / 2, 0, w, h);
  }
  camera.updateProjectionMatrix();
  needsRender = true;
}
window.addEventListener('resize', resize);

function pointScale() {
  const bufferHeight = renderer.getDrawingBufferSize(new THREE.Vector2()).y;
  if (dim === 2) return bufferHeight * camera.zoom / (camera.top - camera.bottom);
  return bufferHeight / (2 * Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2));
}

// ---- the frames -----------------------------------------------------------------------------
const current = { step: 0, time: 0, n: 0, fluid: 0, rate: 0, lo: 0, hi: 1, hasValue: false,
                  stepping: false, sequence: 0, missed: 0 };
let held = null;        // the colour range "hold range" keeps
let pending = null;     // the newest message not yet drawn
let needsRender = true;
let drawn = 0, changes = 0, lastHash = -1, lit = 0, drawMs = 0;  // drawMs: per frame, averaged
const drawTimes = [];
let state = { playing: false, status: '' };
let colorField = info.color_fields.find((f) => f.name === info.color_by) ||
                 { name: info.color_by, unit: '' };

function applyMessage(buffer) {
  const v = new DataView(buffer);
  const magic = String.fromCharCode(v.getUint8(0), v.getUint8(1), v.getUint8(2), v.getUint8(3));
  if (magic !== 'SPHV' || v.getUint32(4, true) !== 1) throw new Error('not a frame message');
  const n = v.getUint32(12, true), flags = v.getUint32(48, true);
  Object.assign(current, {
    n, time: v.getFloat64(16, true), step: v.getFloat64(24, true), rate: v.getFloat64(32, true),
    lo: v.getFloat32(40, true), hi: v.getFloat32(44, true), hasValue: (flags & 1) !== 0,
    stepping: (flags & 4) !== 0, fluid: v.getUint32(52, true), missed: v.getUint32(56, true),
    sequence: v.getUint32(60, true) });
  ensureCapacity(n);
  let at = 64;
  geometry.attributes.position.array.set(new Float32Array(buffer, at, 3 * n));
  at += 12 * n;
  if (flags & 1) {
    geometry.attributes.value.array.set(new Float32Array(buffer, at, n));
    at += 4 * n;
  }
  const kind = geometry.attributes.kind.array;
  if (flags & 2) {
    const k = new Uint8Array(buffer, at, n);
    for (let i = 0; i < n; ++i) kind[i] = k[i];
    at += 4 * Math.ceil(n / 4);
  } else {
    kind.fill(0, 0, n);
  }
  current.hasSurface = (flags & 8) !== 0;
  if (current.hasSurface) {
    applySurface(v, buffer, at);
  } else {
    surfaceCounts.vertices = surfaceCounts.faces = 0;
  }
  for (const name of ['position', 'value', 'kind']) {
    geometry.attributes[name].needsUpdate = true;
    geometry.attributes[name].updateRanges.length = 0;
    geometry.attributes[name].addUpdateRange(0, geometry.attributes[name].itemSize * n);
  }
  geometry.setDrawRange(0, current.fluid);
  solidGeometry.setDrawRange(current.fluid, n - current.fluid);
  if (holdBox.checked && held === null) held = [current.lo, current.hi];
  if (!holdBox.checked) held = null;
}

function range() {
  if (info.range) return info.range;
  return held || [current.lo, current.hi];
}

function render() {
  const [a, b] = range();
  material.uniforms.lo.value = a;
  material.uniforms.hi.value = b > a ? b : a + 1;
  material.uniforms.hasValue.value = current.hasValue;
  for (const m of [material, solidMaterial]) {
    m.uniforms.lo.value = material.uniforms.lo.value;
    m.uniforms.hi.value = material.uniforms.hi.value;
    m.uniforms.hasValue.value = current.hasValue;
    m.uniforms.scale.value = pointScale();
  }
  solidPoints.visible = solidsBox.checked;
  points.visible = particlesBox.checked;
  surface.visible = current.hasSurface && surfaceBox.checked;
  const sun = surface.userData.sun;
  if (sun) {
    sun.position.copy(camera.position).addScaledVector(camera.up, extent.length());
    sun.target.position.copy(controls.target);
  }
  renderer.render(scene, camera);
  if (TEST) pixelStatistics();
  drawOverlay();
}

// Lit pixels (not the background) and whether the picture changed: read back by the browser test.
function pixelStatistics() {
  const gl = renderer.getContext();
  const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
  const px = new Uint8Array(4 * w * h);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const br = (BACKGROUND >> 16) & 255, bg = (BACKGROUND >> 8) & 255, bb = BACKGROUND & 255;
  let count = 0, hash = 0;
  for (let i = 0; i < px.length; i += 4) {
    if (Math.abs(px[i] - br) + Math.abs(px[i + 1] - bg) + Math.abs(px[i + 2] - bb) > 24) {
      ++count;
      hash = (hash * 31 + i + px[i] * 7 + px[i + 1] * 13 + px[i + 2]) >>> 0;
    }
  }
  lit = count;
  if (lastHash !== -1 && hash !== lastHash) ++changes;
  lastHash = hash;
}

function format(x) {
  if (!Number.isFinite(x)) return String(x);
  const ax = Math.abs(x);
  if (ax !== 0 && (ax >= 1e5 || ax < 1e-3)) return x.toExponential(2);
  return String(Number(x.toPrecision(4)));
}

function fps() {
  const now = performance.now();
  while (drawTimes.length > 0 && now - drawTimes[0] > 2000) drawTimes.shift();
  if (drawTimes.length < 2) return 0;
  return (drawTimes.length - 1) * 1000 / (drawTimes[drawTimes.length - 1] - drawTimes[0]);
}

// Stepping, watching another client step it (frames still coming), or paused.
function runText() {
  if (current.stepping) return `${Math.round(current.rate)} steps/s`;
  const recent = drawTimes.length > 0 && performance.now() - drawTimes[drawTimes.length - 1] < 1500;
  return recent && current.rate > 0 ? `watching, ${Math.round(current.rate)} steps/s` : 'paused';
}

// The colour bar (field, unit, range) and the run's numbers, in CSS pixels scaled to the canvas.
function drawOverlay() {
  const ctx = overlay.getContext('2d');
  const dpr = renderer.getPixelRatio();
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  const w = overlay.width / dpr, h = overlay.height / dpr;
  ctx.clearRect(0, 0, w, h);
  ctx.font = '15px system-ui, "DejaVu Sans", sans-serif';
  ctx.textBaseline = 'top';
  const solid = current.n - current.fluid;
  const lines = [
    info.session,
    `t = ${current.time.toFixed(4)} s    step ${current.step}`,
    `${current.fluid} fluid` + (solid > 0 ? ` + ${solid} solid particles` : ' particles'),
    `${runText()}    ${fps().toFixed(0)} frames/s drawn`,
  ];
  if (current.hasSurface) {
    lines.push(`surface: ${surfaceCounts.faces} ${dim === 3 ? 'triangles' : 'segments'}` +
               (state.surface_seconds ? `, made in ${format(state.surface_seconds)} s` : ''));
  } else if (surfaceBox.checked) {
    lines.push('surface: waiting for sphd');
  }
  if (state.status && !state.status.startsWith('stepping') && !state.status.startsWith('watching')) {
    lines.push(state.status);
  }
  ctx.fillStyle = 'rgba(21, 23, 28, 0.72)';
  ctx.fillRect(8, 8, 20 + Math.max(...lines.map((l) => ctx.measureText(l).width)), 12 + 21 * lines.length);
  ctx.fillStyle = '#f0f0f0';
  lines.forEach((l, i) => ctx.fillText(l, 18, 14 + 21 * i));

  if (!current.hasValue || !particlesBox.checked) return;  // (the bar colours the particles)
  // The bar: top = high end.
  const [a, b] = range();
  const barW = 22, barH = Math.min(360, h * 0.55), x = w - 166, y = 60;
  const title = colorField.unit ? `${colorField.name} (${colorField.unit})` : colorField.name;
  ctx.fillStyle = 'rgba(21, 23, 28, 0.72)';
  ctx.fillRect(x - 14, y - 44, 176, barH + 84);
  ctx.fillStyle = '#f0f0f0';
  ctx.font = 'bold 15px system-ui, "DejaVu Sans", sans-serif';
  ctx.fillText(title, x - 4, y - 36);
  ctx.font = '13px system-ui, "DejaVu Sans", sans-serif';
  const grad = ctx.createLinearGradient(0, y + barH, 0, y);
  VIRIDIS.forEach((c, i) => grad.addColorStop(i / (VIRIDIS.length - 1),
    `rgb(${Math.round(255 * c[0])}, ${Math.round(255 * c[1])}, ${Math.round(255 * c[2])})`));
  ctx.fillStyle = grad;
  ctx.fillRect(x, y, barW, barH);
  ctx.strokeStyle = '#c8c8c8';
  ctx.lineWidth = 1;
  ctx.strokeRect(x + 0.5, y + 0.5, barW - 1, barH - 1);
  ctx.fillStyle = '#f0f0f0';
  ctx.textBaseline = 'middle';
  for (let i = 0; i <= 4; ++i) {
    const ty = y + barH * (1 - i / 4);
    ctx.fillRect(x + barW, ty - 0.5, 5, 1);
    ctx.fillText(format(a + (b - a) * i / 4), x + barW + 9, ty);
  }
  ctx.textBaseline = 'top';
  ctx.fillStyle = '#b8bcc4';
  ctx.fillText(info.range ? 'fixed range' : held ? 'held range' : 'auto range (1-99%)',
               x - 4, y + barH + 14);
  if (solidsBox.checked) ctx.fillText(dim === 3 ? 'faint grey: solids' : 'grey: solids', x - 4, y + barH + 32);
}

function publishStatistics() {
  const d = document.body.dataset;
  d.frames = drawn;
  d.step = current.step;
  d.particles = current.n;
  d.fluid = current.fluid;
  d.time = current.time;
  d.lit = lit;
  d.changes = changes;
  d.fps = fps().toFixed(1);
  d.drawMs = drawMs.toFixed(1);
  d.stepping = current.stepping;
  d.surfaceVertices = surfaceCounts.vertices;
  d.surfaceFaces = surfaceCounts.faces;
  d.surfaceShown = surface.visible;
  document.title = `sphctl view: ${info.session} step ${current.step}`;
}

function loop() {
  if (pending !== null) {
    const message = pending;
    pending = null;
    try {
      const t0 = performance.now();
      applyMessage(message);
      // The next frame travels while this one is drawn: one in flight, never more.
      if (socket && socket.readyState === WebSocket.OPEN) socket.send('next');
      render();
      drawMs = drawn === 0 ? performance.now() - t0 : 0.9 * drawMs + 0.1 * (performance.now() - t0);
      ++drawn;
      drawTimes.push(performance.now());
      publishStatistics();
      needsRender = false;
    } catch (e) {
      messageLine.textContent = String(e);
    }
  } else if (needsRender) {
    render();
    needsRender = false;
  }
  requestAnimationFrame(loop);
}

// ---- the socket, the controls, the state ------------------------------------------------------
let socket = null;
function connect() {
  socket = new WebSocket(
      `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}${withToken('/ws')}`);
  socket.binaryType = 'arraybuffer';
  socket.onopen = () => { messageLine.textContent = ''; socket.send('next'); };
  socket.onmessage = (e) => { pending = e.data; };
  socket.onclose = () => {
    messageLine.textContent = 'no connection to sphctl; retrying';
    setTimeout(connect, 1000);
  };
}

async function control(what) {
  const r = await fetch(withToken('/api/control'), {method: 'POST', body: what});
  messageLine.textContent = r.ok ? '' : (await r.text()).trim();
  await pollState();
  return r.ok;
}

async function pollState() {
  try {
    state = await (await fetch(withToken('/api/state'))).json();
    playButton.textContent = state.playing ? 'Pause' : 'Play';
    surfaceBox.checked = !!state.surface;
    needsRender = true;
  } catch (e) { /* sphctl went away; the socket says so */ }
}

for (const f of info.color_fields) {
  const o = document.createElement('option');
  o.value = f.name;
  o.textContent = f.unit ? `${f.name} (${f.unit})` : f.name;
  colorSelect.appendChild(o);
}
colorSelect.value = info.color_by;
colorSelect.addEventListener('change', async () => {
  if (await control(`color-by ${colorSelect.value}`)) {
    colorField = info.color_fields.find((f) => f.name === colorSelect.value);
    held = null;
  }
});
holdBox.addEventListener('change', () => { held = null; needsRender = true; });
solidsBox.addEventListener('change', () => { needsRender = true; });
particlesBox.addEventListener('change', () => { needsRender = true; });
surfaceBox.addEventListener('change', async () => {
  if (!await control(surfaceBox.checked ? 'surface on' : 'surface off')) {
    surfaceBox.checked = !surfaceBox.checked;
  }
  needsRender = true;
});
playButton.addEventListener('click', () => control(state.playing ? 'pause' : 'play'));
document.getElementById('home').addEventListener('click', home);
document.getElementById('png').addEventListener('click', () => {
  render();  // (in the same task, so the WebGL canvas still holds the picture)
  const out = document.createElement('canvas');
  out.width = glCanvas.width;
  out.height = glCanvas.height;
  const ctx = out.getContext('2d');
  ctx.drawImage(glCanvas, 0, 0);
  ctx.drawImage(overlay, 0, 0);
  out.toBlob((blob) => {
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = `${info.session.replace(/\//g, '-')}-step${current.step}.png`;
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }, 'image/png');
});

home();
connect();
pollState();
setInterval(pollState, 1000);
requestAnimationFrame(loop);
