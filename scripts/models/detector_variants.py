#!/usr/bin/env python3
"""Make the detector's faster variants from the fetched float32 YOLOv8 model (fetch time only).

  * smaller inputs (480, 416): the network is fully convolutional, only its head holds
    constants sized for 640×640 (the anchor grid, the strides, the DFL reshapes); they are
    recomputed for the new size, every weight is unchanged;
  * int8: ONNX Runtime's own static quantisation (QDQ, per-channel int8 weights, uint8
    activations), calibrated on still photos that are not the evaluation video (the
    calibration set is listed in docs/vision.md). The Detect head stays float32 by default:
    quantising its convolutions too is faster but moves more boxes (docs/vision.md).

Usage: detector_variants.py --model yolov8-person-fall.onnx --out DIR [--sizes 480 416]
           [--int8 640 416 --calib IMG...]
Writes DIR/yolov8-person-fall-<size>.onnx and DIR/yolov8-person-fall[-<size>]-int8.onnx
(skipping files already there unless --force).
Needs numpy, onnx, onnxruntime and Pillow (the fetch step's pinned Python dependencies).
"""
import argparse
import os
import sys

import numpy as np
import onnx
from onnx import numpy_helper

STRIDES = (8, 16, 32)
GREY = 114
HEAD = "/model.22/"  # the Detect head's node names in an Ultralytics YOLOv8 export


def anchors_for(size):
    """Grid-cell centres (x, y) and strides of YOLOv8's three heads for a square input."""
    points, strides = [], []
    for s in STRIDES:
        n = size // s
        ys, xs = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5, indexing="ij")
        points.append(np.stack([xs.ravel(), ys.ravel()], axis=0))
        strides.append(np.full(n * n, s, dtype=np.float32))
    return np.concatenate(points, axis=1).astype(np.float32), np.concatenate(strides)


def resized(model, size):
    """A copy of `model` for a `size`×`size` input: head constants recomputed, weights kept."""
    if size % 32:
        sys.exit(f"input size must be a multiple of 32, got {size}")
    m = onnx.ModelProto()
    m.CopyFrom(model)
    g = m.graph
    inp = g.input[0].type.tensor_type.shape.dim
    old = inp[2].dim_value
    old_n = sum((old // s) ** 2 for s in STRIDES)
    new_n = sum((size // s) ** 2 for s in STRIDES)
    inp[2].dim_value = size
    inp[3].dim_value = size
    g.output[0].type.tensor_type.shape.dim[2].dim_value = new_n
    del g.value_info[:]  # stale shapes; ORT infers them again
    old_points, old_strides = anchors_for(old)
    points, strides = anchors_for(size)
    changed = 0
    for t in g.initializer:
        a = numpy_helper.to_array(t)
        new = None
        if a.shape == (1, 2, old_n) and np.allclose(a[0], old_points):
            new = points[None]
        elif a.shape == (1, old_n) and np.allclose(a[0], old_strides):
            new = strides[None]
        elif a.dtype == np.int64 and a.ndim == 1 and old_n in a.tolist():
            new = np.where(a == old_n, new_n, a).astype(np.int64)
        if new is not None:
            t.CopyFrom(numpy_helper.from_array(new.astype(a.dtype), t.name))
            changed += 1
    for kv in m.metadata_props:
        if kv.key == "imgsz":
            kv.value = f"[{size}, {size}]"
    if changed < 4:
        sys.exit(f"the head's constants were not found ({changed} changed): not a YOLOv8 export?")
    onnx.checker.check_model(m)
    return m


def letterbox(path, size):
    from PIL import Image

    img = Image.open(path).convert("RGB")
    w, h = img.size
    r = min(size / w, size / h)
    nw, nh = round(w * r), round(h * r)
    canvas = Image.new("RGB", (size, size), (GREY, GREY, GREY))
    canvas.paste(img.resize((nw, nh), Image.BILINEAR), ((size - nw) // 2, (size - nh) // 2))
    x = np.asarray(canvas, dtype=np.float32) / 255.0
    return x.transpose(2, 0, 1)[None]


class Calibration:
    """Letterboxed calibration photos, each also mirrored (ONNX Runtime's data reader)."""

    def __init__(self, images, size, name):
        self.batches = []
        for p in images:
            x = letterbox(p, size)
            self.batches += [x, x[..., ::-1].copy()]
        self.name = name
        self.i = 0

    def get_next(self):
        if self.i >= len(self.batches):
            return None
        self.i += 1
        return {self.name: self.batches[self.i - 1]}

    def rewind(self):
        self.i = 0


def quantised(src, dst, calib, size, method="minmax", activations="u8", float_head=False):
    from onnxruntime.quantization import (CalibrationMethod, QuantFormat, QuantType,
                                          quantize_static)
    from onnxruntime.quantization.shape_inference import quant_pre_process

    pre = dst + ".pre.onnx"
    quant_pre_process(src, pre, skip_symbolic_shape=True)
    graph = onnx.load(pre).graph
    name = graph.input[0].name
    # The head's decoding (DFL, anchors, strides, the final concat of box coordinates in
    # pixels with class scores in [0, 1]) stays float: one uint8 scale over 0…640 would round
    # every score to 0. Its convolutions are quantised like the rest.
    head = [n.name for n in graph.node
            if n.name.startswith(HEAD) and (float_head or n.op_type != "Conv" or "/dfl/" in n.name)]
    quantize_static(pre, dst, Calibration(calib, size, name),
                    quant_format=QuantFormat.QDQ, per_channel=True,
                    activation_type=QuantType.QUInt8 if activations == "u8" else QuantType.QInt8,
                    weight_type=QuantType.QInt8,
                    calibrate_method={"minmax": CalibrationMethod.MinMax,
                                      "percentile": CalibrationMethod.Percentile,
                                      "entropy": CalibrationMethod.Entropy}[method],
                    nodes_to_exclude=head,
                    extra_options={"CalibPercentile": 99.99,
                                   "ActivationSymmetric": activations == "s8"})
    os.remove(pre)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--sizes", nargs="*", type=int, default=[480, 416],
                    help="float32 builds at these input sides")
    ap.add_argument("--int8", nargs="*", type=int, default=[],
                    help="int8 builds at these input sides (needs --calib)")
    ap.add_argument("--calib", nargs="+", default=[])
    ap.add_argument("--calib-method", default="minmax", choices=["minmax", "percentile", "entropy"])
    ap.add_argument("--activations", default="u8", choices=["u8", "s8"])
    ap.add_argument("--quantised-head", action="store_true",
                    help="quantise the Detect head's convolutions too (faster, less faithful)")
    ap.add_argument("--suffix", default="", help="appended to the int8 files' names")
    ap.add_argument("--force", action="store_true", help="rebuild files that exist")
    args = ap.parse_args()
    base = onnx.load(args.model)
    stem = os.path.splitext(os.path.basename(args.model))[0]
    full = base.graph.input[0].type.tensor_type.shape.dim[2].dim_value
    made = {full: args.model}
    for s in sorted(set(args.sizes) | set(args.int8)):
        if s == full:
            continue
        out = os.path.join(args.out, f"{stem}-{s}.onnx")
        if args.force or not os.path.exists(out):
            onnx.save(resized(base, s), out + ".tmp")
            os.replace(out + ".tmp", out)
            print("wrote", out, flush=True)
        made[s] = out
    if args.int8 and not args.calib:
        sys.exit("--int8 needs --calib images")
    for s in args.int8:
        tag = "" if s == full else f"-{s}"
        out = os.path.join(args.out, f"{stem}{tag}-int8{args.suffix}.onnx")
        if args.force or not os.path.exists(out):
            quantised(made[s], out + ".tmp.onnx", args.calib, s, args.calib_method,
                      args.activations, not args.quantised_head)
            os.replace(out + ".tmp.onnx", out)
            print("wrote", out, flush=True)


if __name__ == "__main__":
    main()
