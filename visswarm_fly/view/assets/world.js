// visswarm-fly replay page: the mission's world in the scene (payload.py `world`).
// Obstacles: one instanced mesh a kind (unit shapes scaled), see-through so the agents behind
// them stay visible; outsiders: one instanced sphere each, placed by show(frame, weight).
// Frame: local ENU, m (x east, y north, z up).
"use strict";
window.replayWorld = async function (THREE, scene, world, unpack, colors) {
  const M = world.outsider_ids.length;
  const places = await unpack(world.outsiders, Float32Array); // (frame, k, axis), NaN: absent
  function position(frame, k, out) { // false when outsider k is not in the world then
    const o = (frame * M + k) * 3;
    if (!Number.isFinite(places[o])) return false;
    out[0] = places[o]; out[1] = places[o + 1]; out[2] = places[o + 2];
    return true;
  }
  const meshes = [];
  const material = new THREE.MeshLambertMaterial({ color: colors.obstacle, transparent: true, opacity: 0.6 });
  const m4 = new THREE.Matrix4(), scale = new THREE.Matrix4();
  const upright = new THREE.Matrix4().makeRotationX(Math.PI / 2); // three's cylinders stand along y
  function instanced(geometry, rows, place) {
    if (!rows.length) return;
    const mesh = new THREE.InstancedMesh(geometry, material, rows.length);
    rows.forEach((row, i) => { place(row); mesh.setMatrixAt(i, m4); });
    mesh.name = geometry.type;
    scene.add(mesh);
    meshes.push(mesh);
  }
  instanced(new THREE.CylinderGeometry(1, 1, 1, 24), world.cylinders, ([x, y, r, z0, z1]) => {
    m4.makeTranslation(x, y, (z0 + z1) / 2).multiply(scale.makeScale(r, r, z1 - z0)).multiply(upright);
  });
  instanced(new THREE.BoxGeometry(1, 1, 1), world.boxes, ([x0, y0, z0, x1, y1, z1]) => {
    m4.makeTranslation((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2).multiply(scale.makeScale(x1 - x0, y1 - y0, z1 - z0));
  });
  instanced(new THREE.SphereGeometry(1, 18, 12), world.spheres, ([x, y, z, r]) => {
    m4.makeTranslation(x, y, z).multiply(scale.makeScale(r, r, r));
  });
  const outsiders = new THREE.InstancedMesh(new THREE.SphereGeometry(1, 18, 12),
    new THREE.MeshLambertMaterial({ color: colors.outsider }), Math.max(M, 1));
  outsiders.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  outsiders.count = M;
  scene.add(outsiders);

  const a = [0, 0, 0], b = [0, 0, 0], matrix = new THREE.Matrix4();
  const hidden = new THREE.Matrix4().makeScale(0, 0, 0);
  const present = new Uint8Array(M);
  let shown = 0;
  return {
    M,
    position,
    corners(add, frames, every) { // add(x, y, z) each obstacle's box corners, each outsider place
      for (const [x, y, r, z0, z1] of world.cylinders) { add(x - r, y - r, z0); add(x + r, y + r, z1); }
      for (const [x0, y0, z0, x1, y1, z1] of world.boxes) { add(x0, y0, z0); add(x1, y1, z1); }
      for (const [x, y, z, r] of world.spheres) { add(x - r, y - r, z - r); add(x + r, y + r, z + r); }
      for (let f = 0; f < frames; f += every) for (let k = 0; k < M; k++) if (position(f, k, a)) add(a[0], a[1], a[2]);
    },
    show(f0, w) { // between frame f0 and the next, by weight w in [0, 1)
      shown = 0;
      for (let k = 0; k < M; k++) {
        const here = position(f0, k, a);
        const next = w > 0 && here && position(f0 + 1, k, b);
        if (!here) { outsiders.setMatrixAt(k, hidden); present[k] = 0; continue; }
        if (next) for (let e = 0; e < 3; e++) a[e] += w * (b[e] - a[e]);
        const r = world.outsider_radii[k];
        matrix.makeTranslation(a[0], a[1], a[2]).multiply(scale.makeScale(r, r, r));
        outsiders.setMatrixAt(k, matrix);
        present[k] = 1; shown++;
      }
      outsiders.instanceMatrix.needsUpdate = true;
    },
    hooks: { // for tests and scripts: what the scene shows of the world
      obstacles() { // instances drawn a kind
        const n = (type) => meshes.filter((m) => m.name === type).reduce((s, m) => s + m.count, 0);
        return { cylinders: n("CylinderGeometry"), boxes: n("BoxGeometry"), spheres: n("SphereGeometry") };
      },
      outsiderIds: world.outsider_ids,
      shownOutsiders: () => shown,
      outsider(id) { // the outsider's centre as drawn, or null when it is not in the world
        const k = world.outsider_ids.indexOf(id);
        if (k < 0 || !present[k]) return null;
        outsiders.getMatrixAt(k, matrix);
        return [matrix.elements[12], matrix.elements[13], matrix.elements[14]];
      },
    },
  };
};
