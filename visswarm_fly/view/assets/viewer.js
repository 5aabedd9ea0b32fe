// visswarm-fly replay page: a 3-D view of a run (three.js), a time slider, the metric plots.
// The data block (#replay-data) is written by visswarm_fly/view/payload.py; its arrays are
// gzip'd and base64'd, decoded here with the browser's DecompressionStream (no network).
// Frame: local ENU, m (x east, y north, z up); time: mission s.
"use strict";
(async function () {
  const COLORS = {
    follower: 0x3d8bfd, leader: 0xff8c1a, hold: 0xe6c300, landing: 0x9a9a9a,
    failsafe: 0xa23dff, violation: 0xff1a1a, obstacle: 0x8b5a2b, outsider: 0xe0169c,
  };
  const TRAIL_FRAMES = 20; // frames of trail behind each agent
  const MAX_PAIR_LINES = 4000;
  const data = JSON.parse(document.getElementById("replay-data").textContent);
  const $ = (id) => document.getElementById(id);

  async function unpack(b64, Type) {
    const text = atob(b64);
    const bytes = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Type(await new Response(stream).arrayBuffer());
  }

  const N = data.ids.length, F = data.frames, dt = data.dt, t0 = data.t0;
  const tEnd = t0 + (F - 1) * dt;
  const codes = await unpack(data.positions, Uint16Array);
  for (let k = 3 * N; k < codes.length; k++) codes[k] = (codes[k] + codes[k - 3 * N]) & 0xffff;
  const flags = await unpack(data.flags, Uint8Array);
  const pairs = await unpack(data.violations, Uint32Array);
  const metrics = await unpack(data.metrics, Float32Array);
  // first row of each frame in `pairs` (rows: frame, a, b)
  const pairStart = new Int32Array(F + 1);
  for (let r = 0, f = 0; f <= F; f++) {
    while (r < pairs.length / 3 && pairs[3 * r] < f) r++;
    pairStart[f] = r;
  }
  const ABSENT = 65535;
  function pos(frame, i, out) { // false when agent i is not seen yet at `frame`
    const k = (frame * N + i) * 3;
    if (codes[k] === ABSENT) return false;
    out[0] = data.lo[0] + codes[k] * data.q[0];
    out[1] = data.lo[1] + codes[k + 1] * data.q[1];
    out[2] = data.lo[2] + codes[k + 2] * data.q[2];
    return true;
  }

  // ------------------------------------------------------------------ header, legend
  $("title").textContent = data.title;
  // Text from the run directory goes in as text only (a shared run is not trusted markup).
  const info = $("info");
  info.textContent = `${data.source} · ${N} agents · ${(tEnd - t0).toFixed(1)} s at ` +
    `${(1 / dt).toFixed(0)} Hz · sphere radius ${data.radius} m · `;
  const violation = document.createElement(data.violation_pairs ? "b" : "span");
  violation.textContent = data.violation_pairs
    ? `${data.violation_pairs} pair(s) closer than ${data.safety} m`
    : `no pair closer than ${data.safety} m`;
  if (data.violation_pairs) violation.style.color = "#e01b1b";
  info.appendChild(violation);
  const hex = (c) => "#" + c.toString(16).padStart(6, "0");
  $("legend").innerHTML = [
    ["leader (has a target)", COLORS.leader], ["follower", COLORS.follower],
    ["hold", COLORS.hold], ["landing", COLORS.landing], ["failsafe", COLORS.failsafe],
    [`closer than ${data.safety} m`, COLORS.violation],
    ...(data.world ? [["obstacle", COLORS.obstacle], ["outsider", COLORS.outsider]] : []),
  ].map(([name, c]) => `<div><span class="swatch" style="background:${hex(c)}"></span>${name}</div>`)
    .join("");

  // ------------------------------------------------------------------ scene
  const box = $("scene");
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true });
  } catch (error) {
    $("message").textContent = "this browser cannot draw WebGL: " + error.message;
    return;
  }
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  box.appendChild(renderer.domElement);
  $("message").remove();
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.2);
  sun.position.set(1, -2, 3);
  scene.add(sun);

  // the mission's world (world.js): obstacles and outsiders, null without one
  const world = data.world ? await window.replayWorld(THREE, scene, data.world, unpack, COLORS) : null;
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  const p = [0, 0, 0];
  const every = Math.max(1, Math.floor(F / 200));
  for (let f = 0; f < F; f += every) for (let i = 0; i < N; i++) if (pos(f, i, p)) {
    for (let a = 0; a < 3; a++) { lo[a] = Math.min(lo[a], p[a]); hi[a] = Math.max(hi[a], p[a]); }
  }
  if (world) world.corners((x, y, z) => {
    lo[0] = Math.min(lo[0], x); lo[1] = Math.min(lo[1], y); lo[2] = Math.min(lo[2], z);
    hi[0] = Math.max(hi[0], x); hi[1] = Math.max(hi[1], y); hi[2] = Math.max(hi[2], z);
  }, F, every);
  if (!isFinite(lo[0])) { lo.fill(0); hi.fill(1); }
  const centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
  const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 10 * data.radius, 5);

  const camera = new THREE.PerspectiveCamera(45, 1, size / 1000, size * 100);
  camera.up.set(0, 0, 1);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  function preset(name) {
    const d = size * (name === "3d" ? 0.75 : 1.1); // about fills the view (fov 45 deg)
    const offsets = { "3d": [0.6 * d, -0.9 * d, 0.6 * d], top: [0, -1e-3 * d, d], side: [0, -d, 0] };
    const o = offsets[name];
    controls.target.copy(centre);
    camera.position.set(centre.x + o[0], centre.y + o[1], centre.z + o[2]);
    controls.update();
    dirty = true;
  }

  const cells = Math.max(2, Math.ceil(size * 1.4 / 5)); // 5 m squares
  const grid = new THREE.GridHelper(cells * 5, cells, 0xb8bec9, 0xdde1e7);
  grid.rotation.x = Math.PI / 2; // XZ plane -> XY (the ground, z = 0)
  grid.position.set(Math.round(centre.x), Math.round(centre.y), 0);
  scene.add(grid);
  const axes = new THREE.AxesHelper(Math.max(2, size / 10));
  axes.position.set(lo[0], lo[1], 0);
  scene.add(axes);

  const sphere = new THREE.SphereGeometry(data.radius, N > 300 ? 10 : 18, N > 300 ? 7 : 12);
  const spheres = new THREE.InstancedMesh(sphere, new THREE.MeshLambertMaterial(), N);
  spheres.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  const white = new THREE.Color(1, 1, 1);
  for (let i = 0; i < N; i++) spheres.setColorAt(i, white);
  scene.add(spheres);

  const trailPositions = new Float32Array(N * TRAIL_FRAMES * 6);
  const trailColors = new Float32Array(N * TRAIL_FRAMES * 6);
  const trailGeometry = new THREE.BufferGeometry();
  trailGeometry.setAttribute("position", new THREE.BufferAttribute(trailPositions, 3).setUsage(THREE.DynamicDrawUsage));
  trailGeometry.setAttribute("color", new THREE.BufferAttribute(trailColors, 3).setUsage(THREE.DynamicDrawUsage));
  const trails = new THREE.LineSegments(trailGeometry, new THREE.LineBasicMaterial({ vertexColors: true }));
  trails.frustumCulled = false;
  scene.add(trails);

  const pairPositions = new Float32Array(MAX_PAIR_LINES * 6);
  const pairGeometry = new THREE.BufferGeometry();
  pairGeometry.setAttribute("position", new THREE.BufferAttribute(pairPositions, 3).setUsage(THREE.DynamicDrawUsage));
  const pairLines = new THREE.LineSegments(pairGeometry, new THREE.LineBasicMaterial({ color: COLORS.violation }));
  pairLines.frustumCulled = false;
  scene.add(pairLines);

  // ------------------------------------------------------------------ one instant
  const matrix = new THREE.Matrix4(), hidden = new THREE.Matrix4().makeScale(0, 0, 0);
  const colour = new THREE.Color();
  const a = [0, 0, 0], b = [0, 0, 0], c = [0, 0, 0];
  const shown = { t: t0, frame: 0, agents: 0, violating: [], pairs: 0, positions: new Float64Array(3 * N), present: new Uint8Array(N) };
  function agentColour(fl) {
    if (fl & 8) return COLORS.violation;
    const state = data.states[(fl >> 1) & 3];
    if (state !== "swarm") return COLORS[state];
    return fl & 1 ? COLORS.leader : COLORS.follower;
  }
  function showTime(t) {
    t = Math.min(Math.max(t, t0), tEnd);
    const x = (t - t0) / dt;
    let f0 = Math.floor(x + 1e-9), w = x - f0;
    if (f0 >= F - 1) { f0 = F - 1; w = 0; }
    const f = w < 0.5 ? f0 : f0 + 1; // the frame the colours and pairs are of
    shown.t = t; shown.frame = f; shown.agents = 0; shown.violating = [];
    for (let i = 0; i < N; i++) {
      const here = pos(f0, i, a);
      const next = w > 0 && here && pos(f0 + 1, i, b);
      if (!here) { spheres.setMatrixAt(i, hidden); shown.present[i] = 0; continue; }
      if (next) for (let k = 0; k < 3; k++) a[k] += w * (b[k] - a[k]);
      matrix.makeTranslation(a[0], a[1], a[2]);
      spheres.setMatrixAt(i, matrix);
      shown.positions.set(a, 3 * i); shown.present[i] = 1; shown.agents++;
      const fl = flags[f * N + i];
      if (fl & 8) shown.violating.push(data.ids[i]);
      colour.setHex(agentColour(fl));
      spheres.setColorAt(i, colour);
      // trail: the agent's last TRAIL_FRAMES frames, fading into the background
      const base = i * TRAIL_FRAMES * 6;
      let have = true;
      c[0] = a[0]; c[1] = a[1]; c[2] = a[2];
      for (let s = 0; s < TRAIL_FRAMES; s++) {
        const o = base + s * 6;
        const g = f0 - s;
        if (have && g >= 0 && pos(g, i, b)) {
          trailPositions[o] = c[0]; trailPositions[o + 1] = c[1]; trailPositions[o + 2] = c[2];
          trailPositions[o + 3] = b[0]; trailPositions[o + 4] = b[1]; trailPositions[o + 5] = b[2];
          for (let e = 0; e < 2; e++) {
            const fade = Math.min(1, 0.15 + 0.85 * (s + e) / TRAIL_FRAMES);
            trailColors[o + 3 * e] = colour.r + fade * (1 - colour.r);
            trailColors[o + 3 * e + 1] = colour.g + fade * (1 - colour.g);
            trailColors[o + 3 * e + 2] = colour.b + fade * (1 - colour.b);
          }
          c[0] = b[0]; c[1] = b[1]; c[2] = b[2];
        } else {
          have = false;
          trailPositions.fill(0, o, o + 6); trailColors.fill(1, o, o + 6);
        }
      }
    }
    spheres.instanceMatrix.needsUpdate = true;
    spheres.instanceColor.needsUpdate = true;
    if (world) world.show(f0, w);
    trailGeometry.attributes.position.needsUpdate = true;
    trailGeometry.attributes.color.needsUpdate = true;
    let lines = 0;
    for (let r = pairStart[f]; r < pairStart[f + 1] && lines < MAX_PAIR_LINES; r++, lines++) {
      const i = pairs[3 * r + 1], j = pairs[3 * r + 2];
      pairPositions.set(shown.positions.subarray(3 * i, 3 * i + 3), 6 * lines);
      pairPositions.set(shown.positions.subarray(3 * j, 3 * j + 3), 6 * lines + 3);
    }
    shown.pairs = lines;
    pairGeometry.setDrawRange(0, 2 * lines);
    pairGeometry.attributes.position.needsUpdate = true;
    $("slider").value = String(t - t0);
    $("clock").textContent = `t = ${t.toFixed(1)} s`;
    dirty = true;
  }

  // ------------------------------------------------------------------ plots
  const plots = [
    { id: "plot-distance", series: [[1, "#d62728", "d_min"], [2, "#1f77b4", "d_avgmin"]], line: data.safety, floor: 0 },
    { id: "plot-polarization", series: [[3, "#2ca02c", "polarization"]], range: [0, 1] },
    { id: "plot-speed", series: [[4, "#9467bd", "speed"]], floor: 0 },
  ];
  const rows = metrics.length / 5;
  function drawPlot(plot) {
    const canvas = $(plot.id), ratio = window.devicePixelRatio || 1;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    canvas.width = Math.max(1, Math.round(w * ratio)); canvas.height = Math.max(1, Math.round(h * ratio));
    const ctx = canvas.getContext("2d");
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    let ymin = Infinity, ymax = -Infinity;
    for (const [c] of plot.series) for (let r = 0; r < rows; r++) {
      const v = metrics[5 * r + c];
      if (Number.isFinite(v)) { ymin = Math.min(ymin, v); ymax = Math.max(ymax, v); }
    }
    if (plot.range) [ymin, ymax] = plot.range;
    if (plot.floor !== undefined) ymin = plot.floor;
    if (plot.line !== undefined) ymax = Math.max(ymax, plot.line * 1.2);
    if (!(ymax > ymin)) ymax = ymin + 1;
    const L = 34, R = 6, T = 16, B = 16;
    const X = (t) => L + (w - L - R) * (t - t0) / Math.max(tEnd - t0, 1e-9);
    const Y = (v) => T + (h - T - B) * (1 - (v - ymin) / (ymax - ymin));
    plot.X = X; plot.T = T; plot.B = B; plot.L = L; plot.R = R; plot.w = w; plot.h = h;
    ctx.clearRect(0, 0, w, h);
    ctx.font = "10px system-ui, sans-serif"; ctx.fillStyle = "#333";
    ctx.fillText(canvas.dataset.title, L, 11);
    let x = L + ctx.measureText(canvas.dataset.title).width + 10;
    for (const [, color, name] of plot.series) if (plot.series.length > 1) {
      ctx.fillStyle = color; ctx.fillText(name, x, 11); x += ctx.measureText(name).width + 8;
    }
    ctx.strokeStyle = "#ccc"; ctx.lineWidth = 1;
    ctx.strokeRect(L, T, w - L - R, h - T - B);
    ctx.fillStyle = "#555";
    for (const v of [ymin, (ymin + ymax) / 2, ymax]) ctx.fillText(v.toFixed(v >= 10 ? 0 : 1), 2, Y(v) + 3);
    ctx.fillText(`${t0.toFixed(0)} s`, L, h - 4);
    const endLabel = `${tEnd.toFixed(0)} s`;
    ctx.fillText(endLabel, w - R - ctx.measureText(endLabel).width, h - 4);
    ctx.strokeStyle = "#8090b0"; ctx.setLineDash([2, 3]);
    for (const s of data.steps) { ctx.beginPath(); ctx.moveTo(X(s.t), T); ctx.lineTo(X(s.t), h - B); ctx.stroke(); }
    if (plot.line !== undefined) {
      ctx.strokeStyle = "#000"; ctx.setLineDash([5, 3]);
      ctx.beginPath(); ctx.moveTo(L, Y(plot.line)); ctx.lineTo(w - R, Y(plot.line)); ctx.stroke();
    }
    ctx.setLineDash([]);
    for (const [c, color] of plot.series) {
      ctx.strokeStyle = color; ctx.lineWidth = 1.2; ctx.beginPath();
      let pen = false;
      for (let r = 0; r < rows; r++) {
        const v = metrics[5 * r + c];
        if (!Number.isFinite(v)) { pen = false; continue; }
        const px = X(metrics[5 * r]), py = Y(Math.min(Math.max(v, ymin), ymax));
        if (pen) ctx.lineTo(px, py); else ctx.moveTo(px, py);
        pen = true;
      }
      ctx.stroke();
    }
    plot.image = ctx.getImageData(0, 0, canvas.width, canvas.height);
    plot.ctx = ctx;
  }
  function drawCursors(t) {
    for (const plot of plots) {
      if (!plot.image) continue;
      plot.ctx.putImageData(plot.image, 0, 0);
      plot.ctx.strokeStyle = "#e0651b"; plot.ctx.lineWidth = 1.5;
      plot.ctx.beginPath(); plot.ctx.moveTo(plot.X(t), plot.T); plot.ctx.lineTo(plot.X(t), plot.h - plot.B); plot.ctx.stroke();
    }
  }
  for (const plot of plots) {
    $(plot.id).addEventListener("click", (event) => {
      const rect = event.target.getBoundingClientRect();
      const frac = (event.clientX - rect.left - plot.L) / (rect.width - plot.L - plot.R);
      pause(); showTime(t0 + frac * (tEnd - t0));
    });
  }

  // ------------------------------------------------------------------ timeline
  const slider = $("slider");
  slider.max = String(tEnd - t0); slider.step = String(dt);
  slider.addEventListener("input", () => { pause(); showTime(t0 + Number(slider.value)); });
  const marks = $("marks");
  const markAt = (t) => `${100 * (t - t0) / Math.max(tEnd - t0, 1e-9)}%`;
  for (const t of data.violation_times) {
    const m = document.createElement("div");
    m.className = "mark violation"; m.style.left = markAt(t);
    m.title = `t = ${t.toFixed(1)} s: closer than ${data.safety} m`;
    m.addEventListener("click", () => { pause(); showTime(t); });
    marks.appendChild(m);
  }
  for (const s of data.steps) {
    const m = document.createElement("div");
    m.className = "mark step"; m.style.left = markAt(s.t);
    m.title = `step ${s.label} at t = ${s.t.toFixed(1)} s`;
    m.addEventListener("click", () => { pause(); showTime(s.t); });
    marks.appendChild(m);
  }

  // ------------------------------------------------------------------ play
  let playing = false, last = 0, dirty = true;
  const playButton = $("play");
  function play() { if (shown.t >= tEnd) showTime(t0); playing = true; last = performance.now(); playButton.textContent = "❚❚"; }
  function pause() { playing = false; playButton.textContent = "▶"; }
  playButton.addEventListener("click", () => (playing ? pause() : play()));
  document.addEventListener("keydown", (event) => {
    if (event.target.tagName === "SELECT") return;
    if (event.code === "Space") { event.preventDefault(); playing ? pause() : play(); }
    if (event.code === "ArrowRight" || event.code === "ArrowLeft") {
      event.preventDefault(); pause();
      showTime(shown.t + (event.code === "ArrowRight" ? dt : -dt));
    }
  });
  $("view-3d").addEventListener("click", () => preset("3d"));
  $("view-top").addEventListener("click", () => preset("top"));
  $("view-side").addEventListener("click", () => preset("side"));
  controls.addEventListener("change", () => { dirty = true; });

  function resize() {
    const w = box.clientWidth, h = box.clientHeight;
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    plots.forEach(drawPlot);
    drawCursors(shown.t);
    dirty = true;
  }
  window.addEventListener("resize", resize);

  function frame(now) {
    if (playing) {
      const speed = Number($("speed").value);
      const t = shown.t + (now - last) / 1000 * speed;
      if (t >= tEnd) { showTime(tEnd); pause(); } else showTime(t);
    }
    last = now;
    if (dirty) { renderer.render(scene, camera); drawCursors(shown.t); dirty = false; }
    requestAnimationFrame(frame);
  }

  preset("3d");
  resize();
  showTime(t0);
  requestAnimationFrame(frame);

  // For tests and scripts: read back what the page shows.
  window.replay = {
    ready: true, count: N, ids: data.ids, t0, tEnd, dt,
    time: () => shown.t, playing: () => playing, play, pause, seek: showTime,
    instances: () => spheres.count,
    shownAgents: () => shown.agents,
    violating: () => shown.violating.slice(), pairLines: () => shown.pairs,
    position(id) { // the sphere's centre as drawn (from the instance matrix), or null
      const i = data.ids.indexOf(id);
      spheres.getMatrixAt(i, matrix);
      const e = matrix.elements;
      return shown.present[i] ? [e[12], e[13], e[14]] : null;
    },
    colour(id) { const c = new THREE.Color(); spheres.getColorAt(data.ids.indexOf(id), c); return c.getHex(); },
    colours: COLORS,
    world: world ? world.hooks : null,
  };
})().catch((error) => { console.error("replay: " + (error && error.stack || error)); });
