// The HTML, CSS and JavaScript of viewer.cpp's pages (see viewer.h). Internal.
#pragma once

namespace topomatch::viewer {

inline constexpr const char* kPageStyle = R"css(
html, body { margin: 0; height: 100%; overflow: hidden; background: #fff; font: 13px/1.4 sans-serif; color: #222; }
#view, #overlay { position: absolute; left: 0; top: 0; width: 100%; height: 100%; display: block; }
#overlay { pointer-events: none; }
#bar { position: absolute; left: 0; right: 0; top: 0; padding: 6px 10px; background: rgba(255,255,255,0.85);
       border-bottom: 1px solid #ddd; }
#bar h1 { font-size: 15px; margin: 0 0 2px 0; }
#bar .note { color: #555; }
#bar label { margin-right: 12px; white-space: nowrap; }
#bar label.off { color: #aaa; }
#legend { display: none; margin-left: 8px; }
#legend span.ramp { display: inline-block; width: 120px; height: 10px; vertical-align: middle;
  background: linear-gradient(to right, rgb(48,18,180), rgb(40,160,220), rgb(120,220,90), rgb(250,200,40), rgb(220,30,20)); }
#picked { position: absolute; left: 10px; bottom: 8px; color: #333; }
.names { position: absolute; bottom: 28px; width: 50%; text-align: center; color: #666; pointer-events: none; }
)css";

inline constexpr const char* kPageBody = R"html(<canvas id="view"></canvas>
<canvas id="overlay"></canvas>
<div id="bar">
  <h1 id="title"></h1>
  <div id="notes" class="note"></div>
  <div>
    colours: <label><input type="radio" name="colors" value="map" checked> by the map</label>
    <label id="rival-label"><input type="radio" name="colors" value="rival"> by the rival map</label>
    <label id="error-label"><input type="radio" name="colors" value="error"> error per vertex</label>
    <span id="legend">0 <span class="ramp"></span> 0.25 of &radic;area or more (grey: no ground truth)</span>
    &nbsp; <label id="lines-label"><input type="checkbox" id="lines"> sparse matches</label>
  </div>
  <div class="note" id="help">drag: turn both shapes &middot; wheel: zoom &middot; hover or click a point: its image is marked</div>
</div>
<div class="names" id="source-name" style="left:0"></div>
<div class="names" id="target-name" style="left:50%"></div>
<div id="picked"></div>
)html";

inline constexpr const char* kViewerScript = R"js(
(function () {
  "use strict";
  const data = JSON.parse(document.getElementById("data").textContent);
  const bytes = (text) => {
    const bin = atob(text);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out.buffer;
  };
  const f32 = (t) => new Float32Array(bytes(t)), i32 = (t) => new Int32Array(bytes(t)),
        u32 = (t) => new Uint32Array(bytes(t)), u8 = (t) => new Uint8Array(bytes(t));

  document.getElementById("title").textContent = data.title;
  const notes = data.notes.slice();
  for (const [key, name] of [["source", "source"], ["target", "target"]]) {
    const d = data[key];
    if (d.shown < d.vertices) notes.push(name + " shown decimated: " + d.shown + " of its " + d.vertices + " vertices");
  }
  document.getElementById("notes").innerHTML = notes.map((n) => n.replace(/&/g, "&amp;").replace(/</g, "&lt;")).join("<br>");

  const canvas = document.getElementById("view"), overlay = document.getElementById("overlay");
  const renderer = new THREE.WebGLRenderer({ canvas: canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setClearColor(0xffffff, 1);
  const v = data.view; // the front view (viewer.cpp frontView): rows right, up, towards the viewer
  const rotation = new THREE.Quaternion().setFromRotationMatrix(
    new THREE.Matrix4().set(v[0], v[1], v[2], 0, v[3], v[4], v[5], 0, v[6], v[7], v[8], 0, 0, 0, 0, 1));

  function side(d) {
    const positions = f32(d.positions), indices = u32(d.indices), n = positions.length / 3;
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < n; i++)
      for (let k = 0; k < 3; k++) {
        lo[k] = Math.min(lo[k], positions[3 * i + k]);
        hi[k] = Math.max(hi[k], positions[3 * i + k]);
      }
    const centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    const radius = Math.max(1e-30, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
    geometry.setIndex(new THREE.BufferAttribute(indices, 1));
    geometry.computeVertexNormals();
    const colors = new THREE.BufferAttribute(new Uint8Array(3 * n), 3, true);
    geometry.setAttribute("color", colors);
    const mesh = new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({ vertexColors: THREE.VertexColors, side: THREE.DoubleSide }));
    mesh.scale.setScalar(1 / radius);
    mesh.position.copy(centre).multiplyScalar(-1 / radius);
    const group = new THREE.Group();
    group.add(mesh);
    const scene = new THREE.Scene();
    scene.add(group);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x555555, 0.75));
    const camera = new THREE.PerspectiveCamera(30, 1, 0.01, 100);
    camera.position.set(0, 0, 4.2);
    const light = new THREE.DirectionalLight(0xffffff, 0.45);
    light.position.set(1, 2, 3);
    camera.add(light);
    scene.add(camera);
    const marker = (color, size) => {
      const m = new THREE.Mesh(new THREE.SphereGeometry(size * radius, 16, 12), new THREE.MeshBasicMaterial({ color: color }));
      m.visible = false;
      mesh.add(m);
      return m;
    };
    return { d: d, positions: positions, n: n, mesh: mesh, group: group, scene: scene, camera: camera, colors: colors,
             input: i32(d.input), base: u8(d.colors), hover: marker(0x333333, 0.018), pick: marker(0xff00cc, 0.03) };
  }
  const source = side(data.source), target = side(data.target);
  document.getElementById("source-name").textContent = "source (" + data.source.vertices + " vertices)";
  document.getElementById("target-name").textContent = "target (" + data.target.vertices + " vertices)";
  target.colors.array.set(target.base);
  target.colors.needsUpdate = true;

  const maps = { map: { shown: i32(data.map), input: i32(data.map_input), colors: source.base } };
  if (data.rival) maps.rival = { shown: i32(data.rival.map), input: i32(data.rival.map_input), colors: u8(data.rival.colors) };
  const errors = data.errors ? f32(data.errors) : null;
  let mode = "map";
  const current = () => maps[mode === "rival" ? "rival" : "map"];

  function errorColors() {
    const stops = [[48, 18, 180], [40, 160, 220], [120, 220, 90], [250, 200, 40], [220, 30, 20]];
    const out = new Uint8Array(3 * source.n);
    for (let i = 0; i < source.n; i++) {
      const e = errors[i];
      if (!(e >= 0)) { out.set([160, 160, 160], 3 * i); continue; }
      const x = Math.min(1, e / 0.25) * (stops.length - 1), k = Math.min(stops.length - 2, Math.floor(x)), f = x - k;
      for (let c = 0; c < 3; c++) out[3 * i + c] = Math.round(stops[k][c] * (1 - f) + stops[k + 1][c] * f);
    }
    return out;
  }
  function colour() {
    source.colors.array.set(mode === "error" ? errorColors() : current().colors);
    source.colors.needsUpdate = true;
    document.getElementById("legend").style.display = mode === "error" ? "inline" : "none";
    redraw();
  }
  for (const [id, present, why] of [["rival-label", !!data.rival, "no rival: the global choice was not uncertain"],
                                    ["error-label", !!errors, "no ground truth was given"]]) {
    const label = document.getElementById(id);
    if (!present) { label.className = "off"; label.querySelector("input").disabled = true; label.title = why; }
  }
  if (data.rival) document.getElementById("rival-label").title = data.rival.note;
  for (const input of document.querySelectorAll("input[name=colors]"))
    input.addEventListener("change", () => { mode = input.value; colour(); });
  const anchors = f32(data.anchors), lines = document.getElementById("lines");
  document.getElementById("lines-label").lastChild.textContent = " sparse matches (" + anchors.length / 6 + ")";
  lines.addEventListener("change", () => redraw());

  // The shapes are drawn below the bar of text: each half is a viewport of w/2 by h - top.
  const bar = document.getElementById("bar");
  let top = 0;
  function layout() {
    const w = window.innerWidth, h = window.innerHeight;
    top = bar.offsetHeight;
    renderer.setSize(w, h, false);
    const ratio = window.devicePixelRatio || 1;
    overlay.width = Math.round(w * ratio);
    overlay.height = Math.round(h * ratio);
    for (const s of [source, target]) { s.camera.aspect = (w / 2) / Math.max(1, h - top); s.camera.updateProjectionMatrix(); }
    redraw();
  }
  // Screen position (CSS pixels) of a point in a side's mesh coordinates.
  function screen(s, x, y, z, left) {
    const p = new THREE.Vector3(x, y, z);
    s.mesh.localToWorld(p);
    p.project(s.camera);
    const w = window.innerWidth / 2, h = window.innerHeight - top;
    return [left + (p.x + 1) / 2 * w, top + (1 - p.y) / 2 * h, p.z];
  }
  let pending = false, ready = false;
  function redraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(draw);
  }
  function draw() {
    pending = false;
    const w = window.innerWidth, h = window.innerHeight;
    for (const s of [source, target]) s.group.quaternion.copy(rotation);
    renderer.setScissorTest(false);
    renderer.clear();
    renderer.setScissorTest(true);
    [[source, 0], [target, w / 2]].forEach(([s, x]) => {
      renderer.setViewport(x, 0, w / 2, h - top);
      renderer.setScissor(x, 0, w / 2, h - top);
      renderer.render(s.scene, s.camera);
    });
    const g = overlay.getContext("2d"), ratio = window.devicePixelRatio || 1;
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.clearRect(0, 0, w, h);
    g.strokeStyle = "#ddd";
    g.beginPath(); g.moveTo(w / 2, top); g.lineTo(w / 2, h); g.stroke();
    if (lines.checked) {
      source.group.updateMatrixWorld(true);
      target.group.updateMatrixWorld(true);
      g.strokeStyle = "rgba(40, 40, 40, 0.45)";
      g.fillStyle = "rgba(200, 0, 160, 0.9)";
      g.beginPath();
      for (let k = 0; k < anchors.length; k += 6) {
        const a = screen(source, anchors[k], anchors[k + 1], anchors[k + 2], 0);
        const b = screen(target, anchors[k + 3], anchors[k + 4], anchors[k + 5], w / 2);
        g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]);
        g.fillRect(a[0] - 1.5, a[1] - 1.5, 3, 3); g.fillRect(b[0] - 1.5, b[1] - 1.5, 3, 3);
      }
      g.stroke();
    }
    if (!ready) { ready = true; document.body.dataset.ready = "1"; }
  }

  // Turning: a drag turns both shapes alike; a press and release without moving is a click.
  let drag = null;
  canvas.addEventListener("mousedown", (e) => { drag = { x: e.clientX, y: e.clientY, moved: false }; });
  window.addEventListener("mouseup", (e) => {
    if (drag && !drag.moved) pick(e, "pick");
    drag = null;
  });
  window.addEventListener("mousemove", (e) => {
    if (!drag) { pick(e, "hover"); return; }
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    if (!drag.moved && Math.hypot(dx, dy) < 4) return;
    drag.moved = true;
    drag.x = e.clientX; drag.y = e.clientY;
    const q = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 1, 0), dx * 0.01);
    q.multiply(new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), dy * 0.01));
    rotation.premultiply(q);
    redraw();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    for (const s of [source, target]) s.camera.position.z = Math.min(40, Math.max(1.2, s.camera.position.z * Math.exp(e.deltaY * 0.001)));
    redraw();
  }, { passive: false });
  window.addEventListener("resize", layout);

  const raycaster = new THREE.Raycaster();
  function hitVertex(s, e, left) {
    const w = window.innerWidth / 2, h = window.innerHeight - top;
    const ndc = new THREE.Vector2((e.clientX - left) / w * 2 - 1, -((e.clientY - top) / h) * 2 + 1);
    raycaster.setFromCamera(ndc, s.camera);
    const hits = raycaster.intersectObject(s.mesh);
    if (!hits.length) return -1;
    const local = s.mesh.worldToLocal(hits[0].point.clone()), f = hits[0].face;
    let best = -1, bestD = Infinity;
    for (const v of [f.a, f.b, f.c]) {
      const d = local.distanceToSquared(new THREE.Vector3().fromArray(s.positions, 3 * v));
      if (d < bestD) { bestD = d; best = v; }
    }
    return best;
  }
  function place(s, marker, v) {
    marker.visible = v >= 0;
    if (v >= 0) marker.position.fromArray(s.positions, 3 * v);
  }
  function pick(e, kind) {
    if (e.clientY < top) return; // over the bar: the shapes are below it
    const half = window.innerWidth / 2;
    const onSource = e.clientX < half, s = onSource ? source : target;
    const v = hitVertex(s, e, onSource ? 0 : half);
    const m = current();
    let i = -1, j = -1;
    if (v >= 0 && onSource) { i = v; j = m.shown[v]; }
    if (v >= 0 && !onSource) { // the source vertex whose image lies nearest to the point
      j = v;
      let bestD = Infinity;
      const p = new THREE.Vector3().fromArray(target.positions, 3 * v), q = new THREE.Vector3();
      for (let k = 0; k < source.n; k++) {
        if (m.shown[k] < 0) continue;
        const d = p.distanceToSquared(q.fromArray(target.positions, 3 * m.shown[k]));
        if (d < bestD) { bestD = d; i = k; }
      }
    }
    if (kind === "hover" && v < 0) return;
    place(source, source[kind], i);
    place(target, target[kind], j);
    if (kind === "pick") {
      const out = document.getElementById("picked");
      if (i >= 0) {
        out.dataset.side = onSource ? "source" : "target";
        out.dataset.sourceVertex = String(source.input[i]);
        out.dataset.targetVertex = String(onSource ? m.input[i] : target.input[j]);
        out.textContent = "source vertex " + source.input[i] + (onSource ? " \u2192 target vertex " + m.input[i]
          : " is mapped nearest to target vertex " + target.input[j]) + (mode === "rival" ? " (rival map)" : "") +
          (errors && errors[i] >= 0 ? "; error " + errors[i].toFixed(4) : "");
      } else {
        delete out.dataset.sourceVertex; delete out.dataset.targetVertex;
        out.textContent = "";
      }
    }
    redraw();
  }
  // For scripts: the screen position (CSS pixels) of the shown vertex nearest the viewer.
  window.topomatchView = {
    frontPoint: function (which) {
      const s = which === "target" ? target : source, left = which === "target" ? window.innerWidth / 2 : 0;
      s.group.updateMatrixWorld(true);
      let best = null, at = -1;
      for (let v = 0; v < s.n; v++) {
        const p = screen(s, s.positions[3 * v], s.positions[3 * v + 1], s.positions[3 * v + 2], left);
        if (!best || p[2] < best[2]) { best = p; at = v; }
      }
      return [best[0], best[1], s.input[at]]; // and that vertex's input index
    }
  };
  colour();
  layout();
})();
)js";

inline constexpr const char* kReportStyle = R"css(
body { font: 13px/1.4 sans-serif; color: #222; margin: 16px; }
h1 { font-size: 17px; }
table { border-collapse: collapse; }
th, td { padding: 3px 8px; border-bottom: 1px solid #e4e4e4; text-align: right; }
td:nth-child(2), td:nth-child(3), td:nth-child(6), th:nth-child(2), th:nth-child(3), th:nth-child(6) { text-align: left; }
th { cursor: pointer; background: #f4f4f4; user-select: none; }
th.up::after { content: " \25B2"; } th.down::after { content: " \25BC"; }
tr.uncertain { background: #fff2cc; }
tr.failed { background: #fde0e0; }
.flag { background: #fff2cc; padding: 0 3px; }
img { display: block; }
)css";

inline constexpr const char* kReportScript = R"js(
(function () {
  "use strict";
  const table = document.getElementById("pairs"), body = table.tBodies[0];
  const heads = Array.from(table.tHead.rows[0].cells);
  heads.forEach((th, column) => {
    if (!th.dataset.type) return;
    th.addEventListener("click", () => {
      const up = !th.classList.contains("up");
      heads.forEach((h) => h.classList.remove("up", "down"));
      th.classList.add(up ? "up" : "down");
      const number = th.dataset.type === "number";
      const key = (row) => row.cells[column].dataset.sort;
      const rows = Array.from(body.rows);
      rows.sort((a, b) => {
        const x = key(a), y = key(b);
        if (x === "" || y === "") return (x === "") - (y === ""); // unknown last, either way
        const c = number ? parseFloat(x) - parseFloat(y) : x.localeCompare(y);
        return up ? c : -c;
      });
      for (const row of rows) body.appendChild(row);
    });
  });
  document.body.dataset.ready = "1";
})();
)js";

} // namespace topomatch::viewer
