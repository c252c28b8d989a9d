// Firefox check of a `dyad view` page over WebDriver BiDi (loopback only):
//   node --experimental-websocket tools/view_firefox.mjs <page.html> <out-dir> <frame>
// Opens the page in headless Firefox ($DYAD_FIREFOX or /usr/bin/firefox-esr), waits until the
// motion and audio are decoded, seeks to <frame>, writes <out-dir>/result.json (the same
// readback as tools/view_browser.mjs `check`) and <out-dir>/shot.png.
import { spawn } from "node:child_process";
import { mkdtempSync, writeFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, resolve } from "node:path";

const [page, outDir, frame] = process.argv.slice(2);
const exe = process.env.DYAD_FIREFOX || "/usr/bin/firefox-esr";
const profile = mkdtempSync(join(tmpdir(), "dyad-firefox-"));
const port = 9000 + Math.floor(Math.random() * 900);
const ff = spawn(exe, ["--headless", "--no-remote", "--profile", profile,
  "--remote-debugging-port", String(port), "about:blank"], { stdio: ["ignore", "ignore", "pipe"] });
let stderr = "";
ff.stderr.on("data", (d) => { stderr += d; });
const done = (code, msg) => {
  if (msg) console.error(`view_firefox: ${msg}\n${stderr.slice(-1500)}`);
  try { ff.kill("SIGKILL"); } catch (_) { /* gone */ }
  setTimeout(() => { try { rmSync(profile, { recursive: true, force: true }); } catch (_) { /* */ } process.exit(code); }, 500);
};
setTimeout(() => done(1, "timed out after 120 s"), 120_000);

async function connect() {
  for (let k = 0; k < 100; k++) {
    if (stderr.includes("WebDriver BiDi listening")) break;
    await new Promise((r) => setTimeout(r, 200));
  }
  const ws = new WebSocket(`ws://127.0.0.1:${port}/session`);
  await new Promise((ok, err) => { ws.onopen = ok; ws.onerror = err; });
  let next = 1;
  const pending = new Map();
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.id && pending.has(m.id)) {
      const { ok, err } = pending.get(m.id);
      pending.delete(m.id);
      m.type === "error" ? err(new Error(`${m.error}: ${m.message}`)) : ok(m.result);
    }
  };
  return (method, params = {}) => {
    const id = next++;
    ws.send(JSON.stringify({ id, method, params }));
    return new Promise((ok, err) => pending.set(id, { ok, err }));
  };
}

async function main() {
  const send = await connect();
  const caps = await send("session.new", { capabilities: {} });
  const tree = await send("browsingContext.getTree", {});
  const context = tree.contexts[0].context;
  await send("browsingContext.setViewport", { context, viewport: { width: 1280, height: 720 } });
  await send("browsingContext.navigate", { context, url: "file://" + resolve(page), wait: "complete" });
  const evaluate = async (expr) => {
    const r = await send("script.evaluate", {
      expression: `(async () => JSON.stringify(await (${expr})))()`, target: { context }, awaitPromise: true,
    });
    if (r.type === "exception") throw new Error(JSON.stringify(r.exceptionDetails).slice(0, 800));
    return JSON.parse(r.result.value);
  };
  const out = { browser: `${caps.capabilities.browserName} ${caps.capabilities.browserVersion}` };
  out.ready = await evaluate("window.dyadTest.ready");
  out.seek = await evaluate(`window.dyadTest.seek(${Number(frame || 0)})`);
  out.pairs = await evaluate(`window.dyadTest.colors().map((pair, i) => pair.map((_, k) => ({
    joints: window.dyadTest.joints(i, k), bbox: window.dyadTest.bbox(i, k) })))`);
  out.audio = await evaluate("window.dyadTest.audioTimes()");
  await evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))");
  const shot = await send("browsingContext.captureScreenshot", { context });
  writeFileSync(join(outDir, "shot.png"), Buffer.from(shot.data, "base64"));
  writeFileSync(join(outDir, "result.json"), JSON.stringify(out));
  console.log(`${out.browser}: frame ${out.seek.frame}, audio ${JSON.stringify(out.audio)}, ready ${JSON.stringify(out.ready)}`);
  await send("session.end", {}).catch(() => {});
  done(0);
}
main().catch((e) => done(1, e.stack || String(e)));
