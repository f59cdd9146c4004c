#!/usr/bin/env python3
"""ONNX Runtime's own (Python) latency for the fetched models, for docs/benchmarks.md.
Measurement only; never used at run time.
Usage: ort_python_timing.py [--threads 2] [--reps 20] [--no-spin] [--detector-only]
                             [--detector FILE ...]
--detector names detector builds in the cache's models folder (default: the float32 640 one,
yolov8-person-fall.onnx); each is timed on an input of its own size.
--no-spin turns off ONNX Runtime's spin-waiting of idle intra-op threads (it spins by default),
which matters when the cores are shared with other work (docs/vision.md)."""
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
    ap.add_argument("--no-spin", action="store_true")
    ap.add_argument("--detector-only", action="store_true")
    ap.add_argument("--detector", action="append", default=None,
                    help="detector file in the cache's models folder (repeatable)")
    a = ap.parse_args()
    cache = os.environ.get("TAGALONG_CACHE") or os.path.expanduser("~/.cache/tagalong")
    so = ort.SessionOptions()
    so.intra_op_num_threads = a.threads
    so.inter_op_num_threads = 1
    if a.no_spin:
        so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    rng = np.random.default_rng(0)
    for name in a.detector or ["yolov8-person-fall.onnx"]:
        det = ort.InferenceSession(os.path.join(cache, "models", name), so,
                                   providers=["CPUExecutionProvider"])
        side = det.get_inputs()[0].shape[2]
        x = rng.uniform(0, 1, (1, 3, side, side)).astype(np.float32)
        print("detector %s 1x3x%dx%d (threads %d, spin %s): median %.1f ms, mean %.1f ms"
              % ((name, side, side, a.threads, "off" if a.no_spin else "on") + bench(det, x, a.reps)))
    if a.detector_only:
        return
    emb = ort.InferenceSession(os.path.join(cache, "models", "mobilenetv2_embedder.onnx"), so,
                               providers=["CPUExecutionProvider"])
    for n, h, w in [(1, 224, 224), (10, 224, 224), (1, 128, 64), (10, 128, 64)]:
        x = rng.standard_normal((n, 3, h, w)).astype(np.float32)
        print("embedder %dx3x%dx%d: median %.1f ms, mean %.1f ms" % ((n, h, w) + bench(emb, x, a.reps)))


if __name__ == "__main__":
    main()
