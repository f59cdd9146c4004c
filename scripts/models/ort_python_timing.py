#!/usr/bin/env python3
"""ONNX Runtime's own (Python) latency for the fetched models, for docs/benchmarks.md.
Measurement only; never used at run time. Usage: ort_python_timing.py [--threads 2]"""
import argparse
import os
import time

import numpy as np
import onnxruntime as ort


def bench(sess, x, reps):
    name = sess.get_inputs()[0].name
    for _ in range(3):
        sess.run(None, {name: x})
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        sess.run(None, {name: x})
        t.append(time.perf_counter() - t0)
    t.sort()
    return 1e3 * t[len(t) // 2], 1e3 * np.mean(t)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reps", type=int, default=20)
    a = ap.parse_args()
    cache = os.environ.get("TAGALONG_CACHE") or os.path.expanduser("~/.cache/tagalong")
    so = ort.SessionOptions()
    so.intra_op_num_threads = a.threads
    so.inter_op_num_threads = 1
    rng = np.random.default_rng(0)
    det = ort.InferenceSession(os.path.join(cache, "models", "yolov8-person-fall.onnx"), so,
                               providers=["CPUExecutionProvider"])
    x = rng.uniform(0, 1, (1, 3, 640, 640)).astype(np.float32)
    print("detector 1x3x640x640: median %.1f ms, mean %.1f ms" % bench(det, x, a.reps))
    emb = ort.InferenceSession(os.path.join(cache, "models", "mobilenetv2_embedder.onnx"), so,
                               providers=["CPUExecutionProvider"])
    for n, h, w in [(1, 224, 224), (10, 224, 224), (1, 128, 64), (10, 128, 64)]:
        x = rng.standard_normal((n, 3, h, w)).astype(np.float32)
        print("embedder %dx3x%dx%d: median %.1f ms, mean %.1f ms" % ((n, h, w) + bench(emb, x, a.reps)))


if __name__ == "__main__":
    main()
