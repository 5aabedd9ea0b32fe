// visswarm-fly live dashboard: a websocket of snapshots (ground/snapshot.py) drawn as a
// 3-D view (three.js), a table of every agent, the mission's steps; buttons post commands
// with this page's token (from its URL). With a mission world: its obstacles (grey, fixed)
// and the outsiders the agents report (red spheres labelled with their id). Frame: local ENU, m.
"use strict";
(function () {
  const token = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  const COLORS = { follower: 0x3d8bfd, leader: 0xff8c1a, hold: 0xe6c300, landing: 0x9a9a9a,
    failsafe: 0xa23dff, ground: 0x555555, unknown: 0xcccccc, obstacle: 0x8d8478, outsider: 0xe53935 };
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

  // ------------------------------------------------------------------ world
  const obstacles = new THREE.Group(), outsiders = new THREE.Group();
  scene.add(obstacles, outsiders);
  let obstaclesKey = "";
  const outsiderMeshes = new Map();  // id -> {ball, label}
  function showObstacles(list) { // fixed: built again only when the list changes
    const key = JSON.stringify(list);
    if (key === obstaclesKey) return;
    obstaclesKey = key;
    obstacles.clear();
    const material = new THREE.MeshLambertMaterial({ color: COLORS.obstacle, transparent: true, opacity: 0.75 });
    list.forEach((o) => {
      const size = [0, 1, 2].map((k) => o.max[k] - o.min[k]);
      let geometry;
      if (o.kind === "box") geometry = new THREE.BoxGeometry(size[0], size[1], size[2]);
      else if (o.kind === "sphere") geometry = new THREE.SphereGeometry(o.radius, 24, 16);
      else { geometry = new THREE.CylinderGeometry(o.radius, o.radius, size[2], 24); geometry.rotateX(Math.PI / 2); }
      const mesh = new THREE.Mesh(geometry, material);
      mesh.position.set(...[0, 1, 2].map((k) => (o.min[k] + o.max[k]) / 2));
      mesh.userData.kind = o.kind;
      obstacles.add(mesh);
    });
  }
  function label(text) {
    const canvas = document.createElement("canvas");
    canvas.width = 128; canvas.height = 48;
    const g = canvas.getContext("2d");
    g.font = "bold 30px sans-serif"; g.fillStyle = "#b71c1c"; g.textAlign = "center"; g.textBaseline = "middle";
    g.fillText(text, 64, 24);
    const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(canvas), depthTest: false }));
    sprite.scale.set(4, 1.5, 1);
    return sprite;
  }
  function showOutsiders(list, radius) { // radius: the agents' spheres (m): a report within it touches
    const now = new Set(list.map((o) => o.id));
    for (const [id, m] of outsiderMeshes) {
      if (!now.has(id)) { outsiders.remove(m.ball, m.label); outsiderMeshes.delete(id); }
    }
    list.forEach((o) => {
      let m = outsiderMeshes.get(o.id);
      if (!m || m.radius !== o.radius) {
        if (m) outsiders.remove(m.ball, m.label);
        const ball = new THREE.Mesh(new THREE.SphereGeometry(o.radius, 20, 14),
          new THREE.MeshLambertMaterial({ color: COLORS.outsider }));
        m = { ball, label: label(String(o.id)), radius: o.radius };
        outsiders.add(m.ball, m.label);
        outsiderMeshes.set(o.id, m);
      }
      if (o.position) {
        m.ball.position.set(o.position[0], o.position[1], o.position[2]);
        m.label.position.set(o.position[0], o.position[1], o.position[2] + o.radius + 1.2);
      }
    });
    const ul = $("outsiders");
    ul.textContent = "";
    list.forEach((o) => {
      const li = document.createElement("li");
      li.dataset.outsider = o.id;
      li.textContent = `${o.id}: ${fmt(o.distance)} m from agent ${o.agent}`;
      if (o.distance !== null && o.distance <= radius) li.className = "touch";
      ul.appendChild(li);
    });
    $("outsiders-box").hidden = !list.length;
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
    showObstacles(s.obstacles || []);
    showOutsiders(s.outsiders || [], s.radius);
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
    count: () => (spheres ? spheres.count : 0),
    obstacles: () => obstacles.children.map((m) => ({ kind: m.userData.kind, position: m.position.toArray() })),
    outsiders: () => [...outsiderMeshes].map(([id, m]) => ({ id, position: m.ball.position.toArray(), radius: m.radius })) };
})();
