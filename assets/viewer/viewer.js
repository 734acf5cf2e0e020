// The page script of `buildingsketch view` (engine/viewer.py inlines it after the three.js
// bundle, which defines the global BSThree). Reads the base64 glb from #bs-model, shows it with
// orbit controls, and links the block list rows (tr[data-block-id]) to the glb nodes (node extras
// block_id, or the node name block_<id>_<type>). State for tests and users: body[data-viewer-state]
// is loading | ready | error; body[data-blocks-in-model] counts the rows found in the model.
(function () {
  "use strict";
  const t0 = performance.now();
  const body = document.body;
  const statusEl = document.getElementById("bs-status");

  function fail(msg) {
    body.dataset.viewerState = "error";
    statusEl.textContent = "Could not show the model: " + msg;
    statusEl.classList.add("error");
    console.error("buildingsketch view: " + msg);
  }
  window.addEventListener("error", (e) => fail(e.message || String(e)));
  window.addEventListener("unhandledrejection", (e) => fail(String(e.reason && e.reason.message || e.reason)));

  const T = window.BSThree;
  if (!T) { fail("the three.js bundle did not load"); return; }

  const view = document.getElementById("bs-view");
  let renderer;
  try {
    // preserveDrawingBuffer: the last frame stays on the canvas for screenshots and printing
    // (the page renders on demand, so nothing would redraw a cleared buffer).
    renderer = new T.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  } catch (e) {
    fail("WebGL is not available in this browser (" + e.message + ")");
    return;
  }
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  renderer.outputColorSpace = T.SRGBColorSpace;
  renderer.toneMapping = T.NeutralToneMapping;
  renderer.shadowMap.enabled = true;
  renderer.shadowMap.type = T.PCFShadowMap;
  view.appendChild(renderer.domElement);

  const scene = new T.Scene();
  scene.background = new T.Color(0xdde4ec);
  // Sky/ground light plus a sun with shadows. No environment map: PMREM prefiltering took ~6 s
  // under software WebGL (SwiftShader), for a small gain on the frames and glass.
  scene.add(new T.HemisphereLight(0xffffff, 0x8a9478, 1.7));
  const sun = new T.DirectionalLight(0xffffff, 2.0);
  sun.castShadow = true;
  sun.shadow.mapSize.set(2048, 2048);
  scene.add(sun, sun.target);

  const camera = new T.PerspectiveCamera(40, 1, 0.1, 1000);
  const controls = new T.OrbitControls(camera, renderer.domElement);
  let highlight = null;  // {meshes: [[mesh, material]], box: Box3Helper}

  // Rendering on demand: nothing moves unless the user orbits, resizes or selects.
  let pending = false;
  function render() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; renderer.render(scene, camera); });
  }
  controls.addEventListener("change", render);

  function resize() {
    const w = Math.max(view.clientWidth, 1), h = Math.max(view.clientHeight, 1);
    const size = renderer.getSize(new T.Vector2());
    if (size.x === w && size.y === h) return;  // setSize clears the canvas even at the same size
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    renderer.render(scene, camera);
  }
  new ResizeObserver(resize).observe(view);

  function blockIdOf(o) {
    const id = o.userData && o.userData.block_id;
    if (Number.isInteger(id)) return id;
    const m = /^block_(\d+)_/.exec(o.name || "");  // a glb written before node extras existed
    return m ? Number(m[1]) : null;
  }

  const nodes = new Map();  // block id -> its glb node (outermost object of that id)
  function ownMeshes(id) {
    // The block's own meshes: its node's subtree, but not the child blocks nested under it
    // (a roof's node is a child of its mass's node).
    const out = [];
    (function walk(o) {
      if (o.isMesh) out.push(o);
      for (const c of o.children) {
        const cid = blockIdOf(c);
        if (cid === null || cid === id) walk(c);
      }
    })(nodes.get(id));
    return out;
  }

  const rows = new Map();
  for (const tr of document.querySelectorAll("tr[data-block-id]")) rows.set(Number(tr.dataset.blockId), tr);

  function select(id) {
    if (highlight) {
      for (const [mesh, mat] of highlight.meshes) { mesh.material.dispose(); mesh.material = mat; }
      scene.remove(highlight.box);
      highlight.box.dispose();
      highlight = null;
    }
    for (const tr of rows.values()) tr.classList.remove("selected");
    if (id !== null && nodes.has(id)) {
      const meshes = ownMeshes(id), box = new T.Box3();
      highlight = { meshes: [], box: null };
      for (const mesh of meshes) {
        const mat = mesh.material.clone();
        if (mat.emissive) { mat.emissive.setHex(0xff9a00); mat.emissiveIntensity = 0.55; }
        highlight.meshes.push([mesh, mesh.material]);
        mesh.material = mat;
        box.expandByObject(mesh);
      }
      highlight.box = new T.Box3Helper(box, 0xff7a00);
      scene.add(highlight.box);
      const tr = rows.get(id);
      if (tr) { tr.classList.add("selected"); tr.scrollIntoView({ block: "nearest" }); }
      statusEl.textContent = "Selected block #" + id + (tr ? " (" + tr.dataset.blockType + ")" : "");
      body.dataset.selected = String(id);
    } else {
      delete body.dataset.selected;
      statusEl.textContent = "";
    }
    render();
  }

  for (const [id, tr] of rows) {
    tr.addEventListener("click", () => select(body.dataset.selected === String(id) ? null : id));
    tr.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); select(id); } });
  }

  // A click (not a drag) in the 3D view selects the block under the pointer.
  const raycaster = new T.Raycaster(), down = new T.Vector2();
  renderer.domElement.addEventListener("pointerdown", (e) => down.set(e.clientX, e.clientY));
  renderer.domElement.addEventListener("pointerup", (e) => {
    if (Math.hypot(e.clientX - down.x, e.clientY - down.y) > 4) return;
    const r = renderer.domElement.getBoundingClientRect();
    raycaster.setFromCamera(new T.Vector2(((e.clientX - r.left) / r.width) * 2 - 1,
                                          -((e.clientY - r.top) / r.height) * 2 + 1), camera);
    let id = null;
    for (const hit of raycaster.intersectObjects([...nodes.values()], true)) {
      for (let o = hit.object; o; o = o.parent) {
        const oid = blockIdOf(o);
        if (oid !== null && nodes.has(oid)) { id = oid; break; }
      }
      if (id !== null) break;
    }
    select(id);
  });

  function frame(root) {
    const box = new T.Box3().setFromObject(root);
    if (box.isEmpty()) box.set(new T.Vector3(-5, 0, -5), new T.Vector3(5, 5, 5));
    const center = box.getCenter(new T.Vector3()), size = box.getSize(new T.Vector3());
    const radius = Math.max(size.length() / 2, 1);
    const dist = radius / Math.sin((camera.fov * Math.PI) / 360) * 0.9;
    camera.near = dist / 200;
    camera.far = dist * 20;
    camera.position.copy(center).add(new T.Vector3(1, 0.75, 1.3).normalize().multiplyScalar(dist));
    camera.updateProjectionMatrix();
    controls.target.copy(center);
    controls.update();
    // Ground: a shadow catcher and a 10 m grid at the model's base.
    const extent = Math.max(size.x, size.z, 10) * 4;
    const ground = new T.Mesh(new T.PlaneGeometry(extent, extent), new T.ShadowMaterial({ opacity: 0.28 }));
    ground.rotation.x = -Math.PI / 2;
    ground.position.set(center.x, box.min.y - 0.01, center.z);
    ground.receiveShadow = true;
    const cells = Math.max(Math.round(extent / 10), 1);
    const grid = new T.GridHelper(cells * 10, cells, 0xa8b2bd, 0xc3ccd5);
    grid.position.set(center.x, box.min.y - 0.005, center.z);
    scene.add(ground, grid);
    sun.position.copy(center).add(new T.Vector3(0.6, 1.0, 0.35).normalize().multiplyScalar(radius * 3));
    sun.target.position.copy(center);
    const s = sun.shadow.camera;
    s.left = s.bottom = -radius * 1.5;
    s.right = s.top = radius * 1.5;
    s.near = radius * 0.5;
    s.far = radius * 6;
    s.updateProjectionMatrix();
  }

  let glb;
  try {
    const b64 = document.getElementById("bs-model").textContent.replace(/\s+/g, "");
    const raw = atob(b64);
    glb = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) glb[i] = raw.charCodeAt(i);
  } catch (e) {
    fail("the embedded model is not valid base64 (" + e.message + ")");
    return;
  }
  new T.GLTFLoader().parse(glb.buffer, "", (gltf) => {
    const root = gltf.scene;
    root.traverse((o) => {
      const id = blockIdOf(o);
      if (id !== null && !nodes.has(id)) nodes.set(id, o);
      // Translucent glass casts no shadow: windows would darken the rooms behind them.
      if (o.isMesh) { o.castShadow = !o.material.transparent; o.receiveShadow = true; }
    });
    scene.add(root);
    frame(root);
    let found = 0;
    for (const [id, tr] of rows) {
      if (nodes.has(id)) found++;
      else { tr.classList.add("absent"); tr.title = "not in the model's nodes"; }
    }
    body.dataset.blocksInModel = String(found);
    resize();
    if (rows.size && found < rows.size) statusEl.textContent = (rows.size - found) + " listed block(s) are not in the model";
    // view.html#block=7 opens with block 7 selected: a link to one block (and how tests click).
    const m = /^#block=(\d+)$/.exec(location.hash);
    if (m) select(Number(m[1]));
    renderer.render(scene, camera);
    // For scripts and tests driving the page: select a block, or find where one is on screen.
    window.buildingsketchViewer = {
      select,
      blocks: () => [...nodes.keys()],
      // The block id of each highlighted mesh (its nearest block node up the tree).
      highlighted: () => (highlight ? highlight.meshes.map(([mesh]) => {
        for (let o = mesh; o; o = o.parent) { const id = blockIdOf(o); if (id !== null) return id; }
        return null;
      }) : []),
      screenPoint(id) {
        if (!nodes.has(id)) return null;
        const box = new T.Box3();
        for (const mesh of ownMeshes(id)) box.expandByObject(mesh);
        const p = box.getCenter(new T.Vector3()).project(camera), r = renderer.domElement.getBoundingClientRect();
        return { x: r.left + (p.x + 1) / 2 * r.width, y: r.top + (1 - p.y) / 2 * r.height };
      },
    };
    body.dataset.loadMs = String(Math.round(performance.now() - t0));  // parse + first frame
    body.dataset.viewerState = "ready";
  }, (err) => fail("the model could not be read: " + (err && err.message || err)));
})();
