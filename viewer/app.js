// The bonefrac dataset viewer: a case table from cases.parquet (api/cases.json),
// a case in 3D from its fragment meshes as glTF (glb/<file>), its case.json
// and pattern.svg (data/<file>). Every URL is relative, so a `--static`
// folder works behind any file server.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const $ = (id) => document.getElementById(id);
const FILTERS = [['f-type', 'ao_type'], ['f-bone', 'bone'], ['f-split', 'split'], ['f-status', 'status']];
const LABEL_COLOURS = { outer_cortex: 0xe3d8bf, canal: 0xc2665a, fracture: 0xe0302a, unlabelled: 0x808080 };
const LABEL_NAMES = { outer_cortex: 'outer cortex', canal: 'canal', fracture: 'fracture surface' };
const BACKGROUND = 0x20242a;
const state = { cases: [], filtered: [], rec: null, frags: [], token: 0 };
window.bonefrac = { timings: {}, background: BACKGROUND };

function fail(err) {
  console.error(err);
  $('error').textContent = String(err.message || err);
}

const fmt = (x, d = 2) => (x === null || x === undefined || Number.isNaN(x)) ? '' : Number(x).toFixed(d);

async function getJson(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: ${r.status} ${await r.text()}`);
  return r.json();
}

// ---- the table ----------------------------------------------------------

async function loadCases() {
  const t0 = performance.now();
  const doc = await getJson('api/cases.json');
  state.cases = doc.cases;
  const d = doc.dataset;
  $('dataset').textContent = d
    ? `${d.name} · ${state.cases.length} cases · bonefrac ${d.tool_version}`
    : `${state.cases.length} cases`;
  for (const [id, key] of FILTERS) {
    const sel = $(id);
    const values = [...new Set(state.cases.map((c) => c[key] ?? ''))].sort();
    sel.replaceChildren(new Option('all', '*'), ...values.map((v) => new Option(v === '' ? '(none)' : v, v)));
    sel.addEventListener('change', render);
  }
  $('f-text').addEventListener('input', render);
  render();
  window.bonefrac.timings.table_ms = performance.now() - t0;
  document.body.dataset.ready = 'table';
}

function render() {
  const want = FILTERS.map(([id, key]) => [key, $(id).value]);
  const q = $('f-text').value.trim().toLowerCase();
  state.filtered = state.cases.filter((c) =>
    want.every(([k, v]) => v === '*' || (c[k] ?? '') === v) &&
    (!q || [c.bone_id, c.ao_code, String(c.case_id)].some((s) => (s || '').toLowerCase().includes(q))));
  const rows = document.createDocumentFragment();
  for (const c of state.filtered) {
    const tr = document.createElement('tr');
    tr.dataset.caseId = c.case_id;
    tr.className = c.status;
    const cells = [c.case_id, c.status, c.split, c.ao_code || c.ao_type, c.zone, c.bone, c.bone_id,
      c.fragments, c.rejections, fmt(c.fragments_volume_mm3 / 1000, 1)];
    for (const v of cells) {
      const td = document.createElement('td');
      td.textContent = v ?? '';
      tr.append(td);
    }
    tr.addEventListener('click', () => openCase(c).catch(fail));
    rows.append(tr);
  }
  $('cases').tBodies[0].replaceChildren(rows);
  $('count').textContent = `${state.filtered.length} of ${state.cases.length} cases`;
}

// ---- 3D -----------------------------------------------------------------

let renderer, scene, camera, controls, root;

function initGL() {
  const canvas = $('canvas');
  renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
  scene = new THREE.Scene();
  scene.background = new THREE.Color(BACKGROUND);
  camera = new THREE.PerspectiveCamera(30, 1, 1, 20000);
  camera.up.set(0, 0, 1);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x445566, 1.6));
  const key = new THREE.DirectionalLight(0xffffff, 1.8);
  key.position.set(1, -2, 3);
  camera.add(key);
  scene.add(camera);
  root = new THREE.Group();
  scene.add(root);
  controls = new OrbitControls(camera, canvas);
  controls.addEventListener('change', draw);
  new ResizeObserver(resize).observe($('view3d'));
  resize();
}

function resize() {
  const el = $('view3d');
  const w = Math.max(1, el.clientWidth), h = Math.max(1, el.clientHeight);
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  draw();
}

function draw() {
  if (renderer) renderer.render(scene, camera);
}

// The file the page shows for a fragment: its GLB when written, else its PLY
// (the labels), else its first file (view_mesh_file in src/view/mod.rs).
function meshFile(f) {
  return f.files.find((p) => p.endsWith('.glb')) || f.files.find((p) => p.endsWith('.ply')) || f.files[0];
}

function fragmentColour(k, n) {
  return new THREE.Color().setHSL((k / Math.max(n, 1) + 0.58) % 1, 0.55, 0.58);
}

function clearScene() {
  for (const g of [...root.children]) {
    root.remove(g);
    g.traverse((o) => { if (o.isMesh) { o.geometry.dispose(); o.material.dispose(); } });
  }
  state.frags = [];
}

async function openCase(c) {
  const token = ++state.token;
  const t0 = performance.now();
  document.body.dataset.ready = 'loading';
  for (const tr of $('cases').tBodies[0].rows) tr.classList.toggle('selected', Number(tr.dataset.caseId) === c.case_id);
  $('case-title').textContent = `case ${c.case_id} · ${c.ao_code || c.ao_type} · ${c.bone_id} · ${c.status}`;
  clearScene();
  draw();
  if (c.status !== 'ok') {
    $('controls').disabled = true;
    $('pattern').removeAttribute('src');
    $('images').replaceChildren();
    showNumbers(c, null);
    finishOpen(c, t0);
    return;
  }
  const rec = await getJson(`data/${c.path}/case.json`);
  if (token !== state.token) return;
  state.rec = rec;
  const loader = new GLTFLoader();
  const loaded = await Promise.all(rec.fragments.map((f) => loader.loadAsync(`glb/${meshFile(f)}`)));
  if (token !== state.token) return;
  const n = rec.fragments.length;
  loaded.forEach((gltf, k) => {
    const f = rec.fragments[k];
    const group = new THREE.Group();
    group.matrixAutoUpdate = false;
    // Millimetres, as the manifests: drop the node's 0.001 (metres for other viewers).
    gltf.scene.traverse((o) => {
      o.scale.set(1, 1, 1);
      if (o.isMesh) {
        const label = o.material.name || 'unlabelled';
        o.userData.label = label;
        o.userData.fragment = k;
        o.material.dispose();
        o.material = new THREE.MeshStandardMaterial({ roughness: 0.75, metalness: 0, flatShading: true, side: THREE.DoubleSide });
      }
    });
    group.add(gltf.scene);
    const pose = f.pose ? new THREE.Matrix4().set(...f.pose.flat()) : null;
    group.userData = { fragment: f, pose, colour: fragmentColour(k, n) };
    root.add(group);
    state.frags.push(group);
  });
  // Exploded view: the main fragments pushed apart along the shaft, the
  // wedges and intermediate fragments outwards from the fracture zone.
  const box = new THREE.Box3().setFromObject(root);
  const size = box.getSize(new THREE.Vector3());
  const spread = 0.18 * Math.max(size.x, size.y, size.z);
  const centreOf = (f) => new THREE.Vector3().fromArray(f.bbox_min).add(new THREE.Vector3().fromArray(f.bbox_max)).multiplyScalar(0.5);
  const isMain = (f) => f.role === 'proximal' || f.role === 'distal';
  const byRole = (r) => rec.fragments.find((f) => f.role === r);
  const axis = (byRole('distal') && byRole('proximal'))
    ? centreOf(byRole('distal')).sub(centreOf(byRole('proximal'))).normalize()
    : new THREE.Vector3(0, 0, -1);
  const minors = rec.fragments.filter((f) => !isMain(f));
  const zone = minors.length
    ? minors.reduce((a, f) => a.add(centreOf(f)), new THREE.Vector3()).multiplyScalar(1 / minors.length)
    : box.getCenter(new THREE.Vector3());
  for (const g of state.frags) {
    const f = g.userData.fragment;
    const dir = centreOf(f).sub(zone);
    if (isMain(f)) {
      dir.copy(axis).multiplyScalar(f.role === 'distal' ? 1 : -1);
    } else {
      dir.addScaledVector(axis, -dir.dot(axis));
      if (dir.lengthSq() < 1e-9) dir.set(axis.y, -axis.x, 0);
      if (dir.lengthSq() < 1e-9) dir.set(1, 0, 0);
    }
    g.userData.explode = dir.normalize().multiplyScalar(isMain(f) ? spread : 0.6 * spread);
  }
  const hasPoses = rec.fragments.some((f) => f.pose);
  $('displaced').disabled = !hasPoses;
  $('displaced').parentElement.title = hasPoses ? '' : 'no displaced pose (output.displacement off)';
  $('controls').disabled = false;
  $('displaced').disabled = !hasPoses;
  if (!hasPoses) $('displaced').checked = false;
  $('pattern').src = `data/${c.path}/pattern.svg`;
  showRadiographs(rec, token).catch(fail);
  applyPose();
  applyColours();
  showNumbers(c, rec);
  finishOpen(c, t0);
}

function finishOpen(c, t0) {
  draw();
  requestAnimationFrame(() => {
    window.bonefrac.timings.case_ms = performance.now() - t0;
    document.body.dataset.caseId = c.case_id;
    document.body.dataset.ready = 'case';
  });
}

function applyPose() {
  const displaced = $('displaced').checked, exploded = $('exploded').checked;
  for (const g of state.frags) {
    const m = new THREE.Matrix4();
    if (displaced && g.userData.pose) m.copy(g.userData.pose);
    if (exploded) m.premultiply(new THREE.Matrix4().makeTranslation(g.userData.explode));
    g.matrix.copy(m);
    g.matrixWorldNeedsUpdate = true;
  }
  // Keep every fragment in view as they move.
  root.updateMatrixWorld(true);
  if (state.frags.length) fitCamera(new THREE.Box3().setFromObject(root), state.rec?.bone?.frame);
  draw();
}

function applyColours() {
  const byLabel = document.querySelector('input[name=colour]:checked').value === 'label';
  const labels = new Set();
  for (const g of state.frags) {
    g.traverse((o) => {
      if (!o.isMesh) return;
      labels.add(o.userData.label);
      o.material.color.set(byLabel ? (LABEL_COLOURS[o.userData.label] ?? LABEL_COLOURS.unlabelled) : g.userData.colour);
    });
  }
  const legend = $('legend');
  legend.replaceChildren();
  const item = (colour, text) => {
    const sw = document.createElement('span');
    sw.style.background = '#' + new THREE.Color(colour).getHexString();
    legend.append(sw, text);
  };
  if (byLabel) {
    for (const l of ['outer_cortex', 'canal', 'fracture']) if (labels.has(l)) item(LABEL_COLOURS[l], LABEL_NAMES[l]);
  } else {
    for (const g of state.frags) item(g.userData.colour, `${g.userData.fragment.fragment_id} ${g.userData.fragment.role}`);
  }
  document.body.dataset.colour = byLabel ? 'label' : 'fragment';
  draw();
}

// From the side, proximal end up: the bone's canonical frame (bone.frame,
// row-major 4×4, canonical → mesh coordinates) gives the long axis (its +z)
// and the anterior direction (its +y); the camera looks from behind (−y),
// so an imported bone in its own file's frame is not seen end-on.
function fitCamera(box, frame) {
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3());
  const r = 0.5 * size.length();
  const dist = r / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 1.05;
  const column = (k) => (frame ? new THREE.Vector3(frame[0][k], frame[1][k], frame[2][k]) : new THREE.Vector3(...[0, 1, 2].map((i) => (i === k ? 1 : 0)))).normalize();
  camera.up.copy(column(2));
  // OrbitControls keeps the up direction it was made with: tell it the new one.
  controls._quat.setFromUnitVectors(camera.up, new THREE.Vector3(0, 1, 0));
  controls._quatInverse.copy(controls._quat).invert();
  camera.position.copy(centre).add(column(1).multiplyScalar(-dist));
  camera.near = dist / 100;
  camera.far = dist * 10;
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
}

// ---- radiographs ----------------------------------------------------------

// The bytes of `bytes` inflated (`format`: 'deflate' for zlib, 'gzip').
async function inflate(bytes, format) {
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream(format));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

// A greyscale PNG (8 or 16 bits, not interlaced) as {width, height, values}:
// a browser's <img> would drop a 16-bit image to 8 bits before any window.
async function readGreyPng(url) {
  const buf = new Uint8Array(await (await fetch(url)).arrayBuffer());
  const view = new DataView(buf.buffer);
  let width = 0, height = 0, depth = 8;
  const idat = [];
  for (let at = 8; at < buf.length;) {
    const len = view.getUint32(at);
    const type = String.fromCharCode(...buf.subarray(at + 4, at + 8));
    if (type === 'IHDR') {
      width = view.getUint32(at + 8);
      height = view.getUint32(at + 12);
      depth = buf[at + 16];
      if (buf[at + 17] !== 0 || buf[at + 20] !== 0) throw new Error(`${url}: not a plain greyscale PNG`);
    } else if (type === 'IDAT') {
      idat.push(buf.subarray(at + 8, at + 8 + len));
    }
    at += 12 + len;
  }
  const raw = await inflate(new Blob(idat), 'deflate');
  const bpp = depth / 8, stride = width * bpp;
  const out = new Uint8Array(height * stride);
  for (let y = 0; y < height; y++) {
    const f = raw[y * (stride + 1)];
    const src = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const row = out.subarray(y * stride, (y + 1) * stride);
    const prev = y > 0 ? out.subarray((y - 1) * stride, y * stride) : new Uint8Array(stride);
    for (let i = 0; i < stride; i++) {
      const a = i >= bpp ? row[i - bpp] : 0, b = prev[i], c = i >= bpp ? prev[i - bpp] : 0;
      let p = 0;
      if (f === 1) p = a;
      else if (f === 2) p = b;
      else if (f === 3) p = (a + b) >> 1;
      else if (f === 4) { const q = a + b - c, pa = Math.abs(q - a), pb = Math.abs(q - b), pc = Math.abs(q - c); p = pa <= pb && pa <= pc ? a : pb <= pc ? b : c; }
      row[i] = (src[i] + p) & 255;
    }
  }
  const values = new Float32Array(width * height);
  for (let i = 0; i < values.length; i++) values[i] = depth === 16 ? (out[2 * i] << 8) | out[2 * i + 1] : out[i];
  return { width, height, values };
}

// The CT's slice previews, then each radiograph of the case
// (volume.radiographs in case.json), windowed
// to its own 1st–99.5th percentiles, with every fragment's projected mask
// outlined in its colour and the fracture surfaces' mask in white.
async function showRadiographs(rec, token) {
  const box = $('images');
  box.replaceChildren();
  delete document.body.dataset.radiographs;
  // The CT's slices through the fracture (8-bit previews, as read).
  for (const p of rec.volume?.previews ?? []) {
    const fig = document.createElement('figure');
    const img = document.createElement('img');
    img.className = 'slice';
    img.src = `data/${p}`;
    img.alt = p;
    const cap = document.createElement('figcaption');
    cap.textContent = `CT ${p.replace(/^.*ct_(\w+)\.png$/, '$1')}`;
    fig.append(img, cap);
    box.append(fig);
  }
  const views = rec.volume?.radiographs ?? [];
  for (const r of views) {
    const [img, ...masks] = await Promise.all([r.path, ...r.masks.map((m) => m.path), r.fracture_mask].map((p) => readGreyPng(`data/${p}`)));
    if (token !== state.token) return;
    const fracture = masks.pop();
    const { width: w, height: h, values } = img;
    const sorted = Float32Array.from(values).sort();
    const lo = sorted[Math.floor(0.01 * sorted.length)], hi = sorted[Math.floor(0.995 * sorted.length)];
    const canvas = document.createElement('canvas');
    canvas.width = w;
    canvas.height = h;
    const ctx = canvas.getContext('2d');
    const data = ctx.createImageData(w, h);
    for (let i = 0; i < w * h; i++) {
      const g = Math.max(0, Math.min(255, (255 * (values[i] - lo)) / Math.max(hi - lo, 1e-9)));
      data.data.set([g, g, g, 255], 4 * i);
    }
    const outline = (mask, colour) => {
      const c = new THREE.Color(colour);
      for (let y = 1; y < h - 1; y++) {
        for (let x = 1; x < w - 1; x++) {
          const i = x + w * y;
          if (mask.values[i] && !(mask.values[i - 1] && mask.values[i + 1] && mask.values[i - w] && mask.values[i + w])) {
            data.data.set([255 * c.r, 255 * c.g, 255 * c.b, 255], 4 * i);
          }
        }
      }
    };
    masks.forEach((m, k) => {
      const g = state.frags.find((f) => f.userData.fragment.fragment_id === r.masks[k].fragment_id);
      outline(m, g ? g.userData.colour : 0xffff00);
    });
    outline(fracture, 0xffffff);
    ctx.putImageData(data, 0, 0);
    const fig = document.createElement('figure');
    const cap = document.createElement('figcaption');
    cap.textContent = `${r.view}: ${w}×${h} px, ${r.pixel_mm.toFixed(2)} mm`;
    fig.append(canvas, cap);
    fig.dataset.view = r.view;
    box.append(fig);
  }
  document.body.dataset.radiographs = String(views.length);
}

// ---- numbers ------------------------------------------------------------

function table(rows, head) {
  const t = document.createElement('table');
  if (head) {
    const tr = t.createTHead().insertRow();
    for (const h of head) { const th = document.createElement('th'); th.textContent = h; tr.append(th); }
  }
  const body = t.createTBody();
  for (const r of rows) {
    const tr = body.insertRow();
    for (const v of r) tr.insertCell().textContent = v ?? '';
  }
  return t;
}

function showNumbers(c, rec) {
  const out = $('numbers');
  const rel = c.intact_volume_mm3 ? (c.fragments_volume_mm3 - c.intact_volume_mm3) / c.intact_volume_mm3 : NaN;
  const rows = [
    ['AO/OTA', `${c.ao_code || '(failed)'} (drawn ${c.ao_type}), ${c.zone || '–'} third`],
    ['bone', `${c.bone_id} (${c.bone}, ${c.side}${c.sex ? ', ' + c.sex : ''}; ${c.bone_source}), ${fmt(c.bone_length_mm, 1)} mm`],
    ['centre', `${fmt(c.centre_v_mm, 1)} mm (${fmt(c.centre_share * 100, 1)} % of the diaphysis), rotation ${fmt(c.rotation_deg, 1)}°`],
    ['volume', `intact ${fmt(c.intact_volume_mm3 / 1000, 3)} cm³, fragments ${fmt(c.fragments_volume_mm3 / 1000, 3)} cm³ (Δ ${Number.isNaN(rel) ? '–' : rel.toExponential(1)})`],
    ['quality 2r/R', `crossed faces ${c.crossed_faces}: mean ${fmt(c.quality_mean_before, 3)} → ${fmt(c.quality_mean_after, 3)}, min ${fmt(c.quality_min_before, 3)} → ${fmt(c.quality_min_after, 3)}`],
    ['roughness', `${fmt(c.perturbation_mm, 2)} mm`],
    ['attempts', `${c.attempts} (${c.rejections} rejected)`],
  ];
  if (c.displaced) rows.push(['displacement', `shortening ${fmt(c.shortening_mm, 1)} mm, angulation ${fmt(c.angulation_anterior_deg, 1)}° apex anterior and ${fmt(c.angulation_lateral_deg, 1)}° apex lateral, ${fmt(c.rotation_external_deg, 1)}° external rotation, shift ${fmt(c.translation_anterior_mm, 1)} mm anterior and ${fmt(c.translation_lateral_mm, 1)} mm lateral`]);
  if (c.assembly_path) rows.push(['assembly', `${c.assembly_path} (${c.assembly_split}, scale ${c.assembly_scale})`]);
  const parts = [table(rows)];
  if (rec) {
    parts.push(table(rec.fragments.map((f) => [f.fragment_id, f.role, fmt(f.volume_mm3 / 1000, 3),
      fmt(f.area_outer_mm2, 0), fmt(f.area_canal_mm2, 0), fmt(f.area_fracture_mm2, 0), f.triangles]),
    ['id', 'role', 'cm³', 'outer mm²', 'canal mm²', 'fracture mm²', 'triangles']));
  }
  const reasons = c.rejection_reasons || [];
  if (reasons.length) {
    const ol = document.createElement('ol');
    for (const r of reasons) { const li = document.createElement('li'); li.textContent = r; ol.append(li); }
    const h = document.createElement('div');
    h.textContent = 'rejections:';
    parts.push(h, ol);
  }
  out.replaceChildren(...parts);
}

// ---- start --------------------------------------------------------------

for (const el of document.querySelectorAll('input[name=colour]')) el.addEventListener('change', applyColours);
$('exploded').addEventListener('change', applyPose);
$('displaced').addEventListener('change', applyPose);
try {
  initGL();
} catch (e) {
  fail(new Error(`WebGL is not available: ${e.message || e}`));
}
loadCases().catch(fail);
