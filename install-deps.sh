#!/usr/bin/env bash
# System packages the workspace needs on Debian 12 (run as root, or with sudo available), then
# the real-viewer test's npm packages (tests/viewer: npm ci, as the invoking user).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi
$SUDO apt-get update
# chromium: the real-viewer test (tests/viewer.rs) opens logs in Foxglove Studio in it.
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends \
  build-essential pkg-config libmujoco-dev libmujoco-samples \
  libfontconfig1-dev libfreetype-dev fonts-dejavu-core chromium
# Node.js and npm for tests/viewer: kept if present (the viewer's playwright-core wants Node.js
# 20 or newer); otherwise Debian's.
if ! command -v npm >/dev/null; then
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends nodejs npm
fi
"$(dirname "$0")/tests/viewer/setup.sh"
