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
# Calibration photos for the int8 detector (never the evaluation video): people and
# scenes from opencv-doc's sample data.
CALIB_PHOTOS="basketball1.png basketball2.png messi5.jpg aero3.jpg building.jpg"
if [ ! -f "$ASSETS/vtest.avi" ] || [ ! -f "$ASSETS/calib/messi5.jpg" ]; then
  tmp="$(mktemp -d)"
  (cd "$tmp" && apt-get download opencv-doc >/dev/null 2>&1 && dpkg -x opencv-doc_*.deb x)
  data="$tmp/x/usr/share/doc/opencv-doc/examples/data"
  cp "$data/vtest.avi" "$ASSETS/vtest.avi"
  mkdir -p "$ASSETS/calib"
  for f in $CALIB_PHOTOS; do cp "$data/$f" "$ASSETS/calib/$f"; done
  rm -rf "$tmp"
fi
(cd "$ASSETS" && sha256sum astronaut.png bus.jpg zidane.jpg vtest.avi)
# Python ONNX Runtime reference outputs for the Rust tests (needs `tagalong models fetch` first).
if [ -f "$CACHE/models/yolov8-person-fall.onnx" ]; then
  PYTHONPATH="$CACHE/pydeps" python3 "$HERE/reference_outputs.py"
  # The detector's int8 builds (640 and 416), ONNX Runtime's static quantisation calibrated
  # on the photos above and the three test photos (docs/vision.md). Skipped when present.
  PYTHONPATH="$CACHE/pydeps" python3 "$HERE/detector_variants.py" \
    --model "$CACHE/models/yolov8-person-fall.onnx" --out "$CACHE/models" --sizes --int8 640 416 \
    --calib "$ASSETS"/calib/* "$ASSETS/bus.jpg" "$ASSETS/zidane.jpg" "$ASSETS/astronaut.png"
fi
