// dyad view: the page's viewer. Embedded verbatim into every page by crates/view (no build
// step, no libraries). Data flow: the JSON header (#dyad-meta) and base64 blobs
// (#dyad-blob-N) -> gzip streams through DecompressionStream -> joint positions per frame
// (varints of second differences of 1 mm integers, see crates/view/src/encode.rs) and flag
// bytes (bit 0 speaking, bits 1/2 left/right foot contact); IMA ADPCM speech -> 16-bit WAV
// blobs -> one <audio> element per distinct track. A clock (performance.now() times the
// speed) drives the frame; the audio elements follow it and are re-seeked when they drift.
// Drawing: canvas 2D with our own perspective projection, one viewport per pair.
"use strict";
(function () {
  const meta = JSON.parse(document.getElementById("dyad-meta").textContent);
  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d");
  const ui = {
    play: document.getElementById("play"), time: document.getElementById("time"),
    scrub: document.getElementById("scrub"), speed: document.getElementById("speed"),
    who: document.getElementById("who"), status: document.getElementById("status"),
  };
  const fps = meta.fps, frames = meta.frames;
  const BONE_R = 0.035, FINGER_R = 0.009, HEAD_R = 0.1, NEAR = 0.05, FOV = 45 * Math.PI / 180;

  // ---- decoding (in Web Workers when the browser allows, else on this thread) -----------
  // decoderMain is self-contained: its source text also becomes each worker's script.
  function decoderMain() {
    const B64 = new Uint8Array(128);
    "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/".split("")
      .forEach((c, i) => { B64[c.charCodeAt(0)] = i; });
    function unbase64(s) {
      const pad = s.endsWith("==") ? 2 : s.endsWith("=") ? 1 : 0;
      const out = new Uint8Array(s.length / 4 * 3 - pad);
      const full = (s.length / 4 | 0) - (pad ? 1 : 0);
      let o = 0, i = 0;
      for (let q = 0; q < full; q++, i += 4) {
        const n = (B64[s.charCodeAt(i)] << 18) | (B64[s.charCodeAt(i + 1)] << 12) |
          (B64[s.charCodeAt(i + 2)] << 6) | B64[s.charCodeAt(i + 3)];
        out[o++] = n >> 16; out[o++] = (n >> 8) & 255; out[o++] = n & 255;
      }
      if (pad) {
        const n = (B64[s.charCodeAt(i)] << 18) | (B64[s.charCodeAt(i + 1)] << 12) | (B64[s.charCodeAt(i + 2)] << 6);
        out[o++] = n >> 16;
        if (pad === 1) out[o++] = (n >> 8) & 255;
      }
      return out;
    }
    async function gunzip(bytes) {
      const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
      return new Uint8Array(await new Response(stream).arrayBuffer());
    }
    // Positions, frame-major: out[(f * joints + j) * 3 + axis], metres (encode.rs: varints of
    // second time differences of integers, one stream per joint and axis).
    function decodePositions(raw, frames, joints, unit) {
      const out = new Float32Array(frames * joints * 3);
      let at = 0;
      for (let s = 0; s < joints * 3; s++) {
        const j = (s / 3) | 0, axis = s % 3;
        let q = 0, d = 0;
        for (let f = 0; f < frames; f++) {
          let v = raw[at++];
          if (v & 128) {
            let mul = 128, b;
            v &= 127;
            do { b = raw[at++]; v += (b & 127) * mul; mul *= 128; } while (b & 128);
          }
          d += (v % 2) ? -(v + 1) / 2 : v / 2;
          q += d;
          out[(f * joints + j) * 3 + axis] = q * unit;
        }
      }
      return out;
    }
    const STEPS = [7, 8, 9, 10, 11, 12, 13, 14, 16, 17, 19, 21, 23, 25, 28, 31, 34, 37, 41, 45,
      50, 55, 60, 66, 73, 80, 88, 97, 107, 118, 130, 143, 157, 173, 190, 209, 230, 253, 279, 307,
      337, 371, 408, 449, 494, 544, 598, 658, 724, 796, 876, 963, 1060, 1166, 1282, 1411, 1552,
      1707, 1878, 2066, 2272, 2499, 2749, 3024, 3327, 3660, 4026, 4428, 4871, 5358, 5894, 6484,
      7132, 7845, 8630, 9493, 10442, 11487, 12635, 13899, 15289, 16818, 18500, 20350, 22385,
      24623, 27086, 29794, 32767];
    const ADJ = [-1, -1, -1, -1, 2, 4, 6, 8];
    // Per (step index, nibble): the signed difference added and the next step index.
    const DIFF = new Int32Array(89 * 16), NEXT = new Int32Array(89 * 16);
    for (let i = 0; i < 89; i++) {
      for (let c = 0; c < 16; c++) {
        const step = STEPS[i];
        const d = (step >> 3) + (c & 4 ? step : 0) + (c & 2 ? step >> 1 : 0) + (c & 1 ? step >> 2 : 0);
        DIFF[i * 16 + c] = c & 8 ? -d : d;
        NEXT[i * 16 + c] = Math.max(0, Math.min(88, i + ADJ[c & 7]));
      }
    }
    // IMA ADPCM -> 16-bit mono WAV file bytes (crates/view/src/adpcm.rs: the same arithmetic).
    function adpcmToWav(bytes, n, rate) {
      const buf = new ArrayBuffer(44 + 2 * n), wav = new DataView(buf);
      const str = (o, t) => { for (let i = 0; i < t.length; i++) wav.setUint8(o + i, t.charCodeAt(i)); };
      str(0, "RIFF"); wav.setUint32(4, 36 + 2 * n, true); str(8, "WAVE"); str(12, "fmt ");
      wav.setUint32(16, 16, true); wav.setUint16(20, 1, true); wav.setUint16(22, 1, true);
      wav.setUint32(24, rate, true); wav.setUint32(28, 2 * rate, true);
      wav.setUint16(32, 2, true); wav.setUint16(34, 16, true); str(36, "data");
      wav.setUint32(40, 2 * n, true);
      const pcm = new Int16Array(buf, 44, n);
      let pred = 0, index = 0, k = 0;
      for (let i = 0; i < bytes.length && k < n; i++) {
        const b = bytes[i];
        let e = (index << 4) | (b & 15);
        pred += DIFF[e]; pred = pred < -32768 ? -32768 : pred > 32767 ? 32767 : pred;
        index = NEXT[e]; pcm[k++] = pred;
        if (k === n) break;
        e = (index << 4) | (b >> 4);
        pred += DIFF[e]; pred = pred < -32768 ? -32768 : pred > 32767 ? 32767 : pred;
        index = NEXT[e]; pcm[k++] = pred;
      }
      return buf;
    }
    async function job(m) {
      const bytes = unbase64(m.text);
      if (m.kind === "motion") return decodePositions(await gunzip(bytes), m.frames, m.joints, m.unit).buffer;
      if (m.kind === "flags") return (await gunzip(bytes)).buffer;
      return adpcmToWav(bytes, m.samples, m.rate);
    }
    if (typeof window === "undefined") {
      self.onmessage = async (e) => {
        const out = await job(e.data);
        self.postMessage({ id: e.data.id, out }, [out]);
      };
    }
    return job;
  }
  const localJob = decoderMain();
  const workers = [];
  let jobs = 0;
  const waiting = new Map();
  try {
    const url = URL.createObjectURL(new Blob(["(" + decoderMain.toString() + ")()"], { type: "text/javascript" }));
    const count = Math.max(1, Math.min(4, navigator.hardwareConcurrency || 2));
    for (let i = 0; i < count; i++) {
      const w = new Worker(url);
      w.onmessage = (e) => { waiting.get(e.data.id).ok(e.data.out); waiting.delete(e.data.id); };
      w.onerror = (e) => { for (const v of waiting.values()) v.err(e); };
      workers.push(w);
    }
  } catch (_) { workers.length = 0; /* decode on this thread */ }
  // Decodes blob k as `kind` (motion | flags | audio); resolves to an ArrayBuffer.
  function decodeBlob(k, kind, extra) {
    const m = { kind, text: document.getElementById("dyad-blob-" + k).textContent.trim(), ...extra };
    if (!workers.length) return localJob(m);
    const id = jobs++;
    return new Promise((ok, err) => { waiting.set(id, { ok, err }); workers[id % workers.length].postMessage({ id, ...m }); });
  }

  // ---- scene state ----------------------------------------------------------------------
  const state = {
    t: 0, frame: 0, playing: false, speed: 1, wall0: 0, t0: 0,
    yaw: 0.6, pitch: 0.35, dist: 6, muted: [false, false],
    pairs: [], tracks: [], rendered: [], stats: { render: [], interval: [], last: 0 },
  };
  const hex = (c, a) => a === undefined ? `rgb(${c[0]},${c[1]},${c[2]})` : `rgba(${c[0]},${c[1]},${c[2]},${a})`;

  const timings = {};
  let audioReady = false;
  // Motion first: the page shows its first frame as soon as the motion is decoded
  // (`dyadTest.shown`); the speech follows (`dyadTest.ready`), the play button waits for it.
  async function loadMotion() {
    timings.scriptStart = performance.now();
    const jobsDone = meta.pairs.map((pair) => Promise.all(pair.persons.map((pm) => Promise.all([
      decodeBlob(pm.motion, "motion", { frames, joints: pm.joints.length, unit: meta.step }),
      decodeBlob(pm.flags, "flags", {}),
    ]))));
    const decoded = await Promise.all(jobsDone);
    meta.pairs.forEach((pair, p) => {
      const persons = pair.persons.map((pm, i) => {
        const joints = pm.joints.length, pos = new Float32Array(decoded[p][i][0]);
        const thin = pm.joints.map((n) => /Hand./.test(n) || /Toe_End|HeadTop/.test(n));
        return { meta: pm, joints, pos, flags: new Uint8Array(decoded[p][i][1]), thin,
          head: pm.joints.indexOf("Head"), track: null, path: floorPath(pos, joints) };
      });
      state.pairs.push({ label: pair.label, persons });
    });
    // Far enough to see both persons' whole bodies: their distance at the first frame.
    const ps = state.pairs[0].persons;
    const gap = Math.hypot(ps[0].pos[0] - ps[1].pos[0], ps[0].pos[2] - ps[1].pos[2]);
    state.dist = Math.max(3.5, 1.3 * gap + 3);
    buildChips();
    ui.scrub.max = String(frames - 1);
    ui.status.textContent = meta.pairs.map((p) => p.label).join("  |  ") + "  ·  decoding audio…";
    resize();
    const hash = /frame=(\d+)/.exec(location.hash);
    seek(hash ? Number(hash[1]) : 0);
    timings.shown = performance.now();
    return { shown: timings.shown };
  }
  async function loadAudio() {
    await shown;
    const trackOf = new Map(), pending = [];
    state.pairs.forEach((pair) => pair.persons.forEach((person, i) => {
      const pm = person.meta;
      if (pm.audio === null) return;
      if (!trackOf.has(pm.audio)) {
        const el = document.createElement("audio");
        el.preload = "auto";
        el.dataset.person = String(i);
        const tr = { el, person: i };
        trackOf.set(pm.audio, tr);
        pending.push(decodeBlob(pm.audio, "audio", { samples: pm.audio_samples, rate: meta.sample_rate }).then((wav) => {
          el.src = URL.createObjectURL(new Blob([wav], { type: "audio/wav" }));
          document.body.appendChild(el);
          return new Promise((res) => {
            el.addEventListener("loadedmetadata", res, { once: true });
            el.addEventListener("error", res, { once: true });
          });
        }));
      }
      person.track = trackOf.get(pm.audio);
    }));
    await Promise.all(pending);
    state.tracks = [...trackOf.values()];
    for (const tr of state.tracks) { tr.el.currentTime = state.t; tr.el.muted = state.muted[tr.person]; }
    for (const w of workers) w.terminate();
    ui.status.textContent = meta.pairs.map((p) => p.label).join("  |  ");
    timings.ready = performance.now();
    audioReady = true;
    return { ...timings };
  }
  // Root path on the floor, at most ~1500 points.
  function floorPath(pos, joints) {
    const every = Math.max(1, Math.ceil(frames / 1500)), out = [];
    for (let f = 0; f < frames; f += every) out.push(pos[f * joints * 3], pos[f * joints * 3 + 2]);
    return out;
  }
  function buildChips() {
    meta.pairs.forEach((pair, p) => pair.persons.forEach((pm, i) => {
      const chip = document.createElement("span");
      chip.className = "chip";
      chip.textContent = (meta.pairs.length > 1 ? pair.label + ": " : "") + pm.name;
      chip.title = "click or press " + (i + 1) + " to mute";
      chip.onclick = () => toggleMute(i);
      ui.who.appendChild(chip);
      state.pairs[p].persons[i].chip = chip;
    }));
  }

  // ---- clock, audio ---------------------------------------------------------------------
  function frameAt(t) { return Math.max(0, Math.min(frames - 1, Math.floor(t * fps + 1e-6))); }
  function seek(f) {
    state.frame = Math.max(0, Math.min(frames - 1, f | 0));
    state.t = state.frame / fps;
    state.t0 = state.t; state.wall0 = performance.now();
    for (const tr of state.tracks) tr.el.currentTime = state.t;
    render();
  }
  function play() {
    if (state.playing) return;
    if (!audioReady) { ready.then(() => { audioReady = true; play(); }); return; }
    if (state.frame >= frames - 1) seek(0);
    state.playing = true; state.t0 = state.t; state.wall0 = performance.now();
    for (const tr of state.tracks) {
      tr.el.currentTime = state.t; tr.el.playbackRate = state.speed;
      tr.el.muted = state.muted[tr.person];
      const p = tr.el.play(); if (p) p.catch(() => {});
    }
    ui.play.textContent = "pause";
    requestAnimationFrame(tick);
  }
  function pause() {
    state.playing = false;
    for (const tr of state.tracks) { tr.el.pause(); tr.el.currentTime = state.t; }
    ui.play.textContent = "play";
  }
  function setSpeed(s) {
    state.t0 = state.t; state.wall0 = performance.now(); state.speed = s;
    for (const tr of state.tracks) tr.el.playbackRate = s;
  }
  function toggleMute(i) {
    state.muted[i] = !state.muted[i];
    for (const tr of state.tracks) if (tr.person === i) tr.el.muted = state.muted[i];
    render();
  }
  function tick(now) {
    if (!state.playing) return;
    if (state.stats.last) state.stats.interval.push(now - state.stats.last);
    state.stats.last = now;
    state.t = state.t0 + (performance.now() - state.wall0) / 1000 * state.speed;
    if (state.t >= frames / fps) { state.t = (frames - 1) / fps; state.frame = frames - 1; pause(); render(); return; }
    state.frame = frameAt(state.t);
    // The audio follows the clock: a big drift re-seeks it; a small one (start-up latency of
    // the audio output) moves the clock a little towards the first playing track instead, so
    // motion and speech converge within about a second without audible jumps.
    let master = null;
    for (const tr of state.tracks) {
      if (tr.el.paused) continue;
      const err = tr.el.currentTime - state.t;
      if (Math.abs(err) > 0.3) tr.el.currentTime = state.t;
      else if (!master && tr.el.readyState >= 3 && tr.el.currentTime > 0) master = err;
    }
    if (master !== null) state.t0 += master * 0.05;
    render();
    requestAnimationFrame(tick);
  }

  // ---- camera and projection -------------------------------------------------------------
  let vp = null; // the viewport being drawn: {x, w, h, eye, r, u, f, focal}
  function camera(x, w, h, target) {
    const cp = Math.cos(state.pitch);
    const eye = [target[0] + state.dist * cp * Math.sin(state.yaw), target[1] + state.dist * Math.sin(state.pitch),
      target[2] + state.dist * cp * Math.cos(state.yaw)];
    const f = norm([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
    const r = norm([-f[2], 0, f[0]]); // f x up
    const u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
    return { x, w, h, eye, f, r, u, focal: (h / 2) / Math.tan(FOV / 2) };
  }
  function norm(v) { const n = Math.hypot(v[0], v[1], v[2]) || 1; return [v[0] / n, v[1] / n, v[2] / n]; }
  function toCam(x, y, z) {
    const dx = x - vp.eye[0], dy = y - vp.eye[1], dz = z - vp.eye[2];
    return [dx * vp.r[0] + dy * vp.r[1] + dz * vp.r[2], dx * vp.u[0] + dy * vp.u[1] + dz * vp.u[2],
      dx * vp.f[0] + dy * vp.f[1] + dz * vp.f[2]];
  }
  function toScreen(c) { return [vp.x + vp.w / 2 + c[0] / c[2] * vp.focal, vp.h / 2 - c[1] / c[2] * vp.focal]; }
  // A world segment clipped to the near plane, in screen space (null when behind the camera).
  function segment(a, b) {
    let ca = toCam(a[0], a[1], a[2]), cb = toCam(b[0], b[1], b[2]);
    if (ca[2] < NEAR && cb[2] < NEAR) return null;
    if (ca[2] < NEAR || cb[2] < NEAR) {
      const s = (NEAR - ca[2]) / (cb[2] - ca[2]);
      const c = [ca[0] + s * (cb[0] - ca[0]), ca[1] + s * (cb[1] - ca[1]), NEAR];
      if (ca[2] < NEAR) ca = c; else cb = c;
    }
    return { a: toScreen(ca), b: toScreen(cb), za: ca[2], zb: cb[2] };
  }

  // ---- drawing ---------------------------------------------------------------------------
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(canvas.clientWidth * dpr);
    canvas.height = Math.round(canvas.clientHeight * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    render();
  }
  function render() {
    if (!state.pairs.length) return;
    const t0 = performance.now();
    const W = canvas.clientWidth, H = canvas.clientHeight, n = state.pairs.length;
    ctx.fillStyle = "#15181d";
    ctx.fillRect(0, 0, W, H);
    state.rendered = [];
    state.pairs.forEach((pair, p) => {
      const x = (W / n) * p, w = W / n;
      ctx.save();
      ctx.beginPath(); ctx.rect(x, 0, w, H); ctx.clip();
      const c = centre(pair, state.frame);
      vp = camera(x, w, H, [c[0], 0.9, c[1]]);
      drawFloor(c);
      state.rendered.push(drawPair(pair));
      if (n > 1) {
        ctx.fillStyle = "#9aa1ac"; ctx.font = "14px system-ui, sans-serif";
        ctx.fillText(pair.label, x + 12, 44);
        if (p > 0) { ctx.fillStyle = "#30353e"; ctx.fillRect(x, 0, 1, H); }
      }
      ctx.restore();
    });
    ui.time.textContent = `${state.t.toFixed(2)} s  ·  ${state.frame + 1}/${frames}`;
    if (document.activeElement !== ui.scrub) ui.scrub.value = String(state.frame);
    state.stats.render.push(performance.now() - t0);
  }
  // The camera looks at the middle of the pair's roots (the grid stays put in the world, so
  // sliding feet show against it).
  function centre(pair, f) {
    let x = 0, z = 0;
    for (const p of pair.persons) { x += p.pos[f * p.joints * 3]; z += p.pos[f * p.joints * 3 + 2]; }
    return [x / pair.persons.length, z / pair.persons.length];
  }
  function drawFloor(c) {
    const step = 0.5, m = 6;
    const x0 = Math.floor((c[0] - m) / step) * step, x1 = Math.ceil((c[0] + m) / step) * step;
    const z0 = Math.floor((c[1] - m) / step) * step, z1 = Math.ceil((c[1] + m) / step) * step;
    ctx.lineWidth = 1;
    for (let pass = 0; pass < 2; pass++) {
      ctx.strokeStyle = pass ? "#3b414b" : "#262a31";
      ctx.beginPath();
      for (let x = x0; x <= x1 + 1e-9; x += step) {
        if ((Math.abs(Math.round(x) - x) < 1e-6) !== !!pass) continue;
        line(segment([x, 0, z0], [x, 0, z1]));
      }
      for (let z = z0; z <= z1 + 1e-9; z += step) {
        if ((Math.abs(Math.round(z) - z) < 1e-6) !== !!pass) continue;
        line(segment([x0, 0, z], [x1, 0, z]));
      }
      ctx.stroke();
    }
  }
  function line(s) { if (s) { ctx.moveTo(s.a[0], s.a[1]); ctx.lineTo(s.b[0], s.b[1]); } }
  function polyline(pts, color, alpha, width) {
    ctx.strokeStyle = hex(color, alpha); ctx.lineWidth = width; ctx.beginPath();
    for (let k = 2; k < pts.length; k += 2) line(segment([pts[k - 2], 0.002, pts[k - 1]], [pts[k], 0.002, pts[k + 1]]));
    ctx.stroke();
  }
  function drawPair(pair) {
    const f = state.frame, bones = [], out = [];
    for (const person of pair.persons) {
      const c = person.meta.color, J = person.joints, base = f * J * 3, P = person.pos;
      // Trajectory: the whole root path faintly, the last 3 s stronger.
      polyline(person.path, c, 0.22, 2);
      const trail = [];
      for (let g = Math.max(0, f - 3 * fps); g <= f; g++) trail.push(P[g * J * 3], P[g * J * 3 + 2]);
      polyline(trail, c, 0.55, 3);
      // Shadows.
      ctx.strokeStyle = "rgba(0,0,0,0.38)"; ctx.lineCap = "round";
      for (let j = 1; j < J; j++) {
        const q = person.meta.parents[j], a = base + q * 3, b = base + j * 3;
        const s = segment([P[a], 0.003, P[a + 2]], [P[b], 0.003, P[b + 2]]);
        if (!s) continue;
        ctx.lineWidth = Math.max(1, 2 * (person.thin[j] ? FINGER_R : BONE_R) * vp.focal / ((s.za + s.zb) / 2));
        ctx.beginPath(); line(s); ctx.stroke();
      }
      // Foot contacts: a ring on the floor under the toes.
      const flags = person.flags[f];
      ["Left", "Right"].forEach((side, k) => {
        if (!(flags & (2 << k))) return;
        const toe = person.meta.joints.indexOf(side + "ToeBase");
        if (toe >= 0) ring(P[base + toe * 3], 0.004, P[base + toe * 3 + 2], 0.09, "rgba(240,240,240,0.85)", 2);
      });
      const rec = { joints: new Array(J), bbox: [Infinity, Infinity, -Infinity, -Infinity], speaking: !!(flags & 1) };
      rec.joints[0] = [P[base], P[base + 1], P[base + 2]];
      for (let j = 1; j < J; j++) {
        const q = person.meta.parents[j], a = [P[base + q * 3], P[base + q * 3 + 1], P[base + q * 3 + 2]];
        const b = [P[base + j * 3], P[base + j * 3 + 1], P[base + j * 3 + 2]];
        rec.joints[j] = b;
        const s = segment(a, b);
        if (!s) continue;
        const z = (s.za + s.zb) / 2, width = Math.max(1.5, 2 * (person.thin[j] ? FINGER_R : BONE_R) * vp.focal / z);
        bones.push({ s, z, width, color: c });
        grow(rec.bbox, s.a, width / 2); grow(rec.bbox, s.b, width / 2);
      }
      if (person.head >= 0) {
        const h = base + person.head * 3, top = person.meta.parents.indexOf(person.head);
        const hc = top >= 0 ? [(P[h] + P[base + top * 3]) / 2, (P[h + 1] + P[base + top * 3 + 1]) / 2, (P[h + 2] + P[base + top * 3 + 2]) / 2]
          : [P[h], P[h + 1] + 0.08, P[h + 2]];
        const cc = toCam(hc[0], hc[1], hc[2]);
        if (cc[2] > NEAR) {
          const sc = toScreen(cc), r = HEAD_R * vp.focal / cc[2];
          bones.push({ head: sc, r, z: cc[2], color: c, speaking: rec.speaking });
          grow(rec.bbox, sc, r + (rec.speaking ? 6 : 0));
        }
      }
      if (person.chip) {
        person.chip.classList.toggle("speaking", rec.speaking);
        person.chip.classList.toggle("muted", state.muted[pair.persons.indexOf(person)]);
      }
      out.push(rec);
    }
    // Bones of both persons, far to near.
    bones.sort((x, y) => y.z - x.z);
    ctx.lineCap = "round";
    for (const b of bones) {
      if (b.head) {
        ctx.fillStyle = hex(b.color);
        ctx.beginPath(); ctx.arc(b.head[0], b.head[1], b.r, 0, 2 * Math.PI); ctx.fill();
        if (b.speaking) {
          ctx.strokeStyle = "rgba(255,236,140,0.95)"; ctx.lineWidth = 3;
          ctx.beginPath(); ctx.arc(b.head[0], b.head[1], b.r + 4, 0, 2 * Math.PI); ctx.stroke();
        }
        continue;
      }
      ctx.strokeStyle = hex(b.color); ctx.lineWidth = b.width;
      ctx.beginPath(); line(b.s); ctx.stroke();
    }
    return out;
  }
  function grow(bb, p, r) {
    bb[0] = Math.min(bb[0], p[0] - r); bb[1] = Math.min(bb[1], p[1] - r);
    bb[2] = Math.max(bb[2], p[0] + r); bb[3] = Math.max(bb[3], p[1] + r);
  }
  function ring(x, y, z, r, color, width) {
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
    for (let k = 0; k < 16; k++) {
      const a0 = (k / 16) * 2 * Math.PI, a1 = ((k + 1) / 16) * 2 * Math.PI;
      line(segment([x + r * Math.cos(a0), y, z + r * Math.sin(a0)], [x + r * Math.cos(a1), y, z + r * Math.sin(a1)]));
    }
    ctx.stroke();
  }

  // ---- input -----------------------------------------------------------------------------
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    state.yaw -= (e.clientX - drag[0]) * 0.008;
    state.pitch = Math.max(0.05, Math.min(1.45, state.pitch + (e.clientY - drag[1]) * 0.006));
    drag = [e.clientX, e.clientY];
    if (!state.playing) render();
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    state.dist = Math.max(1, Math.min(80, state.dist * Math.exp(e.deltaY * 0.001)));
    if (!state.playing) render();
  }, { passive: false });
  ui.play.onclick = () => (state.playing ? pause() : play());
  ui.scrub.oninput = () => { const was = state.playing; if (was) pause(); seek(Number(ui.scrub.value)); };
  ui.speed.onchange = () => setSpeed(Number(ui.speed.value));
  window.addEventListener("resize", resize);
  window.addEventListener("keydown", (e) => {
    if (e.target === ui.speed) return;
    if (e.key === " ") { e.preventDefault(); state.playing ? pause() : play(); }
    else if (e.key === "ArrowRight" || e.key === "ArrowLeft") {
      e.preventDefault(); if (state.playing) pause();
      seek(state.frame + (e.key === "ArrowRight" ? 1 : -1) * (e.shiftKey ? 10 : 1));
    } else if (e.key === "1" || e.key === "2") toggleMute(Number(e.key) - 1);
  });

  // ---- test hook (tools/view_browser_test.sh) --------------------------------------------
  const shown = loadMotion();
  const ready = loadAudio();
  Promise.all([shown, ready]).catch((err) => { ui.status.textContent = "cannot show this page: " + err; });
  window.dyadTest = {
    shown,
    ready,
    seek: (f) => { if (state.playing) pause(); seek(f); return { frame: state.frame, time: state.t }; },
    state: () => ({ frame: state.frame, time: state.t, playing: state.playing, speed: state.speed, muted: state.muted.slice() }),
    // World positions of every joint of person i of pair p, as the last frame drew them.
    joints: (p, i) => state.rendered[p][i].joints,
    bbox: (p, i) => state.rendered[p][i].bbox,
    speaking: (p, i) => state.rendered[p][i].speaking,
    audioTimes: () => state.tracks.map((tr) => ({ person: tr.person, time: tr.el.currentTime, duration: tr.el.duration })),
    colors: () => meta.pairs.map((p) => p.persons.map((q) => q.color)),
    play, pause, setSpeed, toggleMute,
    stats: () => ({ render: state.stats.render.slice(), interval: state.stats.interval.slice() }),
    resetStats: () => { state.stats = { render: [], interval: [], last: 0 }; },
  };
})();
