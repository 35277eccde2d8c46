// liftcell's episode viewer: a canvas renderer written for this page (no library). It reads
// the data block, draws the hand's boxes, the food, the support and, with an arm, the arm's
// cylinders and the crate in 3-D (drag to orbit,
// wheel to zoom), the six pads' texels as heatmaps, the forces over time, and the vision
// stages, all following one tick cursor. `window.liftcellViewer` exposes the state and a few
// geometric helpers, for the browser test.
"use strict";
(function () {
  const DATA = JSON.parse(document.getElementById("liftcell-data").textContent);
  const FOOD_COLOURS = { lettuce: [70, 170, 60], courgette: [40, 110, 40], "bell-pepper": [210, 40, 30] };
  const PHASE_COLOURS = { Idle: "rgba(120,120,120,0.10)", Approaching: "rgba(180,120,255,0.16)", Closing: "rgba(80,140,255,0.16)", Holding: "rgba(80,220,120,0.16)", Opening: "rgba(255,170,60,0.16)" };
  const $ = (id) => document.getElementById(id);
  const state = { episode: 0, tick: 0, playing: false, speed: 1, az: -0.9, el: 0.35, dist: 0.75, frames: 0 };

  // --- small vector helpers ---------------------------------------------------------------
  const qrot = (q, v) => {
    const [x, y, z, w] = q;
    const [vx, vy, vz] = v;
    const tx = 2 * (y * vz - z * vy), ty = 2 * (z * vx - x * vz), tz = 2 * (x * vy - y * vx);
    return [vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx)];
  };
  const qmul = (a, b) => [
    a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
    a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
    a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
    a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
  ];
  const compose = (p, c) => { const r = qrot(p.slice(3), c.slice(0, 3)); return [p[0] + r[0], p[1] + r[1], p[2] + r[2], ...qmul(p.slice(3), c.slice(3))]; };
  const apply = (p, v) => { const r = qrot(p.slice(3), v); return [p[0] + r[0], p[1] + r[1], p[2] + r[2]]; };
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => { const l = Math.hypot(...a) || 1; return a.map((v) => v / l); };

  const ep = () => DATA.episodes[state.episode];
  const tk = () => ep().ticks[Math.min(state.tick, ep().ticks.length - 1)];

  // --- 3-D view ----------------------------------------------------------------------------
  const c3 = $("view3d"), g3 = c3.getContext("2d");
  const ARM_COLOUR = [80, 130, 200], CRATE_COLOUR = [150, 110, 70], SUPPORT_COLOUR = [70, 76, 86];
  // With an arm the view takes in the whole cell: the pick, the arm's base and the crate.
  let target = [0, 0, 0.3];
  if (DATA.arm) {
    const base = (DATA.episodes[0].ticks.find((t) => t.arm) || { arm: [[0, 0, 0]] }).arm[0], box = DATA.arm.crate[0];
    const pts = [[0, 0, 0.3], base.slice(0, 3), box ? box.centre : [0, 0, 0.3]];
    target = [0, 1, 2].map((k) => pts.reduce((s, p) => s + p[k], 0) / pts.length);
    state.dist = 2.2;
  }
  function camera() {
    const eye = [target[0] + state.dist * Math.cos(state.el) * Math.cos(state.az), target[1] + state.dist * Math.cos(state.el) * Math.sin(state.az), target[2] + state.dist * Math.sin(state.el)];
    const f = norm(sub(target, eye)), r = norm(cross(f, [0, 0, 1])), u = cross(r, f);
    return { eye, f, r, u, focal: 1.4 * c3.height };
  }
  function project(cam, p) {
    const d = sub(p, cam.eye), z = dot(d, cam.f);
    if (z < 1e-3) return null;
    return [c3.width / 2 + (cam.focal * dot(d, cam.r)) / z, c3.height / 2 - (cam.focal * dot(d, cam.u)) / z, z];
  }
  const BOX_FACES = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
  function boxPolys(pose, size, colour, out) {
    const h = size.map((s) => s / 2), corners = [];
    for (let i = 0; i < 8; i++) corners.push(apply(pose, [(i & 1 ? 1 : -1) * h[0], (i & 2 ? 1 : -1) * h[1], (i & 4 ? 1 : -1) * h[2]]));
    for (const f of BOX_FACES) out.push({ pts: f.map((i) => corners[i]), colour });
  }
  // A cylinder along its frame's z axis, `n` segments round, with both caps.
  function cylinderPolys(pose, r, l, colour, out) {
    const n = 14, rings = [-l / 2, l / 2].map((z) => Array.from({ length: n }, (_, j) => apply(pose, [r * Math.cos((2 * Math.PI * j) / n), r * Math.sin((2 * Math.PI * j) / n), z])));
    for (let j = 0; j < n; j++) out.push({ pts: [rings[0][j], rings[0][(j + 1) % n], rings[1][(j + 1) % n], rings[1][j]], colour });
    for (const ring of rings) out.push({ pts: ring, colour });
  }
  // A sphere as latitude-longitude quads.
  function spherePolys(pose, r, colour, out) {
    const n = 10, at = (i, j) => { const th = (Math.PI * i) / n, ph = (2 * Math.PI * j) / n; return apply(pose, [r * Math.sin(th) * Math.cos(ph), r * Math.sin(th) * Math.sin(ph), r * Math.cos(th)]); };
    for (let i = 0; i < n; i++) for (let j = 0; j < n; j++) out.push({ pts: [at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)], colour });
  }
  // The arm's URDF collision shapes on its recorded frames, the support and the crate.
  function armPolys(t, out) {
    if (!DATA.arm) return;
    for (const b of DATA.arm.support) boxPolys([...b.centre, 0, 0, 0, 1], b.size, SUPPORT_COLOUR, out);
    for (const b of DATA.arm.crate) boxPolys([...b.centre, 0, 0, 0, 1], b.size, CRATE_COLOUR, out);
    if (!t.arm) return;
    for (const s of DATA.arm.shapes) {
      const frame = t.arm[s.frame];
      if (!frame) continue;
      const pose = compose(frame, s.pose), kind = Object.keys(s.shape)[0], v = s.shape[kind];
      if (kind === "cylinder") cylinderPolys(pose, v[0], v[1], ARM_COLOUR, out);
      else if (kind === "box") boxPolys(pose, v, ARM_COLOUR, out);
      else if (kind === "sphere") spherePolys(pose, v, ARM_COLOUR, out);
    }
  }
  // The food as quads around its body y axis (length), `n` segments round.
  function foodPolys(pose, shape, colour, out) {
    const kind = Object.keys(shape)[0], s = shape[kind], n = 18, rings = [];
    const L = s.length_m, half = L / 2;
    const radius = (t) => {
      if (kind === "Cylinder") return [s.radius_m, s.radius_m];
      if (kind === "Capsule") { const r = s.radius_m, a = Math.abs(t) - (half - r); return a <= 0 ? [r, r] : Array(2).fill(Math.sqrt(Math.max(r * r - a * a, 0))); }
      const k = Math.sqrt(Math.max(1 - (t / half) ** 2, 0)); return [(s.width_m / 2) * k, (s.height_m / 2) * k];
    };
    const steps = kind === "Cylinder" ? [-half, half] : Array.from({ length: 13 }, (_, i) => -half + (L * i) / 12);
    for (const y of steps) {
      const [a, b] = radius(y), ring = [];
      for (let j = 0; j < n; j++) { const t = (2 * Math.PI * j) / n; ring.push(apply(pose, [a * Math.cos(t), y, b * Math.sin(t)])); }
      rings.push(ring);
    }
    for (let i = 0; i + 1 < rings.length; i++) for (let j = 0; j < n; j++) out.push({ pts: [rings[i][j], rings[i][(j + 1) % n], rings[i + 1][(j + 1) % n], rings[i + 1][j]], colour });
    if (kind === "Cylinder") for (const ring of [rings[0], rings[rings.length - 1]]) out.push({ pts: ring, colour });
  }
  function draw3d() {
    const cam = camera(), t = tk(), polys = [];
    g3.fillStyle = "#0f1216"; g3.fillRect(0, 0, c3.width, c3.height);
    // The support (z = 0) as a grid.
    g3.strokeStyle = "#2a3039"; g3.lineWidth = 1;
    for (let i = -5; i <= 5; i++) for (const [a, b] of [[[i * 0.05, -0.25, 0], [i * 0.05, 0.25, 0]], [[-0.25, i * 0.05, 0], [0.25, i * 0.05, 0]]]) {
      const p = project(cam, a), q = project(cam, b);
      if (p && q) { g3.beginPath(); g3.moveTo(p[0], p[1]); g3.lineTo(q[0], q[1]); g3.stroke(); }
    }
    // The camera: a small box and its line of sight.
    const cp = DATA.camera.position, cl = DATA.camera.look_at;
    if (cp && cp.length === 3) {
      boxPolys([...cp, 0, 0, 0, 1], [0.09, 0.025, 0.025], [120, 130, 150], polys);
      const p = project(cam, cp), q = project(cam, cl);
      if (p && q) { g3.strokeStyle = "#55606e"; g3.setLineDash([4, 4]); g3.beginPath(); g3.moveTo(p[0], p[1]); g3.lineTo(q[0], q[1]); g3.stroke(); g3.setLineDash([]); }
    }
    DATA.links.forEach((link, i) => {
      const pose = t.links[i];
      if (!pose) return;
      const colour = link.pad !== null && link.pad !== undefined ? [200, 170, 60] : [150, 158, 170];
      for (const [o, size] of link.boxes) boxPolys(compose(pose, o), size, colour, polys);
    });
    armPolys(t, polys);
    const obj = ep().object;
    if (t.obj) foodPolys(t.obj, obj.shape, FOOD_COLOURS[obj.food] || [90, 170, 90], polys);
    const light = norm([0.3, -0.5, 0.8]);
    const drawn = [];
    for (const p of polys) {
      const pr = p.pts.map((v) => project(cam, v));
      if (pr.some((v) => !v)) continue;
      const n = norm(cross(sub(p.pts[1], p.pts[0]), sub(p.pts[2], p.pts[0])));
      const shade = 0.45 + 0.55 * Math.abs(dot(n, light));
      drawn.push({ pr, depth: pr.reduce((s, v) => s + v[2], 0) / pr.length, fill: `rgb(${p.colour.map((c) => Math.round(c * shade)).join(",")})` });
    }
    drawn.sort((a, b) => b.depth - a.depth);
    for (const d of drawn) {
      g3.fillStyle = d.fill; g3.beginPath(); g3.moveTo(d.pr[0][0], d.pr[0][1]);
      for (const v of d.pr.slice(1)) g3.lineTo(v[0], v[1]);
      g3.closePath(); g3.fill();
    }
    // Contact forces: an arrow from each distal pad along its inward normal, 1 cm per 2 N.
    const forces = [t.f[3], t.f[4]];
    (t.faces || []).forEach((face, k) => {
      const f = forces[k];
      if (!(f > 0.05)) return;
      const a = face.slice(0, 3), b = [a[0] + face[3] * f * 0.005, a[1] + face[4] * f * 0.005, a[2] + face[5] * f * 0.005];
      const p = project(cam, a), q = project(cam, b);
      if (!p || !q) return;
      g3.strokeStyle = "#ff5db1"; g3.fillStyle = "#ff5db1"; g3.lineWidth = 2.5;
      g3.beginPath(); g3.moveTo(p[0], p[1]); g3.lineTo(q[0], q[1]); g3.stroke();
      const ang = Math.atan2(q[1] - p[1], q[0] - p[0]);
      g3.beginPath(); g3.moveTo(q[0], q[1]);
      g3.lineTo(q[0] - 8 * Math.cos(ang - 0.4), q[1] - 8 * Math.sin(ang - 0.4));
      g3.lineTo(q[0] - 8 * Math.cos(ang + 0.4), q[1] - 8 * Math.sin(ang + 0.4));
      g3.fill(); g3.lineWidth = 1;
    });
  }
  let drag = null;
  c3.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; c3.style.cursor = "grabbing"; });
  window.addEventListener("mouseup", () => { drag = null; c3.style.cursor = "grab"; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    state.az -= (e.clientX - drag[0]) * 0.01;
    state.el = Math.max(-1.4, Math.min(1.4, state.el + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY]; render();
  });
  c3.addEventListener("wheel", (e) => { e.preventDefault(); state.dist = Math.max(0.15, Math.min(3, state.dist * Math.exp(e.deltaY * 0.001))); render(); }, { passive: false });

  // --- tactile heatmaps --------------------------------------------------------------------
  const CELL = 11;
  const padCanvases = [];
  const FINGERS = [["finger 1", 1, 0], ["finger 2", 3, 2], ["finger 3", 5, 4]];
  function colourMap(x) {
    // Dark blue → cyan → yellow → red, x in [0, 1].
    const stops = [[20, 30, 70], [30, 150, 200], [250, 220, 60], [230, 40, 30]];
    const s = Math.max(0, Math.min(0.9999, x)) * (stops.length - 1), i = Math.floor(s), f = s - i;
    return stops[i].map((c, k) => Math.round(c + f * (stops[i + 1][k] - c)));
  }
  function buildPads() {
    const host = $("pads");
    for (const [name, distal, proximal] of FINGERS) {
      const col = document.createElement("div"); col.className = "finger";
      const label = document.createElement("div"); label.textContent = name; col.appendChild(label);
      for (const m of [distal, proximal]) {
        const [cx, cy] = DATA.pad_cells[m], c = document.createElement("canvas");
        c.width = cx * CELL; c.height = cy * CELL; c.id = `pad${m}`; c.title = `pad ${m} (${m % 2 ? "distal" : "proximal"}), ${cx} × ${cy}`;
        col.appendChild(c); padCanvases[m] = c;
      }
      host.appendChild(col);
    }
    const bar = document.createElement("canvas"); bar.id = "colourbar"; bar.width = 60; bar.height = 14 * CELL;
    host.appendChild(bar);
  }
  function padScaleKpa() {
    let max = 0;
    for (const t of ep().ticks) for (const p of t.pads) for (const v of p) if (v > max) max = v;
    return Math.max(1, (max * DATA.pa_per_count) / 1000);
  }
  function drawPads() {
    const t = tk(), maxKpa = state.padMax;
    t.pads.forEach((texels, m) => {
      const c = padCanvases[m]; if (!c) return;
      const g = c.getContext("2d"), [cx] = DATA.pad_cells[m];
      texels.forEach((v, i) => {
        const x = i % cx, y = Math.floor(i / cx);
        g.fillStyle = v > 0 ? `rgb(${colourMap((v * DATA.pa_per_count) / 1000 / maxKpa).join(",")})` : "#181c22";
        g.fillRect(x * CELL, y * CELL, CELL - 1, CELL - 1);
      });
    });
    const bar = $("colourbar"), g = bar.getContext("2d");
    g.clearRect(0, 0, bar.width, bar.height);
    for (let y = 0; y < bar.height - 20; y++) { g.fillStyle = `rgb(${colourMap(1 - y / (bar.height - 20)).join(",")})`; g.fillRect(0, y + 10, 12, 1); }
    g.fillStyle = "#dde3ea"; g.font = "10px sans-serif";
    g.fillText(`${maxKpa.toFixed(0)} kPa`, 15, 14); g.fillText("0", 15, bar.height - 8);
  }

  // --- force plot --------------------------------------------------------------------------
  const cp = $("plot"), gp = cp.getContext("2d");
  // Drawn in this order: the grasp force over the two fingers it averages.
  const SERIES = [["left finger", 3, "#90be6d", []], ["right finger", 4, "#b5838d", []], ["F̃_g (FA-I)", 2, "#f72585", []], ["F_g (SA-I)", 1, "#4cc9f0", []], ["desired F", 0, "#ffd166", [6, 3]]];
  // Text goes in as text, never as markup: a recording's strings cannot run in this page.
  const swatch = (label, colour, height) => {
    const s = document.createElement("span"), i = document.createElement("i");
    i.style.background = colour;
    if (height) i.style.height = height;
    s.append(i, label);
    return s;
  };
  $("legend").replaceChildren(
    ...SERIES.map(([n, , c]) => swatch(n, c)),
    ...Object.entries(PHASE_COLOURS).filter(([p]) => DATA.arm || p !== "Approaching").map(([p, c]) => swatch(p, c.replace(/0\.1\d\)/, "0.8)"), "10px")),
  );
  const PLOT = { l: 42, r: 10, t: 8, b: 22 };
  function plotX(i) { const n = Math.max(1, ep().ticks.length - 1); return PLOT.l + ((cp.width - PLOT.l - PLOT.r) * i) / n; }
  function drawPlot() {
    const ticks = ep().ticks, W = cp.width, H = cp.height;
    gp.fillStyle = "#1e232a"; gp.fillRect(0, 0, W, H);
    let ymax = 1;
    for (const t of ticks) for (const k of [0, 1, 2, 3, 4]) ymax = Math.max(ymax, t.f[k]);
    ymax *= 1.1;
    const y = (v) => H - PLOT.b - ((H - PLOT.t - PLOT.b) * v) / ymax;
    // Phase bands.
    let start = 0;
    for (let i = 1; i <= ticks.length; i++) {
      if (i === ticks.length || ticks[i].phase !== ticks[start].phase) {
        gp.fillStyle = PHASE_COLOURS[ticks[start].phase] || "transparent";
        gp.fillRect(plotX(start), PLOT.t, plotX(i - 1) - plotX(start) + 1, H - PLOT.t - PLOT.b);
        start = i;
      }
    }
    gp.strokeStyle = "#3a434e"; gp.fillStyle = "#8b96a3"; gp.font = "10px sans-serif";
    for (let v = 0; v <= ymax; v += ymax > 40 ? 10 : 5) { gp.beginPath(); gp.moveTo(PLOT.l, y(v)); gp.lineTo(W - PLOT.r, y(v)); gp.stroke(); gp.fillText(`${v} N`, 4, y(v) + 3); }
    gp.fillText(`tick →  (${DATA.rate_hz} Hz)`, W / 2 - 30, H - 6);
    for (const [, k, colour, dash] of SERIES) {
      gp.strokeStyle = colour; gp.setLineDash(dash); gp.lineWidth = 1.5; gp.beginPath();
      ticks.forEach((t, i) => (i ? gp.lineTo(plotX(i), y(t.f[k])) : gp.moveTo(plotX(i), y(t.f[k]))));
      gp.stroke();
    }
    gp.setLineDash([]); gp.lineWidth = 1;
    gp.strokeStyle = "#ffffff"; gp.beginPath(); gp.moveTo(plotX(state.tick), PLOT.t); gp.lineTo(plotX(state.tick), H - PLOT.b); gp.stroke();
  }
  cp.addEventListener("click", (e) => {
    const r = cp.getBoundingClientRect(), x = ((e.clientX - r.left) * cp.width) / r.width;
    seek(Math.round(((x - PLOT.l) / (cp.width - PLOT.l - PLOT.r)) * (ep().ticks.length - 1)));
  });

  // --- header, vision, episode list --------------------------------------------------------
  function header() {
    const e = ep(), o = e.object, r = e.record;
    const feats = r && e.feature_names ? e.feature_names.map((n, i) => `${n} ${Number(r.features[i]).toFixed(1)} mm`).join(", ") : "–";
    const span = (text, cls, id) => {
      const x = document.createElement("span");
      x.textContent = text;
      if (cls) x.className = cls;
      if (id) x.id = id;
      return x;
    };
    const outcome = span("", null, "h-outcome");
    if (!r) outcome.textContent = "running";
    else if (r.trip && r.reason === "held") {
      // With an arm: held through the trip, then set down in the crate and unbruised or not.
      if (r.success) outcome.append(span("delivered", "ok"));
      else outcome.append(span(r.trip.delivered ? "delivered bruised" : "held, not in the crate", "bad"));
    } else if (r.success) outcome.append(span("held", "ok"));
    else outcome.append(span("not held", "bad"), ` (${r.reason})`);
    $("summary").replaceChildren(
      span(String(o.food), null, "h-food"),
      span(`scale ${Number(o.scale).toFixed(3)}`),
      span(`${Number(o.mass_kg).toFixed(3)} kg, μ ${o.friction}`),
      span(`features: ${feats}`),
      span(`initial action ${r ? r.initial_action : "–"} (${r ? Number(r.initial_force_n).toFixed(2) : "–"} N)`),
      outcome,
    );
    $("title").textContent = `${DATA.title} — episode ${e.episode}`;
  }
  function vision() {
    const v = ep().vision, host = $("vision"), res = $("vision-result");
    host.replaceChildren(); res.textContent = "";
    if (!v) { host.textContent = "no depth frames recorded for this episode (features: GroundTruth)"; return; }
    for (const [key, caption] of [["reference", "reference depth"], ["object", "object depth"], ["difference", "difference"], ["threshold", "thresholded"], ["contour", "contour, principal axis, a b c"]]) {
      if (!v.images[key]) continue;
      const f = document.createElement("figure"), img = document.createElement("img"), c = document.createElement("figcaption");
      img.src = v.images[key]; img.alt = caption; c.textContent = caption; f.append(img, c); host.appendChild(f);
    }
    const r = v.result;
    res.textContent = r && r.error ? `vision failed: ${r.error}` : r ? `l_a ${r.l_a_mm.toFixed(1)} mm, w_a ${r.w_a_mm.toFixed(1)} mm, w_b ${r.w_b_mm.toFixed(1)}, w_c ${r.w_c_mm.toFixed(1)}, h_a ${r.h_a_mm.toFixed(1)} mm, angle ${((r.angle_rad * 180) / Math.PI).toFixed(1)}°` : "";
  }
  const sel = $("episode");
  DATA.episodes.forEach((e, i) => { const o = document.createElement("option"); o.value = i; o.textContent = `${e.episode}: ${e.object.food}${e.record ? (e.record.success ? (e.record.trip ? " (delivered)" : " (held)") : " (" + (e.record.reason === "held" && e.record.trip ? "bruised" : e.record.reason) + ")") : ""}`; sel.appendChild(o); });
  sel.addEventListener("change", () => selectEpisode(Number(sel.value)));

  // --- time --------------------------------------------------------------------------------
  const scrub = $("scrub");
  function render() {
    draw3d(); drawPads(); drawPlot();
    $("tick").textContent = `${state.tick} / ${ep().ticks.length - 1} · ${tk().phase}`;
    scrub.value = state.tick;
    state.frames++;
  }
  function seek(i) { state.tick = Math.max(0, Math.min(ep().ticks.length - 1, i)); render(); }
  function selectEpisode(i) {
    state.episode = i; state.tick = 0; sel.value = i;
    scrub.max = ep().ticks.length - 1; state.padMax = padScaleKpa();
    header(); vision(); render();
  }
  scrub.addEventListener("input", () => seek(Number(scrub.value)));
  $("back").onclick = () => seek(state.tick - 1);
  $("fwd").onclick = () => seek(state.tick + 1);
  $("speed").onchange = (e) => { state.speed = Number(e.target.value); };
  let last = null, carry = 0;
  function loop(now) {
    if (!state.playing) { last = null; return; }
    if (last !== null) {
      carry += ((now - last) / 1000) * DATA.rate_hz * state.speed;
      const steps = Math.floor(carry);
      if (steps > 0) {
        carry -= steps;
        if (state.tick + steps >= ep().ticks.length - 1) { state.tick = ep().ticks.length - 1; state.playing = false; $("play").textContent = "▶"; }
        else state.tick += steps;
      }
    }
    last = now; render();
    requestAnimationFrame(loop);
  }
  function togglePlay() {
    state.playing = !state.playing; $("play").textContent = state.playing ? "⏸" : "▶";
    if (state.playing) { if (state.tick >= ep().ticks.length - 1) state.tick = 0; requestAnimationFrame(loop); }
  }
  $("play").onclick = togglePlay;
  window.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT") return;
    const speeds = [0.25, 0.5, 1, 2, 4];
    if (e.key === " ") { e.preventDefault(); togglePlay(); }
    else if (e.key === "ArrowLeft") seek(state.tick - 1);
    else if (e.key === "ArrowRight") seek(state.tick + 1);
    else if (e.key === "Home") seek(0);
    else if (e.key === "End") seek(ep().ticks.length - 1);
    else if (e.key === "[" || e.key === "]") {
      const i = Math.max(0, Math.min(4, speeds.indexOf(state.speed) + (e.key === "]" ? 1 : -1)));
      state.speed = speeds[i]; $("speed").value = String(speeds[i]);
    }
  });

  buildPads();
  selectEpisode(0);
  window.liftcellViewer = {
    state, seek, selectEpisode, togglePlay, data: DATA,
    // Canvas-pixel centre of texel `i` of pad `m`.
    texelCentre(m, i) { const [cx] = DATA.pad_cells[m]; return [(i % cx) * CELL + CELL / 2, Math.floor(i / cx) * CELL + CELL / 2]; },
    // Where the object's centre is drawn in the 3-D canvas, or null.
    objectScreen() { const t = tk(); return t.obj ? project(camera(), t.obj.slice(0, 3)).slice(0, 2) : null; },
    foodColour() { return FOOD_COLOURS[ep().object.food] || [90, 170, 90]; },
    // Where the centre of the arm's shape `k` is drawn at this tick, or null (no arm).
    armShapeScreen(k) {
      const t = tk(), s = DATA.arm && DATA.arm.shapes[k];
      if (!s || !t.arm || !t.arm[s.frame]) return null;
      const p = project(camera(), compose(t.arm[s.frame], s.pose).slice(0, 3));
      return p ? p.slice(0, 2) : null;
    },
    armColour: ARM_COLOUR,
  };
})();
