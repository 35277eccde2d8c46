#!/usr/bin/env python3
"""sweep.md and sweep.svg of scripts/pick_place_sweep.sh's results (standard library only):
against the trip's peak palm acceleration, for LIFT (last 30 episodes) and each constant
force, the share of heads held through the trip and the share delivered (in the crate and
unbruised: the cell's success), and LIFT's applied/minimal force.

    python3 scripts/pick_place_sweep_figure.py OUT_DIR
"""
import csv
import json
import statistics
import sys
from pathlib import Path

out = Path(sys.argv[1])


def lift_held_last(episodes_csv, window):
    """LIFT's held share over each roll-out's last `window` episodes, mean over roll-outs."""
    by_rollout = {}
    with open(episodes_csv) as f:
        for r in csv.DictReader(f):
            by_rollout.setdefault(r["rollout"], []).append(r["reason"] == "held")
    return statistics.mean(sum(v[-window:]) / len(v[-window:]) for v in by_rollout.values())


rows = []
for a in ("a1", "a3", "a6"):
    trip = json.loads((out / a / "trip" / "trip.json").read_text())
    lift = json.loads((out / a / "lift" / "summary.json").read_text())
    sweep = json.loads((out / a / "force_sweep.json").read_text())
    held = lift_held_last(out / a / "lift" / "episodes.csv", lift["success_window"])
    rows.append({
        "name": a,
        "peak": trip["peak_acceleration_m_s2"],
        "load": trip["peak_load_factor"],
        "trip_s": trip["duration_s"],
        "lift_last": lift["success_last_window"]["mean"],
        "lift_last_std": lift["success_last_window"]["std"],
        "lift_first": lift["success_first_window"]["mean"],
        "ratio": lift["force_over_minimum"]["mean"],
        "ratio_std": lift["force_over_minimum"]["std"],
        "ratio_first": lift["force_over_minimum_first_window"]["mean"],
        "damage": lift["damage_rate_last_window"],
        "lift_held": held,
        "constant": {f["desired_force_n"]: f["held"] for f in sweep["forces"]},
        "constant_success": {f["desired_force_n"]: f["success"] for f in sweep["forces"]},
    })
forces = sorted(rows[0]["constant"])
lines = [
    "| trip | peak palm acceleration | peak load factor (g − a)/g | trip | LIFT delivered unbruised, first 30 | LIFT delivered unbruised, last 30 | LIFT held, last 30 | LIFT applied/minimal force | LIFT damage (last 30) | "
    + " | ".join(f"constant {f:g} N held / delivered unbruised" for f in forces) + " |",
    "|---|---|---|---|---|---|---|---|---|" + "---|" * len(forces),
]
for r in rows:
    lines.append(
        f"| {r['name']} | {r['peak']:.2f} m/s² | {r['load']:.3f} | {r['trip_s']:.2f} s | {r['lift_first']:.3f} | {r['lift_last']:.3f} ± {r['lift_last_std']:.3f} | "
        f"{r['lift_held']:.3f} | {r['ratio']:.2f} | {r['damage']:.3f} | "
        + " | ".join(f"{100 * r['constant'][f]:.0f} % / {100 * r['constant_success'][f]:.0f} %" for f in forces) + " |"
    )
(out / "sweep.md").write_text("\n".join(lines) + "\n")
(out / "sweep.json").write_text(json.dumps(rows, indent=1) + "\n")

# The figure: left, the shares of heads (0–1) against the peak acceleration; right, LIFT's
# applied/minimal force (held episodes, against the friction limit under the trip's load).
PW, W, H, L, R, T, B = 900, 1290, 440, 70, 210, 40, 60
xmax = max(r["peak"] for r in rows) * 1.1
X = lambda v: L + (PW - L - R) * v / xmax  # noqa: E731
Y = lambda v: H - B - (H - T - B) * v  # noqa: E731
colours = ["#c0392b", "#2471a3", "#27ae60", "#8e44ad"]
# Solid: delivered (in the crate, unbruised); dashed: held through the trip.
series = [("LIFT, last 30", [r["lift_last"] for r in rows], [r["lift_held"] for r in rows])] + [
    (f"constant {f:g} N", [r["constant_success"][f] for r in rows], [r["constant"][f] for r in rows]) for f in forces
]
svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="13">',
       f'<rect width="{W}" height="{H}" fill="white"/>',
       f'<text x="{PW / 2 - 60}" y="22" font-size="16" text-anchor="middle">Heads held (dashed) and delivered unbruised (solid) against the trip\'s peak acceleration</text>']
for k in range(6):
    v = k / 5
    svg.append(f'<line x1="{L}" y1="{Y(v)}" x2="{PW - R}" y2="{Y(v)}" stroke="#ddd"/><text x="{L - 8}" y="{Y(v) + 4}" text-anchor="end">{v:.1f}</text>')
for k in range(0, int(xmax) + 1):
    svg.append(f'<line x1="{X(k)}" y1="{T}" x2="{X(k)}" y2="{H - B}" stroke="#eee"/><text x="{X(k)}" y="{H - B + 18}" text-anchor="middle">{k}</text>')
svg.append(f'<text x="{(L + PW - R) / 2}" y="{H - 18}" text-anchor="middle">peak palm acceleration (m/s²)</text>')
svg.append(f'<text x="18" y="{(T + H - B) / 2}" transform="rotate(-90 18 {(T + H - B) / 2})" text-anchor="middle">share of heads</text>')
for i, (label, ys, held) in enumerate(series):
    c = colours[i % len(colours)]
    for values, dash in ((ys, ""), (held, ' stroke-dasharray="6 4"')):
        pts = " ".join(f"{X(r['peak']):.1f},{Y(y):.1f}" for r, y in zip(rows, values))
        svg.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="2.5"{dash}/>')
        for r, y in zip(rows, values):
            svg.append(f'<circle cx="{X(r["peak"]):.1f}" cy="{Y(y):.1f}" r="4" fill="{c}"/>')
    svg.append(f'<line x1="{PW - R + 12}" y1="{T + 20 + 20 * i}" x2="{PW - R + 32}" y2="{T + 20 + 20 * i}" stroke="{c}" stroke-width="2.5"/><text x="{PW - R + 38}" y="{T + 24 + 20 * i}">{label}</text>')
# The right panel: LIFT's applied/minimal force, first window (dashed) and last (solid, ± std).
x0, x1 = PW + 60, W - 20
lo, hi = 1.0, max(max(r["ratio_first"], r["ratio"] + r["ratio_std"]) for r in rows) * 1.05
X2 = lambda v: x0 + (x1 - x0) * v / xmax  # noqa: E731
Y2 = lambda v: H - B - (H - T - B) * (v - lo) / (hi - lo)  # noqa: E731
svg.append(f'<text x="{(x0 + x1) / 2}" y="22" font-size="16" text-anchor="middle">LIFT\'s applied / minimal force</text>')
for k in range(6):
    v = lo + (hi - lo) * k / 5
    svg.append(f'<line x1="{x0}" y1="{Y2(v)}" x2="{x1}" y2="{Y2(v)}" stroke="#ddd"/><text x="{x0 - 8}" y="{Y2(v) + 4}" text-anchor="end">{v:.2f}</text>')
for k in range(0, int(xmax) + 1):
    svg.append(f'<text x="{X2(k)}" y="{H - B + 18}" text-anchor="middle">{k}</text>')
svg.append(f'<text x="{(x0 + x1) / 2}" y="{H - 18}" text-anchor="middle">peak palm acceleration (m/s²)</text>')
for key, dash, label, dy in (("ratio_first", ' stroke-dasharray="6 4"', "first 30 episodes", 0), ("ratio", "", "last 30 episodes (± std)", 20)):
    pts = " ".join(f"{X2(r['peak']):.1f},{Y2(r[key]):.1f}" for r in rows)
    svg.append(f'<polyline points="{pts}" fill="none" stroke="#c0392b" stroke-width="2.5"{dash}/>')
    for r in rows:
        svg.append(f'<circle cx="{X2(r["peak"]):.1f}" cy="{Y2(r[key]):.1f}" r="4" fill="#c0392b"/>')
    svg.append(f'<line x1="{x1 - 190}" y1="{T + 20 + dy}" x2="{x1 - 170}" y2="{T + 20 + dy}" stroke="#c0392b" stroke-width="2.5"{dash}/><text x="{x1 - 164}" y="{T + 24 + dy}">{label}</text>')
for r in rows:
    svg.append(f'<line x1="{X2(r["peak"]):.1f}" y1="{Y2(r["ratio"] - r["ratio_std"]):.1f}" x2="{X2(r["peak"]):.1f}" y2="{Y2(r["ratio"] + r["ratio_std"]):.1f}" stroke="#c0392b"/>')
svg.append("</svg>")
(out / "sweep.svg").write_text("\n".join(svg) + "\n")
print((out / "sweep.md").read_text())
