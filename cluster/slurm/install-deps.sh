#!/usr/bin/env bash
# Debian 12 packages for cluster/slurm/local-test.sh (a private single-node Slurm): the Slurm
# controller, node daemon and client commands (sbatch, squeue, ...) and MUNGE. Root or sudo.
# No daemon is started or configured here: local-test.sh starts its own, with its own config.
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi
$SUDO apt-get update
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends \
  slurmctld slurmd slurm-client munge
