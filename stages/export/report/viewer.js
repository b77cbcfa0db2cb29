// report.html's 3D view (embedded into the file by stages/export/report/embed.cmake). Reads the
// plan from <script id="viewtour-data"> (written by stages/export/report.cpp) and draws it with
// the three.js bundle (window.THREE): the mesh coloured by photos per sample of each face, the
// flight path and waypoints coloured by sortie, camera frusta, homes. Local frame, z up, metres.
// window.viewtour is the hook the browser test uses (ready, stats, screen positions, select).
(function () {
  'use strict';
  const container = document.getElementById('viewer-canvas');
  const info = document.getElementById('waypoint-info');
  const api = { ready: false, renders: 0, stats: {}, error: null };
  window.viewtour = api;

  function fail(message) {
    api.error = message;
    container.innerHTML = '';
    const p = document.createElement('p');
    p.className = 'viewer-error';
    p.textContent = 'The 3D view could not be shown: ' + message;
    container.appendChild(p);
    console.error('viewtour 3D view: ' + message);
  }

  function decode(text, Type) {
    const bin = atob(text);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }

  // Photos per sample → colour: red (0) → yellow (κ) → green (≥ 2κ), as on the 2D map.
  function viewsColour(views, kappa, out) {
    if (views === 255 || kappa <= 0) { out.setRGB(0.72, 0.72, 0.72); return; }
    const t = Math.max(0, Math.min(1, views / (2 * kappa)));
    const r = t < 0.5 ? 220 : 220 - (t - 0.5) * 2 * 180;
    const g = t < 0.5 ? 50 + t * 2 * 150 : 200 - (t - 0.5) * 60;
    out.setRGB(r / 255, g / 255, 60 / 255);
  }

  function esc(s) {
    return String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
  }

  function start() {
    if (typeof THREE === 'undefined') throw new Error('three.js is missing from the report');
    const data = JSON.parse(document.getElementById('viewtour-data').textContent);
    const wp = data.waypoints, ph = data.photos;
    const nwp = wp.kind.length;
    const colours = data.sortie_colours.map((c) => new THREE.Color(c));
    const sortieColour = (k) => colours[((k % colours.length) + colours.length) % colours.length];

    const scene = new THREE.Scene();
    scene.background = new THREE.Color(0xf2f4f7);
    const layers = {};
    for (const name of ['mesh', 'path', 'waypoints', 'frusta', 'homes']) {
      layers[name] = new THREE.Group();
      layers[name].name = name;
      scene.add(layers[name]);
    }
    const box = new THREE.Box3();

    // The mesh: flat triangles, one colour per face.
    const m = data.mesh;
    const q = decode(m.positions, Uint16Array);
    const idx = decode(m.indices, m.index_bits === 16 ? Uint16Array : Uint32Array);
    const views = decode(m.views, Uint8Array);
    const nf = idx.length / 3;
    const pos = new Float32Array(9 * nf), col = new Float32Array(9 * nf);
    const c = new THREE.Color();
    for (let f = 0; f < nf; ++f) {
      viewsColour(views[f], data.kappa, c);
      for (let k = 0; k < 3; ++k) {
        const v = idx[3 * f + k];
        for (let a = 0; a < 3; ++a) pos[9 * f + 3 * k + a] = m.origin[a] + q[3 * v + a] * m.step[a];
        col[9 * f + 3 * k] = c.r; col[9 * f + 3 * k + 1] = c.g; col[9 * f + 3 * k + 2] = c.b;
      }
    }
    if (nf > 0) {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
      g.setAttribute('color', new THREE.BufferAttribute(col, 3));
      g.computeVertexNormals();
      g.computeBoundingBox();
      box.union(g.boundingBox);
      layers.mesh.add(new THREE.Mesh(g, new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide })));
    }
    const P = (i) => new THREE.Vector3(wp.xyz[3 * i], wp.xyz[3 * i + 1], wp.xyz[3 * i + 2]);
    const meshBox = box.clone();  // the mesh alone, before the waypoints: what the view frames
    for (let i = 0; i < nwp; ++i) box.expandByPoint(P(i));
    if (box.isEmpty()) box.expandByPoint(new THREE.Vector3(0, 0, 0));
    // Frame everything, unless a far-off home would shrink the mesh: then the mesh alone.
    const frame = meshBox.isEmpty() || box.getSize(new THREE.Vector3()).length() <
      3 * meshBox.getSize(new THREE.Vector3()).length() ? box : meshBox;
    const diag = Math.max(1, box.getSize(new THREE.Vector3()).length());
    const view = Math.max(1, frame.getSize(new THREE.Vector3()).length());
    const centre = frame.getCenter(new THREE.Vector3());

    // The flight path: each leg in the colour of the sortie it belongs to.
    if (nwp > 1) {
      const lp = new Float32Array(6 * (nwp - 1)), lc = new Float32Array(6 * (nwp - 1));
      for (let i = 1; i < nwp; ++i) {
        const a = P(i - 1), b = P(i), s = sortieColour(wp.sortie[i]);
        lp.set([a.x, a.y, a.z, b.x, b.y, b.z], 6 * (i - 1));
        lc.set([s.r, s.g, s.b, s.r, s.g, s.b], 6 * (i - 1));
      }
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(lp, 3));
      g.setAttribute('color', new THREE.BufferAttribute(lc, 3));
      layers.path.add(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ vertexColors: true })));
    }

    // Waypoints: spheres (start black and larger, transit and return small and grey).
    const radius = Math.max(0.25, Math.min(diag * 0.0035, 2.5));
    const sphere = new THREE.SphereGeometry(radius, 12, 8);
    const dots = new THREE.InstancedMesh(sphere, new THREE.MeshLambertMaterial(), Math.max(1, nwp));
    const mat = new THREE.Matrix4();
    const grey = new THREE.Color(0x888888), black = new THREE.Color(0x111111);
    for (let i = 0; i < nwp; ++i) {
      const kind = wp.kind[i];
      const scale = kind === 'start' ? 2 : (kind === 'stop' ? 1 : 0.6);
      mat.makeScale(scale, scale, scale).setPosition(P(i));
      dots.setMatrixAt(i, mat);
      dots.setColorAt(i, kind === 'start' ? black : (kind === 'stop' ? sortieColour(wp.sortie[i]) : grey));
    }
    dots.count = nwp;
    dots.instanceMatrix.needsUpdate = true;
    if (dots.instanceColor) dots.instanceColor.needsUpdate = true;
    layers.waypoints.add(dots);

    // Camera frusta: apex at the waypoint, four corners at frustum_m along the optical axis.
    const cam = data.camera;
    function frustum(i, j, out) {
      const apex = P(i);
      const d = new THREE.Vector3(ph.axis[3 * j], ph.axis[3 * j + 1], ph.axis[3 * j + 2]).normalize();
      let r = new THREE.Vector3().crossVectors(d, new THREE.Vector3(0, 0, 1));
      if (r.length() < 1e-9) {
        const y = ph.yaw[j] * Math.PI / 180;
        r = new THREE.Vector3(Math.sin(y), -Math.cos(y), 0);
      }
      r.normalize();
      const u = new THREE.Vector3().crossVectors(r, d);
      const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([sr, su]) =>
        apex.clone().addScaledVector(d, cam.frustum_m)
          .addScaledVector(r, sr * cam.tan_h * cam.frustum_m)
          .addScaledVector(u, su * cam.tan_v * cam.frustum_m));
      for (let k = 0; k < 4; ++k) {
        out.push(apex, corners[k], corners[k], corners[(k + 1) % 4]);
      }
    }
    function segments(points, colour, opacity) {
      const g = new THREE.BufferGeometry().setFromPoints(points);
      const transparent = opacity !== undefined && opacity < 1;
      return new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: colour, transparent, opacity: transparent ? opacity : 1 }));
    }
    const bySortie = new Map();
    for (let i = 0; i < nwp; ++i) {
      for (let j = wp.photo_ptr[i]; j < wp.photo_ptr[i + 1]; ++j) {
        const k = wp.sortie[i];
        if (!bySortie.has(k)) bySortie.set(k, []);
        frustum(i, j, bySortie.get(k));
      }
    }
    for (const [k, points] of bySortie) layers.frusta.add(segments(points, sortieColour(k), 0.35));

    // Homes: a cone on the takeoff point (or under the home viewpoint) and a line up to it.
    for (const h of data.homes) {
      const top = new THREE.Vector3(h.xyz[0], h.xyz[1], h.xyz[2]);
      const ground = h.takeoff ? new THREE.Vector3(h.takeoff[0], h.takeoff[1], h.takeoff[2])
                               : new THREE.Vector3(h.xyz[0], h.xyz[1], box.min.z);
      const colour = sortieColour(h.sorties[0]);
      const cone = new THREE.Mesh(new THREE.ConeGeometry(radius * 3, radius * 8, 16),
                                  new THREE.MeshLambertMaterial({ color: colour }));
      cone.rotation.x = -Math.PI / 2;  // tip down onto the takeoff point
      cone.position.copy(ground).add(new THREE.Vector3(0, 0, radius * 4));
      layers.homes.add(cone);
      layers.homes.add(segments([ground, top], 0x111111));
    }

    // Selection: the chosen waypoint's frusta in black.
    const selection = new THREE.Group();
    scene.add(selection);

    scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(0.4, -0.6, 1).multiplyScalar(diag);
    scene.add(sun);

    const width = container.clientWidth || 800, height = container.clientHeight || 600;
    const camera = new THREE.PerspectiveCamera(45, width / height, diag / 2000, diag * 20);
    camera.up.set(0, 0, 1);
    camera.position.copy(centre).add(new THREE.Vector3(0.45, -0.7, 0.55).multiplyScalar(view * 0.9));
    const renderer = new THREE.WebGLRenderer({ antialias: true });
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setSize(width, height);
    container.appendChild(renderer.domElement);
    const controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.target.copy(centre);
    controls.screenSpacePanning = true;
    controls.update();

    function render() {
      renderer.render(scene, camera);
      api.renders += 1;
    }
    controls.addEventListener('change', render);
    window.addEventListener('resize', () => {
      const w = container.clientWidth, h = container.clientHeight;
      if (!w || !h) return;
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
      renderer.setSize(w, h);
      render();
    });
    for (const box of document.querySelectorAll('#layers input[data-layer]')) {
      layers[box.dataset.layer].visible = box.checked;
      box.addEventListener('change', () => {
        layers[box.dataset.layer].visible = box.checked;
        render();
      });
    }

    function select(i) {
      selection.clear();
      if (i < 0 || i >= nwp) { info.innerHTML = '<p class="hint">No waypoint selected.</p>'; render(); return; }
      const points = [];
      for (let j = wp.photo_ptr[i]; j < wp.photo_ptr[i + 1]; ++j) frustum(i, j, points);
      if (points.length) selection.add(segments(points, 0x000000));
      const ring = new THREE.Mesh(sphere, new THREE.MeshBasicMaterial({ color: 0xffcc00, wireframe: true }));
      ring.scale.setScalar(2.6);
      ring.position.copy(P(i));
      selection.add(ring);
      const n = wp.photo_ptr[i + 1] - wp.photo_ptr[i];
      let html = '<h3>Waypoint ' + (i + 1) + ' of ' + nwp + '</h3><table>' +
        '<tr><td>kind</td><td>' + esc(wp.kind[i]) + '</td></tr>' +
        '<tr><td>sortie</td><td><span class="swatch" style="background:' +
        esc(data.sortie_colours[wp.sortie[i] % data.sortie_colours.length]) + '"></span>' + (wp.sortie[i] + 1) + '</td></tr>' +
        '<tr><td>viewpoint</td><td>' + wp.viewpoint[i] + '</td></tr>' +
        '<tr><td>local x, y, z</td><td>' + [0, 1, 2].map((a) => wp.xyz[3 * i + a].toFixed(1)).join(', ') + ' m</td></tr>' +
        '<tr><td>height</td><td>' + wp.height[i].toFixed(1) + ' m above takeoff</td></tr>' +
        (data.georeferenced ? '<tr><td>lat, lon</td><td>' + wp.lat[i].toFixed(6) + ', ' + wp.lon[i].toFixed(6) + '</td></tr>' : '') +
        '</table>';
      if (n > 0) {
        html += '<h3 id="waypoint-photos">' + n + (n === 1 ? ' photo' : ' photos') + '</h3><table>' +
          '<tr><th>#</th><th>heading</th><th>gimbal</th><th>direction (x, y, z)</th></tr>';
        for (let j = wp.photo_ptr[i]; j < wp.photo_ptr[i + 1]; ++j) {
          html += '<tr class="photo-row"><td>' + ph.sequence[j] + '</td><td>' + ph.heading[j].toFixed(1) + '°</td><td>' +
            ph.pitch[j].toFixed(1) + '°</td><td>' + [0, 1, 2].map((a) => ph.axis[3 * j + a].toFixed(2)).join(', ') + '</td></tr>';
        }
        html += '</table>';
      } else {
        html += '<p class="hint">No photos here (' + esc(wp.kind[i]) + ' waypoint).</p>';
      }
      info.innerHTML = html;
      render();
    }

    const raycaster = new THREE.Raycaster();
    let down = null;
    renderer.domElement.addEventListener('pointerdown', (e) => { down = [e.clientX, e.clientY]; });
    renderer.domElement.addEventListener('pointerup', (e) => {
      if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 5) return;
      const rect = renderer.domElement.getBoundingClientRect();
      const ndc = new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1,
                                    -((e.clientY - rect.top) / rect.height) * 2 + 1);
      raycaster.setFromCamera(ndc, camera);
      const hit = layers.waypoints.visible ? raycaster.intersectObject(dots)[0] : undefined;
      if (hit && hit.instanceId !== undefined) select(hit.instanceId);
    });

    api.select = select;
    // Client coordinates of waypoint i on the canvas (for the browser test's click).
    api.screenPosition = (i) => {
      const v = P(i).project(camera);
      const rect = renderer.domElement.getBoundingClientRect();
      return { x: rect.left + (v.x + 1) / 2 * rect.width, y: rect.top + (1 - v.y) / 2 * rect.height };
    };
    api.stats = { faces: nf, waypoints: nwp, photos: ph.sequence.length, homes: data.homes.length,
                  sorties: data.sortie_colours.length };
    render();
    api.ready = true;
    container.dataset.ready = '1';
  }

  try {
    start();
  } catch (e) {
    fail(e && e.message ? e.message : String(e));
  }
})();
