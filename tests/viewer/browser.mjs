// The episode viewer in a real browser: Debian's Chromium, headless, driven by playwright-core.
// usage: node browser.mjs REPLAY.html SCREENSHOT_DIR
// Checks: the page opens from file:// with no console error and no network request; at a
// holding tick a loaded pad's heatmap is coloured where the texels are loaded and background
// where they are zero; the 3-D canvas shows the food's colour around its projected centre;
// play advances the tick; switching episodes changes the header. Measures the frame rate
// while playing (reported, not asserted) and writes screenshots of a held and of a dropped
// episode. Exits 1 on the first failed check.
import path from "node:path";
import { check, fail, openReplay } from "./check.mjs";
import fs from "node:fs";

const [page_path, shots] = process.argv.slice(2);
if (!page_path || !shots) {
  console.error("usage: node browser.mjs REPLAY.html SCREENSHOT_DIR");
  process.exit(2);
}

const { browser, page, errors, requests } = await openReplay(page_path);
try {
  check(errors.length === 0, `no console error on load (${errors.join("; ")})`);
  check(requests.length === 0, `no network request (${requests.join(", ")})`);
  check(await page.evaluate(() => window.liftcellViewer.data.arm === null), "a fixed-frame page has no arm to draw");

  const episodes = await page.evaluate(() => window.liftcellViewer.data.episodes.map((e, i) => ({ i, success: e.record ? e.record.success : null, reason: e.record ? e.record.reason : null, food: e.object.food })));
  const held = episodes.find((e) => e.success === true);
  const dropped = episodes.find((e) => e.success === false && e.reason === "dropped") || episodes.find((e) => e.success === false);
  check(held !== undefined, "the recording holds a held episode");

  // A holding tick with a loaded pad.
  await page.evaluate((i) => window.liftcellViewer.selectEpisode(i), held.i);
  const probe = await page.evaluate(() => {
    const v = window.liftcellViewer, ticks = v.data.episodes[v.state.episode].ticks;
    let best = null;
    ticks.forEach((t, i) => {
      if (t.phase !== "Holding" || !t.obj) return;
      t.pads.forEach((texels, m) => {
        const loaded = texels.filter((x) => x > 0).length;
        if (loaded > 0 && loaded < texels.length && (!best || loaded > best.loaded)) best = { tick: i, pad: m, loaded };
      });
    });
    return best;
  });
  check(probe !== null, "a holding tick with a partly loaded pad");
  const pixels = await page.evaluate(({ tick, pad }) => {
    const v = window.liftcellViewer;
    v.seek(tick);
    const texels = v.data.episodes[v.state.episode].ticks[tick].pads[pad];
    const g = document.getElementById(`pad${pad}`).getContext("2d");
    const at = (i) => { const [x, y] = v.texelCentre(pad, i); return Array.from(g.getImageData(x, y, 1, 1).data.slice(0, 3)); };
    const loaded = texels.map((x, i) => [x, i]).filter(([x]) => x > 0).map(([, i]) => at(i));
    const empty = texels.map((x, i) => [x, i]).filter(([x]) => x === 0).map(([, i]) => at(i));
    const c = document.getElementById("view3d").getContext("2d"), [cx, cy] = v.objectScreen(), food = v.foodColour();
    const around = [];
    for (let dy = -4; dy <= 4; dy += 2) for (let dx = -4; dx <= 4; dx += 2) around.push(Array.from(c.getImageData(Math.round(cx + dx), Math.round(cy + dy), 1, 1).data.slice(0, 3)));
    return { loaded, empty, around, food, tickText: document.getElementById("tick").textContent };
  }, probe);
  const background = [24, 28, 34];
  const same = (a, b) => a.every((x, k) => Math.abs(x - b[k]) <= 2);
  check(pixels.loaded.every((p) => !same(p, background)), `pad ${probe.pad}: every loaded texel is coloured (${pixels.loaded.length} of them)`);
  check(pixels.empty.every((p) => same(p, background)), `pad ${probe.pad}: every zero texel is background (${pixels.empty.length})`);
  // The food's hue (its dominant channel) around its projected centre, shaded.
  const dominant = (c) => c.indexOf(Math.max(...c));
  const foodLike = pixels.around.filter((p) => dominant(p) === dominant(pixels.food) && Math.max(...p) > 40);
  check(foodLike.length >= pixels.around.length / 2, `the 3-D view shows the food's colour around its projected centre (${foodLike.length}/${pixels.around.length})`);
  await page.screenshot({ path: path.join(shots, "viewer_held.png") });

  // Play advances the tick counter.
  const before = await page.evaluate(() => window.liftcellViewer.state.tick);
  await page.evaluate(() => window.liftcellViewer.seek(0));
  await page.click("#play");
  const t0 = Date.now(), f0 = await page.evaluate(() => window.liftcellViewer.state.frames);
  await page.waitForTimeout(2000);
  const [ticks, f1] = await page.evaluate(() => [window.liftcellViewer.state.tick, window.liftcellViewer.state.frames]);
  const fps = ((f1 - f0) * 1000) / (Date.now() - t0);
  check(ticks > 0, `play advances the tick counter (0 → ${ticks}; it was at ${before})`);
  await page.click("#play");
  console.log(`frame rate while playing: ${fps.toFixed(1)} fps`);
  fs.writeFileSync(path.join(shots, "fps.txt"), `${fps.toFixed(1)}\n`);

  // Switching episodes changes the header.
  if (dropped !== undefined) {
    const h1 = await page.textContent("#summary");
    await page.selectOption("#episode", String(dropped.i));
    const h2 = await page.textContent("#summary");
    check(h1 !== h2 && h2.includes(dropped.reason), `switching to episode ${dropped.i} changes the header (${dropped.reason})`);
    const t = await page.evaluate(() => {
      const v = window.liftcellViewer, ticks = v.data.episodes[v.state.episode].ticks;
      const i = ticks.findIndex((t) => t.loaded);
      return i < 0 ? Math.floor(ticks.length / 2) : Math.min(ticks.length - 1, i + 4);
    });
    await page.evaluate((t) => window.liftcellViewer.seek(t), t);
    await page.screenshot({ path: path.join(shots, "viewer_dropped.png") });
  } else {
    console.log("no dropped episode in this recording: header switch and its screenshot skipped");
  }
  check(errors.length === 0, `no console error after the checks (${errors.join("; ")})`);
} finally {
  await browser.close();
}
