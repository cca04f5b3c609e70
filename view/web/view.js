// relume-view's page: lights edited here, frames rendered by the server:
// through the frame stream (GET /api/stream, a WebSocket: every light change
// sent as it happens, every pass of the newest state's frame pushed back), or
// POST /api/frame and /api/passes where the stream is not used (the live
// modes, comparisons, no WebSocket); docs/view.md.
'use strict';

const $ = (id) => document.getElementById(id);

const state = {
  info: null,
  lights: [],
  selected: 0,
  exposure: 0,
  layer: 'combined',
  mode: 'view',         // 'view', 'online' or 'grow' (the live ones with relume-view --grow)
  sets: {},             // name → lights (this browser's localStorage, per cache)
  compareA: '',         // '' = the current lights, else a saved set's name
  compareB: '',
  flipB: false,
  recording: null,      // frames recorded so far, or null
  session: Math.random().toString(36).slice(2),
  last: null,           // the last frame's statistics
  // From a light change to its frame on screen (performance.now(), ms): the
  // oldest change a shown frame includes, and when it was drawn; the last 2000
  // frames. The page shows the median; tests read it (tests/browser).
  changedAt: null,
  shown: [],
};

// ---- camera: world ↔ image, as relume's Camera (x right, y down, looking along −Z)
// A surface cache is seen from any camera (state.camera, moved on the page);
// a screen cache from the one it was built for.
function camera() { return state.camera || state.info.camera; }
function column(m, c) { return [m[3 * c], m[3 * c + 1], m[3 * c + 2]]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
function scale(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
function norm(a) { const l = Math.hypot(a[0], a[1], a[2]); return l > 0 ? scale(a, 1 / l) : [0, 0, -1]; }

// World point → {x, y, depth} in pixels (depth: distance along the view axis; ≤ 0 behind).
function project(p) {
  const c = camera(), w = state.info.width, h = state.info.height;
  const d = sub(p, c.eye);
  const m = c.worldFromCamera;
  const xc = dot(d, column(m, 0)), yc = dot(d, column(m, 1)), zc = dot(d, column(m, 2));
  const tanHalf = Math.tan(0.5 * c.yfovDeg * Math.PI / 180), aspect = w / h;
  const depth = -zc;
  if (depth <= 1e-6) return { x: NaN, y: NaN, depth };
  const ndcX = xc / (depth * tanHalf * aspect), ndcY = yc / (depth * tanHalf);
  return { x: (ndcX + 1) * 0.5 * w, y: (1 - ndcY) * 0.5 * h, depth };
}

// Pixel (x, y) at view depth `depth` → world point.
function unproject(x, y, depth) {
  const c = camera(), w = state.info.width, h = state.info.height;
  const tanHalf = Math.tan(0.5 * c.yfovDeg * Math.PI / 180), aspect = w / h;
  const ndcX = 2 * x / w - 1, ndcY = 1 - 2 * y / h;
  const m = c.worldFromCamera;
  const dirCam = [ndcX * tanHalf * aspect * depth, ndcY * tanHalf * depth, -depth];
  return add(c.eye, add(add(scale(column(m, 0), dirCam[0]), scale(column(m, 1), dirCam[1])),
                        scale(column(m, 2), dirCam[2])));
}

// ---- colours: the picker shows sRGB; lights take linear RGB
function srgbToLinear(v) { return v <= 0.04045 ? v / 12.92 : Math.pow((v + 0.055) / 1.055, 2.4); }
function linearToSrgb(v) { return v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055; }
function hexToLinear(hex) {
  const n = parseInt(hex.slice(1), 16);
  return [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((c) => srgbToLinear(c / 255));
}
function linearToHex(rgb) {
  const peak = Math.max(rgb[0], rgb[1], rgb[2], 1e-9);
  return '#' + rgb.map((c) => Math.round(255 * linearToSrgb(Math.min(1, c / peak)))
    .toString(16).padStart(2, '0')).join('');
}

// ---- lights as the API's JSON
function lightJson(l) {
  const j = { pos: l.pos.slice(), color: l.color.slice(), intensity: l.intensity };
  if (l.spot) j.spot = [...norm(l.spot.dir), l.spot.inner, l.spot.outer];
  return j;
}
function lightFromJson(j) {
  const l = { pos: j.pos.slice(), color: (j.color || [1, 1, 1]).slice(),
              intensity: j.intensity === undefined ? 1 : j.intensity, spot: null };
  if (j.spot) l.spot = { dir: j.spot.slice(0, 3), inner: j.spot[3], outer: j.spot[4] };
  return l;
}
function cloneLights(lights) { return lights.map((l) => lightFromJson(lightJson(l))); }
// One trajectory frame as relume-player --trajectory reads it.
function frameJson(lights) {
  return lights.length === 1 ? lightJson(lights[0]) : { lights: lights.map(lightJson) };
}
function requestBody(lights, extra) {
    const body = {
        lights: lights.map(lightJson),
        exposure: state.exposure,
        layer: state.layer,
        session: state.session,
        mode: state.mode
    };
    if (state.camera) body.camera = cameraSpec();
    return Object.assign(body, extra || {});
}
const modeLabels = { view: 'view', online: 'online (paper)', grow: 'grow' };

// ---- rendering: at most one request in flight; a change while passes stream cancels them
let inflight = null;  // {controller, token}
// A live mode's still light: the same frame again while the server shoots
// trees at it, until it answers that it converged (or the light moves).
let refineTimer = null;
function refine() {
  refineTimer = null;
  if (dirty) return;
  if (inflight) { refineTimer = setTimeout(refine, 100); return; }
  dirty = true;
  pump();
}
let dirty = false;
let token = 0;

function requestFrame() {
  if (refineTimer) { clearTimeout(refineTimer); refineTimer = null; }
  if (state.changedAt === null) state.changedAt = performance.now();
  dirty = true;
  if (state.recording) recordFrame();
  pump();
}

function pump() {
  if (!dirty || !state.info) return;
  if (streamUsable()) {
    dirty = false;
    sendState(state.changedAt);
    state.changedAt = null;
    return;
  }
  if (inflight) {
    // Passes in flight show an old light: stop them. A single frame is short: let it land.
    if (inflight.passes) inflight.controller.abort(); else return;
  }
  dirty = false;
  const changedAt = state.changedAt;
  state.changedAt = null;
  const my = ++token;
  const controller = new AbortController();
  const compare = $('compare').value;
  // Online frames are the window's, one pass each.
  const usePasses = compare === 'off' && $('progressive').checked && !state.info.playsCompact &&
                    state.mode !== 'online';
  inflight = { controller, token: my, passes: usePasses };
  let job;
  const shown = () => noteShown(changedAt);
  if (compare === 'off') {
    job = usePasses ? streamPasses(state.lights, controller.signal, $('image'), shown)
                    : fetchFrame(state.lights, controller.signal, $('image')).then(shown);
  } else {
    const a = state.compareA ? state.sets[state.compareA] : state.lights;
    const b = state.compareB ? state.sets[state.compareB] : state.lights;
    // Two light sets in turn: played, not made the live target.
    job = fetchFrame(a, controller.signal, $('image'), { mode: 'view' })
      .then(() => fetchFrame(b || state.lights, controller.signal, $('imageB'), { mode: 'view' }));
  }
  job.catch((e) => { if (e.name !== 'AbortError') showError(e.message); })
    .finally(() => {
      if (inflight && inflight.token === my) inflight = null;
      pump();
    });
}

// A frame of the change made at `changedAt` is on screen (the first pass, for
// streamed passes): its latency, for the page's status line and the tests.
function noteShown(changedAt) {
  if (changedAt === null) return;
  const now = performance.now();
  state.shown.push({ at: now, latency: now - changedAt });
  if (state.shown.length > 2000) state.shown.shift();
  const recent = state.shown.slice(-30).map((s) => s.latency).sort((a, b) => a - b);
  $('latency').textContent = `light to screen ${recent[recent.length >> 1].toFixed(0)} ms`;
}

// ---- the frame stream: one WebSocket per page (docs/view.md, "The frame stream")
const stream = {
  socket: null,
  open: false,
  seq: 0,
  sent: [],            // [seq, changedAt] of states not yet on screen, oldest first
  shownSeq: 0,         // the newest state whose frame is on screen
  decoding: false,     // a frame is being decoded and drawn
  unpainted: null,     // the frame drawn, not yet painted (its animation frame to come)
  // A frame received and not yet on screen.
  get drawing() { return this.decoding || this.unpainted !== null; },
  next: null,          // the newest frame received meanwhile ({meta, bytes, …}); older ones are dropped
  counts: { frames: 0, jpeg: 0, png: 0, finals: 0, dropped: 0 },
  last: null,          // the last frame's meta
  // Every frame painted: {at (performance.now(), ms), seq, pass, kind, format,
  // final}; the last 2000. Tests read it (tests/browser).
  paints: [],
  closed: null,        // why the stream closed ({code, reason}), null while open
};

function streamUsable() {
  return stream.open && state.mode === 'view' && $('compare').value === 'off';
}

function openStream() {
  if (!window.WebSocket || !state.info.stream) return;
  const url = new URL(state.info.stream.path, location.href);
  url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
  const socket = new WebSocket(url);
  socket.binaryType = 'arraybuffer';
  socket.onopen = () => { stream.socket = socket; stream.open = true; stream.closed = null; requestFrame(); };
  socket.onmessage = (e) => { if (e.data instanceof ArrayBuffer) receiveFrame(e.data); };
  socket.onclose = (e) => {
    const wasOpen = stream.open;
    stream.open = false;
    stream.socket = null;
    stream.closed = { code: e.code, reason: e.reason };
    // Frames go through the HTTP API meanwhile; the stream is tried again.
    if (wasOpen) showError(`frame stream closed (${e.code}${e.reason ? ': ' + e.reason : ''}); using HTTP`);
    setTimeout(openStream, 2000);
  };
}

// The lights as they are now; `still`: not mid-drag (the server refines at once).
function sendState(changedAt) {
  const seq = ++stream.seq;
  stream.sent.push([seq, changedAt === null ? performance.now() : changedAt]);
  if (stream.sent.length > 4000) stream.sent.shift();
  const still = !dragging();
  const message = {
      seq,
      still,
      lights: state.lights.map(lightJson),
      exposure: state.exposure,
      layer: state.layer
  };
  if (state.camera) message.camera = cameraSpec();
  stream.socket.send(JSON.stringify(message));
}

// A binary message: u32 little-endian length n, n bytes of JSON (the pass),
// the image (JPEG or PNG).
function receiveFrame(buffer) {
  const view = new DataView(buffer);
  const n = view.getUint32(0, true);
  const meta = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
  const bytes = new Uint8Array(buffer, 4 + n);
  ++stream.counts.frames;
  if (stream.next) ++stream.counts.dropped;
  const own = stream.sent.find(([seq]) => seq === meta.seq);
  stream.next = { meta, bytes, changedAt: own ? own[1] : null, arrivedAt: performance.now() };
  if (!stream.decoding) drawNext();
}

// An image's bytes decoded off the main thread: WebCodecs' ImageDecoder
// where the browser has it (the bytes go to the decoder as they are), else
// createImageBitmap on a Blob (which Chromium first hands to its browser
// process and reads back). Returns something drawImage takes, and its close().
async function decodeImage(bytes, type) {
  if (window.ImageDecoder) {
    const decoder = new ImageDecoder({ data: bytes, type });
    try {
      const { image } = await decoder.decode();
      return image;
    } finally {
      decoder.close();
    }
  }
  return createImageBitmap(new Blob([bytes], { type }));
}

// Decodes the newest frame and draws it; one decode at a time (frames that
// arrive meanwhile replace each other in stream.next). The canvas then holds
// it: at the next animation frame it is painted (painted() notes its states
// as on screen), unless a newer frame is drawn before that, whose paint then
// shows both. The next decode does not wait for the paint.
async function drawNext() {
  const frame = stream.next;
  stream.next = null;
  if (!frame) return;
  stream.decoding = true;
  try {
    frame.decodeAt = performance.now();
    const image = await decodeImage(frame.bytes, frame.meta.format === 'png' ? 'image/png' : 'image/jpeg');
    frame.decodedAt = performance.now();
    // A moving frame at reduced resolution (meta.scale > 1) goes to a canvas of
    // its own size over the image, which the compositor scales up: drawing it
    // scaled into the full-size canvas cost the page's thread 3–5 ms a frame
    // at 1280×720. A full-resolution frame hides it again.
    const reduced = (frame.meta.scale || 1) > 1;
    const canvas = $(reduced ? 'preview' : 'image');
    if (reduced && (canvas.width !== frame.meta.width || canvas.height !== frame.meta.height)) {
      canvas.width = frame.meta.width;
      canvas.height = frame.meta.height;
    }
    canvas.getContext('2d').drawImage(image, 0, 0, canvas.width, canvas.height);
    image.close();
    $('preview').hidden = !reduced;
    frame.drawnAt = performance.now();
    if (stream.unpainted === null) requestAnimationFrame(painted);
    else ++stream.counts.dropped;
    stream.unpainted = frame;
  } catch (e) {
    showError('frame: ' + e.message);
  }
  stream.decoding = false;
  if (stream.next) drawNext();
}

// The animation frame after a draw: the newest frame drawn is on screen.
function painted() {
  const frame = stream.unpainted;
  stream.unpainted = null;
  if (!frame) return;
  const now = performance.now(), meta = frame.meta;
  while (stream.sent.length && stream.sent[0][0] <= meta.seq) {
    const [seq, changedAt] = stream.sent.shift();
    state.shown.push({ at: now, latency: now - changedAt, seq, kind: meta.kind, format: meta.format });
    if (state.shown.length > 2000) state.shown.shift();
  }
  // Where the time from the state's change to its paint went (ms, page
  // clock): changedAt (null when that state is no longer in stream.sent),
  // arrivedAt (the message), decodeAt, decodedAt, drawnAt, at (painted).
  stream.paints.push({ at: now, seq: meta.seq, pass: meta.pass, kind: meta.kind, format: meta.format,
                       final: meta.final, changedAt: frame.changedAt, arrivedAt: frame.arrivedAt,
                       decodeAt: frame.decodeAt, decodedAt: frame.decodedAt, drawnAt: frame.drawnAt,
                       serverMs: meta.ms + meta.encodeMs, scale: meta.scale || 1 });
  if (stream.paints.length > 2000) stream.paints.shift();
  stream.shownSeq = Math.max(stream.shownSeq, meta.seq);
  ++stream.counts[meta.format];
  if (meta.final) ++stream.counts.finals;
  stream.last = meta;
  showStreamStats(meta);
}

function showStreamStats(m) {
  state.last = m;
  $('frameMs').textContent = `${m.ms.toFixed(1)} ms + ${m.encodeMs.toFixed(1)} ms ${m.format.toUpperCase()}` +
    (m.compact ? ' (compact)' : '');
  const kinds = { moving: 'moving', direct: 'direct samples', exact: 'exact combine' };
  const info = $('passInfo');
  info.textContent = `pass ${m.pass + 1}, ${kinds[m.kind] || m.kind}` +
    (m.scale > 1 ? ` at 1/${m.scale} resolution` : '') + (m.final ? ', final' : '…');
  info.dataset.final = m.final ? '1' : '0';
  info.dataset.kind = m.kind;
  if (m.coverage.length) showCoverage(m.coverage);  // moving frames carry none
  const recent = state.shown.slice(-30).map((s) => s.latency).sort((a, b) => a - b);
  if (recent.length) $('latency').textContent = `light to screen ${recent[recent.length >> 1].toFixed(0)} ms`;
  setStatus(m.final ? 'ready' : 'refining…');
}

async function apiError(res) {
  try { return (await res.json()).error || res.statusText; } catch (e) { return res.statusText; }
}

async function draw(canvas, blob) {
  const bitmap = await createImageBitmap(blob);
  canvas.getContext('2d').drawImage(bitmap, 0, 0);
}

async function fetchFrame(lights, signal, canvas, extra) {
  const res = await fetch('api/frame', { method: 'POST', signal,
    headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(requestBody(lights, extra)) });
  if (!res.ok) throw new Error(await apiError(res));
  const h = (k) => res.headers.get(k);
  const coverage = (h('X-Relume-Coverage') || '').split(',').filter((s) => s).map(Number);
  const error = h('X-Relume-Error');
  const stats = { ms: Number(h('X-Relume-Frame-Ms')), pass: Number(h('X-Relume-Pass')),
                  final: h('X-Relume-Final') === '1', weightFraction: Number(h('X-Relume-Weight-Fraction')),
                  compact: h('X-Relume-Compact') === '1', coverage, mode: h('X-Relume-Mode') || 'view',
                  trees: Number(h('X-Relume-Trees')), error: error && error !== 'unknown' ? Number(error) : null,
                  converging: h('X-Relume-Converging') === '1' };
  await draw(canvas, await res.blob());
  showStats(stats);
}

// POST /api/passes: records of u32 length + JSON, u32 length + PNG, one per pass.
async function streamPasses(lights, signal, canvas, onFirstPass) {
  const res = await fetch('api/passes', { method: 'POST', signal,
    headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(requestBody(lights)) });
  if (!res.ok) throw new Error(await apiError(res));
  const reader = res.body.getReader();
  let buffer = new Uint8Array(0);
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    const joined = new Uint8Array(buffer.length + value.length);
    joined.set(buffer); joined.set(value, buffer.length);
    buffer = joined;
    for (;;) {
      const view = new DataView(buffer.buffer, buffer.byteOffset, buffer.byteLength);
      if (buffer.length < 4) break;
      const metaLength = view.getUint32(0, true);
      if (buffer.length < 8 + metaLength) break;
      const pngLength = view.getUint32(4 + metaLength, true);
      const end = 8 + metaLength + pngLength;
      if (buffer.length < end) break;
      const meta = JSON.parse(new TextDecoder().decode(buffer.subarray(4, 4 + metaLength)));
      const png = new Blob([buffer.slice(8 + metaLength, end)], { type: 'image/png' });
      buffer = buffer.slice(end);
      showStats(meta);
      await draw(canvas, png);
      if (onFirstPass) { onFirstPass(); onFirstPass = null; }
    }
  }
}

function showCoverage(coverage) {
  $('coverage').textContent = 'coverage ' + coverage.map((c) => (100 * c).toFixed(1) + ' %').join(', ');
  const poor = coverage.map((c, i) => [c, i]).filter(([c]) => c < 0.99);
  const warning = $('coverageWarning');
  warning.hidden = poor.length === 0;
  warning.textContent = poor.map(([c, i]) =>
    `light ${i + 1}: only ${(100 * c).toFixed(1)} % covered, part of its light is missing`).join('; ');
}

function showStats(s) {
  state.last = s;
  $('frameMs').textContent = `${s.ms.toFixed(1)} ms${s.compact ? ' (compact)' : ''}`;
  $('passInfo').textContent = s.final ? `pass ${s.pass + 1}, exact`
    : `pass ${s.pass + 1}, ${(100 * s.weightFraction).toFixed(1)} % of the weight read`;
  showCoverage(s.coverage);
  // The live modes: the frame's trees and estimated error; a still light's
  // frame is asked for again while the server shoots trees at it.
  if (s.mode && s.mode !== 'view' && s.final) {
    const error = s.error === null || s.error === undefined ? 'unknown'
      : `${(100 * s.error).toFixed(s.error < 0.1 ? 2 : 1)} %`;
    const converged = s.error !== null && s.error !== undefined && s.error < 0.005;
    setStatus(`ready · ${modeLabels[s.mode] || s.mode}: ${s.trees} trees, estimated error ${error}` +
              (s.converging && !converged ? ' · converging…' : ''));
    if (s.converging && !converged && !refineTimer && !dirty) refineTimer = setTimeout(refine, 150);
  } else {
    setStatus('ready');
  }
  // A poorly covered light starts growth on the server: follow it.
  if (state.info.grow && state.info.grow.enabled && s.coverage.some((c) => c < state.info.grow.coverage) && !growPoll)
    growPoll = setTimeout(pollGrowth, 300);
}

// ---- online growth (--grow): the server adds trees where lights are poorly
// covered; the page polls /api/info while it works and re-renders when it grew.
let growPoll = null;
function showGrowth(grow) {
  if (!grow || !grow.enabled) return;
  $('growRow').hidden = false;
  const waiting = grow.queue.length;
  $('growInfo').textContent = (grow.running ? `growing: shooting ${grow.treesPerKey} trees at ` +
      grow.queue[0].map((c) => c.toFixed(2)).join(', ') + (waiting > 1 ? ` (${waiting - 1} more waiting)` : '')
    : `cache: ${state.info.trees} trees in ${grow.layers} layer${grow.layers > 1 ? 's' : ''}` +
      (grow.grown ? `, grown ${grow.grown}× (last ${grow.lastSeconds.toFixed(1)} s)` : '')) +
    (grow.lastError ? ` — last growth failed: ${grow.lastError}` : '');
  if ((grow.running || waiting) && !growPoll) growPoll = setTimeout(pollGrowth, 500);
}
async function pollGrowth() {
  growPoll = null;
  try {
    const res = await fetch('api/info');
    if (!res.ok) return;
    const info = await res.json();
    const grew = info.trees !== state.info.trees;
    state.info.keys = info.keys; state.info.trees = info.trees;
    state.info.grow = info.grow; state.info.playsCompact = info.playsCompact;
    showGrowth(info.grow);
    if (grew) { drawOverlay(); drawPlan(); requestFrame(); }
  } catch (e) { /* the next frame shows the error */ }
}

function setStatus(text, error) {
  const el = $('status');
  el.textContent = text;
  el.classList.toggle('error', !!error);
}
function showError(message) { setStatus(message, true); }

// ---- overlay: keys, lights, spot directions
// The overlay is drawn at display resolution (handles stay a few screen
// pixels wide on an enlarged small image): `s` maps image pixels to it.
function drawOverlay() {
  const canvas = $('overlay'), ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!state.info) return;
  const s = canvas.width / state.info.width;
  const at = (p) => ({ x: p.x * s, y: p.y * s, depth: p.depth });
  if ($('showKeys').checked) {
    ctx.fillStyle = 'rgba(120, 200, 255, 0.8)';
    for (const k of state.info.keys) {
      const p = at(project(k));
      if (p.depth > 0) ctx.fillRect(p.x - 1.5, p.y - 1.5, 3, 3);
    }
  }
  const compare = $('compare').value;
  if (compare === 'split') {
    const x = Number($('split').value) * canvas.width;
    ctx.strokeStyle = '#fff'; ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, canvas.height); ctx.stroke();
    ctx.fillStyle = '#fff'; ctx.font = '12px sans-serif';
    ctx.fillText('A', 6, 16); ctx.fillText('B', canvas.width - 14, 16);
  }
  if (compare !== 'off') return;
  state.lights.forEach((l, i) => {
    const p = at(project(l.pos));
    if (!(p.depth > 0)) return;
    if (l.spot) {
      const q = at(project(add(l.pos, scale(norm(l.spot.dir), 0.25 * sceneSize()))));
      if (q.depth > 0) {
        ctx.strokeStyle = '#fc4'; ctx.beginPath(); ctx.moveTo(p.x, p.y); ctx.lineTo(q.x, q.y); ctx.stroke();
      }
    }
    ctx.beginPath(); ctx.arc(p.x, p.y, 7, 0, 2 * Math.PI);
    ctx.fillStyle = linearToHex(l.color); ctx.fill();
    ctx.lineWidth = i === state.selected ? 3 : 1.5;
    ctx.strokeStyle = i === state.selected ? '#fc4' : '#000'; ctx.stroke();
    ctx.lineWidth = 1;
    ctx.fillStyle = '#fff'; ctx.font = '11px sans-serif'; ctx.fillText(String(i + 1), p.x + 9, p.y - 6);
  });
}

function sceneSize() {
  const b = state.info.sceneBounds;
  return Math.hypot(...sub(b.max, b.min));
}

// ---- plan view: x to the right, z down, over the scene's bounds
function planFrame() {
  const b = state.info.sceneBounds, c = $('plan');
  const margin = 0.05 * Math.max(b.max[0] - b.min[0], b.max[2] - b.min[2]);
  const x0 = b.min[0] - margin, z0 = b.min[2] - margin;
  const span = Math.max(b.max[0] - b.min[0], b.max[2] - b.min[2]) + 2 * margin;
  return { toPlan: (p) => [(p[0] - x0) / span * c.width, (p[2] - z0) / span * c.height],
           fromPlan: (u, v) => [x0 + u / c.width * span, z0 + v / c.height * span] };
}

function drawPlan() {
  const c = $('plan'), ctx = c.getContext('2d');
  ctx.clearRect(0, 0, c.width, c.height);
  if (!state.info) return;
  const f = planFrame(), b = state.info.sceneBounds;
  const [ax, az] = f.toPlan(b.min), [bx, bz] = f.toPlan(b.max);
  ctx.strokeStyle = '#666'; ctx.strokeRect(ax, az, bx - ax, bz - az);
  const eye = f.toPlan(camera().eye);
  ctx.fillStyle = '#aaa'; ctx.fillRect(eye[0] - 3, eye[1] - 3, 6, 6);
  if (state.camera) {  // where a surface cache's camera looks
      const ahead = f.toPlan(add(camera().eye, scale(forwardOf(camera()), 0.08 * sceneSize())));
      ctx.strokeStyle = '#aaa';
      ctx.beginPath();
      ctx.moveTo(eye[0], eye[1]);
      ctx.lineTo(ahead[0], ahead[1]);
      ctx.stroke();
  }
  ctx.fillStyle = 'rgba(120, 200, 255, 0.8)';
  for (const k of state.info.keys) { const p = f.toPlan(k); ctx.fillRect(p[0] - 1.5, p[1] - 1.5, 3, 3); }
  state.lights.forEach((l, i) => {
    const p = f.toPlan(l.pos);
    ctx.beginPath(); ctx.arc(p[0], p[1], 6, 0, 2 * Math.PI);
    ctx.fillStyle = linearToHex(l.color); ctx.fill();
    ctx.strokeStyle = i === state.selected ? '#fc4' : '#000'; ctx.lineWidth = i === state.selected ? 3 : 1;
    ctx.stroke(); ctx.lineWidth = 1;
  });
}

// ---- the lights panel
function numberInput(value, step, onInput) {
  const input = document.createElement('input');
  input.type = 'number'; input.step = step; input.value = Number(value.toPrecision(6));
  input.addEventListener('input', () => { const v = Number(input.value); if (Number.isFinite(v)) onInput(v); });
  return input;
}

function row(...children) {
  const d = document.createElement('div'); d.className = 'row';
  for (const c of children) d.append(c);
  return d;
}

function renderLightsPanel() {
  const box = $('lights');
  box.textContent = '';
  state.lights.forEach((l, i) => {
    const div = document.createElement('div');
    div.className = 'light' + (i === state.selected ? ' selected' : '');
    div.addEventListener('mousedown', () => { if (state.selected !== i) { state.selected = i; refresh(false); } });
    const title = document.createElement('strong'); title.textContent = `Light ${i + 1}`;
    const remove = document.createElement('button'); remove.type = 'button'; remove.textContent = 'Remove';
    remove.disabled = state.lights.length === 1;
    remove.addEventListener('click', (e) => {
      e.stopPropagation();
      state.lights.splice(i, 1);
      state.selected = Math.min(state.selected, state.lights.length - 1);
      refresh(true);
    });
    const xyz = row('pos', ...[0, 1, 2].map((c) => numberInput(l.pos[c], 0.01, (v) => { l.pos[c] = v; changed(); })));
    xyz.classList.add('xyz');
    const colour = document.createElement('input'); colour.type = 'color'; colour.value = linearToHex(l.color);
    colour.addEventListener('input', () => { l.color = hexToLinear(colour.value); changed(); });
    const intensity = numberInput(l.intensity, 0.1, (v) => { if (v >= 0) { l.intensity = v; changed(); } });
    const spot = document.createElement('input'); spot.type = 'checkbox'; spot.checked = !!l.spot;
    spot.addEventListener('change', () => {
      l.spot = spot.checked ? { dir: [0, -1, 0], inner: 20, outer: 35 } : null;
      refresh(true);
    });
    const spotLabel = document.createElement('label'); spotLabel.append(spot, ' spot');
    div.append(row(title, remove), xyz, row('colour', colour, 'W/sr', intensity), spotLabel);
    if (l.spot) {
      const dir = row('axis', ...[0, 1, 2].map((c) => numberInput(l.spot.dir[c], 0.05, (v) => { l.spot.dir[c] = v; changed(); })));
      dir.classList.add('xyz');
      const inner = numberInput(l.spot.inner, 1, (v) => { l.spot.inner = v; changed(); });
      const outer = numberInput(l.spot.outer, 1, (v) => { l.spot.outer = v; changed(); });
      div.append(dir, row('cone°', inner, outer));
    }
    box.append(div);
  });
}

// A light edited in place (inputs keep focus): redraw overlays, render.
function changed() { drawOverlay(); drawPlan(); requestFrame(); }
// Lights added, removed, selected or moved by a handle: rebuild the panel too.
function refresh(render) {
  renderLightsPanel(); drawOverlay(); drawPlan();
  if (render) requestFrame();
}

// ---- dragging in the image and in the plan view
function canvasPoint(canvas, event) {
  const r = canvas.getBoundingClientRect();
  return [(event.clientX - r.left) * canvas.width / r.width, (event.clientY - r.top) * canvas.height / r.height];
}
// The mouse in image pixels (the cache's resolution).
function imagePoint(event) {
  const r = $('overlay').getBoundingClientRect();
  return [(event.clientX - r.left) * state.info.width / r.width,
          (event.clientY - r.top) * state.info.height / r.height];
}

// The light whose handle is within 10 screen pixels of image point (x, y).
function lightUnder(x, y) {
  const r = $('overlay').getBoundingClientRect(), s = r.width / state.info.width;
  for (let i = state.lights.length - 1; i >= 0; --i) {
    const p = project(state.lights[i].pos);
    if (p.depth > 0 && Math.hypot(p.x - x, p.y - y) * s <= 10) return i;
  }
  return -1;
}

let drag = null;
let planDragging = false;
function dragging() { return drag !== null || planDragging || walk.keys.size > 0; }
function setupImageEvents() {
  const overlay = $('overlay');
  overlay.addEventListener('mousedown', async (e) => {
    const [x, y] = imagePoint(e);
    if ($('compare').value === 'split') { drag = { split: true }; return; }
    if ($('compare').value === 'flip') { state.flipB = !state.flipB; showCompare(); return; }
    const i = lightUnder(x, y);
    if (i >= 0) {
      state.selected = i;
      drag = { light: i, depth: project(state.lights[i].pos).depth };
      refresh(false);
      return;
    }
    if ($('placeMode').checked) {
        await place(x, y);
        return;
    }
    // A surface cache: drag to orbit, shift-drag or the right button to pan.
    if (state.camera) {
        e.preventDefault();
        drag = {camera: e.shiftKey || e.button === 2 ? 'pan' : 'orbit', x: e.clientX, y: e.clientY};
    }
  });
  overlay.addEventListener('contextmenu', (e) => {
      if (state.camera) e.preventDefault();
  });
  window.addEventListener('mousemove', (e) => {
    if (!drag) return;
    const [x, y] = imagePoint(e);
    if (drag.split) { $('split').value = Math.min(1, Math.max(0, x / state.info.width)); showCompare(); return; }
    if (drag.camera) {
        const r = $('overlay').getBoundingClientRect();
        const dx = (e.clientX - drag.x) * state.info.width / r.width;
        const dy = (e.clientY - drag.y) * state.info.height / r.height;
        drag.x = e.clientX;
        drag.y = e.clientY;
        if (drag.camera === 'orbit')
            orbitCamera(dx, dy);
        else
            panCamera(dx, dy);
        cameraMoved();
        return;
    }
    state.lights[drag.light].pos = unproject(x, y, drag.depth);
    refresh(true);
  });
  window.addEventListener('mouseup', () => {
      const wasCamera = drag && drag.camera;
      drag = null;
      if (wasCamera) cameraStopped();
  });
  overlay.addEventListener('wheel', (e) => {
    const [x, y] = imagePoint(e);
    const i = lightUnder(x, y);
    if (i < 0 && state.camera) {  // dolly toward the orbit's centre
        e.preventDefault();
        dollyCamera(Math.sign(e.deltaY));
        cameraMoved();
        clearTimeout(walk.wheelTimer);
        walk.wheelTimer = setTimeout(cameraStopped, 150);
        return;
    }
    if (i < 0) return;
    e.preventDefault();
    const p = project(state.lights[i].pos);
    state.lights[i].pos = unproject(p.x, p.y, p.depth * Math.pow(1.05, Math.sign(e.deltaY)));
    refresh(true);
  }, { passive: false });

  const plan = $('plan');
  let planDrag = -1;
  plan.addEventListener('mousedown', (e) => {
    const [u, v] = canvasPoint(plan, e), f = planFrame();
    planDrag = -1;
    state.lights.forEach((l, i) => { const p = f.toPlan(l.pos); if (Math.hypot(p[0] - u, p[1] - v) <= 9) planDrag = i; });
    if (planDrag >= 0) { state.selected = planDrag; planDragging = true; refresh(false); }
  });
  window.addEventListener('mousemove', (e) => {
    if (planDrag < 0) return;
    const [u, v] = canvasPoint(plan, e), [x, z] = planFrame().fromPlan(u, v);
    const l = state.lights[planDrag];
    l.pos = [x, l.pos[1], z];
    refresh(true);
  });
  window.addEventListener('mouseup', () => { planDrag = -1; planDragging = false; });
}

// ---- the camera of a surface cache: orbit, pan, dolly and walk (WASD).
// The camera keeps the world's +Y up; its orbit centre lies `orbitDistance`
// ahead of the eye (the surface seen at the image's centre, picked when the
// camera stops). The lights stay where they are in the scene.
const walk = {
    keys: new Set(),
    last: 0,
    wheelTimer: null,
    frame: 0
};
function forwardOf(c) { return scale(column(c.worldFromCamera, 2), -1); }
function cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}
// A camera at `eye` looking along `forward`, +Y up (a vertical forward keeps the last right axis).
function lookAlong(eye, forward, yfovDeg) {
    const f = norm(forward);
    let right = cross(f, [0, 1, 0]);
    if (Math.hypot(...right) < 1e-6) right = column(camera().worldFromCamera, 0);
    right = norm(right);
    const up = cross(right, f);
    return {eye, yfovDeg, worldFromCamera: [...right, ...up, ...scale(f, -1)]};
}
function cameraSpec() {
    const c = camera(), f = forwardOf(c), up = column(c.worldFromCamera, 1);
    const v = (a) => a.map((x) => Number(x.toPrecision(7))).join(',');
    return `eye=${v(c.eye)} target=${v(add(c.eye, f))} up=${v(up)} fov=${
        Number(c.yfovDeg.toPrecision(7))}`;
}
// Pixel motion → turns: a drag across the image's height turns the camera by 180°.
function orbitCamera(dx, dy) {
    const c = camera(), h = state.info.height;
    const centre = add(c.eye, scale(forwardOf(c), state.orbitDistance));
    const yaw = -Math.PI * dx / h, pitch = -Math.PI * dy / h;
    let f = forwardOf(c);
    // Yaw about +Y, then pitch about the camera's right axis, kept off the poles.
    const cy = Math.cos(yaw), sy = Math.sin(yaw);
    f = [cy * f[0] + sy * f[2], f[1], -sy * f[0] + cy * f[2]];
    const elevation = Math.asin(Math.max(-1, Math.min(1, f[1])));
    const target = Math.max(-1.5, Math.min(1.5, elevation + pitch));
    const horizontal = norm([f[0], 0, f[2]]);
    f = add(scale(horizontal, Math.cos(target)), [0, Math.sin(target), 0]);
    state.camera = lookAlong(sub(centre, scale(f, state.orbitDistance)), f, c.yfovDeg);
}
// The point under the mouse moves with it (at the orbit centre's depth).
function panCamera(dx, dy) {
    const c = camera(), m = c.worldFromCamera;
    const perPixel =
        2 * state.orbitDistance * Math.tan(0.5 * c.yfovDeg * Math.PI / 180) / state.info.height;
    const move = add(scale(column(m, 0), -dx * perPixel), scale(column(m, 1), dy * perPixel));
    state.camera = Object.assign({}, c, {eye: add(c.eye, move)});
}
function dollyCamera(direction) {
    const c = camera(), step = 0.15 * state.orbitDistance * -direction;
    state.orbitDistance = Math.max(1e-3 * sceneSize(), state.orbitDistance - step);
    state.camera = Object.assign({}, c, {eye: add(c.eye, scale(forwardOf(c), step))});
}
// WASD walks in the horizontal plane (Q down, E up), a quarter of the scene a second, Shift ×4.
const walkKeys = {
    KeyW: [0, 0, 1],
    KeyS: [0, 0, -1],
    KeyA: [-1, 0, 0],
    KeyD: [1, 0, 0],
    KeyQ: [0, -1, 0],
    KeyE: [0, 1, 0]
};
function walkStep(now) {
    walk.frame = 0;
    if (!walk.keys.size || !state.camera) return;
    const seconds = Math.min(0.1, (now - walk.last) / 1000);
    walk.last = now;
    const c = camera(), f = forwardOf(c);
    const ahead = norm([f[0], 0, f[2]]), right = norm(cross(ahead, [0, 1, 0]));
    let move = [0, 0, 0];
    for (const k of walk.keys) {
        const [r, u, a] = walkKeys[k];
        move = add(move, add(add(scale(right, r), [0, u, 0]), scale(ahead, a)));
    }
    const speed = 0.25 * sceneSize() * (walk.fast ? 4 : 1);
    state.camera = Object.assign({}, c, {eye: add(c.eye, scale(move, speed * seconds))});
    cameraMoved();
    walk.frame = requestAnimationFrame(walkStep);
}
function setupCameraEvents() {
    const typing = (e) => e.target && ['INPUT', 'SELECT', 'TEXTAREA'].includes(e.target.tagName);
    window.addEventListener('keydown', (e) => {
        if (!state.camera || typing(e) || !(e.code in walkKeys) || e.ctrlKey || e.metaKey ||
            e.altKey)
            return;
        e.preventDefault();
        walk.fast = e.shiftKey;
        if (!walk.keys.size) {
            walk.last = performance.now();
            walk.keys.add(e.code);
            walk.frame = requestAnimationFrame(walkStep);
        }
        walk.keys.add(e.code);
    });
    window.addEventListener('keyup', (e) => {
        if (!walk.keys.delete(e.code)) return;
        if (!walk.keys.size) {
            cancelAnimationFrame(walk.frame);
            walk.frame = 0;
            cameraStopped();
        }
    });
    window.addEventListener('blur', () => {
        if (walk.keys.size) {
            walk.keys.clear();
            cameraStopped();
        }
    });
    $('resetCamera').addEventListener('click', () => {
        state.camera = JSON.parse(JSON.stringify(state.info.camera));
        cameraStopped();
    });
}
function cameraMoved() {
    $('cameraSpec').value = cameraSpec();
    drawOverlay();
    drawPlan();
    requestFrame();
}
// The camera came to rest: its still frame, and the orbit centre on the surface it looks at.
async function cameraStopped() {
    cameraMoved();
    const res = await fetch('api/pick', {
        method: 'POST',
        headers: {'Content-Type': 'application/json'},
        body: JSON.stringify(
            {x: 0.5 * state.info.width, y: 0.5 * state.info.height, camera: cameraSpec()})
    });
    if (!res.ok) return;
    const hit = await res.json();
    if (hit.hit && hit.distance > 0) state.orbitDistance = hit.distance;
}

async function place(x, y) {
    const body = {x, y};
    if (state.camera) body.camera = cameraSpec();
    const res = await fetch('api/pick', {
        method: 'POST',
        headers: {'Content-Type': 'application/json'},
        body: JSON.stringify(body)
    });
    if (!res.ok) {
        showError(await apiError(res));
        return; }
  const hit = await res.json();
  if (!hit.hit) { setStatus('no surface there'); return; }
  const offset = Number($('placeOffset').value) || 0.2;
  state.lights[state.selected].pos = add(hit.pos, scale(hit.normal, offset));
  refresh(true);
}

// ---- alternatives: saved sets, A/B, export, recording
function storageKey() { return 'relume-view:' + state.info.cache; }
function loadSets() {
  try { state.sets = JSON.parse(localStorage.getItem(storageKey()) || '{}'); } catch (e) { state.sets = {}; }
}
function storeSets() { localStorage.setItem(storageKey(), JSON.stringify(state.sets)); }

function renderSets() {
  const ul = $('sets');
  ul.textContent = '';
  for (const name of Object.keys(state.sets)) {
    const li = document.createElement('li');
    if (state.compareA === name) li.classList.add('a');
    if (state.compareB === name) li.classList.add('b');
    const label = document.createElement('span'); label.textContent = name;
    const button = (text, f) => { const b = document.createElement('button'); b.type = 'button'; b.textContent = text; b.addEventListener('click', f); return b; };
    li.append(label,
      button('Load', () => { state.lights = cloneLights(state.sets[name].map(lightFromJson)); state.selected = 0; $('setName').value = name; refresh(true); }),
      button('A', () => { state.compareA = state.compareA === name ? '' : name; renderSets(); requestFrame(); }),
      button('B', () => { state.compareB = state.compareB === name ? '' : name; renderSets(); requestFrame(); }),
      button('×', () => { delete state.sets[name]; if (state.compareA === name) state.compareA = ''; if (state.compareB === name) state.compareB = ''; storeSets(); renderSets(); }));
    ul.append(li);
  }
}

function showCompare() {
  const mode = $('compare').value, b = $('imageB');
  $('split').hidden = mode !== 'split';
  b.hidden = mode === 'off' || (mode === 'flip' && !state.flipB);
  b.style.clipPath = mode === 'split' ? `inset(0 0 0 ${100 * Number($('split').value)}%)` : 'none';
  drawOverlay();
}

function download(name, text) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(new Blob([text], { type: 'application/json' }));
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

function safeName() {
  return ($('setName').value || 'set').replace(/[^A-Za-z0-9_.-]+/g, '_').replace(/^[.]+/, '').slice(0, 60) || 'set';
}

function recordFrame() {
  const f = frameJson(state.lights), last = state.recording[state.recording.length - 1];
  if (state.camera) f.camera = cameraSpec();  // relume-player plays the walk too
  if (!last || JSON.stringify(last) !== JSON.stringify(f)) state.recording.push(f);
  $('recordInfo').textContent = `${state.recording.length} frames`;
}

function setupPanelEvents() {
  $('exposure').addEventListener('input', () => {
    state.exposure = Number($('exposure').value);
    $('exposureValue').textContent = state.exposure.toFixed(1);
    requestFrame();
  });
  $('layer').addEventListener('change', () => { state.layer = $('layer').value; requestFrame(); });
  $('mode').addEventListener('change', () => { state.mode = $('mode').value; requestFrame(); });
  $('showKeys').addEventListener('change', drawOverlay);
  $('progressive').addEventListener('change', requestFrame);
  $('addLight').addEventListener('click', () => {
    if (state.lights.length >= state.info.limits.lights) { showError(`at most ${state.info.limits.lights} lights`); return; }
    const b = state.info.keyBounds;
    state.lights.push({ pos: scale(add(b.min, b.max), 0.5), color: [1, 1, 1],
                        intensity: state.lights[0] ? state.lights[0].intensity : 1, spot: null });
    state.selected = state.lights.length - 1;
    refresh(true);
  });
  $('saveSet').addEventListener('click', () => {
    const name = $('setName').value.trim() || 'set';
    state.sets[name] = state.lights.map(lightJson);
    storeSets(); renderSets();
  });
  $('compare').addEventListener('change', () => { showCompare(); requestFrame(); });
  $('split').addEventListener('input', showCompare);
  $('exportExr').addEventListener('click', async () => {
    if (!state.info.export) { showError('export is off: start relume-view with --export-dir DIR'); return; }
    const res = await fetch('api/export', { method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify(requestBody(state.lights, { name: safeName() })) });
    if (!res.ok) { showError(await apiError(res)); return; }
    $('exportInfo').textContent = 'wrote ' + (await res.json()).file + ' in the export directory';
  });
  // A surface cache: the lit atlas as a lightmap EXR, and the lit scene as binary glTF.
  for (const [id, what] of [['exportLightmaps', 'lightmaps'], ['exportGlb', 'glb']])
      $(id).addEventListener('click', async () => {
          if (!state.info.export) {
              showError('export is off: start relume-view with --export-dir DIR');
              return;
          }
          setStatus('exporting…');
          const res = await fetch('api/export', {
              method: 'POST',
              headers: {'Content-Type': 'application/json'},
              body: JSON.stringify(requestBody(state.lights, {what}))
          });
          if (!res.ok) {
              showError(await apiError(res));
              return;
          }
          $('exportInfo').textContent =
              'wrote ' + (await res.json()).file + ' in the export directory';
          setStatus('ready');
      });
  $('exportJson').addEventListener('click', () => {
    download(safeName() + '.json', JSON.stringify({ frames: [frameJson(state.lights)] }, null, 1));
  });
  $('growHere').addEventListener('click', async () => {
    const res = await fetch('api/grow', { method: 'POST', headers: { 'Content-Type': 'application/json' },
                                          body: JSON.stringify({ lights: state.lights.map(lightJson) }) });
    if (!res.ok) { showError(await apiError(res)); return; }
    showGrowth((await res.json()).grow);
  });
  $('record').addEventListener('click', () => {
    const button = $('record');
    if (!state.recording) {
      state.recording = [];
      recordFrame();
      button.textContent = 'Stop and save'; button.classList.add('on');
    } else {
      const frames = state.recording;
      state.recording = null;
      button.textContent = 'Record trajectory'; button.classList.remove('on');
      download(safeName() + '-trajectory.json', JSON.stringify({ frames }, null, 1));
      $('recordInfo').textContent = `saved ${frames.length} frames`;
    }
  });
}

async function start() {
  try {
    const res = await fetch('api/info');
    if (!res.ok) throw new Error(await apiError(res));
    state.info = await res.json();
  } catch (e) { showError('cannot reach the server: ' + e.message); return; }
  const info = state.info;
  $('cacheName').textContent = `${info.cache} — ${info.width}×${info.height}` +
      (info.surface ?
           ` from any camera (atlas ${info.surface.atlasWidth}×${info.surface.atlasHeight})` :
           '') +
      `, ${info.keys.length} keys, ${info.trees} trees${info.playsCompact ? ', compact' : ''}`;
  if (info.surface) {
      state.camera = JSON.parse(JSON.stringify(info.camera));
      state.orbitDistance = Math.max(
          1e-3,
          Math.hypot(...sub(
              scale(add(info.sceneBounds.min, info.sceneBounds.max), 0.5), info.camera.eye)));
      for (const id of ['cameraBox', 'exportLightmaps', 'exportGlb', 'cameraHint'])
          $(id).hidden = false;
      $('cameraSpec').value = cameraSpec();
      setupCameraEvents();
  }
  // Small caches are shown enlarged (whole pixels), large ones fit the window.
  const zoom = Math.max(1, Math.floor(640 / Math.max(info.width, info.height)));
  for (const id of ['image', 'imageB', 'overlay']) {
    $(id).width = info.width * (id === 'overlay' ? zoom : 1);
    $(id).height = info.height * (id === 'overlay' ? zoom : 1);
    $(id).style.width = `${info.width * zoom}px`;
  }
  state.lights = [info.keyLight ? lightFromJson(info.keyLight) : { pos: scale(add(info.keyBounds.min, info.keyBounds.max), 0.5), color: [1, 1, 1], intensity: 1, spot: null }];
  loadSets();
  // The live modes need relume-view --grow; with it, grow is the server's default.
  const growing = info.grow && info.grow.enabled;
  for (const option of Array.from($('mode').options))
    if (option.value !== 'view' && !growing) option.remove();
  state.mode = growing ? 'grow' : 'view';
  $('mode').value = state.mode;
  showGrowth(info.grow);
  setupImageEvents();
  setupPanelEvents();
  renderSets();
  refresh(true);
  openStream();
}

start();
