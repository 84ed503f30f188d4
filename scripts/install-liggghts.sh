#!/usr/bin/env bash
# Debian's LIGGGHTS-PUBLIC 3.8.0 (/usr/bin/liggghts, OpenMPI build), the second engine of the walls
# geometry (shearcell/engine.py finds it). Does nothing when it is installed; needs root and apt.
set -euo pipefail
command -v liggghts >/dev/null && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
    echo "install-liggghts: liggghts missing; install Debian's liggghts package (needs root and apt)" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends liggghts >/dev/null 2>&1
echo "install-liggghts: installed $(dpkg-query -W -f='${Version}' liggghts)"
