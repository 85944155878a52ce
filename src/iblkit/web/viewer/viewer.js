// iblkit view: the page. Loads /view.json (what `iblkit view` serves), lights the sphere grid,
// the mirror ball and an optional glTF model with the bake's three target files exactly as a
// three.js app does (KTX2Loader + iblkit-three.js, scene.environment), and draws on demand.
//
// Query options (also what the controls set): exposure=EV, rotation=deg, blur=mip (0: the
// skybox), mode=full|diffuse|specular, tonemap=aces|agx|neutral|linear, show=model|spheres|both,
// ui=0 (no panel), dpr=X (pixel ratio), fps=1 (draw every frame and show frames per second),
// snapshot=1 (hand the first frame's pixels to a test) or snapshot=NAME[:key=value,...];...
// (one frame per entry, with those controls changed).
//
// For tests and benchmarks the page reports through `window.__iblkit` (the protocol of the
// browser test harness, tests/engines/harness.js): state "pending" -> "rendered" after the first
// frame (kind "canvas", or "images" with snapshot), or "failed" with the error.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { KTX2Loader } from "three/addons/loaders/KTX2Loader.js";
import { loadEnvironment } from "iblkit-three";

const report = { state: "pending" };
window.__iblkit = report;
const query = new URLSearchParams(location.search);
const $ = (id) => document.getElementById(id);

function fail(error) {
  const text = error && error.stack ? `${error}\n${error.stack}` : String(error);
  $("error").hidden = false;
  $("error").textContent = `iblkit view: ${error}`;
  if (report.state === "pending") Object.assign(report, { state: "failed", error: text });
}
window.addEventListener("error", (e) => fail(e.error || e.message));
window.addEventListener("unhandledrejection", (e) => fail(e.reason));

const TONEMAPS = {
  aces: THREE.ACESFilmicToneMapping, agx: THREE.AgXToneMapping,
  neutral: THREE.NeutralToneMapping, linear: THREE.LinearToneMapping,
};
const MODES = { full: [1, 1], diffuse: [1, 0], specular: [0, 1] };

async function json(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
  return r.json();
}

// diffuse-only / specular-only: scale three's indirect diffuse and specular terms after its own
// lighting code ran (weights 1, 1 leave MeshStandardMaterial's result untouched)
const weights = { value: new THREE.Vector2(1, 1) };
function withWeights(material) {
  material.onBeforeCompile = (shader) => {
    shader.uniforms.iblkitWeights = weights;
    shader.fragmentShader = "uniform vec2 iblkitWeights;\n" + shader.fragmentShader.replace(
      "#include <lights_fragment_end>",
      "#include <lights_fragment_end>\n" +
      "\treflectedLight.indirectDiffuse *= iblkitWeights.x;\n" +
      "\treflectedLight.indirectSpecular *= iblkitWeights.y;");
  };
  material.customProgramCacheKey = () => "iblkit-weights";
  return material;
}

function sphereGrid(desc) {
  const group = new THREE.Group();
  const seg = desc.sphere_segments;
  const geometry = new THREE.SphereGeometry(1, seg.width, seg.height);
  for (const s of desc.spheres) {
    const mesh = new THREE.Mesh(geometry, withWeights(new THREE.MeshStandardMaterial({
      color: new THREE.Color(...s.base_colour), metalness: s.metallic,
      roughness: s.roughness })));
    mesh.name = s.name;
    mesh.position.set(...s.centre);
    mesh.scale.setScalar(s.radius);
    group.add(mesh);
  }
  return group;
}

// the model, scaled and moved to sit where the sphere grid is
async function loadModel(url, ktx2, desc) {
  const loader = new GLTFLoader().setKTX2Loader(ktx2);
  const gltf = await loader.loadAsync(url);
  const root = gltf.scene;
  root.traverse((o) => { if (o.isMesh) [].concat(o.material).forEach(withWeights); });
  const box = new THREE.Box3().setFromObject(root);
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  const target = new THREE.Vector3(...desc.camera.target);
  const scale = 6 / size;
  root.scale.multiplyScalar(scale);
  root.position.sub(box.getCenter(new THREE.Vector3()).multiplyScalar(scale)).add(target);
  return root;
}

// how many of the model's texture maps came from KTX2 files (compressed textures)
function ktx2Maps(root) {
  const maps = new Set();
  root?.traverse((o) => {
    for (const m of [].concat(o.material || [])) {
      for (const v of Object.values(m)) if (v && v.isCompressedTexture) maps.add(v);
    }
  });
  return maps.size;
}

function fmtBytes(n) {
  return n >= 1 << 20 ? `${(n / (1 << 20)).toFixed(1)} MiB` : `${(n / 1024).toFixed(0)} KiB`;
}

function row(table, cells, numeric = []) {
  const tr = table.insertRow();
  cells.forEach((c, i) => {
    const td = tr.insertCell();
    td.textContent = c;
    if (numeric.includes(i)) td.className = "num";
  });
}

function showManifest(m) {
  const t = $("manifest");
  const src = m.source || {};
  row(t, ["source", `${src.path ?? "?"} (${src.width}×${src.height} ${src.format ?? ""})`]);
  const ad = m.adapter || {};
  row(t, ["adapter", [ad.name, ad.backend, ad.adapter_type].filter(Boolean).join(", ") || "?"]);
  row(t, ["iblkit", m.iblkit ?? "?"]);
  for (const [name, p] of Object.entries(m.products || {})) {
    const size = p.width ? `${p.width}×${p.height}${p.faces === 6 ? "×6" : ""}` : "";
    row(t, [name, [[size, p.format].filter(Boolean).join(" "),
      p.levels > 1 ? `${p.levels} levels` : "", fmtBytes(p.bytes ?? 0)]
      .filter(Boolean).join(", ")]);
  }
  const three = (m.targets || {}).three;
  if (three) {
    for (const [name, f] of Object.entries(three.files)) row(t, [`three/${name}`, fmtBytes(f.bytes)]);
    const r = three.specular.roughness.map((x) => x.toFixed(2)).join(", ");
    row(t, ["three levels", `${three.specular.face_size}², roughness ${r}`]);
  }
  const ms = m.timings_ms || {};
  if (ms.total_wall != null) {
    const top = Object.entries(ms.wall || {}).sort((a, b) => b[1] - a[1]).slice(0, 3)
      .map(([k, v]) => `${k} ${(v / 1000).toFixed(1)} s`);
    row(t, ["bake time", `${(ms.total_wall / 1000).toFixed(1)} s (${top.join(", ")})`]);
  }
  $("manifest-json").textContent = JSON.stringify(m, null, 1);
}

function showCompare(c) {
  if (!c) return;
  $("compare-box").hidden = false;
  $("compare").src = c.image;
  $("compare-link").href = c.image;
  $("compare-caption").textContent =
    `iblkit preview --compare at ${c.width}×${c.height}, reference ${c.samples} samples per ` +
    `pixel and strategy. Right panel: relative luminance error |split − ref| / ref, ` +
    `black 0 % → red → yellow → white ${Math.round(c.scale_max * 100)} % and above.`;
  // relative RMSE per sphere as the grid: rows dielectric / metal, columns roughness 0 .. 1
  const t = $("compare-table");
  const columns = c.errors.length / 2;
  const head = t.createTHead().insertRow();
  head.insertCell().textContent = "RMSE %";
  for (let k = 0; k < columns; k++) {
    head.insertCell().textContent = `r ${(k / (columns - 1)).toFixed(1)}`;
  }
  for (const [r, name] of ["dielectric", "metal"].entries()) {
    const tr = t.insertRow();
    tr.insertCell().textContent = name;
    for (const e of c.errors.slice(r * columns, (r + 1) * columns)) {
      const td = tr.insertCell();
      td.className = "num";
      td.textContent = (e.rmse * 100).toFixed(1);
      td.title = `${e.label}: relative RMSE ${(e.rmse * 100).toFixed(2)} %` +
        (e.noise == null ? "" : `, reference noise ${(e.noise * 100).toFixed(2)} %`);
      if (e.noise != null && e.noise >= 0.5 * e.rmse) td.classList.add("noisy");
    }
  }
}

async function main() {
  const cfg = await json("/view.json");
  const desc = await json(cfg.scene);
  const canvas = $("view");
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
  renderer.setPixelRatio(query.has("dpr") ? +query.get("dpr") : window.devicePixelRatio);
  renderer.setSize(window.innerWidth, window.innerHeight, false);

  const ktx2 = new KTX2Loader().detectSupport(renderer);
  const [pmrem, skybox] = await Promise.all([
    loadEnvironment(ktx2, cfg.pmrem), loadEnvironment(ktx2, cfg.skybox, { pmrem: false })]);
  const maxLod = pmrem.image[0].mipmaps.length - 1;

  const scene = new THREE.Scene();
  scene.environment = pmrem;
  const grid = sphereGrid(desc);
  scene.add(grid);
  let model = null;
  if (cfg.model) {
    model = await loadModel(cfg.model, ktx2, desc);
    scene.add(model);
  }

  const c = desc.camera;
  const camera = new THREE.PerspectiveCamera(c.fov_y_deg, 1, c.near, c.far);
  const controls = new OrbitControls(camera, canvas);
  function resetView() {
    camera.position.set(...c.position);
    camera.up.set(...c.up);
    controls.target.set(...c.target);
    camera.lookAt(controls.target);
    controls.update();
  }
  resetView();

  // --- controls -------------------------------------------------------------------------
  const ui = {
    exposure: $("exposure"), rotation: $("rotation"), blur: $("blur"), mode: $("mode"),
    tonemap: $("tonemap"), show: $("show"),
  };
  ui.blur.max = String(maxLod);
  for (const [k, el] of Object.entries(ui)) if (query.has(k)) el.value = query.get(k);
  if (model) { $("show-row").hidden = false; if (!query.has("show")) ui.show.value = "model"; }
  if (query.get("ui") === "0") $("panel").classList.add("hidden");
  $("title").textContent = cfg.title + (cfg.model
    ? ` · ${decodeURIComponent(cfg.model.split("/").pop())}` +
      (cfg.model_textures ? ` (${cfg.model_textures} KTX2 textures)` : "")
    : "");
  document.title = `iblkit view: ${cfg.title}`;

  function settings() {
    const ev = +ui.exposure.value, deg = +ui.rotation.value, mip = +ui.blur.value;
    if (!(ui.tonemap.value in TONEMAPS)) ui.tonemap.value = "aces";
    if (!(ui.mode.value in MODES)) ui.mode.value = "full";
    renderer.toneMapping = TONEMAPS[ui.tonemap.value];
    renderer.toneMappingExposure = 2 ** ev;
    scene.environmentRotation.set(0, THREE.MathUtils.degToRad(deg), 0);
    scene.backgroundRotation.copy(scene.environmentRotation);
    // blur: show level `mip` of the prefiltered cube (three samples lod = maxLod r (2 - r))
    scene.background = mip > 0 ? pmrem : skybox;
    scene.backgroundBlurriness = mip > 0 ? 1 - Math.sqrt(1 - Math.min(mip / maxLod, 1)) : 0;
    weights.value.set(...MODES[ui.mode.value]);
    const show = model ? ui.show.value : "spheres";
    grid.visible = show !== "model";
    if (model) model.visible = show !== "spheres";
    $("exposure-value").textContent = `${ev >= 0 ? "+" : ""}${ev.toFixed(1)} EV`;
    $("rotation-value").textContent = `${deg.toFixed(0)}°`;
    $("blur-value").textContent = mip > 0 ? `prefiltered level ${mip} of ${maxLod}` : "skybox";
  }
  function apply() { settings(); requestDraw(); }
  for (const el of Object.values(ui)) el.addEventListener("input", apply);
  $("reset").addEventListener("click", () => { resetView(); requestDraw(); });
  $("hide").addEventListener("click", () => $("panel").classList.add("hidden"));
  window.addEventListener("keydown", (e) => {
    if (e.key === "h" || e.key === "H") $("panel").classList.toggle("hidden");
  });
  controls.addEventListener("change", () => requestDraw());
  window.addEventListener("resize", () => requestDraw());

  // --- drawing: on demand, or every frame with ?fps=1 ------------------------------------
  const fps = query.get("fps") === "1";
  const times = [];
  let queued = false, first = true;
  function requestDraw() {
    if (!queued) { queued = true; requestAnimationFrame(draw); }
  }
  function render() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    const px = renderer.getPixelRatio();
    if (canvas.width !== Math.floor(w * px) || canvas.height !== Math.floor(h * px)) {
      renderer.setSize(w, h, false);
    }
    camera.aspect = w / h;
    // narrower than 16:9 (the panel beside it): keep the grid's width in view
    const tanY = Math.tan(THREE.MathUtils.degToRad(c.fov_y_deg) / 2);
    const fit = Math.min(1, camera.aspect / (16 / 9));
    camera.fov = THREE.MathUtils.radToDeg(2 * Math.atan(tanY / fit));
    camera.updateProjectionMatrix();
    renderer.render(scene, camera);
    report.frames = (report.frames || 0) + 1;  // frames drawn (the view-fps benchmark)
  }
  function draw(now) {
    queued = false;
    render();
    if (first) { first = false; firstFrame(); }
    if (fps) {
      times.push(now);
      while (times.length > 1 && now - times[0] > 2000) times.shift();
      if (times.length > 1) {
        const dt = (times[times.length - 1] - times[0]) / (times.length - 1);
        const fpsInfo = { fps: 1000 / dt, frame_ms: dt, frames: times.length,
                          width: canvas.width, height: canvas.height };
        report.fps = fpsInfo;
        $("fps").textContent = `${fpsInfo.fps.toFixed(1)} fps  ${dt.toFixed(2)} ms  ` +
          `${canvas.width}×${canvas.height}`;
      }
      requestDraw();
    }
  }
  function firstFrame() {
    const info = {
      three: THREE.REVISION, size: pmrem.image[0].width, levels: maxLod + 1,
      width: canvas.width, height: canvas.height, tonemap: ui.tonemap.value,
      exposure: +ui.exposure.value, model: Boolean(model), model_ktx2: ktx2Maps(model),
    };
    if (query.has("snapshot")) {
      Object.assign(report, { state: "rendered", kind: "images", images: snapshots(), info });
    } else {
      requestAnimationFrame(() => requestAnimationFrame(() => Object.assign(
        report, { state: "rendered", kind: "canvas", selector: "#view", info })));
    }
  }
  // ?snapshot=1: the first frame; ?snapshot=NAME[:key=value,...];... : one frame per entry,
  // each with those controls changed from the page's settings (tests compare several
  // renders of one page). Each is read in the same task as its draw, before the browser may
  // clear the buffer.
  function snapshots() {
    const spec = query.get("snapshot");
    const base = Object.fromEntries(Object.entries(ui).map(([k, el]) => [k, el.value]));
    const images = {};
    for (const entry of spec === "1" ? ["view"] : spec.split(";").filter(Boolean)) {
      const [name, changes = ""] = entry.split(":");
      for (const [k, el] of Object.entries(ui)) el.value = base[k];
      for (const kv of changes.split(",").filter(Boolean)) {
        const [k, v] = kv.split("=");
        if (!(k in ui)) throw new Error(`snapshot ${name}: no control ${k}`);
        ui[k].value = v;
      }
      settings();
      render();
      images[name] = canvas.toDataURL("image/png");
    }
    for (const [k, el] of Object.entries(ui)) el.value = base[k];
    settings();
    return images;
  }
  $("fps").hidden = !fps;
  apply();

  // the panel's information loads after the first frame is queued
  showCompare(cfg.compare);
  showManifest(await json(cfg.manifest));
}

main().catch(fail);
