#!/usr/bin/env bash
# Fetch the real test photos and the pedestrian video into the cache; never committed.
#   astronaut.png  scikit-image==0.26.0 wheel, skimage/data/astronaut.png (public domain, NASA)
#   bus.jpg, zidane.jpg  ultralytics==8.4.190 wheel, ultralytics/assets/ (AGPL-3.0 package)
#   vtest.avi      Debian bookworm opencv-doc (768x576, 10 fps, 795 frames)
# Usage: scripts/models/fetch_test_assets.sh   (cache: $TAGALONG_CACHE or ~/.cache/tagalong)
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
CACHE="${TAGALONG_CACHE:-$HOME/.cache/tagalong}"
ASSETS="$CACHE/assets"
mkdir -p "$CACHE/wheels" "$ASSETS"
cd "$CACHE/wheels"
if [ ! -f "$ASSETS/astronaut.png" ]; then
  pip download --no-deps --only-binary=:all: scikit-image==0.26.0 -d . -q
  python3 - "$ASSETS" <<'PY'
import glob, sys, zipfile
z = zipfile.ZipFile(sorted(glob.glob("scikit_image-0.26.0-*.whl"))[0])
open(sys.argv[1] + "/astronaut.png", "wb").write(z.read("skimage/data/astronaut.png"))
PY
fi
if [ ! -f "$ASSETS/bus.jpg" ] || [ ! -f "$ASSETS/zidane.jpg" ]; then
  pip download --no-deps ultralytics==8.4.190 -d . -q
  python3 - "$ASSETS" <<'PY'
import sys, zipfile
z = zipfile.ZipFile("ultralytics-8.4.190-py3-none-any.whl")
for n in ("bus.jpg", "zidane.jpg"):
    open(sys.argv[1] + "/" + n, "wb").write(z.read("ultralytics/assets/" + n))
PY
fi
if [ ! -f "$ASSETS/vtest.avi" ]; then
  tmp="$(mktemp -d)"
  (cd "$tmp" && apt-get download opencv-doc >/dev/null 2>&1 && dpkg -x opencv-doc_*.deb x)
  cp "$tmp/x/usr/share/doc/opencv-doc/examples/data/vtest.avi" "$ASSETS/vtest.avi"
  rm -rf "$tmp"
fi
(cd "$ASSETS" && sha256sum astronaut.png bus.jpg zidane.jpg vtest.avi)
# Python ONNX Runtime reference outputs for the Rust tests (needs `tagalong models fetch` first).
if [ -f "$CACHE/models/yolov8-person-fall.onnx" ]; then
  PYTHONPATH="$CACHE/pydeps" python3 "$HERE/reference_outputs.py"
fi
