// The live dashboard of `drivelab realtime --live-port` in headless Chromium: while the bus
// runs in real time the page receives samples over the WebSocket (speed vs target, engine
// speed, gear, fuel rate) and the overrun and link counters, and shows the end of the run.
// Fails on any console error. Usage: node live.mjs <dashboard-url> <out-dir>
import { launch } from "./launch.mjs";
import path from "node:path";

const [url, outDir] = process.argv.slice(2);
const browser = await launch();
const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
const errors = [];
page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
page.on("pageerror", (e) => errors.push(String(e)));
try {
  await page.goto(url);
  await page.waitForFunction(() => window.drivelab.livePoints > 12 && window.drivelab.runStatus === "running", null, { timeout: 30000 });
  const note = await page.textContent("#rnote");
  if (!/overruns \d+/.test(note)) throw new Error(`no overrun counter on the page: "${note}"`);
  await page.screenshot({ path: path.join(outDir, "realtime-live.png") });
  await page.waitForFunction(() => window.drivelab.runStatus !== "running", null, { timeout: 60000 });
  const status = await page.evaluate(() => window.drivelab.runStatus);
  if (status !== "done") throw new Error(`the run ended ${status}`);
  console.log(`ok   live dashboard: ${await page.evaluate(() => window.drivelab.livePoints)} samples, ${note.trim()}`);
} catch (e) {
  errors.push(e.message);
}
await browser.close();
if (errors.length) { console.log("FAIL live dashboard:\n  " + errors.join("\n  ")); process.exit(1); }
