// The report page's replay: two three.js views (clean | attacked) of the recorded body
// poses, a play/pause button and a time slider. What the browser test reads is written into
// <body data-*>: errors, figures loaded, frame digests at two times, and data-ready.
const body = document.body;
const errors = [];
function fail(text) {
  errors.push(String(text));
  body.dataset.errors = String(errors.length);
  const box = document.getElementById('errors');
  box.hidden = false;
  box.textContent = errors.join('\n');
}
window.addEventListener('error', (e) => fail(e.message || e.type));
window.addEventListener('unhandledrejection', (e) => fail(e.reason));
const consoleError = console.error.bind(console);
console.error = (...args) => { fail(args.join(' ')); consoleError(...args); };
body.dataset.errors = '0';

function countFigures() {
  const imgs = [...document.querySelectorAll('figure img')];
  body.dataset.figures = String(imgs.length);
  body.dataset.figuresLoaded = String(imgs.filter((i) => i.complete && i.naturalWidth > 0).length);
}

// FNV-1a over a string: a digest of a canvas's pixels (its PNG data URL).
function digest(text) {
  let h = 0x811c9dc5;
  for (let i = 0; i < text.length; i++) {
    h ^= text.charCodeAt(i);
    h = Math.imul(h, 0x01000193) >>> 0;
  }
  return h.toString(16).padStart(8, '0');
}

const data = JSON.parse(document.getElementById('replay-data').textContent);
const source = document.getElementById('three-src').textContent;
const THREE = await import(URL.createObjectURL(new Blob([source], { type: 'text/javascript' })));

function shapeMesh(shape, material) {
  let geometry;
  if (shape.box) {
    geometry = new THREE.BoxGeometry(...shape.box);
  } else if (shape.cylinder) {
    // three's cylinders run along y, the URDF's along z.
    geometry = new THREE.CylinderGeometry(shape.cylinder[0], shape.cylinder[0], shape.cylinder[1], 24);
    geometry.rotateX(Math.PI / 2);
  } else {
    geometry = new THREE.SphereGeometry(shape.sphere, 20, 14);
  }
  const mesh = new THREE.Mesh(geometry, material);
  mesh.position.set(...shape.p);
  mesh.quaternion.set(...shape.q);
  mesh.castShadow = true;
  return mesh;
}

function makeView(canvas, run) {
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.shadowMap.enabled = true;
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xdfe6ee);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.8);
  sun.castShadow = true;
  sun.shadow.mapSize.set(1024, 1024);
  Object.assign(sun.shadow.camera, { left: -2, right: 2, top: 2, bottom: -2, near: 0.1, far: 12 });
  scene.add(sun, sun.target);
  const ground = new THREE.Mesh(new THREE.PlaneGeometry(400, 400), new THREE.MeshStandardMaterial({ color: 0xc9ced6 }));
  ground.receiveShadow = true;
  scene.add(ground);
  const grid = new THREE.GridHelper(400, 400, 0x9aa1ad, 0xaeb4bf);
  grid.rotation.x = Math.PI / 2;
  grid.position.z = 0.001;
  scene.add(grid);
  const links = data.bodies.map((b) => {
    const group = new THREE.Group();
    const material = new THREE.MeshStandardMaterial({ color: b.colour, roughness: 0.6 });
    b.shapes.forEach((s) => group.add(shapeMesh(s, material)));
    scene.add(group);
    return group;
  });
  // A thin rod from each body's joint to its parent's, where the URDF may give no shape
  // (ANYmal's thigh); none from the trunk, whose box covers it.
  const rodMaterial = new THREE.MeshStandardMaterial({ color: 0x3d434d, roughness: 0.7 });
  const rods = data.bodies
    .map((b, i) => ({ child: i, parent: b.parent }))
    .filter((r) => r.parent !== null && r.parent !== 0)
    .map((r) => {
      const mesh = new THREE.Mesh(new THREE.CylinderGeometry(0.018, 0.018, 1, 12), rodMaterial);
      mesh.castShadow = true;
      scene.add(mesh);
      return { ...r, mesh };
    });
  const camera = new THREE.PerspectiveCamera(40, canvas.width / canvas.height, 0.05, 100);
  camera.up.set(0, 0, 1);
  return { renderer, scene, camera, sun, links, rods, run, label: document.getElementById(canvas.id.replace('view', 'label')) };
}

// The last frame of `run` at or before control step `step`.
function frameAt(run, step) {
  let lo = 0;
  let hi = run.steps.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (run.steps[mid] <= step) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function show(view, step) {
  const run = view.run;
  const f = frameAt(run, step);
  const n = data.bodies.length;
  const p = run.poses;
  view.links.forEach((group, b) => {
    const o = (f * n + b) * 7;
    group.position.set(p[o] / 1e3, p[o + 1] / 1e3, p[o + 2] / 1e3);
    group.quaternion.set(p[o + 3] / 1e4, p[o + 4] / 1e4, p[o + 5] / 1e4, p[o + 6] / 1e4).normalize();
  });
  const up = new THREE.Vector3(0, 1, 0);
  view.rods.forEach((r) => {
    const a = view.links[r.parent].position;
    const d = new THREE.Vector3().subVectors(view.links[r.child].position, a);
    const length = d.length();
    r.mesh.visible = length > 1e-3;
    if (!r.mesh.visible) return;
    r.mesh.position.copy(a).addScaledVector(d, 0.5);
    r.mesh.quaternion.setFromUnitVectors(up, d.divideScalar(length));
    r.mesh.scale.set(1, length, 1);
  });
  const base = view.links[0].position;
  view.camera.position.set(base.x - 1.2, base.y - 1.7, 0.85);
  view.camera.lookAt(base.x, base.y, Math.max(base.z * 0.6, 0.2));
  view.sun.position.set(base.x + 1.5, base.y - 1.0, 4.0);
  view.sun.target.position.copy(base);
  view.renderer.render(view.scene, view.camera);
  const fell = run.falls.filter((s) => s <= run.steps[f]).length;
  view.label.textContent = `${run.label} | t = ${(run.steps[f] * data.dt).toFixed(2)} s | reward so far ${(run.reward_e4[f] / 1e4).toFixed(3)} / step | falls ${fell}`;
  return { f, base: [base.x, base.y, base.z] };
}

const views = [0, 1].map((i) => makeView(document.getElementById(`view-${i}`), data.runs[i]));
const lastStep = Math.max(...data.runs.map((r) => r.steps[r.steps.length - 1]));
const slider = document.getElementById('time');
const button = document.getElementById('play');
const clock = document.getElementById('clock');
slider.max = String(lastStep);
let step = 0;
let playing = true;
let last = null;

function draw() {
  const out = views.map((v) => show(v, step));
  slider.value = String(Math.round(step));
  clock.textContent = `${(step * data.dt).toFixed(2)} s`;
  return out;
}

function tick(now) {
  if (playing && last !== null) {
    step += (now - last) / 1000 / data.dt;
    if (step > lastStep) step = 0;
    draw();
  }
  last = now;
  requestAnimationFrame(tick);
}

button.addEventListener('click', () => {
  playing = !playing;
  button.textContent = playing ? 'Pause' : 'Play';
});
slider.addEventListener('input', () => {
  step = Number(slider.value);
  draw();
});

// What the browser test checks: the frames at t = 0 and t = 1 s (or the end) differ.
function probe(at) {
  step = at;
  const out = draw();
  return {
    pixels: views.map((v) => digest(v.renderer.domElement.toDataURL('image/png'))).join(','),
    base: out.map((o) => o.base.map((x) => x.toFixed(3)).join(' ')).join(', '),
  };
}
const later = Math.min(Math.round(1 / data.dt), lastStep);
const a = probe(0);
const b = probe(later);
Object.assign(body.dataset, { frame0: a.pixels, frame1: b.pixels, base0: a.base, base1: b.base, probeStep: String(later) });
step = 0;
draw();
countFigures();
const pending = [...document.querySelectorAll('figure img')].filter((i) => !i.complete);
await Promise.all(pending.map((i) => new Promise((done) => { i.addEventListener('load', done); i.addEventListener('error', done); })));
countFigures();
body.dataset.ready = '1';
requestAnimationFrame(tick);
