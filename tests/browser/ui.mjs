// The web UI's acceptance flow in headless Chromium against a running `drivelab serve`:
// open the city bus, change its mass and a point of its full-load curve, save it as a new vehicle, run it on manhattan_bus and
// watch the live plot, open the result, run the original bus, compare the two (also on the
// distance axis and aligned at their stops and shifts, with the difference trace), export the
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
// Refusals the flow provokes on purpose (a value the server refuses) log one failed request
// each; those are expected, any other console error fails the flow.
let expected422 = 0;
page.on("console", (m) => {
  if (m.type() !== "error") return;
  if (expected422 > 0 && m.text().includes("status of 422")) { expected422--; return; }
  errors.push(m.text());
});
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
  // A curve is a table of cells: lower the full-load torque at one speed; the plot redraws
  // and the edit counts as a second change. A speed axis out of order is refused, named.
  const cell = (path, i) => page.locator(`#fields input.cell[data-path="${path}"][data-i="${i}"]`);
  const torqueCell = cell("engine.full_load.torque_nm", 2);
  const torqueWas = Number(await torqueCell.inputValue());
  await torqueCell.fill(String(torqueWas - 100));
  await page.locator("#vmsg", { hasText: "2 change(s), valid" }).waitFor({ timeout: 10000 });
  const speedCell = cell("engine.full_load.speed_rpm", 3);
  const speedWas = await speedCell.inputValue();
  await speedCell.fill("100");
  await page.locator('#fields tr[data-path="engine.full_load.speed_rpm"] td.err').filter({ hasText: "speed_rpm" }).waitFor({ timeout: 10000 });
  await speedCell.fill(speedWas);
  await page.locator("#vmsg", { hasText: "2 change(s), valid" }).waitFor({ timeout: 10000 });
  await page.locator("#fullload canvas").first().waitFor();
  await page.fill("#newname", name);
  await shot(page, "ui-vehicles");
  await page.click("#savev");
  await page.waitForFunction((n) => location.hash === "#/vehicles/" + n, name, { timeout: 10000 });
  await page.locator(`#vlist a[data-name="${name}"]`).waitFor();
  const saved = await page.inputValue('#fields input[name="chassis.mass_kg"]');
  if (Number(saved) !== 18000) throw new Error(`saved vehicle has mass ${saved}`);
  const savedTorque = Number(await cell("engine.full_load.torque_nm", 2).inputValue());
  if (savedTorque !== torqueWas - 100) throw new Error(`saved full-load torque ${savedTorque}, edited ${torqueWas - 100}`);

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
  // The run's own settings: a step the server refuses is named; 1 ms and 10 Hz go
  // through.
  await page.fill("#rstep", "500");
  expected422++;
  await page.click("#start");
  await page.locator("#rstatus", { hasText: "settings.step_ms" }).waitFor({ timeout: 10000 });
  await page.fill("#rstep", "1");
  await page.fill("#rhz", "10");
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
  // The aligned comparison: the heavier bus falls behind; aligned at the stops both make, its
  // speed trace is drawn on the first run's clock, and its difference to the first run is a
  // trace of its own. Each redraw asks the server for the axis and names it on the plot.
  const axisLabel = () => page.evaluate(() => document.querySelector("#cmpplot .u-label")?.textContent || "");
  const legend = () => page.locator("#cmpplot .u-legend .u-series").count();
  const before = await legend();
  for (const [axis, want] of [["distance", "distance km"], ["stops", "aligned at stops"], ["shifts", "aligned at shifts"]]) {
    await page.locator(`input[name=cmpaxis][value=${axis}]`).check();
    await page.waitForFunction((w) => (document.querySelector("#cmpplot .u-label")?.textContent || "").includes(w), want, { timeout: 20000 });
    const msg = await page.locator("#cmpmsg").textContent();
    if (msg) throw new Error(`axis ${axis}: ${msg}`);
  }
  await page.locator("input[name=cmpaxis][value=stops]").check();
  await page.waitForFunction(() => (document.querySelector("#cmpplot .u-label")?.textContent || "").includes("stops"));
  await page.locator("#cmpdiff").check();
  await page.waitForFunction((n) => document.querySelectorAll("#cmpplot .u-legend .u-series").length === n + 1, before, { timeout: 20000 });
  await page.selectOption("#cmpsig", "Gearbox_Gear_1");
  await page.waitForFunction(() => (document.querySelector("#cmpplot .u-title")?.textContent || "").startsWith("Gearbox_Gear_1"), null, { timeout: 20000 });
  await shot(page, "ui-compare-aligned");
  step(`compare aligned: distance, stops and shifts axes drawn (${await axisLabel()}), difference trace on, gear shown`);

  // The inspector: the signal tree grouped by component, the ticked signals stacked on one
  // axis, one cursor reading every signal of both runs, the difference traces.
  await page.click("#inspectlink");
  await page.locator("#itree details").first().waitFor({ timeout: 20000 });
  await page.waitForFunction(() => document.querySelectorAll("#iplots .istack canvas").length >= 3, null, { timeout: 20000 });
  const groups = await page.locator("#itree summary").allTextContents();
  if (!groups.some((g) => g.startsWith("Engine")) || !groups.some((g) => g.startsWith("Vehicle")))
    throw new Error(`signal tree groups: ${groups.join(", ")}`);
  const stacked = () => page.locator("#iplots .istack").count();
  const n0 = await stacked();
  await page.locator('#itree input[value="Engine_FuelRate_gps"]').check();
  await page.waitForFunction((n) => document.querySelectorAll("#iplots .istack").length === n + 1, n0, { timeout: 20000 });
  // Hover the middle of the first plot: the readout fills with a value per signal and run.
  const over = page.locator("#iplots .istack .u-over").first();
  const box = await over.boundingBox();
  await page.mouse.move(box.x + box.width * 0.5, box.y + box.height * 0.5);
  await page.waitForTimeout(200);
  const cells = await page.locator("#iread tr").nth(1).locator("td.num").allTextContents();
  const readRows = await page.locator("#iread tr").count();
  if (readRows !== n0 + 2 || cells.length !== 2 || cells.some((c) => c === "–" || c === ""))
    throw new Error(`readout: ${readRows} rows, first signal ${cells.join(" | ")}`);
  await page.locator("#idiff").check();
  await page.waitForFunction(() => document.querySelectorAll("#iread tr th").length === 4, null, { timeout: 20000 });
  await page.locator("input[name=iaxis][value=distance]").check();
  await page.waitForFunction(() => (document.querySelector("#iplots .u-label")?.textContent || "").includes("distance"), null, { timeout: 20000 });
  await page.mouse.move(box.x + box.width * 0.4, box.y + box.height * 0.5);
  await page.waitForTimeout(200);
  await shot(page, "ui-inspector");
  step(`inspector: ${groups.length} signal groups, ${n0 + 1} stacked plots, readout ${cells.join(" / ")}, difference and distance axis`);
} catch (e) {
  await shot(page, "ui-failure").catch(() => {});
  errors.push("flow: " + e.message);
}
await browser.close();
if (errors.length) {
  console.log("FAIL web UI flow:\n  " + errors.join("\n  "));
  process.exit(1);
}
console.log("ok   web UI flow: vehicle edited and saved, live run watched, result opened, runs compared (aligned too), inspected, CSV exported");
