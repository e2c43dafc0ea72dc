// The viewer of `shac render RUN --out FILE.html`: plays the recorded trajectory embedded in this
// page (the JSON in #shac-trajectory, format in docs/rendering.md) with three.js.
//
// World frame as in the simulator: z up, metres, the walkers heading along +x. Each body's pose
// per frame is (position, unit quaternion w x y z) in world; shapes sit at fixed poses in their
// body's frame, as in the model.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const data = JSON.parse(document.getElementById('shac-trajectory').textContent);
const E = data.episodes, F = data.frames, B = data.bodies.length, M = data.muscles.length;

/** The bytes of a base64 string. */
function bytes(b64) {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out;
}
/** A little-endian float32 array from base64 (DataView, so the host's byte order does not matter). */
function floats(b64) {
  const raw = bytes(b64), view = new DataView(raw.buffer), out = new Float32Array(raw.length / 4);
  for (let i = 0; i < out.length; i++) out[i] = view.getFloat32(4 * i, true);
  return out;
}
const poses = floats(data.poses);          // [episode][frame][body][x y z qw qx qy qz]
const returns = floats(data.returns);      // [episode][frame]
const activations = M > 0 ? bytes(data.activations) : null; // [episode][frame][muscle], α·255
const check = (what, got, want) => { if (got !== want) throw new Error(`trajectory: ${what} has ${got} values, expected ${want}`); };
check('poses', poses.length, E * F * B * 7);
check('returns', returns.length, E * F);
if (activations) check('activations', activations.length, E * F * M);

// Episode e is drawn shifted by offsetY(e) along y, so the episodes walk side by side.
const offsetY = (e) => (e - (E - 1) / 2) * data.spacing;

// --- renderer, scene, camera ------------------------------------------------------------------
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.shadowMap.enabled = true;
renderer.shadowMap.type = THREE.PCFSoftShadowMap;
document.getElementById('view').appendChild(renderer.domElement);

const sky = new THREE.Color(0xdde6ee);
const scene = new THREE.Scene();
scene.background = sky;
scene.fog = new THREE.Fog(sky, 25, 90);

const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.05, 300);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;

const hemi = new THREE.HemisphereLight(0xffffff, 0x8a7f70, 1.6);
hemi.position.set(0, 0, 1);
scene.add(hemi);
const sun = new THREE.DirectionalLight(0xffffff, 2.4);
sun.castShadow = true;
sun.shadow.mapSize.set(2048, 2048);
sun.shadow.bias = -0.0005;
scene.add(sun, sun.target);

// --- ground: a plane textured with a 1 m grid, moved in whole metres with the camera target ----
// (a texture rather than line segments: long lines that pass behind the camera are dropped by
// some WebGL rasterisers, and the texture's mipmaps keep the far grid calm).
function gridTexture() {
  const px = 128, canvas = document.createElement('canvas');
  canvas.width = canvas.height = px;
  const g = canvas.getContext('2d');
  g.fillStyle = '#d8d2c4';
  g.fillRect(0, 0, px, px);
  g.fillStyle = '#a49c8a';
  g.fillRect(0, 0, px, 3);
  g.fillRect(0, 0, 3, px);
  const texture = new THREE.CanvasTexture(canvas);
  texture.wrapS = texture.wrapT = THREE.RepeatWrapping;
  texture.repeat.set(GROUND_SIZE, GROUND_SIZE);
  texture.anisotropy = renderer.capabilities.getMaxAnisotropy();
  texture.colorSpace = THREE.SRGBColorSpace;
  return texture;
}
const GROUND_SIZE = 400; // m
const ground = new THREE.Mesh(new THREE.PlaneGeometry(GROUND_SIZE, GROUND_SIZE),
  new THREE.MeshStandardMaterial({ map: gridTexture(), roughness: 1 }));
ground.receiveShadow = true;
scene.add(ground);

// --- bodies -----------------------------------------------------------------------------------
/** The geometry of one shape in its own frame (capsules and cylinders along local x). */
function geometry(shape) {
  switch (shape.kind) {
    case 'sphere': return new THREE.SphereGeometry(shape.radius, 24, 16);
    case 'capsule': return new THREE.CapsuleGeometry(shape.radius, 2 * shape.half_length, 8, 16).rotateZ(-Math.PI / 2);
    case 'cylinder': return new THREE.CylinderGeometry(shape.radius, shape.radius, 2 * shape.half_length, 20).rotateZ(-Math.PI / 2);
    case 'box': { const h = shape.half_extents; return new THREE.BoxGeometry(2 * h[0], 2 * h[1], 2 * h[2]); }
    default: throw new Error(`trajectory: unknown shape kind "${shape.kind}"`);
  }
}
const quat = (q) => new THREE.Quaternion(q[1], q[2], q[3], q[0]); // ours w x y z, three's x y z w
const translucent = M > 0; // let the muscles show through the bones
const bodyGroups = []; // [episode][body]
for (let e = 0; e < E; e++) {
  const groups = [];
  for (const body of data.bodies) {
    const g = new THREE.Group();
    for (const shape of body.shapes) {
      const mesh = new THREE.Mesh(geometry(shape), new THREE.MeshStandardMaterial({
        color: shape.colour, roughness: 0.55, metalness: 0.05,
        transparent: translucent, opacity: translucent ? 0.4 : 1, depthWrite: !translucent,
      }));
      mesh.position.fromArray(shape.pos);
      mesh.quaternion.copy(quat(shape.quat));
      mesh.castShadow = true;
      mesh.receiveShadow = !translucent;
      g.add(mesh);
    }
    scene.add(g);
    groups.push(g);
  }
  bodyGroups.push(groups);
}

// --- muscles: each via-point path as a chain of thin tubes, coloured by activation -------------
const segments = []; // {muscle, a: [body, local], b: [body, local]}
data.muscles.forEach((m, k) => {
  for (let s = 0; s + 1 < m.path.length; s++) {
    const p = m.path[s], q = m.path[s + 1];
    segments.push({ muscle: k, a: [p[0], new THREE.Vector3(p[1], p[2], p[3])], b: [q[0], new THREE.Vector3(q[1], q[2], q[3])] });
  }
});
const tubes = [];
if (segments.length > 0) {
  const tube = new THREE.CylinderGeometry(1, 1, 1, 8); // along y, scaled per segment
  for (let e = 0; e < E; e++) {
    const mesh = new THREE.InstancedMesh(tube, new THREE.MeshStandardMaterial({ roughness: 0.6 }), segments.length);
    mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    mesh.castShadow = true;
    mesh.frustumCulled = false;
    scene.add(mesh);
    tubes.push(mesh);
  }
  document.getElementById('legend').hidden = false;
}
const lowColour = new THREE.Color(0x3b5bdb), highColour = new THREE.Color(0xe03131);
const TUBE_RADIUS = 0.008; // m

// --- one frame --------------------------------------------------------------------------------
const base = (e, f, b) => ((e * F + f) * B + b) * 7;
const tmp = { p: new THREE.Vector3(), q: new THREE.Quaternion(), a: new THREE.Vector3(), b: new THREE.Vector3(),
  mid: new THREE.Vector3(), dir: new THREE.Vector3(), rot: new THREE.Quaternion(), scale: new THREE.Vector3(),
  m: new THREE.Matrix4(), c: new THREE.Color(), yAxis: new THREE.Vector3(0, 1, 0) };
/** Writes the world position of a point fixed on body b (local coordinates) at (e, f) into out. */
function worldPoint(e, f, b, local, out) {
  const i = base(e, f, b);
  tmp.q.set(poses[i + 4], poses[i + 5], poses[i + 6], poses[i + 3]);
  return out.copy(local).applyQuaternion(tmp.q).add(tmp.p.set(poses[i], poses[i + 1] + offsetY(e), poses[i + 2]));
}
function showFrame(f) {
  for (let e = 0; e < E; e++) {
    for (let b = 0; b < B; b++) {
      const i = base(e, f, b), g = bodyGroups[e][b];
      g.position.set(poses[i], poses[i + 1] + offsetY(e), poses[i + 2]);
      g.quaternion.set(poses[i + 4], poses[i + 5], poses[i + 6], poses[i + 3]);
    }
    if (tubes.length === 0) continue;
    segments.forEach((s, k) => {
      worldPoint(e, f, s.a[0], s.a[1], tmp.a);
      worldPoint(e, f, s.b[0], s.b[1], tmp.b);
      tmp.dir.subVectors(tmp.b, tmp.a);
      const length = tmp.dir.length();
      tmp.mid.addVectors(tmp.a, tmp.b).multiplyScalar(0.5);
      tmp.rot.setFromUnitVectors(tmp.yAxis, length > 0 ? tmp.dir.divideScalar(length) : tmp.yAxis);
      tmp.scale.set(TUBE_RADIUS, length, TUBE_RADIUS);
      tubes[e].setMatrixAt(k, tmp.m.compose(tmp.mid, tmp.rot, tmp.scale));
      const alpha = activations[(e * F + f) * M + s.muscle] / 255;
      tubes[e].setColorAt(k, tmp.c.copy(lowColour).lerp(highColour, alpha));
    });
    tubes[e].instanceMatrix.needsUpdate = true;
    tubes[e].instanceColor.needsUpdate = true;
  }
}

// --- camera: looks at the episodes' mean root (body 0) position, following it when asked -------
// The height the camera looks at: the mean height of the body origins at the first frame.
let lookHeight = 0;
for (let e = 0; e < E; e++) for (let b = 0; b < B; b++) lookHeight += poses[base(e, 0, b) + 2] / (E * B);
/** The mean root position over the episodes at frame f, at the height the camera looks at. */
function rootCentre(f, out) {
  out.set(0, 0, lookHeight);
  for (let e = 0; e < E; e++) {
    const i = base(e, f, 0);
    out.x += poses[i] / E; out.y += (poses[i + 1] + offsetY(e)) / E;
  }
  return out;
}
// One episode is seen from the side (it walks left to right); several, spaced along y, from
// behind and to the side, so that they stand side by side.
const centre0 = rootCentre(0, new THREE.Vector3());
const view = Math.max(1.7 * data.radius, 1.2) + 0.5 * data.spacing * (E - 1);
const direction = E > 1 ? new THREE.Vector3(-1.0, -1.2, 0.75) : new THREE.Vector3(0.8, -1.6, 0.45);
camera.position.copy(centre0).addScaledVector(direction, view);
controls.target.copy(centre0);
controls.update();
const shadowHalf = Math.max(4, 1.5 * view);
Object.assign(sun.shadow.camera, { left: -shadowHalf, right: shadowHalf, top: shadowHalf, bottom: -shadowHalf, near: 0.1, far: 60 });
sun.shadow.camera.updateProjectionMatrix();

const follow = document.getElementById('follow');
follow.checked = data.follow_root;
const lastCentre = centre0.clone(), centre = new THREE.Vector3(), shift = new THREE.Vector3();
function placeCamera(f) {
  if (follow.checked) {
    rootCentre(f, centre);
    shift.subVectors(centre, lastCentre);
    shift.z = 0;
    camera.position.add(shift);
    controls.target.add(shift);
    lastCentre.copy(centre);
    controls.update();
  }
  const t = controls.target;
  ground.position.set(Math.round(t.x), Math.round(t.y), 0);
  sun.target.position.copy(t);
  sun.position.copy(t).add(new THREE.Vector3(4, -6, 12));
}
follow.addEventListener('change', () => { if (follow.checked) rootCentre(frame, lastCentre); });

// --- the HUD and the player -------------------------------------------------------------------
document.getElementById('title').textContent = `${data.task} · ${data.run}` + (E > 1 ? ` · ${E} episodes` : '');
const clock = document.getElementById('clock'), returnsBox = document.getElementById('returns');
const slider = document.getElementById('slider'), playButton = document.getElementById('play');
const speedSelect = document.getElementById('speed');
slider.max = String(F - 1);
let frame = 0, time = 0, playing = true, lastWall = null;

function hud(f) {
  const steps = Math.max(...data.steps);
  clock.textContent = `step ${f} / ${steps} · t = ${(f * data.dt).toFixed(2)} s`;
  const lines = [];
  for (let e = 0; e < E; e++) {
    const ended = f >= data.steps[e] ? (data.terminated[e] ? ' (fell)' : ' (time-out)') : '';
    lines.push(`${E > 1 ? `episode ${e + 1}: ` : ''}return ${returns[e * F + f].toFixed(1)}${ended}`);
  }
  returnsBox.textContent = lines.join('\n');
  slider.value = String(f);
}
function draw() {
  showFrame(frame);
  placeCamera(frame);
  hud(frame);
  renderer.render(scene, camera);
}
/** Shows the frame at simulated time t (seconds, clamped to the trajectory). */
function seek(t) {
  time = Math.min(Math.max(t, 0), (F - 1) * data.dt);
  frame = Math.round(time / data.dt);
  draw();
}
function setPlaying(on) {
  playing = on;
  playButton.innerHTML = on ? '&#10074;&#10074;' : '&#9654;';
  lastWall = null;
}
function tick(wall) {
  if (playing) {
    if (lastWall !== null) {
      const duration = (F - 1) * data.dt;
      const t = time + (wall - lastWall) / 1000 * Number(speedSelect.value);
      seek(duration > 0 ? t % duration : 0); // loops
    }
    lastWall = wall;
  }
  requestAnimationFrame(tick);
}
playButton.addEventListener('click', () => setPlaying(!playing));
const step = (k) => { setPlaying(false); seek((frame + k) * data.dt); };
document.getElementById('back').addEventListener('click', () => step(-1));
document.getElementById('forward').addEventListener('click', () => step(1));
slider.addEventListener('input', () => { setPlaying(false); seek(Number(slider.value) * data.dt); });
window.addEventListener('keydown', (ev) => {
  if (['SELECT', 'INPUT', 'BUTTON'].includes(ev.target.tagName)) return; // they handle their own keys
  if (ev.code === 'Space') { setPlaying(!playing); ev.preventDefault(); }
  if (ev.code === 'ArrowLeft') step(-1);
  if (ev.code === 'ArrowRight') step(1);
});
controls.addEventListener('change', () => { if (!playing) renderer.render(scene, camera); });
window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
  draw();
});

// `#t=SECONDS` in the address opens the page paused at that time (used by the browser test).
const start = new URLSearchParams(window.location.hash.slice(1)).get('t');
setPlaying(start === null);
seek(start === null ? 0 : Number(start));
requestAnimationFrame(tick);
// For scripts and the browser's console: the player, and three's objects.
window.shacViewer = { frames: F, dt: data.dt, seek, play: () => setPlaying(true), pause: () => setPlaying(false), frame: () => frame,
  three: { THREE, scene, camera, controls, renderer } };
document.documentElement.dataset.ready = '1';
