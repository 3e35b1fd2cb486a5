#!/usr/bin/python3
"""Trains BiSeNetV2 on datasets rendered by `alight sim` (see dataset.py for the layout).

  /usr/bin/python3 tools/segmentation/train.py --train DIR [DIR...] --val DIR \
      --out build-vision/seg/ckpt.pt --minutes 30

Recipe (paper, Table I): SGD lr 0.05, momentum 0.9, weight decay 5e-4, polynomial decay with
power 0.9 down to 1e-4, iteration based; augmentation by random resize (0.75-1.5), random
crop, flip and photometric distortion; cross entropy on the main head plus the four booster
heads (weight 1 each), unknown pixels (255) ignored. With --minutes the iteration count is
fitted after a warm-up and re-fitted every 100 iterations (the rate changes on a shared
machine), so the run ends on time and the poly schedule still reaches its end.

Options beyond the plain recipe (used for the committed model's third stage, see
models/README.md): --ohem 0.7 is BiSeNetV2's online hard example mining (only pixels whose
true-class probability is below 0.7 count, at least 1/16 of the valid pixels);
--class-weight-power 0.5 weights each class by freq^-0.5 over the training labels (a
deviation from the paper, for the rare people, buildings and rock pixels).
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

import dataset as ds
from bisenetv2 import BiSeNetV2, MEAN_BGR, SCALE

CLASS_NAMES = ["water", "people_animals", "sky", "trees", "man_made_obstacles",
               "nature_obstacles", "safe_landing_site", "light", "vehicles", "background",
               "buildings"]


def poly_lr(it, total, base, minimum, power=0.9):
    return (base - minimum) * (1 - min(it, total) / total) ** power + minimum


def class_weights(labels, num_classes, power, max_weight):
    """Class-balanced loss weights w_c ~ freq_c^-power over the training labels, normalised so
    the pixel-weighted mean weight is 1, clipped to max_weight (absent classes get 0)."""
    count = np.bincount(labels[labels != ds.IGNORE].ravel(), minlength=num_classes)[:num_classes]
    freq = count / max(count.sum(), 1)
    w = np.where(freq > 0, np.maximum(freq, 1e-12) ** -power, 0.0)
    w /= max((freq * w).sum(), 1e-12)
    return np.minimum(w, max_weight).astype(np.float32), freq


def seg_loss(logits, target, weight, ohem_thresh, ohem_min_frac):
    """Cross entropy (optionally class-weighted), unknown pixels ignored. With ohem_thresh > 0:
    online hard example mining as BiSeNetV2 uses it - only pixels whose true-class probability
    is below ohem_thresh count, but at least ohem_min_frac of the valid pixels (the hardest)."""
    if ohem_thresh <= 0:
        return F.cross_entropy(logits, target, weight=weight, ignore_index=ds.IGNORE)
    pixel = F.cross_entropy(logits, target, weight=weight, ignore_index=ds.IGNORE,
                            reduction="none").flatten()
    valid = target.flatten() != ds.IGNORE
    n_valid = int(valid.sum())
    if n_valid == 0:
        return logits.sum() * 0
    with torch.no_grad():
        prob = F.softmax(logits, 1).gather(1, target.clamp(max=logits.shape[1] - 1)
                                           .unsqueeze(1)).flatten()
        prob = torch.where(valid, prob, torch.ones_like(prob))
        min_kept = max(1, int(ohem_min_frac * n_valid))
        kth = torch.kthvalue(prob, min(min_kept, prob.numel())).values
        keep = valid & (prob <= torch.maximum(kth, torch.tensor(ohem_thresh)))
    if weight is None:
        return pixel[keep].mean()
    w = weight[target.flatten().clamp(max=logits.shape[1] - 1)]
    return pixel[keep].sum() / w[keep].sum().clamp(min=1e-12)


def fmt_time(s):
    s = int(max(0, s))
    return f"{s // 60:02d}:{s % 60:02d}"


@torch.no_grad()
def evaluate(model, images, labels, num_classes, batch=8):
    """Argmax at the network's input size, as the C++ runner does."""
    model.eval()
    conf = np.zeros((num_classes, num_classes), np.int64)
    for i in range(0, len(images), batch):
        x = torch.from_numpy(ds.normalise(images[i:i + batch], MEAN_BGR, SCALE))
        pred = model(x).argmax(1).numpy().astype(np.uint8)
        conf += ds.confusion(pred, labels[i:i + batch], num_classes)
    return ds.scores(conf)


def print_scores(s, names, file=sys.stdout):
    print(f"{'class':<22}{'IoU %':>8}{'Acc %':>8}", file=file)
    for n, iou, acc in zip(names, s["iou"], s["acc"]):
        if not math.isnan(iou):
            print(f"{n:<22}{100 * iou:8.2f}{100 * acc:8.2f}", file=file)
    print(f"{'mean':<22}{100 * s['miou']:8.2f}{100 * s['macc']:8.2f}   "
          f"(pixel accuracy {100 * s['aacc']:.2f})", file=file)


def make_ckpt(model, a, num_classes, in_h, in_w, iters, history):
    return {"model": model.state_dict(), "num_classes": num_classes, "width": a.width,
            "input_height": in_h, "input_width": in_w, "mean_bgr": MEAN_BGR, "scale": SCALE,
            "class_names": CLASS_NAMES, "iters": iters, "history": list(history),
            "args": vars(a)}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--train", nargs="+", required=True, help="dataset directories")
    p.add_argument("--val", nargs="*", default=[], help="held-out dataset directories")
    p.add_argument("--out", required=True, help="checkpoint path (.pt)")
    p.add_argument("--width", type=float, default=0.5, help="channel width multiplier")
    p.add_argument("--input", default="256x192", help="network input WxH (multiples of 32)")
    p.add_argument("--crop", default="160x128", help="training crop WxH (multiples of 32)")
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--iters", type=int, default=2000)
    p.add_argument("--minutes", type=float, default=None, help="fit --iters to this budget")
    p.add_argument("--lr", type=float, default=0.05)
    p.add_argument("--lr-min", type=float, default=1e-4)
    p.add_argument("--momentum", type=float, default=0.9)
    p.add_argument("--weight-decay", type=float, default=5e-4)
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-frames", type=int, default=None, help="per dataset directory")
    p.add_argument("--init", default=None, help="start from this checkpoint's weights "
                   "(fine-tuning, as the paper's second stage)")
    p.add_argument("--class-weight-power", type=float, default=0.0,
                   help="class-balanced loss weights freq^-power (0: plain cross entropy; "
                   "0.5: inverse square root of the pixel frequency)")
    p.add_argument("--class-weight-max", type=float, default=10.0)
    p.add_argument("--ohem", type=float, default=0.0,
                   help="OHEM probability threshold (BiSeNetV2: 0.7; 0: off)")
    p.add_argument("--ohem-min-frac", type=float, default=1 / 16,
                   help="OHEM keeps at least this fraction of the valid pixels")
    p.add_argument("--save-every", type=int, default=0,
                   help="also write the checkpoint every N iterations (0: only at the end)")
    a = p.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    in_w, in_h = (int(v) for v in a.input.split("x"))
    crop_w, crop_h = (int(v) for v in a.crop.split("x"))
    if in_w % 32 or in_h % 32 or crop_w % 32 or crop_h % 32:
        sys.exit("train: --input and --crop must be multiples of 32")
    t_load = time.time()
    images, labels = ds.load(a.train, (in_h, in_w), a.max_frames)
    val_images, val_labels = (ds.load(a.val, (in_h, in_w)) if a.val else (None, None))
    num_classes = len(CLASS_NAMES)
    if labels[labels != ds.IGNORE].max(initial=0) >= num_classes:
        sys.exit(f"train: label values above {num_classes - 1} (besides 255) in the training set")
    print(f"train: {len(images)} training frames from {len(a.train)} dirs, "
          f"{0 if val_images is None else len(val_images)} held-out; loaded in "
          f"{time.time() - t_load:.1f} s; input {in_w}x{in_h}, crop {crop_w}x{crop_h}, "
          f"width {a.width}, {a.threads} thread(s)", flush=True)

    model = BiSeNetV2(num_classes, a.width, boosters=True)
    if a.init:
        init = torch.load(a.init, map_location="cpu")
        if init["width"] != a.width or init["num_classes"] != num_classes:
            sys.exit(f"train: --init {a.init} has width {init['width']}, "
                     f"{init['num_classes']} classes")
        model.load_state_dict(init["model"])
        print(f"train: starting from {a.init} ({init['iters']} iterations)", flush=True)
    params = sum(p.numel() for p in model.parameters())
    weight = None
    if a.class_weight_power > 0:
        w, freq = class_weights(labels, num_classes, a.class_weight_power, a.class_weight_max)
        weight = torch.from_numpy(w)
        print("train: class weights " + ", ".join(
            f"{n} {wc:.2f} ({100 * fc:.2f} %)" for n, wc, fc in zip(CLASS_NAMES, w, freq)),
            flush=True)
    opt = torch.optim.SGD(model.parameters(), lr=a.lr, momentum=a.momentum,
                          weight_decay=a.weight_decay)
    aug = ds.Augment((crop_h, crop_w), seed=a.seed)
    rng = np.random.default_rng(a.seed + 1)
    total = a.iters
    per_epoch = max(1, len(images) // a.batch)
    t0 = time.time()
    history = []
    ema = None
    tty = sys.stderr.isatty()
    it = 0
    fit_it, fit_elapsed = 0, 0.0
    while it < total:
        model.train()
        idx = rng.integers(0, len(images), a.batch)
        batch = [aug(images[i], labels[i]) for i in idx]
        x = torch.from_numpy(ds.normalise(np.stack([b[0] for b in batch]), MEAN_BGR, SCALE))
        y = torch.from_numpy(np.stack([b[1] for b in batch]).astype(np.int64))
        lr = poly_lr(it, total, a.lr, a.lr_min)
        for g in opt.param_groups:
            g["lr"] = lr
        out, aux = model(x)
        loss = seg_loss(out, y, weight, a.ohem, a.ohem_min_frac)
        for o in aux:
            loss = loss + seg_loss(o, y, weight, a.ohem, a.ohem_min_frac)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        it += 1
        lv = float(loss)
        ema = lv if ema is None else 0.95 * ema + 0.05 * lv
        elapsed = time.time() - t0
        # Fit the iteration count to the time budget after a warm-up, then re-fit every 100
        # iterations from the rate since the last fit: on a shared machine the rate changes
        # by several times as other jobs come and go. The poly schedule follows the current
        # total, so it still ends at lr_min when the time is up.
        if a.minutes and (it == 20 or (it > 20 and it % 100 == 0)):
            if it == 20:
                rate = elapsed / it
            else:
                rate = (elapsed - fit_elapsed) / (it - fit_it)
            left_s = a.minutes * 60 - elapsed
            fitted = max(it + 1, it + int(left_s / rate))
            if it == 20 or abs(fitted - total) > 0.02 * total:
                print(f"\ntrain: {rate:.2f} s/iter; fitting {total} -> {fitted} iterations "
                      f"into {a.minutes:g} min", file=sys.stderr, flush=True)
            total = fitted
            fit_it, fit_elapsed = it, elapsed
        eta = elapsed / it * (total - it)
        line = (f"epoch {it // per_epoch + 1:3d}  iter {it:5d}/{total}  loss {lv:6.3f} "
                f"(avg {ema:6.3f})  lr {lr:.5f}  elapsed {fmt_time(elapsed)}  ETA {fmt_time(eta)}")
        if tty:
            print("\r" + line, end="", file=sys.stderr, flush=True)
        elif it % 10 == 0 or it == total:
            print(line, file=sys.stderr, flush=True)
        if it % 50 == 0:
            history.append({"iter": it, "loss": ema, "lr": lr, "elapsed_s": elapsed})
        if a.save_every and it % a.save_every == 0 and it < total:
            torch.save(make_ckpt(model, a, num_classes, in_h, in_w, it, history), a.out)
    if tty:
        print(file=sys.stderr)
    train_s = time.time() - t0

    ckpt = make_ckpt(model, a, num_classes, in_h, in_w, total, history)
    summary = {"iters": total, "train_minutes": round(train_s / 60, 2), "final_loss": ema,
               "params": params, "train_frames": len(images)}
    if val_images is not None:
        s = evaluate(model, val_images, val_labels, num_classes)
        ckpt["val"] = {"miou": s["miou"], "macc": s["macc"], "aacc": s["aacc"],
                       "iou": [None if math.isnan(v) else v for v in s["iou"]]}
        summary.update(val_miou=s["miou"], val_macc=s["macc"], val_frames=len(val_images))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    torch.save(ckpt, a.out)
    print(f"\n=== training summary ===\n{total} iterations ({total * a.batch} crops) in "
          f"{train_s / 60:.1f} min, {params / 1e6:.2f} M parameters, final loss {ema:.3f}")
    if val_images is not None:
        print(f"held-out: {len(val_images)} frames at {in_w}x{in_h}")
        print_scores(s, CLASS_NAMES)
    print(f"checkpoint: {a.out}\n{json.dumps(summary)}")


if __name__ == "__main__":
    main()
