// The replay page never runs code from its data: a recording whose strings are markup and
// script (the food's name, the algorithm in the title) opens in Chromium with no script of
// its own running, no console error, and the strings shown as text.
// usage: node hostile.mjs HOSTILE_REPLAY.html
import { chromium } from "playwright-core";
import { pathToFileURL } from "node:url";
import path from "node:path";
import { check, fail } from "./check.mjs";

const [page_path] = process.argv.slice(2);
const browser = await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium", headless: true, args: ["--no-sandbox"] });
try {
  const page = await browser.newPage();
  const errors = [];
  let dialogs = 0;
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
  page.on("dialog", (d) => { dialogs += 1; d.dismiss(); });
  await page.goto(pathToFileURL(path.resolve(page_path)).href, { waitUntil: "load" });
  await page.waitForFunction(() => window.liftcellViewer !== undefined, null, { timeout: 10000 }).catch(() => fail("the page's own script did not run (CSP hash?)"));
  await page.waitForTimeout(500);
  const seen = await page.evaluate(() => ({
    title: document.title,
    food: document.getElementById("h-food").textContent,
    heading: document.getElementById("title").textContent,
    injected: document.querySelectorAll("#summary img, #summary script, #title script, select option img").length,
  }));
  check(!seen.title.includes("PWNED"), `no script from the recording ran (title "${seen.title}")`);
  check(dialogs === 0, "no dialog opened");
  check(seen.injected === 0, "no element made from the recording's strings");
  check(seen.food.includes("<img src=x onerror="), `the food's name is shown as text (${seen.food})`);
  check(seen.heading.includes("<script>"), "the algorithm's name is shown as text");
  check(errors.length === 0, `no console error (${errors.join("; ")})`);
} finally {
  await browser.close();
}
