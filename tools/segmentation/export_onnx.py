#!/usr/bin/python3
"""Exports a trained BiSeNetV2 checkpoint to an ONNX graph that OpenCV 4.6's DNN module loads.

  /usr/bin/python3 tools/segmentation/export_onnx.py CKPT.pt models/alight11_bisenetv2.onnx

torch 1.13's exporter leaves Identity nodes where initialisers are shared, and OpenCV 4.6
rejects them, so the graph is cleaned afterwards: every Identity is removed and its consumers
read its input instead, unused initialisers are dropped, and the result is checked with
onnx.checker. Batch norms that follow a convolution are folded into it by the exporter in
eval mode. If python3-opencv is installed the file is loaded with cv2.dnn and its logits
compared with PyTorch's on a random input.
"""
import argparse
import sys

import numpy as np
import onnx
import torch

from bisenetv2 import BiSeNetV2


def remove_identities(model):
    graph = model.graph
    rename = {}
    keep = []
    graph_outputs = {o.name for o in graph.output}
    for node in graph.node:
        if node.op_type == "Identity" and node.output[0] not in graph_outputs:
            rename[node.output[0]] = node.input[0]
        else:
            keep.append(node)

    def resolve(name):
        while name in rename:
            name = rename[name]
        return name

    removed = len(graph.node) - len(keep)
    for node in keep:
        for i, name in enumerate(node.input):
            node.input[i] = resolve(name)
    # An Identity that feeds a graph output: make its producer write the output directly.
    for node in list(keep):
        if node.op_type == "Identity" and node.output[0] in graph_outputs:
            src = resolve(node.input[0])
            for other in keep:
                for j, name in enumerate(other.output):
                    if name == src:
                        other.output[j] = node.output[0]
                for j, name in enumerate(other.input):
                    if name == src and other is not node:
                        other.input[j] = node.output[0]
            keep.remove(node)
            removed += 1
    del graph.node[:]
    graph.node.extend(keep)
    used = {name for node in graph.node for name in node.input}
    inits = [init for init in graph.initializer if init.name in used]
    dropped = len(graph.initializer) - len(inits)
    del graph.initializer[:]
    graph.initializer.extend(inits)
    # Initialisers listed as graph inputs confuse older importers; keep only the real input.
    real_inputs = [i for i in graph.input if i.name not in {x.name for x in inits}]
    del graph.input[:]
    graph.input.extend(real_inputs)
    return removed, dropped


def export(model, path, height, width):
    model.eval()
    dummy = torch.zeros(1, 3, height, width)
    torch.onnx.export(model, dummy, path, opset_version=11, input_names=["input"],
                      output_names=["logits"], do_constant_folding=True,
                      training=torch.onnx.TrainingMode.EVAL)
    onnx_model = onnx.load(path)
    removed, dropped = remove_identities(onnx_model)
    onnx.checker.check_model(onnx_model)
    onnx.save(onnx_model, path)
    ops = sorted({n.op_type for n in onnx_model.graph.node})
    print(f"export: {path}: removed {removed} Identity nodes, {dropped} unused initialisers; "
          f"ops: {' '.join(ops)}")
    return onnx_model


def verify_with_opencv(model, path, height, width):
    try:
        import cv2
    except ImportError:
        print("export: python3-opencv not installed; skipping the cv2.dnn check")
        return True
    net = cv2.dnn.readNetFromONNX(path)
    x = np.random.RandomState(0).randn(1, 3, height, width).astype(np.float32)
    net.setInput(x)
    got = net.forward()
    with torch.no_grad():
        want = model(torch.from_numpy(x)).numpy()
    err = float(np.abs(got - want).max())
    agree = float((got.argmax(1) == want.argmax(1)).mean())
    print(f"export: cv2.dnn {cv2.__version__} loads it; max |logit diff| {err:.2e}, "
          f"argmax agreement {100 * agree:.2f}%")
    return err < 1e-2 and agree > 0.999


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("output")
    p.add_argument("--height", type=int, default=None, help="input height (default: checkpoint's)")
    p.add_argument("--width", type=int, default=None, help="input width (default: checkpoint's)")
    a = p.parse_args()
    torch.set_num_threads(1)  # export/reference are tiny; leave the other core free
    ckpt = torch.load(a.checkpoint, map_location="cpu")
    model = BiSeNetV2(ckpt["num_classes"], ckpt["width"], boosters=False)
    missing, _ = model.load_state_dict(ckpt["model"], strict=False)
    if missing:
        sys.exit(f"export: checkpoint lacks {missing[:3]}...")
    h = a.height or ckpt["input_height"]
    w = a.width or ckpt["input_width"]
    export(model, a.output, h, w)
    if not verify_with_opencv(model, a.output, h, w):
        sys.exit("export: OpenCV's output differs from PyTorch's")


if __name__ == "__main__":
    main()
