// Drives headless Chromium over the DevTools protocol (on a pipe: no network port, no npm
// packages) for the `dyad view` browser tests in crates/view/tests/view_browser.rs.
//
//   node tools/view_browser.mjs check <page.html> <out-dir> <frame>
//     seeks to <frame>, writes <out-dir>/result.json (joint positions read back through
//     window.dyadTest, projected boxes, audio element times, colours) and <out-dir>/shot.png.
//   node tools/view_browser.mjs open <page.html> <out-dir> <runs>
//     opens the page <runs> times; result.json: milliseconds from navigation to ready.
//   node tools/view_browser.mjs play <page.html> <out-dir> <seconds>
//     plays for <seconds>; result.json: per-frame render times and frame intervals (ms).
//
// Chromium: $DYAD_CHROMIUM or /usr/bin/chromium.
import { spawn } from "node:child_process";
import { mkdtempSync, writeFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, resolve } from "node:path";

const [mode, page, outDir, arg] = process.argv.slice(2);
if (!mode || !page || !outDir) {
  console.error("usage: node tools/view_browser.mjs check|open|play <page.html> <out-dir> <arg>");
  process.exit(2);
}
const exe = process.env.DYAD_CHROMIUM || "/usr/bin/chromium";
const profile = mkdtempSync(join(tmpdir(), "dyad-chromium-"));
const W = 1280, H = 720;
const chrome = spawn(exe, [
  "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
  "--disable-component-update", "--disable-sync", "--no-first-run", "--mute-audio",
  "--autoplay-policy=no-user-gesture-required", `--window-size=${W},${H}`,
  `--user-data-dir=${profile}`, "--remote-debugging-pipe", "about:blank",
], { stdio: ["ignore", "ignore", "pipe", "pipe", "pipe"] });
let stderr = "";
chrome.stderr.on("data", (d) => { stderr += d; });
const timer = setTimeout(() => fail("timed out after 120 s"), 120_000);

function fail(msg) {
  console.error(`view_browser: ${msg}\n${stderr.slice(-2000)}`);
  try { chrome.kill("SIGKILL"); } catch (_) { /* gone */ }
  try { rmSync(profile, { recursive: true, force: true }); } catch (_) { /* best effort */ }
  process.exit(1);
}

// ---- a minimal CDP client over fds 3 (to Chromium) and 4 (from Chromium) ----------------
let nextId = 1, buffer = "";
const pending = new Map(), waiters = [];
chrome.stdio[4].on("data", (chunk) => {
  buffer += chunk.toString("utf8");
  let end;
  while ((end = buffer.indexOf("\0")) >= 0) {
    const msg = JSON.parse(buffer.slice(0, end));
    buffer = buffer.slice(end + 1);
    if (msg.id && pending.has(msg.id)) {
      const { ok, err } = pending.get(msg.id);
      pending.delete(msg.id);
      msg.error ? err(new Error(JSON.stringify(msg.error))) : ok(msg.result);
    } else if (msg.method) {
      for (let i = waiters.length - 1; i >= 0; i--) {
        if (waiters[i].method === msg.method && (!waiters[i].session || waiters[i].session === msg.sessionId)) {
          waiters.splice(i, 1)[0].ok(msg.params);
        }
      }
    }
  }
});
chrome.on("exit", (code) => { if (pending.size && !closing) fail(`chromium exited (${code})`); });
let closing = false;
function send(method, params = {}, sessionId) {
  const id = nextId++;
  chrome.stdio[3].write(JSON.stringify({ id, method, params, sessionId }) + "\0");
  return new Promise((ok, err) => pending.set(id, { ok, err }));
}
function waitFor(method, session) { return new Promise((ok) => waiters.push({ method, session, ok })); }

async function openPage() {
  const { targetId } = await send("Target.createTarget", { url: "about:blank" });
  const { sessionId } = await send("Target.attachToTarget", { targetId, flatten: true });
  const s = (m, p) => send(m, p, sessionId);
  await s("Page.enable");
  await s("Runtime.enable");
  await s("Emulation.setDeviceMetricsOverride", { width: W, height: H, deviceScaleFactor: 1, mobile: false });
  const evaluate = async (expression) => {
    const r = await s("Runtime.evaluate", { expression, awaitPromise: true, returnByValue: true });
    if (r.exceptionDetails) throw new Error(`page: ${JSON.stringify(r.exceptionDetails).slice(0, 800)}`);
    return r.result.value;
  };
  const navigate = async () => {
    const loaded = waitFor("Page.loadEventFired", sessionId);
    await s("Page.navigate", { url: "file://" + resolve(page) });
    await loaded;
    // Resolves once the blobs are decoded, the audio has its metadata and a frame is drawn.
    return evaluate("window.dyadTest.ready.then(r => ({ ...r, now: performance.now() }))");
  };
  return { s, evaluate, navigate, targetId };
}

async function main() {
  const out = {};
  if (mode === "check") {
    const p = await openPage();
    out.ready = await p.navigate();
    const frame = Number(arg || 0);
    out.seek = await p.evaluate(`window.dyadTest.seek(${frame})`);
    out.colors = await p.evaluate("window.dyadTest.colors()");
    out.pairs = await p.evaluate(`window.dyadTest.colors().map((pair, i) => pair.map((_, k) => ({
      joints: window.dyadTest.joints(i, k), bbox: window.dyadTest.bbox(i, k),
      speaking: window.dyadTest.speaking(i, k) })))`);
    out.audio = await p.evaluate("window.dyadTest.audioTimes()");
    // One more frame on screen before the screenshot.
    await p.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))");
    const shot = await p.s("Page.captureScreenshot", { format: "png" });
    writeFileSync(join(outDir, "shot.png"), Buffer.from(shot.data, "base64"));
    // Keyboard: arrows step frames, 1/2 mute A/B, space plays and pauses.
    const key = async (k, code, keyCode) => {
      const base = { key: k, code, windowsVirtualKeyCode: keyCode, nativeVirtualKeyCode: keyCode };
      await p.s("Input.dispatchKeyEvent", { type: "keyDown", ...base, text: k.length === 1 ? k : undefined });
      await p.s("Input.dispatchKeyEvent", { type: "keyUp", ...base });
      return p.evaluate("window.dyadTest.state()");
    };
    out.keys = {
      right: await key("ArrowRight", "ArrowRight", 39),
      left2: (await key("ArrowLeft", "ArrowLeft", 37), await key("ArrowLeft", "ArrowLeft", 37)),
      one: await key("1", "Digit1", 49),
      two: await key("2", "Digit2", 50),
      space: await key(" ", "Space", 32),
    };
    await p.evaluate("new Promise(r => setTimeout(r, 500))");
    out.keys.afterHalfSecond = await key(" ", "Space", 32);
    // Speed 2x: the motion clock runs at twice the wall clock, the audio follows it.
    out.speed = await p.evaluate(`new Promise(res => {
      const d = window.dyadTest; d.seek(30); d.setSpeed(2);
      d.play();
      let t0, m0;
      setTimeout(() => { t0 = performance.now(); m0 = d.state().time; }, 600);
      setTimeout(() => {
        const s = d.state(), wall = (performance.now() - t0) / 1000, audio = d.audioTimes();
        d.pause(); d.setSpeed(1);
        res({ rate: (s.time - m0) / wall, time: s.time, audio });
      }, 1600);
    })`);
  } else if (mode === "open") {
    out.runs = [];
    for (let k = 0; k < Number(arg || 3); k++) {
      const p = await openPage();
      out.runs.push(await p.navigate());
      await send("Target.closeTarget", { targetId: p.targetId });
    }
  } else if (mode === "play") {
    const p = await openPage();
    out.ready = await p.navigate();
    const seconds = Number(arg || 5);
    out.result = await p.evaluate(`new Promise(res => {
      window.dyadTest.resetStats(); window.dyadTest.play();
      setTimeout(() => { window.dyadTest.pause(); res(window.dyadTest.stats()); }, ${seconds * 1000});
    })`);
    out.state = await p.evaluate("window.dyadTest.state()");
    const shot = await p.s("Page.captureScreenshot", { format: "png" });
    writeFileSync(join(outDir, "shot.png"), Buffer.from(shot.data, "base64"));
  } else {
    fail(`unknown mode ${mode}`);
  }
  writeFileSync(join(outDir, "result.json"), JSON.stringify(out));
  clearTimeout(timer);
  closing = true;
  const exited = new Promise((res) => chrome.on("exit", res));
  await send("Browser.close").catch(() => {});
  await Promise.race([exited, new Promise((res) => setTimeout(res, 5000))]);
  try { rmSync(profile, { recursive: true, force: true }); } catch (_) { /* best effort */ }
  process.exit(0);
}
main().catch((e) => fail(e.stack || String(e)));
