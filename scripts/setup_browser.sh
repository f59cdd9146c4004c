#!/usr/bin/env bash
# Installs what the dashboard's real-browser test needs when it is missing: Debian's
# `chromium` and `chromium-driver` (chromedriver), from the distribution's own archive.
# Nothing else: the test itself is a standard-library Python script.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1; then
  exit 0
fi
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
echo "== installing chromium and chromium-driver (apt) =="
if ! $SUDO apt-get install -y --no-install-recommends chromium chromium-driver; then
  $SUDO apt-get update
  $SUDO apt-get install -y --no-install-recommends chromium chromium-driver
fi
command -v chromium >/dev/null && command -v chromedriver >/dev/null
