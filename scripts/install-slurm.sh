#!/usr/bin/env bash
# Debian's SLURM and munge, for the test suite's single-node cluster (tests/slurm_cluster.py).
# Does nothing when they are installed; needs root and apt (Debian 12: slurm 22.05, munge 0.5.15).
set -euo pipefail
need=()
for prog in slurmctld slurmd sbatch munged; do command -v "$prog" >/dev/null || need+=("$prog"); done
[ ${#need[@]} -eq 0 ] && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
    echo "install-slurm: missing ${need[*]}; install Debian's slurmctld slurmd slurm-client munge (needs root and apt)" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
echo "install-slurm: installed $(slurmctld -V)"
