#!/usr/bin/env bash
# System packages the workspace needs on Debian 12 (run as root, or with sudo available), then
# the real-viewer test's npm packages (tests/viewer: npm ci, as the invoking user).
# slurmctld, slurmd, slurm-client and munge are for the cluster test (tests/cluster.rs runs
# cluster/slurm/local-test.sh); python3-venv is for cluster/k8s/validate.sh, which puts the
# PyPI package kubernetes-validate in a virtualenv; debootstrap is for the cluster image test
# (tests/cluster_image.rs makes a Debian 12 root filesystem of cluster/runtime-packages.txt).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi
$SUDO apt-get update
# chromium: the real-viewer test (tests/viewer.rs) opens logs in Foxglove Studio in it.
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends \
  build-essential pkg-config libmujoco-dev libmujoco-samples \
  libfontconfig1-dev libfreetype-dev fonts-dejavu-core chromium \
  slurmctld slurmd slurm-client munge python3 python3-venv debootstrap
# Node.js and npm for tests/viewer: kept if present (the viewer's playwright-core wants Node.js
# 20 or newer); otherwise Debian's.
if ! command -v npm >/dev/null; then
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends nodejs npm
fi
"$(dirname "$0")/tests/viewer/setup.sh"
