// papilio's live panel (docs/panel.md): one WebSocket to /rpc speaking JSON-RPC 2.0. It asks for
// `info` and `mesh` once, subscribes to every object at 20 Hz, and draws what the pushes carry:
// the butterfly in 3D (three.js from Debian's libjs-three), strip charts, the limiter, the buses
// and the safety state. Sliders and buttons send `set` and `estop`; nothing here can reset.
'use strict';

const $ = (id) => document.getElementById(id);
const ANGLES = ['β', 'γ', 'ζ', 'ψ', 'φ'];
const ANGLE_COLOURS = ['#ff6b6b', '#4fb3ff', '#7ee787', '#ffb74f', '#d2a8ff'];
const HISTORY_S = 10;

const panel = {
  ws: null, nextId: 1, pending: new Map(), info: null, samples: 0, lastTick: -1, lastSample: null,
  state: 'offline', refused: false, backoff: 500,
  history: [],  // {t, angles, cmd, fb}
  trail: [],
};
window.papilio = panel;  // for the browser test and the curious

// ---- the connection ----------------------------------------------------------------------------

function token() {
  return new URLSearchParams(location.search).get('token');
}

function call(method, params) {
  return new Promise((resolve, reject) => {
    if (!panel.ws || panel.ws.readyState !== WebSocket.OPEN) { reject(new Error('not connected')); return; }
    const id = panel.nextId++;
    panel.pending.set(id, { resolve, reject });
    const req = { jsonrpc: '2.0', method, id };
    if (params !== undefined) req.params = params;
    panel.ws.send(JSON.stringify(req));
  });
}

function setConn(text, bad) {
  const c = $('conn');
  c.textContent = text;
  c.classList.toggle('bad', !!bad);
}

function connect() {
  const t = token();
  const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/rpc' +
              (t ? '?token=' + encodeURIComponent(t) : '');
  let opened = false;
  const ws = new WebSocket(url);
  panel.ws = ws;
  ws.onopen = async () => {
    opened = true;
    panel.backoff = 500;
    panel.refused = false;
    setConn('connected to ' + location.host);
    try {
      panel.info = await call('info');
      buildInfo(panel.info);
      buildMesh(await call('mesh'));
      showStatus(await call('status'));
      await call('subscribe', { objects: ['angles', 'joints', 'position', 'limiter', 'status'], rate_hz: 20 });
    } catch (e) {
      setConn('the sculpture refused a request: ' + e.message, true);
    }
  };
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch (e) { return; }
    for (const m of Array.isArray(msg) ? msg : [msg]) handle(m);
  };
  ws.onclose = (ev) => {
    for (const p of panel.pending.values()) p.reject(new Error('connection closed'));
    panel.pending.clear();
    showState('offline');
    if (!opened) {
      // The server answers a WebSocket without its token with 401, which a browser only shows as a
      // failed connection: say what the likely reason is.
      panel.refused = true;
      setConn(t ? 'no connection: the token was refused, the panel is full, or papilio is not running' :
                  'no connection: refused (this panel may need its token: open the page as …/?token=…), full, or ' +
                  'papilio is not running', true);
    } else {
      setConn('connection lost; trying again', true);
    }
    setTimeout(connect, panel.backoff);
    panel.backoff = Math.min(panel.backoff * 2, 10000);
  };
}

function handle(m) {
  if (m.method === 'notify_update') { onUpdate(m.params); return; }
  const p = panel.pending.get(m.id);
  if (!p) return;
  panel.pending.delete(m.id);
  if (m.error) p.reject(new Error(m.error.message + (m.error.data ? ': ' + m.error.data : '')));
  else p.resolve(m.result);
}

// ---- the controls ------------------------------------------------------------------------------

// Sliders send at most every 100 ms while dragged, and always their last value.
function throttled(fn) {
  let timer = null, last = null;
  return (v) => {
    last = v;
    if (timer) return;
    fn(last);
    timer = setTimeout(() => { timer = null; fn(last); }, 100);
  };
}

// The newest `set` result (its after_tick says from which tick on it holds), for the browser test.
function report(promise) {
  promise.then((r) => { panel.lastResult = r; }).catch((e) => setConn(e.message, true));
}

const sendSpeed = throttled((v) => report(call('set', { speed: v })));
const sendTempo = throttled((v) => report(call('set', { tempo: v })));

$('speed').addEventListener('input', (e) => {
  const v = Number(e.target.value);
  $('auto').checked = false;
  $('speed-out').textContent = v.toFixed(2);
  sendSpeed(v);
});
$('auto').addEventListener('change', (e) => {
  if (e.target.checked) { $('speed-out').textContent = 'auto'; report(call('set', { drive: 'auto' })); }
  else { report(call('set', { speed: Number($('speed').value) })); $('speed-out').textContent = Number($('speed').value).toFixed(2); }
});
$('tempo').addEventListener('input', (e) => {
  const v = Number(e.target.value);
  $('tempo-out').textContent = v.toFixed(2);
  sendTempo(v);
});
$('estop').addEventListener('click', () => report(call('estop')));
for (const b of document.querySelectorAll('[data-cue]')) b.addEventListener('click', () => report(call('set', { cue: b.dataset.cue })));
$('go').addEventListener('click', () => {
  const k = Number($('keypoint').value);
  if (k >= 1) report(call('set', { cue: 'keypoint', keypoint: k }));
});

function buildInfo(info) {
  const kp = $('keypoint');
  kp.innerHTML = '';
  info.keypoints.forEach((p, i) => {
    const o = document.createElement('option');
    o.value = i + 1;
    o.textContent = 'keypoint ' + (i + 1);
    kp.appendChild(o);
  });
  const joints = $('joints'), gains = $('gains');
  joints.innerHTML = '';
  gains.innerHTML = '';
  panel.jointCharts = info.joints.map((j, i) => {
    const div = document.createElement('div');
    div.className = 'joint';
    div.innerHTML = '<div class="name"></div><canvas></canvas>';
    div.querySelector('.name').textContent = j.name + ' (' + j.angle + ')';
    joints.appendChild(div);
    const g = document.createElement('label');
    g.className = 'gain';
    g.innerHTML = '<span></span><input type="range" min="0" step="0.01"><output></output>';
    g.querySelector('span').textContent = j.name;
    const input = g.querySelector('input');
    input.max = j.gain_max;
    input.value = j.gain_max;
    g.querySelector('output').textContent = j.gain_max.toFixed(2);
    const send = throttled((v) => report(call('set', { gain: { [j.name]: v } })));
    input.addEventListener('input', () => { g.querySelector('output').textContent = Number(input.value).toFixed(2); send(Number(input.value)); });
    gains.appendChild(g);
    return div.querySelector('canvas');
  });
  $('angles-legend').innerHTML = ANGLES.map((a, i) => '<span style="color:' + ANGLE_COLOURS[i] + '">' + a + ' ' +
                                               info.angles[i] + '</span>').join('');
  buildScene(info);
}

// ---- what the pushes carry ---------------------------------------------------------------------

function showState(s) {
  // The loop names it "e-stop"; the page's class is "estop".
  const name = s === 'e-stop' ? 'estop' : s;
  panel.state = name;
  const el = $('state');
  el.className = 'state ' + name;
  el.textContent = name === 'estop' ? 'E-STOP latched' : s;
}

function showStatus(st) {
  showState(st.state);
  const rows = st.buses.map((b) => '<tr><td>' + esc(b.name) + ' <small>' + esc(b.type) + '</small></td><td>' +
    b.frames_ok + '</td><td>' + b.frames_written + '</td><td' + (b.timeouts ? ' class="bad"' : '') + '>' + b.timeouts +
    '</td><td' + (b.io_errors + b.protocol_errors ? ' class="bad"' : '') + '>' + (b.io_errors + b.protocol_errors) +
    '</td><td>' + b.reconnects + '</td><td>' + b.dropped_frames + '</td></tr>');
  const body = document.querySelector('#buses tbody'), html = rows.join('');
  if (body.innerHTML !== html) body.innerHTML = html;
  $('loop').textContent = 'tick ' + st.tick + ', up ' + st.uptime_s.toFixed(0) + ' s, overruns ' + st.overruns +
    ', lateness p99 ' + st.lateness_p99_us.toFixed(0) + ' µs, guard clips ' + st.guard_clips + ', e-stops ' + st.estops +
    (st.reason !== 'none' ? ', stopped: ' + st.reason : '') + ', panel clients ' + st.panel.clients;
  if (st.controls) {
    const c = st.controls;
    $('auto').checked = c.drive === 'auto';
    if (c.speed !== null) { $('speed').value = c.speed; $('speed-out').textContent = c.speed.toFixed(2); }
    else $('speed-out').textContent = 'auto';
    if (c.tempo !== null) { $('tempo').value = c.tempo; $('tempo-out').textContent = c.tempo.toFixed(2); }
  }
}

function esc(s) {
  return String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);
}

function onUpdate(p) {
  if (p.status && ((p.status.state === 'e-stop' ? 'estop' : p.status.state) !== panel.state || performance.now() - (panel.statusAt || 0) > 500)) {
    panel.statusAt = performance.now();
    showStatus(p.status);
  }
  for (const s of p.samples) {
    panel.samples++;
    panel.lastTick = s.tick;
    panel.lastSample = s;
    panel.history.push({ t: s.t, angles: s.angles, cmd: s.cmd, fb: s.fb });
    if (s.pos) panel.trail.push(s.pos);
  }
  if (p.flock) panel.flock = p.flock;
  const last = panel.lastSample;
  if (!last) return;
  while (panel.history.length > 2 && panel.history[0].t < last.t - HISTORY_S) panel.history.shift();
  if (panel.trail.length > 600) panel.trail.splice(0, panel.trail.length - 600);
  if (!p.status) showState(last.state);
  $('angles-text').textContent = ANGLES.map((a, i) => a + ' ' + last.angles[i].toFixed(1) + '°').join('  ') +
    '  ' + last.flap_hz.toFixed(2) + ' Hz  t ' + last.t.toFixed(2) + ' s';
  $('amp').value = last.amp_scale;
  $('amp-out').textContent = last.amp_scale.toFixed(2);
  $('tempo-scale').value = Math.min(1, last.tempo_scale);
  $('tempo-scale-out').textContent = last.tempo_scale.toFixed(2);
  // The charts five times a second: enough for the eye, and light on a phone.
  const now = performance.now();
  if (now - (panel.chartsAt || 0) > 200) {
    panel.chartsAt = now;
    drawCharts();
  }
  poseScene(last);
}

// ---- strip charts ------------------------------------------------------------------------------

function fit(canvas) {
  const r = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * r)), h = Math.max(1, Math.round(canvas.clientHeight * r));
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  return canvas.getContext('2d');
}

function plot(canvas, series) {
  const g = fit(canvas), w = canvas.width, h = canvas.height, hist = panel.history;
  g.clearRect(0, 0, w, h);
  if (hist.length < 2) return;
  // At most a point per two pixels: the rest would not show.
  const step = Math.max(1, Math.floor(hist.length / Math.max(1, w / 2)));
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (let k = 0; k < hist.length; k += step) { const v = s.get(hist[k]); if (v !== null && isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }
  if (!isFinite(lo)) return;
  if (hi - lo < 1) { hi += 0.5; lo -= 0.5; }
  const t1 = hist[hist.length - 1].t, t0 = t1 - HISTORY_S;
  const x = (t) => (t - t0) / HISTORY_S * w, y = (v) => h - 4 - (v - lo) / (hi - lo) * (h - 8);
  g.strokeStyle = '#2c3540';
  g.beginPath(); g.moveTo(0, y(0)); g.lineTo(w, y(0)); g.stroke();
  g.lineWidth = Math.max(1, (window.devicePixelRatio || 1) * 1.2);
  for (const s of series) {
    g.strokeStyle = s.colour;
    g.beginPath();
    let pen = false;
    for (let k = 0; k < hist.length; k += step) {
      const e = hist[k];
      const v = s.get(e);
      if (v === null || !isFinite(v)) { pen = false; continue; }
      if (pen) g.lineTo(x(e.t), y(v)); else g.moveTo(x(e.t), y(v));
      pen = true;
    }
    g.stroke();
  }
  g.fillStyle = '#8a96a3';
  g.font = (10 * (window.devicePixelRatio || 1)) + 'px sans-serif';
  g.fillText(hi.toFixed(0) + '°', 2, 12 * (window.devicePixelRatio || 1));
  g.fillText(lo.toFixed(0) + '°', 2, h - 3);
}

function drawCharts() {
  plot($('angles-chart'), ANGLES.map((a, i) => ({ colour: ANGLE_COLOURS[i], get: (e) => e.angles ? e.angles[i] : null })));
  (panel.jointCharts || []).forEach((c, j) => plot(c, [
    { colour: '#4fb3ff', get: (e) => e.cmd ? e.cmd[j] : null },
    { colour: '#ffb74f', get: (e) => e.fb ? e.fb[j] : null },
  ]));
}

// ---- the 3D view -------------------------------------------------------------------------------

const view = { scene: null, camera: null, renderer: null, controls: null, body: null, wings: {}, trail: null,
               target: null, scale: 6, dirty: true, drawnAt: 0, cost: 16, frames: 0 };
panel.view = view;

function buildScene(info) {
  // ?view=off: no 3D (a device without WebGL, or too slow for it); everything else works.
  if (new URLSearchParams(location.search).get('view') === 'off') return;
  if (typeof THREE === 'undefined') { $('angles-text').textContent = 'three.js did not load'; return; }
  if (view.renderer) return;
  const canvas = $('view');
  view.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  view.renderer.setPixelRatio(window.devicePixelRatio || 1);
  view.scene = new THREE.Scene();
  view.scene.background = new THREE.Color(0x0b0f13);
  view.camera = new THREE.PerspectiveCamera(50, 1, 0.01, 100);
  view.camera.up.set(0, 0, 1);  // the model's z is up
  view.camera.position.set(0.9, -0.9, 0.55);
  view.scene.add(new THREE.HemisphereLight(0xffffff, 0x223344, 1.0));
  const sun = new THREE.DirectionalLight(0xffffff, 0.6);
  sun.position.set(1, -1, 3);
  view.scene.add(sun);
  const grid = new THREE.GridHelper(4, 20, 0x334455, 0x1c252e);
  grid.rotation.x = Math.PI / 2;  // onto the x-y floor
  view.scene.add(grid);
  // Keypoints, and path mode's curve.
  const kpMat = new THREE.MeshBasicMaterial({ color: 0xffd400 });
  for (const p of info.keypoints) {
    const m = new THREE.Mesh(new THREE.SphereGeometry(0.03, 12, 8), kpMat);
    m.position.set(p[0], p[1], p[2]);
    view.scene.add(m);
  }
  if (info.path.length > 1) view.scene.add(line(info.path, 0x886600));
  view.target = new THREE.Mesh(new THREE.TorusGeometry(0.05, 0.008, 8, 24), new THREE.MeshBasicMaterial({ color: 0xff6b6b }));
  view.scene.add(view.target);
  view.trailGeom = new THREE.BufferGeometry();
  view.trailGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(600 * 3), 3));
  view.trail = new THREE.Line(view.trailGeom, new THREE.LineBasicMaterial({ color: 0x4fb3ff }));
  view.scene.add(view.trail);
  // A flock: every butterfly as a small marker, in a colour of its own; the first is the one the
  // wings, the trail and the charts show.
  if (info.butterflies && info.butterflies.length > 1) {
    view.flock = info.butterflies.map((name, i) => {
      const color = new THREE.Color().setHSL((i * 0.618034) % 1, 0.75, 0.6);
      const m = new THREE.Mesh(new THREE.SphereGeometry(0.04, 10, 6), new THREE.MeshBasicMaterial({ color }));
      m.name = name;
      view.scene.add(m);
      return m;
    });
  }
  view.body = new THREE.Group();
  view.body.rotation.order = 'ZYX';  // heading about z, then the thorax pitch β about y
  view.scene.add(view.body);
  if (THREE.OrbitControls) {
    view.controls = new THREE.OrbitControls(view.camera, canvas);
    view.controls.enableDamping = true;
  }
  const resize = () => {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    view.renderer.setSize(w, h, false);
    view.camera.aspect = w / Math.max(1, h);
    view.camera.updateProjectionMatrix();
    view.dirty = true;
  };
  window.addEventListener('resize', resize);
  resize();
  // Draws only when something changed, and no more often than three times what a frame costs:
  // a phone, or a browser without a GPU, keeps up with the data instead of drowning in frames.
  const frame = (now) => {
    requestAnimationFrame(frame);
    if (view.controls && view.controls.update()) view.dirty = true;
    if (!view.dirty || now - view.drawnAt < Math.max(30, 3 * view.cost)) return;
    const t0 = performance.now();
    view.renderer.render(view.scene, view.camera);
    view.cost = performance.now() - t0;
    view.drawnAt = now;
    view.dirty = false;
    view.frames++;
  };
  requestAnimationFrame(frame);
}

function line(points, colour) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(points.flat()), 3));
  return new THREE.Line(g, new THREE.LineBasicMaterial({ color: colour }));
}

// One wing as the aerodynamics has it: its own frame, mirrored in y for a right wing.
function wingMesh(w, mirror, colour) {
  const pos = new Float32Array(w.vertices.length * 3);
  w.vertices.forEach((v, i) => { pos[3 * i] = v[0]; pos[3 * i + 1] = mirror ? -v[1] : v[1]; pos[3 * i + 2] = 0; });
  const idx = [];
  for (const t of w.triangles) mirror ? idx.push(t[0], t[2], t[1]) : idx.push(t[0], t[1], t[2]);
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  g.setIndex(idx);
  g.computeVertexNormals();
  return new THREE.Mesh(g, new THREE.MeshLambertMaterial({ color: colour, side: THREE.DoubleSide }));
}

function buildMesh(mesh) {
  if (!view.body) return;
  const s = view.scale;
  const span = Math.max(...mesh.fore.vertices.map((v) => Math.hypot(v[0], v[1])));
  const thorax = new THREE.Mesh(new THREE.CylinderGeometry(span * 0.06, span * 0.04, span * 0.9, 12),
                                new THREE.MeshLambertMaterial({ color: 0x2b1d14 }));
  thorax.rotation.z = Math.PI / 2;  // along the body's x
  const scaled = new THREE.Group();
  scaled.scale.set(s, s, s);
  scaled.add(thorax);
  view.body.add(scaled);
  const wing = (part, root, mirror, colour) => {
    const g = new THREE.Group();
    g.position.set(root[0], mirror ? -root[1] : root[1], root[2]);
    g.rotation.order = 'ZXY';  // sweep ψ about z, then flap γ about x, then feather ζ about the span
    g.add(wingMesh(mesh[part], mirror, colour));
    scaled.add(g);
    return g;
  };
  view.wings = {
    foreL: wing('fore', mesh.fore_root, false, 0xff8c1a), foreR: wing('fore', mesh.fore_root, true, 0xff8c1a),
    hindL: wing('hind', mesh.hind_root, false, 0xe06a00), hindR: wing('hind', mesh.hind_root, true, 0xe06a00),
  };
}

function poseScene(s) {
  if (!view.body || !s.pos) return;
  const d = Math.PI / 180;
  view.body.position.set(s.pos[0], s.pos[1], s.pos[2]);
  view.body.rotation.set(0, s.angles[0] * d, s.heading * d);
  const beta = s.angles[0], gamma = s.angles[1] * d, zeta = s.angles[2] * d, psi = s.angles[3] * d;
  void beta;
  const w = view.wings;
  if (w.foreL) {
    // The right side is the mirror image through the body's x-z plane: ψ and γ change sign.
    w.foreL.rotation.set(gamma, zeta, psi);
    w.foreR.rotation.set(-gamma, zeta, -psi);
    w.hindL.rotation.set(gamma, 0, 0);
    w.hindR.rotation.set(-gamma, 0, 0);
  }
  view.target.position.set(s.target[0], s.target[1], s.target[2]);
  if (view.flock && panel.flock)
    panel.flock.forEach((q, i) => { if (view.flock[i]) view.flock[i].position.set(q[0], q[1], q[2]); });
  const a = view.trailGeom.attributes.position;
  const n = Math.min(panel.trail.length, 600);
  for (let i = 0; i < n; i++) a.setXYZ(i, ...panel.trail[panel.trail.length - n + i]);
  a.needsUpdate = true;
  view.trailGeom.setDrawRange(0, n);
  if (view.controls) {
    // Follow the butterfly, keeping the camera's offset.
    const off = view.camera.position.clone().sub(view.controls.target);
    view.controls.target.set(s.pos[0], s.pos[1], s.pos[2]);
    view.camera.position.copy(view.controls.target).add(off);
  }
  view.dirty = true;
}

showState('offline');
connect();
