// Starts headless Chromium (Debian's /usr/bin/chromium, or $CHROMIUM) for the browser checks,
// trying again when the browser dies while starting: on a loaded CI machine Chromium now and
// then crashes before its first page (SIGSEGV at launch), which says nothing about drivelab.
import { chromium } from "playwright-core";

const ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-component-update", "--no-first-run", "--disable-sync"];

export async function launch(tries = 3) {
  for (let k = 1; ; k++) {
    try {
      return await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium", args: ARGS });
    } catch (e) {
      if (k >= tries) throw e;
      console.log(`chromium did not start (try ${k} of ${tries}): ${String(e).split("\n")[0]}; again`);
      await new Promise((r) => setTimeout(r, 2000));
    }
  }
}
