#!/usr/bin/env bash
# System packages the workspace needs on Debian 12 (run as root, or with sudo available).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi
$SUDO apt-get update
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends \
  build-essential pkg-config libmujoco-dev libmujoco-samples \
  libfontconfig1-dev libfreetype-dev fonts-dejavu-core
