// visswarm-fly live dashboard: a websocket of snapshots (dashboard/snapshot.py) drawn as a
// 3-D view (three.js), a table of every agent, the mission's steps; buttons post commands
// with this page's token (from its URL). Frame: local ENU, m.
"use strict";
(function () {
  const token = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  const COLORS = { follower: 0x3d8bfd, leader: 0xff8c1a, hold: 0xe6c300, landing: 0x9a9a9a,
    failsafe: 0xa23dff, ground: 0x555555, unknown: 0xcccccc };
  const live = { snapshot: null, received: 0, rows: {} };
  let dirty = true;

  // ------------------------------------------------------------------ scene
  const box = $("scene");
  const renderer = new THREE.WebGLRenderer({ antialias: true });
  box.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.2);
  sun.position.set(1, -2, 3);
  scene.add(sun);
  let framed = false;
  function frameOn(agents) { // once every agent has a pose: aim the camera at them
    const ps = agents.filter((a) => a.position).map((a) => a.position);
    if (!ps.length || ps.length < agents.length) return;
    const lo = [0, 1, 2].map((k) => Math.min(...ps.map((p) => p[k])));
    const hi = [0, 1, 2].map((k) => Math.max(...ps.map((p) => p[k])));
    const c = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
    const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], 20);
    controls.target.set(c[0], c[1], c[2]);
    camera.position.set(c[0] + 0.3 * size, c[1] - 1.1 * size, c[2] + 0.7 * size);
    controls.update();
    framed = true;
  }
  const camera = new THREE.PerspectiveCamera(45, 1, 0.1, 5000);
  camera.up.set(0, 0, 1);
  camera.position.set(20, -50, 35);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.set(10, 10, 5);
  controls.update();
  const grid = new THREE.GridHelper(200, 40, 0xb8bec9, 0xdde1e7);
  grid.rotation.x = Math.PI / 2;
  scene.add(grid);
  scene.add(new THREE.AxesHelper(5));
  let spheres = null;
  const matrix = new THREE.Matrix4(), hidden = new THREE.Matrix4().makeScale(0, 0, 0), colour = new THREE.Color();
  function ensureSpheres(n, radius) {
    if (spheres && spheres.count === n) return;
    if (spheres) scene.remove(spheres);
    spheres = new THREE.InstancedMesh(new THREE.SphereGeometry(radius, 16, 12), new THREE.MeshLambertMaterial(), n);
    for (let i = 0; i < n; i++) spheres.setColorAt(i, colour.setHex(COLORS.unknown));
    scene.add(spheres);
  }
  function agentColour(a) {
    if (a.state === "failsafe") return COLORS.failsafe;
    if (a.state === "hold") return COLORS.hold;
    if (a.state === "landing") return COLORS.landing;
    if (a.state === "?") return COLORS.unknown;
    if (!a.in_air) return COLORS.ground;
    return a.leader ? COLORS.leader : COLORS.follower;
  }
  function resize() {
    const w = box.clientWidth, h = box.clientHeight;
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    dirty = true;
  }
  window.addEventListener("resize", resize);
  resize();

  // ------------------------------------------------------------------ table
  const fmt = (v, d = 1) => (v === null || v === undefined ? "-" : Number(v).toFixed(d));
  function row(a) {
    let tr = live.rows[a.id];
    if (!tr) {
      tr = document.createElement("tr");
      tr.dataset.agent = a.id;
      tr.innerHTML = "<td></td>".repeat(14) + '<td class="text">' +
        ["hold", "land", "abort", "resume"].map((k) => `<button data-action="${k}" data-agent="${a.id}">${k}</button>`).join("") + "</td>";
      [1, 2, 13].forEach((k) => tr.children[k].classList.add("text"));
      document.querySelector("#agents tbody").appendChild(tr);
      live.rows[a.id] = tr;
    }
    const dropped = Object.entries(a.dropped).filter(([, n]) => n > 0).map(([k, n]) => `${k} ${n}`).join(", ") || "0";
    const p = a.position || [null, null, null];
    const cells = [a.id, a.state, a.flight_mode, a.offboard ? "yes" : "no", a.armed ? "yes" : "no",
      a.fix === null ? "-" : a.fix, fmt(a.battery, 0), fmt(p[0]), fmt(p[1]), fmt(p[2]),
      fmt(a.link_age, 2), fmt(a.pose_age, 2), dropped,
      (a.key_in_use_twice ? `KEY IN USE TWICE: visswarm-fly keys revoke DIR --ids ${a.id}; ` : "") + a.last_error];
    cells.forEach((v, k) => { const s = String(v); if (tr.children[k].textContent !== s) tr.children[k].textContent = s; });
    tr.className = (a.state === "failsafe" || a.key_in_use_twice ? "failsafe" : "") + (a.link_age === null || a.link_age > 2 ? " stale" : "");
  }

  function show(s) {
    live.snapshot = s; live.received++;
    $("title").textContent = `${s.mission}: live`;
    $("phase").textContent = `phase ${s.phase} · t ${s.t.toFixed(1)} s${s.paused ? " · PAUSED" : ""}`;
    ensureSpheres(s.agents.length, s.radius);
    if (!framed) frameOn(s.agents);
    s.agents.forEach((a, i) => {
      if (a.position) { matrix.makeTranslation(a.position[0], a.position[1], a.position[2]); spheres.setMatrixAt(i, matrix); }
      else spheres.setMatrixAt(i, hidden);
      spheres.setColorAt(i, colour.setHex(agentColour(a)));
      row(a);
    });
    spheres.instanceMatrix.needsUpdate = true;
    spheres.instanceColor.needsUpdate = true;
    const steps = $("steps");
    if (steps.children.length !== s.steps.length) {
      steps.innerHTML = s.steps.map((st) => `<li></li>`).join("");
    }
    s.steps.forEach((st, k) => {
      const li = steps.children[k];
      li.className = st.status;
      li.textContent = `${st.name || st.action} (${st.action})${st.status === "running" ? " ← now" : st.status === "next" ? " · next" : ""}`;
    });
    $("events").textContent = s.events.join("\n");
    dirty = true;
  }

  // ------------------------------------------------------------------ link
  function connect() {
    const scheme = location.protocol === "https:" ? "wss" : "ws";  // TLS: wss
    const ws = new WebSocket(`${scheme}://${location.host}/ws?token=${encodeURIComponent(token)}`);
    ws.onopen = () => { $("link").textContent = "live"; $("link").className = "good"; };
    ws.onmessage = (event) => show(JSON.parse(event.data));
    ws.onclose = () => {
      $("link").textContent = "disconnected: retrying"; $("link").className = "bad";
      setTimeout(connect, 1000);
    };
  }
  connect();

  async function send(action, agent) {
    const response = await fetch("/api/command", {
      method: "POST", headers: { "Content-Type": "application/json", "X-Dashboard-Token": token },
      body: JSON.stringify({ action, agent }),
    });
    const answer = await response.json().catch(() => ({ detail: response.statusText }));
    $("answer").textContent = `${response.status}: ${answer.detail}`;
    return response.status;
  }
  document.addEventListener("click", (event) => {
    const b = event.target.closest("button[data-action]");
    if (!b) return;
    const agent = b.dataset.agent === "all" ? "all" : Number(b.dataset.agent);
    send(b.dataset.action, agent);
  });

  // Draw only when something changed (a snapshot, the camera): an idle page costs no CPU
  // on the ground station's machine.
  controls.addEventListener("change", () => { dirty = true; });
  function frame() {
    if (dirty) { renderer.render(scene, camera); dirty = false; }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
  window.dashboard = { received: () => live.received, snapshot: () => live.snapshot, send,
    count: () => (spheres ? spheres.count : 0) };
})();
