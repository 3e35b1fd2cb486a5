"""Segmentation datasets in the simulator's EuRoC-like layout, and the training augmentation.

  DIR/rgb/data.csv        "#timestamp [ns],filename" then one "t_ns,t_ns.png" line per frame
  DIR/rgb/<t_ns>.png      BGR colour image
  DIR/labels/<t_ns>.png   8-bit SemanticClass per RGB pixel (0..10, 255 = unknown / ignored)

`alight sim` writes the EuRoC form of the same layout, the images one folder down
(DIR/rgb/data/<t_ns>.png, DIR/labels/data/<t_ns>.png); both are read.
"""
import csv
import os

import cv2
import numpy as np

IGNORE = 255


def list_frames(root):
    csv_path = os.path.join(root, "rgb", "data.csv")
    if not os.path.exists(csv_path):
        raise FileNotFoundError(f"{csv_path}: no rgb/data.csv (not a dataset directory?)")
    frames = []
    with open(csv_path, newline="") as f:
        for lineno, row in enumerate(csv.reader(f), 1):
            if not row or row[0].lstrip().startswith("#"):
                continue
            if len(row) < 2:
                raise ValueError(f"{csv_path}:{lineno}: expected 'timestamp,filename'")
            name = row[1].strip()
            sub = "data" if os.path.isdir(os.path.join(root, "rgb", "data")) else ""
            rgb = os.path.join(root, "rgb", sub, name)
            lab = os.path.join(root, "labels", sub, name)
            if not os.path.exists(lab):
                raise FileNotFoundError(f"{csv_path}:{lineno}: {lab} missing")
            frames.append((rgb, lab))
    return frames


def load(roots, size_hw, max_frames=None):
    """Loads every frame of the given dataset directories, resized to size_hw (h, w)."""
    images, labels = [], []
    for root in roots:
        for rgb_path, lab_path in list_frames(root)[:max_frames]:
            img = cv2.imread(rgb_path, cv2.IMREAD_COLOR)
            lab = cv2.imread(lab_path, cv2.IMREAD_UNCHANGED)
            if img is None or lab is None or lab.ndim != 2:
                raise ValueError(f"{rgb_path} / {lab_path}: unreadable or labels not 8-bit grey")
            h, w = size_hw
            images.append(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA))
            labels.append(cv2.resize(lab, (w, h), interpolation=cv2.INTER_NEAREST))
    if not images:
        raise ValueError(f"no frames in {roots}")
    return np.stack(images), np.stack(labels)


class Augment:
    """mmseg-style pipeline: random resize (ratio range), random crop, horizontal flip,
    photometric distortion (brightness, contrast, saturation, hue; each with p = 0.5)."""

    def __init__(self, crop_hw, ratio=(0.75, 1.5), seed=0):
        self.crop_h, self.crop_w = crop_hw
        self.ratio = ratio
        self.rng = np.random.default_rng(seed)

    def __call__(self, img, lab):
        r = self.rng
        s = r.uniform(*self.ratio)
        h, w = lab.shape
        nh, nw = max(1, int(h * s + 0.5)), max(1, int(w * s + 0.5))
        img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)
        lab = cv2.resize(lab, (nw, nh), interpolation=cv2.INTER_NEAREST)
        ph, pw = max(0, self.crop_h - nh), max(0, self.crop_w - nw)
        if ph or pw:
            img = cv2.copyMakeBorder(img, 0, ph, 0, pw, cv2.BORDER_CONSTANT, value=(0, 0, 0))
            lab = cv2.copyMakeBorder(lab, 0, ph, 0, pw, cv2.BORDER_CONSTANT, value=IGNORE)
        y = r.integers(0, img.shape[0] - self.crop_h + 1)
        x = r.integers(0, img.shape[1] - self.crop_w + 1)
        img = img[y:y + self.crop_h, x:x + self.crop_w]
        lab = lab[y:y + self.crop_h, x:x + self.crop_w]
        if r.random() < 0.5:
            img, lab = img[:, ::-1], lab[:, ::-1]
        return self.photometric(np.ascontiguousarray(img)), np.ascontiguousarray(lab)

    def photometric(self, img):
        r = self.rng
        f = img.astype(np.float32)
        if r.random() < 0.5:
            f += r.uniform(-32, 32)
        contrast_first = r.random() < 0.5
        if contrast_first and r.random() < 0.5:
            f *= r.uniform(0.5, 1.5)
        f = np.clip(f, 0, 255)
        if r.random() < 0.5 or r.random() < 0.5:
            hsv = cv2.cvtColor(f.astype(np.uint8), cv2.COLOR_BGR2HSV).astype(np.float32)
            if r.random() < 0.5:
                hsv[..., 1] = np.clip(hsv[..., 1] * r.uniform(0.5, 1.5), 0, 255)
            if r.random() < 0.5:
                hsv[..., 0] = (hsv[..., 0] + r.integers(-9, 10)) % 180  # ±18° (OpenCV halves)
            f = cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2BGR).astype(np.float32)
        if not contrast_first and r.random() < 0.5:
            f = np.clip(f * r.uniform(0.5, 1.5), 0, 255)
        return f.astype(np.uint8)


def normalise(batch_bgr_u8, mean_bgr, scale):
    """(N, H, W, 3) uint8 BGR -> (N, 3, H, W) float32, as cv::dnn::blobFromImage does."""
    x = (batch_bgr_u8.astype(np.float32) - np.asarray(mean_bgr, np.float32)) * scale
    return np.ascontiguousarray(x.transpose(0, 3, 1, 2))


def confusion(pred, truth, num_classes):
    valid = truth != IGNORE
    idx = truth[valid].astype(np.int64) * num_classes + pred[valid].astype(np.int64)
    return np.bincount(idx, minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def scores(conf):
    """Per-class IoU and accuracy (recall) for classes present in the truth; mIoU, aAcc."""
    tp = np.diag(conf).astype(np.float64)
    truth_count = conf.sum(1)
    pred_count = conf.sum(0)
    present = truth_count > 0
    iou = np.where(present, tp / np.maximum(truth_count + pred_count - tp, 1), np.nan)
    acc = np.where(present, tp / np.maximum(truth_count, 1), np.nan)
    return {"iou": iou, "acc": acc, "miou": float(np.nanmean(iou)),
            "macc": float(np.nanmean(acc)), "aacc": float(tp.sum() / max(conf.sum(), 1))}
