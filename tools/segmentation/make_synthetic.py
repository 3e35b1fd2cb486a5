#!/usr/bin/python3
"""Writes a tiny synthetic dataset in the simulator's layout (coloured shapes, one colour per
class, with noise), so the training/export pipeline can be tested without the simulator.

  /usr/bin/python3 tools/segmentation/make_synthetic.py OUT_DIR --frames 16 --seed 0
"""
import argparse
import os

import cv2
import numpy as np

PALETTE_BGR = [(200, 120, 40), (60, 60, 220), (235, 206, 135), (40, 140, 40), (128, 128, 128),
               (90, 110, 130), (80, 200, 120), (40, 230, 250), (160, 40, 160), (110, 110, 110),
               (50, 70, 160)]


def make(out, frames, seed, size=(320, 240)):
    rng = np.random.default_rng(seed)
    os.makedirs(os.path.join(out, "rgb"), exist_ok=True)
    os.makedirs(os.path.join(out, "labels"), exist_ok=True)
    w, h = size
    lines = ["#timestamp [ns],filename"]
    for i in range(frames):
        lab = np.full((h, w), 9, np.uint8)
        lab[: h // 4] = 2  # sky band
        for _ in range(6):
            c = int(rng.integers(0, 11))
            x0, y0 = int(rng.integers(0, w - 40)), int(rng.integers(h // 4, h - 40))
            x1, y1 = x0 + int(rng.integers(30, 120)), y0 + int(rng.integers(30, 100))
            if rng.random() < 0.5:
                cv2.rectangle(lab, (x0, y0), (x1, y1), c, -1)
            else:
                cv2.circle(lab, ((x0 + x1) // 2, (y0 + y1) // 2), (x1 - x0) // 2, c, -1)
        lab[rng.random((h, w)) < 0.002] = 255  # a few unknown pixels
        img = np.zeros((h, w, 3), np.float32)
        for c, col in enumerate(PALETTE_BGR):
            img[lab == c] = col
        img += rng.normal(0, 12, img.shape)
        t = 1_000_000_000 + i * 100_000_000
        cv2.imwrite(os.path.join(out, "rgb", f"{t}.png"), np.clip(img, 0, 255).astype(np.uint8))
        cv2.imwrite(os.path.join(out, "labels", f"{t}.png"), lab)
        lines.append(f"{t},{t}.png")
    with open(os.path.join(out, "rgb", "data.csv"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("out")
    p.add_argument("--frames", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    make(a.out, a.frames, a.seed)
