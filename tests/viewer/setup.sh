#!/usr/bin/env bash
# Installs what tests/viewer/run.sh needs: Debian's Chromium and the pinned npm packages
# (package-lock.json; @foxglove/studio-base 1.48.0 ships the built Foxglove Studio web app).
set -euo pipefail
cd "$(dirname "$0")"
if ! [ -x /usr/bin/chromium ]; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi
if [ -f package-lock.json ]; then
  npm ci --no-audit --no-fund
else
  npm install --no-audit --no-fund
fi
