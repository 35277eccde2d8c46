// What the browser checks share: `check` prints `ok: …` or fails the run with `FAIL: …`, and
// `openReplay` opens a replay page in Debian's Chromium (headless, playwright-core) and
// collects its console errors and every request that leaves the page.
import { chromium } from "playwright-core";
import { pathToFileURL } from "node:url";
import path from "node:path";

export const fail = (what) => {
  console.error(`FAIL: ${what}`);
  process.exit(1);
};
export const check = (ok, what) => {
  if (!ok) fail(what);
  console.log(`ok: ${what}`);
};

// The page at `pagePath`, loaded and its script started: `{ browser, page, errors, requests }`
// (close `browser` when done).
export async function openReplay(pagePath) {
  const browser = await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium", headless: true, args: ["--no-sandbox"] });
  try {
    const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
    const errors = [], requests = [];
    page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
    page.on("pageerror", (e) => errors.push(String(e)));
    page.on("request", (r) => {
      const u = r.url();
      if (!u.startsWith("file:") && !u.startsWith("data:")) requests.push(u);
    });
    await page.goto(pathToFileURL(path.resolve(pagePath)).href, { waitUntil: "load" });
    await page.waitForFunction(() => window.liftcellViewer !== undefined);
    return { browser, page, errors, requests };
  } catch (e) {
    await browser.close();
    throw e;
  }
}
