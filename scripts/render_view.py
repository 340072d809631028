#!/usr/bin/env python3
"""Renders one frame of an rptrack view (.rrd, from ``rptrack track --rrd``) with matplotlib, for a picture
where the rerun viewer cannot run (a headless machine: the viewer needs a GPU) and for docs/view.png.

It reads the file back with rerun's own reader, so the picture shows what the file holds, entity by entity:
the points by ground/background/foreground from above, every cluster's box coloured and labelled as the
view logs it (accepted green, candidate yellow, rejected red, with its track and shape errors), the robots'
model boxes and trajectories, the sensors; beside it, each robot's shape error over the recording.

    python3 scripts/render_view.py VIEW.rrd OUT.png [--time S]

``--time``: seconds from the first frame (default: the frame two thirds in).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np


def read(rrd: Path):
    """Per entity: its static row, and its timed rows as (seconds, row) sorted by time."""
    from rerun.chunk import RrdReader

    static, timed = {}, defaultdict(list)
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch().to_pydict()
        n = chunk.num_rows
        for i in range(n):
            row = {k: v[i] for k, v in batch.items() if k not in ("rerun.controls.RowId", "log_time")}
            if chunk.is_static or "time" not in row:
                static.setdefault(chunk.entity_path, {}).update(row)
            else:
                t = row.pop("time")
                timed[chunk.entity_path].append((t.total_seconds() if hasattr(t, "total_seconds") else float(t), row))
    for rows in timed.values():
        rows.sort(key=lambda r: r[0])
    return static, timed


def latest(rows, t: float):
    """The entity's state at ``t``: its last row at or before it (None once cleared)."""
    best = None
    for when, row in rows:
        if when > t + 1e-9:
            break
        best = None if "Clear:is_recursive" in row else row
    return best


def yaw_of(q) -> float:
    qx, qy, qz, qw = q
    return math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


def box_outline(center, half, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [1, 1]]) * half[:2]
    return corners @ np.array([[c, s], [-s, c]]) + center[:2]


def render(rrd: Path, out: Path, at: float | None = None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    static, timed = read(rrd)
    times = sorted({t for rows in timed.values() for t, _ in rows})
    if not times:
        raise SystemExit(f"{rrd}: no frames in the view")
    t = times[int(len(times) * 2 / 3)] if at is None else times[0] + at
    fig = plt.figure(figsize=(13, 7.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1], height_ratios=[1, 1.3])
    ax = fig.add_subplot(grid[:, 0])
    for name, size in (("ground", 0.3), ("background", 0.5), ("foreground", 2.0)):
        row = latest(timed.get(f"/world/points/{name}", []), t)
        if row and row.get("Points3D:positions"):
            p = np.asarray(row["Points3D:positions"], float)
            color = np.asarray(row["Points3D:colors"][0], float)
            rgb = [((int(color) >> s) & 255) / 255 for s in (24, 16, 8)] if color.ndim == 0 else color[:3] / 255
            ax.scatter(p[:, 0], p[:, 1], s=size, color=rgb, label=f"{name} ({len(p)} points)", linewidths=0)
    lines = []
    row = latest(timed.get("/world/clusters", []), t)
    if row and row.get("Boxes3D:centers"):
        for c, h, q, col, lab in zip(row["Boxes3D:centers"], row["Boxes3D:half_sizes"], row["Boxes3D:quaternions"],
                                     row["Boxes3D:colors"], row["Boxes3D:labels"], strict=True):
            rgb = [((int(col) >> s) & 255) / 255 for s in (24, 16, 8)]
            outline = box_outline(np.asarray(c), np.asarray(h), yaw_of(q))
            ax.plot(outline[:, 0], outline[:, 1], color=rgb, lw=1.5)
            if not lab.startswith("no track"):
                ax.annotate(lab.split(" (")[0], c[:2], xytext=(4, 4), textcoords="offset points", fontsize=7,
                            color=rgb)
            lines.append((rgb, lab))
    for entity, rows in timed.items():
        if entity.startswith("/world/robots/") and entity.endswith("/trajectory"):
            r = latest(rows, t)
            if r:
                strip = np.asarray(r["LineStrips3D:strips"][0], float)
                ax.plot(strip[:, 0], strip[:, 1], color=(0.24, 0.78, 0.35), lw=1, label=f"{entity.split('/')[3]} "
                        "trajectory")
        if entity.startswith("/world/robots/") and entity.endswith("/box"):
            r = latest(rows, t)
            if r:
                outline = box_outline(np.asarray(r["Boxes3D:centers"][0]), np.asarray(r["Boxes3D:half_sizes"][0]),
                                      yaw_of(r["Boxes3D:quaternions"][0]))
                ax.fill(outline[:, 0], outline[:, 1], color=(0.24, 0.78, 0.35), alpha=0.35)
    for entity, row in static.items():
        if entity.startswith("/world/sensors/") and "Transform3D:translation" in row:
            pos = np.asarray(row["Transform3D:translation"][0] if np.ndim(row["Transform3D:translation"]) > 1
                             else row["Transform3D:translation"], float)
            m = np.asarray(row.get("Transform3D:mat3x3", np.eye(3).ravel()), float).reshape(-1)[:9]
            view = m.reshape(3, 3).T[:, 2]  # stored column-major: the third column, the optical axis
            ax.plot(*pos[:2], marker="^", color="k", ms=9)
            ax.arrow(pos[0], pos[1], 0.5 * view[0], 0.5 * view[1], width=0.01, head_width=0.08, color="k")
            ax.annotate(entity.split("/")[-1], pos[:2], xytext=(6, -10), textcoords="offset points", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8, markerscale=6)
    ax.set_title(f"{rrd.name}: seen from above at +{t - times[0]:.1f} s")
    ax2 = fig.add_subplot(grid[0, 1])
    for entity, rows in timed.items():
        if entity.startswith("/robots/") and entity.endswith("/shape_error"):
            ts = [w - times[0] for w, _ in rows]
            vs = [r["Scalars:scalars"][0] for _, r in rows]
            ax2.plot(ts, vs, ".-", ms=3, label=f"{entity.split('/')[2]}: accepted cluster")
    ax2.axvline(t - times[0], color="grey", lw=0.8)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("shape error vs model")
    ax2.set_title("fit of the robot's cluster to its model")
    ax2.legend(fontsize=8)
    ax3 = fig.add_subplot(grid[1, 1])
    ax3.axis("off")
    ax3.set_title(f"clusters at +{t - times[0]:.1f} s (track, points: shape error per model)", fontsize=10)
    def points(label: str) -> int:
        return int(label.split("(", 1)[1].split(" pts")[0]) if " pts)" in label else 0

    shown = sorted(lines, key=lambda x: (x[1].startswith("no track"), -points(x[1])))[:14]
    for k, (rgb, lab) in enumerate(shown):
        ax3.text(0.0, 0.95 - 0.068 * k, lab, color=rgb, fontsize=8, family="monospace", transform=ax3.transAxes)
    if len(lines) > len(shown):
        ax3.text(0.0, 0.95 - 0.068 * len(shown), f"... and {len(lines) - len(shown)} more", fontsize=8,
                 transform=ax3.transAxes)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out} (frame at +{t - times[0]:.1f} s of {times[-1] - times[0]:.1f} s)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--time", type=float, default=None, help="seconds from the first frame")
    args = ap.parse_args(argv)
    if not args.rrd.is_file():
        raise SystemExit(f"{args.rrd}: no such file")
    render(args.rrd, args.out, args.time)
    return 0


if __name__ == "__main__":
    sys.exit(main())
