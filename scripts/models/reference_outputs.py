#!/usr/bin/env python3
"""Write Python-ONNX-Runtime reference outputs that the Rust tests compare against.

Inputs are built so that Rust and Python make them bit-identically without sharing a resize:
  * detector: astronaut.png (512x512, 8-bit RGB) placed unscaled at (64, 64) in a 640x640
    canvas of grey 114, divided by 255, NCHW;
  * embedder: the 128x64 crop at rows 40..168, cols 200..264 of astronaut.png, /255,
    ImageNet mean/std normalised, NCHW.
Outputs go to CACHE/reference/*.f32 (raw little-endian float32) with a JSON index.
Runs in the fetch step only (numpy + onnxruntime from CACHE/pydeps).
"""
import json
import os
import struct
import sys
import zlib

import numpy as np
import onnxruntime as ort


def read_png_rgb8(path):
    """Minimal decoder for non-interlaced 8-bit RGB PNGs (all five filter types)."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, w = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            w, h, depth, ctype, _c, _f, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and ctype == 2 and interlace == 0, "only 8-bit RGB, no interlace"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    bpp, stride = 3, w * 3
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        else:
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                c = prev[x - bpp] if x >= bpp else 0
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (line[x] + p) & 255
        out[y] = cur
        prev = cur
    return out.reshape(h, w, 3)


def main():
    cache = os.environ.get("TAGALONG_CACHE") or os.path.expanduser("~/.cache/tagalong")
    models, ref = os.path.join(cache, "models"), os.path.join(cache, "reference")
    os.makedirs(ref, exist_ok=True)
    img = read_png_rgb8(os.path.join(cache, "assets", "astronaut.png")).astype(np.float32)
    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    index = {}

    det = ort.InferenceSession(os.path.join(models, "yolov8-person-fall.onnx"), so,
                               providers=["CPUExecutionProvider"])
    canvas = np.full((640, 640, 3), 114.0, np.float32)
    canvas[64:576, 64:576] = img
    x = (canvas / 255.0).transpose(2, 0, 1)[None].astype(np.float32)
    y = det.run(None, {det.get_inputs()[0].name: x})[0]
    y.astype("<f4").tofile(os.path.join(ref, "detector_astronaut.f32"))
    index["detector_astronaut"] = {"shape": list(y.shape)}

    emb = ort.InferenceSession(os.path.join(models, "mobilenetv2_embedder.onnx"), so,
                               providers=["CPUExecutionProvider"])
    crop = img[40:168, 200:264] / 255.0
    mean = np.array([0.485, 0.456, 0.406], np.float32)
    std = np.array([0.229, 0.224, 0.225], np.float32)
    x = ((crop - mean) / std).transpose(2, 0, 1)[None].astype(np.float32)
    y = emb.run(None, {"input": x})[0]
    y.astype("<f4").tofile(os.path.join(ref, "embedder_astronaut_crop.f32"))
    index["embedder_astronaut_crop"] = {"shape": list(y.shape)}

    with open(os.path.join(ref, "index.json"), "w") as f:
        json.dump(index, f, indent=1)
    print(f"reference outputs in {ref}: {index}")


if __name__ == "__main__":
    sys.exit(main())
