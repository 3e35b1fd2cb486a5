#!/usr/bin/python3
"""End-to-end check of the training pipeline on a tiny synthetic set in a temporary directory:
make_synthetic -> train (a few iterations) -> export_onnx -> cv2.dnn agrees with PyTorch.

  /usr/bin/python3 tools/segmentation/test_pipeline.py      (about a minute on one core)
"""
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def run(*args):
    print("+", " ".join(args), flush=True)
    subprocess.run([sys.executable, *args], check=True, cwd=HERE)


def main():
    with tempfile.TemporaryDirectory() as tmp:
        run("make_synthetic.py", f"{tmp}/train", "--frames", "12", "--seed", "1")
        run("make_synthetic.py", f"{tmp}/val", "--frames", "3", "--seed", "2")
        run("train.py", "--train", f"{tmp}/train", "--val", f"{tmp}/val", "--out",
            f"{tmp}/ckpt.pt", "--iters", "6", "--batch", "2")
        run("export_onnx.py", f"{tmp}/ckpt.pt", f"{tmp}/model.onnx")  # exits non-zero on mismatch
        assert os.path.getsize(f"{tmp}/model.onnx") > 100_000
    print("pipeline: ok")


if __name__ == "__main__":
    main()
