#!/usr/bin/python3
"""Where a checkpoint's mIoU goes: the confusion matrix and test-time variants.

  /usr/bin/python3 tools/segmentation/diagnose.py CKPT.pt --dataset DIR [DIR...]
      [--confusion] [--sizes WxH[,WxH...]] [--flip] [--ceiling] [--json]

Scores the checkpoint on the datasets at its own input size (argmax at that size, as
train.py's held-out summary), and optionally:
  --confusion  the confusion matrix as a share of all labelled pixels (rows: truth);
  --sizes      the network run at other input sizes (multiples of 32), alone and averaged
               with the native size (softmax averaged at the native size);
  --flip       horizontal-flip averaging at the native size;
  --ceiling    what the data allows: the truth itself resized (nearest) to the input size and
               back to 640 x 480, scored against the full-size labels as the C++ runner scores
               (the mIoU a perfect network could reach at this input size), and the count of
               isolated one-pixel `background` specks per frame (ray-caster holes: frames
               rendered before commit 4db6a86 carry hundreds; a current render has none).
Used for models/README.md, "What limits the mIoU". Needs python3-torch and python3-opencv.
"""
import argparse
import json
import os
import sys

import cv2
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import dataset as ds  # noqa: E402
from bisenetv2 import BiSeNetV2  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("ckpt")
    p.add_argument("--dataset", nargs="+", required=True)
    p.add_argument("--confusion", action="store_true")
    p.add_argument("--sizes", default="", help="other input sizes, e.g. 320x256,384x288")
    p.add_argument("--flip", action="store_true")
    p.add_argument("--ceiling", action="store_true")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    ck = torch.load(a.ckpt, map_location="cpu")
    n = ck["num_classes"]
    model = BiSeNetV2(n, ck["width"], boosters=False)
    model.load_state_dict(ck["model"], strict=False)  # booster heads are not needed here
    model.eval()
    h, w = ck["input_height"], ck["input_width"]
    mean, scale = ck["mean_bgr"], ck["scale"]
    names = ck["class_names"]
    full, labels = ds.load(a.dataset, (480, 640))
    full_labels = labels
    labels = np.stack([cv2.resize(l, (w, h), interpolation=cv2.INTER_NEAREST) for l in labels])

    def probabilities(size, flip=False):
        out = []
        for i in range(0, len(full), 8):
            batch = np.stack([cv2.resize(im, size, interpolation=cv2.INTER_AREA)
                              for im in full[i:i + 8]])
            x = torch.from_numpy(ds.normalise(batch, mean, scale))
            if flip:
                x = torch.flip(x, [3])
            with torch.no_grad():
                y = model(x)
            if flip:
                y = torch.flip(y, [3])
            y = torch.nn.functional.interpolate(y, size=(h, w), mode="bilinear",
                                                align_corners=False)
            out.append(torch.softmax(y, 1).numpy())
        return np.concatenate(out)

    def score(prob):
        conf = ds.confusion(prob.argmax(1).astype(np.uint8), labels, n)
        return conf, ds.scores(conf)

    results = {}
    if a.ceiling:
        back = np.stack([cv2.resize(cv2.resize(lab, (w, h), interpolation=cv2.INTER_NEAREST),
                                    (640, 480), interpolation=cv2.INTER_NEAREST)
                         for lab in full_labels])
        truth = np.where(back == ds.IGNORE, ds.IGNORE, full_labels)  # unknown there: left out
        results[f"ceiling {w}x{h}"] = ds.scores(ds.confusion(back, truth, n))
        background = names.index("background")
        specks = 0
        for lab in full_labels:
            mask = (lab == background).astype(np.uint8)
            _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
            specks += int((stats[1:, cv2.CC_STAT_AREA] == 1).sum())
        specks_per_frame = specks / len(full_labels)
    native = probabilities((w, h))
    conf, s = score(native)
    results[f"{w}x{h}"] = s
    if a.flip:
        results["flip averaged"] = score(native + probabilities((w, h), True))[1]
    for spec in filter(None, a.sizes.split(",")):
        sw, sh = (int(v) for v in spec.split("x"))
        other = probabilities((sw, sh))
        results[spec] = score(other)[1]
        results[f"{spec} + {w}x{h}"] = score(other + native)[1]

    def pct(v):
        return None if v is None or (isinstance(v, float) and np.isnan(v)) else round(100 * v, 2)

    if a.json:
        j = {k: {"miou": pct(v["miou"]),
                 "iou": {names[c]: pct(v["iou"][c]) for c in range(n)}} for k, v in results.items()}
        if a.ceiling:
            j["background_specks_per_frame"] = round(specks_per_frame, 1)
        if a.confusion:
            j["confusion_pct_of_pixels"] = (100 * conf / conf.sum()).round(3).tolist()
        print(json.dumps(j, indent=2))
        return
    for k, v in results.items():
        print(f"{k:>22}  mIoU {pct(v['miou']):6.2f}  " + "  ".join(
            f"{names[c][:8]} {pct(v['iou'][c]):.1f}" for c in range(n)
            if not np.isnan(v["iou"][c])))
    if a.ceiling:
        print(f"isolated one-pixel background specks: {specks_per_frame:.1f} per frame")
    if a.confusion:
        total = conf.sum()
        print("\nconfusion, % of all labelled pixels (rows: truth, columns: prediction)")
        print(f"{'':>12}" + "".join(f"{nm[:7]:>8}" for nm in names))
        for r in range(n):
            if conf[r].sum():
                print(f"{names[r][:12]:>12}" + "".join(f"{100 * conf[r, c] / total:8.2f}"
                                                       for c in range(n)))


if __name__ == "__main__":
    main()
