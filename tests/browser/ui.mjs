// The web UI's acceptance flow in headless Chromium against a running `drivelab serve`:
// open the city bus, change its mass, save it as a new vehicle, run it on manhattan_bus and
// watch the live plot, open the result, run the original bus, compare the two, export the
// CSV. Fails on any browser console error or page error. Screenshots go to <out-dir>.
// Usage: node ui.mjs <base-url> <out-dir>
import { launch } from "./launch.mjs";
import fs from "node:fs";
import path from "node:path";

const [base, outDir] = process.argv.slice(2);
fs.mkdirSync(outDir, { recursive: true });
const shot = (page, name) => page.screenshot({ path: path.join(outDir, name + ".png"), fullPage: true });
const errors = [];
const step = (msg) => console.log(`  ${new Date().toISOString().slice(11, 19)} ${msg}`);

// The server may still be starting.
for (let i = 0; ; i++) {
  try { if ((await fetch(base + "/api/vehicles")).ok) break; } catch (_) { /* not yet */ }
  if (i > 100) throw new Error(`no server at ${base}`);
  await new Promise((r) => setTimeout(r, 200));
}

const browser = await launch();
const context = await browser.newContext({ viewport: { width: 1400, height: 1000 }, acceptDownloads: true });
const page = await context.newPage();
page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
page.on("pageerror", (e) => errors.push(String(e)));
const name = "city-bus-18t-" + Date.now().toString(36);

try {
  step("vehicles: open the city bus, change its mass, save it as " + name);
  await page.goto(base + "/#/vehicles/city-bus");
  const mass = page.locator('#fields input[name="chassis.mass_kg"]');
  await mass.waitFor();
  // A value the reader refuses is shown next to its field…
  await mass.fill("-3");
  await page.locator('#fields tr[data-path="chassis.mass_kg"] td.err').filter({ hasText: "mass" }).waitFor({ timeout: 10000 });
  // …and a valid one is accepted.
  await mass.fill("18000");
  await page.locator("#vmsg", { hasText: "valid" }).waitFor({ timeout: 10000 });
  await page.locator("#fullload canvas").first().waitFor();
  await page.fill("#newname", name);
  await shot(page, "ui-vehicles");
  await page.click("#savev");
  await page.waitForFunction((n) => location.hash === "#/vehicles/" + n, name, { timeout: 10000 });
  await page.locator(`#vlist a[data-name="${name}"]`).waitFor();
  const saved = await page.inputValue('#fields input[name="chassis.mass_kg"]');
  if (Number(saved) !== 18000) throw new Error(`saved vehicle has mass ${saved}`);

  step("scenarios: manhattan_bus");
  await page.goto(base + "/#/scenarios");
  await page.locator("#cycle").waitFor();
  await page.selectOption("#scen", "drive-cycle");
  await page.selectOption("#cycle", "cycle:manhattan_bus");
  await page.locator("#cycleplot canvas").first().waitFor();
  await shot(page, "ui-scenarios");
  await page.click("#use");
  await page.waitForFunction(() => location.hash === "#/run");

  step("run: the edited bus at 100x real time, watching the live plot");
  await page.locator("#rveh").waitFor();
  await page.selectOption("#rveh", name);
  await page.selectOption("#rspeed", "x100");
  await page.click("#start");
  await page.waitForFunction(() => window.drivelab.runStatus === "running" && window.drivelab.livePoints > 100, null, { timeout: 60000 });
  const live = await page.evaluate(() => window.drivelab.livePoints);
  await page.waitForTimeout(1500);
  await shot(page, "ui-run-live");
  step(`live plot has ${live} points while running; waiting for the end`);
  await page.waitForFunction(() => window.drivelab.runStatus !== "running", null, { timeout: 180000 });
  const status = await page.evaluate(() => window.drivelab.runStatus);
  if (status !== "done") throw new Error(`the run ended ${status}: ${await page.textContent("#rstatus")}`);
  const first = await page.evaluate(() => window.drivelab.lastRun);
  await shot(page, "ui-run-done");

  step("result: open run " + first);
  await page.click("#openresult");
  await page.locator("#sigplot canvas").first().waitFor({ timeout: 20000 });
  await page.locator("#audit").waitFor();
  await page.waitForTimeout(500);
  await shot(page, "ui-result");

  step("export the CSV and the Parquet file");
  const [download] = await Promise.all([page.waitForEvent("download"), page.click("#csv")]);
  const csvPath = path.join(outDir, download.suggestedFilename());
  await download.saveAs(csvPath);
  const head = fs.readFileSync(csvPath, "utf8").split("\n")[0];
  if (!download.suggestedFilename().endsWith("timeseries.csv") || !head.startsWith("time_s,") || !head.includes("Vehicle_Speed_kmh"))
    throw new Error(`the export is not the trace: ${download.suggestedFilename()}: ${head.slice(0, 80)}`);

  const [pq] = await Promise.all([page.waitForEvent("download"), page.click("#parquet")]);
  await pq.saveAs(path.join(outDir, "export.parquet"));
  fs.copyFileSync(csvPath, path.join(outDir, "export.csv"));
  const magic = fs.readFileSync(path.join(outDir, "export.parquet")).subarray(0, 4).toString();
  if (magic !== "PAR1") throw new Error(`the Parquet export starts with ${magic}`);

  step("run the original city bus (as fast as it goes)");
  await page.goto(base + "/#/run");
  await page.locator("#rveh").waitFor();
  await page.selectOption("#rveh", "city-bus");
  await page.selectOption("#rspeed", "max");
  await page.click("#start");
  await page.waitForFunction((f) => window.drivelab.lastRun !== f && window.drivelab.runStatus === "done", first, { timeout: 120000 });
  const second = await page.evaluate(() => window.drivelab.lastRun);

  step(`results: compare runs ${first} and ${second}`);
  await page.goto(base + "/#/results");
  await page.locator(`.pick[value="${first}"]`).check();
  await page.locator(`.pick[value="${second}"]`).check();
  await shot(page, "ui-results");
  await page.click("#cmp");
  await page.locator("#cmptable tr").nth(5).waitFor({ timeout: 20000 });
  await page.locator("#cmpplot canvas").first().waitFor();
  const fuelRow = await page.locator("#cmptable tr", { hasText: "fuel_l_per_100km" }).first().textContent();
  if (!/%/.test(fuelRow)) throw new Error(`no delta in the fuel row: ${fuelRow}`);
  await page.waitForTimeout(500);
  await shot(page, "ui-compare");
  step("compare: " + fuelRow.replace(/\s+/g, " ").trim());
} catch (e) {
  await shot(page, "ui-failure").catch(() => {});
  errors.push("flow: " + e.message);
}
await browser.close();
if (errors.length) {
  console.log("FAIL web UI flow:\n  " + errors.join("\n  "));
  process.exit(1);
}
console.log("ok   web UI flow: vehicle edited and saved, live run watched, result opened, runs compared, CSV exported");
