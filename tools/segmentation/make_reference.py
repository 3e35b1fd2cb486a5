#!/usr/bin/python3
"""Writes the C++ runner's reference pair: a small input image and the label image the PyTorch
model produces for it, with the runner's exact pre- and post-processing (bilinear resize to the
network input, (BGR - mean) * scale, argmax at the network resolution, nearest resize back).

  /usr/bin/python3 tools/segmentation/make_reference.py CKPT.pt FRAME.png test/data/segmentation
"""
import argparse
import os

import cv2
import numpy as np
import torch

import dataset as ds
from bisenetv2 import BiSeNetV2, MEAN_BGR, SCALE


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("frame", help="a BGR image, e.g. from a held-out dataset")
    p.add_argument("out_dir")
    p.add_argument("--size", default="160x120", help="reference input WxH (kept small)")
    a = p.parse_args()
    torch.set_num_threads(1)  # export/reference are tiny; leave the other core free
    ckpt = torch.load(a.checkpoint, map_location="cpu")
    model = BiSeNetV2(ckpt["num_classes"], ckpt["width"], boosters=False)
    model.load_state_dict(ckpt["model"], strict=False)
    model.eval()
    w, h = (int(v) for v in a.size.split("x"))
    img = cv2.resize(cv2.imread(a.frame, cv2.IMREAD_COLOR), (w, h), interpolation=cv2.INTER_AREA)
    net_in = cv2.resize(img, (ckpt["input_width"], ckpt["input_height"]),
                        interpolation=cv2.INTER_LINEAR)
    with torch.no_grad():
        logits = model(torch.from_numpy(ds.normalise(net_in[None], MEAN_BGR, SCALE)))
    net_labels = logits.argmax(1)[0].numpy().astype(np.uint8)  # alight11: channel = class
    labels = cv2.resize(net_labels, (w, h), interpolation=cv2.INTER_NEAREST)
    os.makedirs(a.out_dir, exist_ok=True)
    cv2.imwrite(os.path.join(a.out_dir, "input.png"), img)
    cv2.imwrite(os.path.join(a.out_dir, "expected_labels.png"), labels)
    print(f"reference: {w}x{h}, classes {np.unique(labels).tolist()}")


if __name__ == "__main__":
    main()
