// Opens drivelab HTML reports in headless Chromium (Debian's /usr/bin/chromium) and checks what
// a user would see: the page loads without console errors or page errors, every chart is
// drawn, the summary lists the runs. Screenshots go to the output folder.
// Usage: node report.mjs <out-dir> <report.html>...
import { launch } from "./launch.mjs";
import path from "node:path";

const [outDir, ...reports] = process.argv.slice(2);
let passed = 0, failed = 0;
const browser = await launch();
for (const file of reports) {
  const page = await browser.newPage({ viewport: { width: 1250, height: 900 } });
  const errors = [];
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto("file://" + path.resolve(file));
  await page.waitForTimeout(500);
  const uplots = await page.locator(".uplot canvas").count();
  const plain = await page.locator("canvas.plain").count();
  const rows = await page.locator("#summary tr").count();
  // The map and audit canvases must have been painted (not blank).
  const painted = await page.evaluate(() => [...document.querySelectorAll("canvas.plain")].map((c) => {
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] !== 0) n++; return n;
  }));
  // The axis switch: missions open on distance, the rest on time; the other redraws every
  // chart on its axis. The gear table lists the gears driven.
  const axis = await page.evaluate(() => document.querySelector("#axis input:checked")?.value);
  const other = axis === "distance" ? "time" : "distance";
  await page.locator(`#axis input[value=${other}]`).check();
  await page.waitForTimeout(300);
  const redrawn = await page.locator(".uplot canvas").count();
  const label = await page.evaluate(() => document.querySelector(".uplot .u-label")?.textContent || "");
  // The stops axis: the first run's clock, the others aligned at the stops they share.
  await page.locator("#axis input[value=stops]").check();
  await page.waitForTimeout(300);
  const byStops = await page.locator(".uplot canvas").count();
  const stopsLabel = await page.evaluate(() => document.querySelector(".uplot .u-label")?.textContent || "");
  // The shifts axis: the same clock, the others aligned at the shifts they share.
  await page.locator("#axis input[value=shifts]").check();
  await page.waitForTimeout(300);
  const byShifts = await page.locator(".uplot canvas").count();
  const shiftsLabel = await page.evaluate(() => document.querySelector(".uplot .u-label")?.textContent || "");
  await page.locator(`#axis input[value=${axis}]`).check();
  const gearRows = await page.locator("#gears tr").count();
  // The BSFC map's iso-lines, and its heat map of time: the note names the run's seconds.
  const isoLevels = await page.evaluate(() => (JSON.parse(document.getElementById("data").textContent).bsfc?.iso || []).length);
  await page.locator("#mapmode input[value=time]").check();
  await page.waitForTimeout(200);
  const heatNote = await page.locator("#mapnote").textContent();
  await page.locator("#mapmode input[value=points]").check();
  // The audit waterfall ends where the balance closes (its rest printed in kWh).
  const rest = await page.evaluate(() => JSON.parse(document.getElementById("data").textContent).audit.map((a) => {
    const s = a.steps; return s.length ? Math.abs(s[s.length - 1][2]) / Math.max(1e-9, s[0][2]) : 1;
  }));
  const name = path.basename(path.dirname(path.resolve(file))) + "-" + path.basename(file, ".html");
  await page.screenshot({ path: path.join(outDir, name + ".png"), fullPage: true });
  const problems = [];
  if (errors.length) problems.push("console errors: " + errors.join(" | "));
  if (uplots < 6) problems.push(`only ${uplots} time charts drawn`);
  if (plain !== 2 || painted.some((n) => n < 2000)) problems.push(`map/audit canvases not painted: ${painted}`);
  if (rows < 20) problems.push(`summary has ${rows} rows`);
  const mission = file.includes("mission");
  if (mission && axis !== "distance") problems.push(`a mission report opens on ${axis}`);
  if (redrawn !== uplots || !label.startsWith(other === "distance" ? "distance" : "time"))
    problems.push(`switching to ${other}: ${redrawn} charts, first axis label "${label}"`);
  if (byStops !== uplots || !stopsLabel.includes("aligned at stops"))
    problems.push(`switching to stops: ${byStops} charts, first axis label "${stopsLabel}"`);
  if (byShifts !== uplots || !shiftsLabel.includes("aligned at shifts"))
    problems.push(`switching to shifts: ${byShifts} charts, first axis label "${shiftsLabel}"`);
  if (gearRows < 3) problems.push(`gear table has ${gearRows} rows`);
  if (isoLevels < 5) problems.push(`${isoLevels} iso-BSFC lines`);
  if (!/ s under positive torque on the map/.test(heatNote || "")) problems.push(`time heat map note: "${heatNote}"`);
  if (rest.some((r) => r > 1e-6)) problems.push(`audit waterfall does not close: rest/engine work ${rest}`);
  if (problems.length) { failed++; console.log(`FAIL ${file}: ${problems.join("; ")}`); }
  else { passed++; console.log(`ok   ${file}: ${uplots} charts (${axis} axis, ${other}, stops and shifts too), ${rows} summary rows, ${gearRows - 1} gears, ${isoLevels} iso-lines, heat map "${heatNote}", canvases ${painted}`); }
  await page.close();
}
await browser.close();
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
