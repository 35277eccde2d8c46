// The replay page of a pick-and-place recording in a real browser (Debian's Chromium,
// headless, playwright-core): the arm's URDF cylinders are drawn on its recorded frames and
// follow the trip.
// usage: node arm.mjs REPLAY.html SCREENSHOT_DIR
// Checks: no console error and no network request; in an episode whose head was carried into
// the crate, at the tick the palm is farthest from the pick, most of the arm's shapes show the
// arm's colour at their projected centres, and those centres are elsewhere on the canvas than
// at the trip's first tick (the arm moved). Writes a screenshot of the transport.
import path from "node:path";
import { check, fail, openReplay } from "./check.mjs";

const [page_path, shots] = process.argv.slice(2);
if (!page_path || !shots) {
  console.error("usage: node arm.mjs REPLAY.html SCREENSHOT_DIR");
  process.exit(2);
}

const { browser, page, errors, requests } = await openReplay(page_path);
try {
  check(errors.length === 0 && requests.length === 0, `no console error or request on load (${[...errors, ...requests].join("; ")})`);
  const arm = await page.evaluate(() => window.liftcellViewer.data.arm);
  if (!arm) fail("the page has no arm: record a scene with `arm:`");
  check(arm.shapes.length > 0 && arm.frames.length === arm.joints.length + 2, `the page holds the arm's ${arm.shapes.length} shapes on ${arm.frames.length} frames`);

  const probe = await page.evaluate(() => {
    const v = window.liftcellViewer, eps = v.data.episodes;
    const e = eps.findIndex((e) => e.record && e.record.trip && e.record.trip.delivered);
    if (e < 0) return null;
    v.selectEpisode(e);
    const ticks = eps[e].ticks;
    const tool = (t) => t.arm[t.arm.length - 1];
    const first = ticks.findIndex((t) => t.arm);
    let far = first, best = -1;
    ticks.forEach((t, i) => {
      if (!t.arm) return;
      const p = tool(t), q = tool(ticks[first]), d = Math.hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
      if (d > best) { best = d; far = i; }
    });
    const centres = (i) => { v.seek(i); return v.data.arm.shapes.map((_, k) => v.armShapeScreen(k)); };
    const start = centres(first), there = centres(far);
    const g = document.getElementById("view3d").getContext("2d");
    const colours = there.map((c) => (c ? Array.from(g.getImageData(Math.round(c[0]), Math.round(c[1]), 1, 1).data.slice(0, 3)) : null));
    return { e, far, best, start, there, colours, own: v.armColour };
  });
  if (!probe) fail("the recording holds no episode whose head was carried into the crate");
  check(probe.best > 0.3, `the palm travels ${probe.best.toFixed(2)} m in episode ${probe.e}`);
  // The arm's hue: blue dominant, as its colour is, shaded by the light.
  const armLike = (c) => c && c[2] > c[0] + 25 && c[2] > c[1] + 10 && c[2] > 60;
  const shown = probe.colours.filter(armLike).length;
  check(shown >= probe.colours.length / 2, `the arm's colour at ${shown} of its ${probe.colours.length} shapes' centres (tick ${probe.far})`);
  const movedPx = probe.there.map((c, k) => (c && probe.start[k] ? Math.hypot(c[0] - probe.start[k][0], c[1] - probe.start[k][1]) : 0));
  check(Math.max(...movedPx) > 20, `the arm's shapes move on the canvas with the trip (up to ${Math.max(...movedPx).toFixed(0)} px)`);
  await page.screenshot({ path: path.join(shots, "viewer_arm.png") });
  check(errors.length === 0, `no console error after the checks (${errors.join("; ")})`);
} finally {
  await browser.close();
}
