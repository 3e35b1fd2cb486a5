#!/usr/bin/python3
"""Terrain statistics of a saved landing map's cell heights, inside a disc and outside it.

  tools/map-terrain-stats.py MAP_DIR --disc X Y R [--json]

For every cell with a height whose 3 x 3 neighbourhood holds at least 5 heights, fits the
least-squares plane z = a dx + b dy + c to those heights and reports, as percentiles 50/90/99,
the plane's slope (degrees) and the largest height residual (cm). Cells whose centre lies
within R metres of (X, Y) form the "disc" group, all others the "outside" group. Used in
docs/benchmarks.md to show that the outdoor field's rough patch is not resolved by the stereo
heights (same distributions inside and outside it).

MAP_DIR holds map.logodds as written by the map_report stage or `alight map` (the lossless
sidecar: magic ALGTLOD1, version, width, height, min cell x/y, cell size, log-odds scale, then
int16 log-odds and int16 heights in cm, -32768 = none). Needs python3-numpy
(tools/setup.sh --train installs it).
"""
import argparse
import json
import struct
import sys

import numpy as np

UNKNOWN = -32768
MAGIC = b"ALGTLOD1"


def read_heights(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != MAGIC:
        sys.exit(f"{path}: not an alight map.logodds file (bad magic)")
    version, w, h, min_x, min_y = struct.unpack_from("<Iiiii", data, 8)
    if version != 1 or w <= 0 or h <= 0:
        sys.exit(f"{path}: unsupported version {version} or size {w} x {h}")
    (cell_m,) = struct.unpack_from("<d", data, 28)
    offset = 28 + 8 + 4  # cell size (double) and log-odds scale (float)
    need = offset + 4 * w * h
    if len(data) < need:
        sys.exit(f"{path}: truncated ({len(data)} bytes, need {need})")
    heights = np.frombuffer(data, np.int16, w * h, offset + 2 * w * h).reshape(h, w)
    return heights.astype(float), min_x, min_y, cell_m


def plane_stats(heights_cm, cell_cm):
    """Slope (deg) and worst residual (cm) of the 3 x 3 plane fit per cell; NaN where unfit."""
    h, w = heights_cm.shape
    known = heights_cm != UNKNOWN
    slope = np.full((h, w), np.nan)
    resid = np.full((h, w), np.nan)
    dx = np.tile([-1.0, 0.0, 1.0], 3)
    dy = np.repeat([-1.0, 0.0, 1.0], 3)
    design = np.stack([dx, dy, np.ones(9)], axis=1)
    for y in range(1, h - 1):
        for x in range(1, w - 1):
            if not known[y, x]:
                continue
            k = known[y - 1:y + 2, x - 1:x + 2].ravel()
            if k.sum() < 5:
                continue
            z = heights_cm[y - 1:y + 2, x - 1:x + 2].ravel()[k]
            a = design[k]
            coef, *_ = np.linalg.lstsq(a, z, rcond=None)
            resid[y, x] = np.abs(z - a @ coef).max()
            # a, b are cm of height per cell step.
            slope[y, x] = np.degrees(np.arctan(np.hypot(coef[0], coef[1]) / cell_cm))
    return slope, resid


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("map_dir")
    p.add_argument("--disc", nargs=3, type=float, metavar=("X", "Y", "R"), required=True)
    p.add_argument("--json", action="store_true", help="print figures as JSON")
    args = p.parse_args()
    heights, min_x, min_y, cell_m = read_heights(args.map_dir.rstrip("/") + "/map.logodds")
    slope, resid = plane_stats(heights, 100.0 * cell_m)
    ys, xs = np.nonzero(~np.isnan(resid))
    cx = (xs + min_x + 0.5) * cell_m
    cy = (ys + min_y + 0.5) * cell_m
    x0, y0, r = args.disc
    inside = (cx - x0) ** 2 + (cy - y0) ** 2 < r * r
    out = {}
    for name, m in (("disc", inside), ("outside", ~inside)):
        if m.sum() == 0:
            out[name] = {"cells": 0}
            continue
        out[name] = {
            "cells": int(m.sum()),
            "slope_deg_p50_p90_p99": [round(v, 1) for v in
                                      np.percentile(slope[ys[m], xs[m]], [50, 90, 99])],
            "worst_residual_cm_p50_p90_p99": [round(v, 1) for v in
                                              np.percentile(resid[ys[m], xs[m]], [50, 90, 99])],
        }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for name, v in out.items():
        if v["cells"] == 0:
            print(f"{name:8s} no cells")
            continue
        s, e = v["slope_deg_p50_p90_p99"], v["worst_residual_cm_p50_p90_p99"]
        print(f"{name:8s} {v['cells']:7d} cells  3x3 slope p50/p90/p99 {s[0]}/{s[1]}/{s[2]} deg  "
              f"worst residual p50/p90/p99 {e[0]}/{e[1]}/{e[2]} cm")


if __name__ == "__main__":
    main()
