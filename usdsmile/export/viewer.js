// usdsmile inspect --html: the page's viewer (an ES module; three.js comes inlined through the
// page's import map, the glTF export as base64 in <script id="usdsmile-glb">). No network.
//
// Page API (window.usdsmile), for people and for tests:
//   ready                   a Promise, resolved once the face is loaded and drawn
//   smiles                  the smile names (the glTF's morph targets)
//   setWeight(name, w)      move a smile's slider (0..1): morph weight, head turn, key points
//   weights()               {name: weight}
//   showKeyPoints(on), showLabels(on)
//   setPose(on)             turn the head by the smiles' rotation (default on)
//   morphWeights()          {name: weight} the smiling view's face shows now (sliders or clip)
//   play(name = "bake"), stop(), seek(seconds, name = "bake")   the baked clip (if exported)
//   clips                   animation names
//   project(label, view)    [x, y] page pixels of a key point in the "neutral" or "smiling" view
//   render()                draw both views now
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { CSS2DRenderer, CSS2DObject } from "three/addons/renderers/CSS2DRenderer.js";

const SIZE = JSON.parse(document.getElementById("usdsmile-config").textContent);

function decode(id) {
  const text = document.getElementById(id).textContent.trim();
  const bin = atob(text);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out.buffer;
}

function makeView(host, scene, camera) {
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(SIZE.width, SIZE.height);
  renderer.setClearColor(0x20242a);
  const labels = new CSS2DRenderer();
  labels.setSize(SIZE.width, SIZE.height);
  labels.domElement.className = "labels";
  host.appendChild(renderer.domElement);
  host.appendChild(labels.domElement);
  return { renderer, labels, scene, camera, host };
}

function lights(scene) {
  scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 1.6));
  const key = new THREE.DirectionalLight(0xffffff, 1.8);
  key.position.set(1, 1, 2);
  scene.add(key);
}

async function main() {
  const loader = new GLTFLoader();
  const gltf = await loader.parseAsync(decode("usdsmile-glb"), "");
  const info = gltf.parser.json.asset.extras.usdsmile;
  const smiles = info.smiles;
  const neutralRoot = gltf.scene;
  const smilingRoot = gltf.scene.clone(true);
  const faceBox = new THREE.Box3().setFromObject(neutralRoot);
  const centre = faceBox.getCenter(new THREE.Vector3());
  const radius = faceBox.getSize(new THREE.Vector3()).length() / 2;

  const views = {};
  for (const [name, root] of [["neutral", neutralRoot], ["smiling", smilingRoot]]) {
    const scene = new THREE.Scene();
    lights(scene);
    scene.add(root);
    const head = root.getObjectByName("Head");
    const meta = head.userData.usdsmile || {};
    const front = new THREE.Vector3(...(meta.front || [0, 0, 1]));
    const up = new THREE.Vector3(...(meta.up || [0, 1, 0]));
    const camera = new THREE.PerspectiveCamera(30, SIZE.width / SIZE.height, radius / 50, radius * 50);
    camera.position.copy(centre).addScaledVector(front, radius / Math.tan((15 * Math.PI) / 180) * 0.8);
    camera.up.copy(up);
    camera.lookAt(centre);
    const view = makeView(document.getElementById(`view-${name}`), scene, camera);
    view.root = root;
    view.head = head;
    view.rotations = meta.rotation || {};
    view.meshes = [];
    root.traverse((o) => { if (o.isMesh && o.morphTargetDictionary) view.meshes.push(o); });
    view.keypoints = {};
    const kpRoot = root.getObjectByName("KeyPoints");
    for (const node of kpRoot.children) {
      const kp = node.userData.usdsmile;
      if (!kp || !kp.keyPoint) continue;
      const marker = new THREE.Mesh(new THREE.SphereGeometry(radius * 0.012, 12, 8),
        new THREE.MeshBasicMaterial({ color: 0xff3030, depthTest: false }));
      marker.renderOrder = 10;
      node.add(marker);
      const div = document.createElement("div");
      div.className = "label";
      div.textContent = kp.keyPoint;
      const label = new CSS2DObject(div);
      label.position.set(radius * 0.02, radius * 0.02, 0);
      node.add(label);
      view.keypoints[kp.keyPoint] = { node, marker, label, neutral: node.position.clone(), smiling: kp.smiling };
    }
    view.gazes = [];
    root.traverse((o) => { const g = o.userData.usdsmile; if (g && g.gaze) view.gazes.push([o, g.gaze]); });
    view.mixer = new THREE.AnimationMixer(root);
    views[name] = view;
  }

  const weights = Object.fromEntries(smiles.map((s) => [s, 0]));
  let playing = null;
  let posed = true;
  const clock = new THREE.Clock();

  function render() {
    for (const v of Object.values(views)) {
      v.renderer.render(v.scene, v.camera);
      v.labels.render(v.scene, v.camera);
    }
  }

  function applyWeights() {
    const v = views.smiling;
    for (const mesh of v.meshes) {
      for (const [name, i] of Object.entries(mesh.morphTargetDictionary)) {
        mesh.morphTargetInfluences[i] = weights[name] || 0;
      }
    }
    const q = new THREE.Quaternion();
    for (const name of smiles) {
      const r = v.rotations[name];
      if (!r) continue;
      q.multiply(new THREE.Quaternion().slerp(new THREE.Quaternion(...r), weights[name]));
    }
    v.head.quaternion.copy(posed ? q : new THREE.Quaternion());
    for (const [node, gaze] of v.gazes) {
      const g = new THREE.Quaternion();
      for (const name of smiles) {
        if (gaze[name]) g.multiply(new THREE.Quaternion().slerp(new THREE.Quaternion(...gaze[name]), weights[name]));
      }
      node.quaternion.copy(g);
    }
    for (const kp of Object.values(v.keypoints)) {
      const p = kp.neutral.clone();
      for (const name of smiles) {
        const s = kp.smiling[name];
        if (s) p.addScaledVector(new THREE.Vector3(...s).sub(kp.neutral), weights[name]);
      }
      kp.node.position.copy(p);
    }
  }

  function setWeight(name, w) {
    if (!(name in weights)) throw new Error(`no smile ${name}; smiles: ${smiles.join(", ")}`);
    stop();
    weights[name] = Math.min(1, Math.max(0, Number(w)));
    const slider = document.querySelector(`input[data-smile="${name}"]`);
    if (slider) slider.value = String(weights[name]);
    applyWeights();
    render();
  }

  function show(kind, on) {
    for (const v of Object.values(views)) {
      for (const kp of Object.values(v.keypoints)) kp[kind].visible = !!on;
    }
    const box = document.getElementById(`toggle-${kind}`);
    if (box) box.checked = !!on;
    render();
  }

  function clipAction(view, name) {
    const clip = gltf.animations.find((a) => a.name === name);
    if (!clip) throw new Error(`no clip ${name}; clips: ${gltf.animations.map((a) => a.name).join(", ")}`);
    return view.mixer.clipAction(clip);
  }

  function seek(t, name = "bake") {
    stop();
    const v = views.smiling;
    v.mixer.stopAllAction();
    const action = clipAction(v, name);
    action.reset().play();
    v.mixer.setTime(Number(t));
    render();
  }

  function play(name = "bake") {
    const v = views.smiling;
    v.mixer.stopAllAction();
    clipAction(v, name).reset().play();
    playing = name;
    clock.start();
    const tick = () => {
      if (playing !== name) return;
      v.mixer.update(clock.getDelta());
      render();
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  function stop() {
    playing = null;
  }

  function project(label, view = "smiling") {
    const v = views[view];
    const kp = v.keypoints[label];
    if (!kp) throw new Error(`no key point ${label}`);
    v.root.updateMatrixWorld(true);
    const p = kp.node.getWorldPosition(new THREE.Vector3()).project(v.camera);
    const rect = v.renderer.domElement.getBoundingClientRect();
    return [rect.left + ((p.x + 1) / 2) * rect.width, rect.top + ((1 - p.y) / 2) * rect.height];
  }

  function setPose(on) {
    posed = !!on;
    const box = document.getElementById("toggle-pose");
    if (box) box.checked = posed;
    applyWeights();
    render();
  }

  function morphWeights() {
    const mesh = views.smiling.meshes[0];
    if (!mesh) return {};
    return Object.fromEntries(Object.entries(mesh.morphTargetDictionary)
      .map(([name, i]) => [name, mesh.morphTargetInfluences[i]]));
  }

  const panel = document.getElementById("sliders");
  for (const name of smiles) {
    const row = document.createElement("label");
    row.className = "slider";
    row.innerHTML = `<span>${name}</span>`;
    const input = document.createElement("input");
    Object.assign(input, { type: "range", min: "0", max: "1", step: "0.01", value: "0" });
    input.dataset.smile = name;
    input.addEventListener("input", () => setWeight(name, input.value));
    row.appendChild(input);
    panel.appendChild(row);
  }
  document.getElementById("toggle-marker").addEventListener("change", (e) => show("marker", e.target.checked));
  document.getElementById("toggle-pose").addEventListener("change", (e) => setPose(e.target.checked));
  document.getElementById("toggle-label").addEventListener("change", (e) => show("label", e.target.checked));
  const playButton = document.getElementById("play");
  const clips = gltf.animations.map((a) => a.name);
  if (clips.includes("bake")) {
    playButton.addEventListener("click", () => (playing ? stop() : play("bake")));
  } else {
    playButton.disabled = true;
    playButton.title = "exported without --bake: no clip";
  }

  Object.assign(window.usdsmile, {
    smiles, clips, setWeight, setPose, morphWeights, weights: () => ({ ...weights }), render, project, play, stop, seek,
    showKeyPoints: (on) => show("marker", on), showLabels: (on) => show("label", on),
  });
  applyWeights();
  render();
}

window.usdsmile = window.usdsmile || {};
window.usdsmile.ready = main().then(() => true, (err) => {
  document.getElementById("status").textContent = `could not show the face: ${err}`;
  throw err;
});
