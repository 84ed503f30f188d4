#!/usr/bin/env bash
# Debian's YADE 2023.02a (/usr/bin/yade), the engine that cross-checks the Lees-Edwards geometry
# (a periodic cell with a prescribed velocity gradient). Does nothing when it is installed; needs
# root and apt.
set -euo pipefail
command -v yade >/dev/null && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
    echo "install-yade: yade missing; install Debian's yade package (needs root and apt)" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends yade >/dev/null 2>&1
echo "install-yade: installed $(dpkg-query -W -f='${Version}' yade)"
