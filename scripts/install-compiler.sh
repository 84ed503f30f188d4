#!/usr/bin/env bash
# A C++ compiler for the project's LAMMPS plugin (fix pyy/barostat, the default P_yy control;
# shearcell/plugin.py builds it against the lammps wheel's headers). Does nothing when g++ (or $CXX)
# is there; otherwise Debian's g++ (needs root and apt). Without one, loading.control: nph runs.
set -euo pipefail
command -v "${CXX:-g++}" >/dev/null && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
    echo "install-compiler: no C++ compiler; install g++ (or set CXX), or use loading.control: nph" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends g++ >/dev/null 2>&1
echo "install-compiler: installed $(g++ --version | head -1)"
