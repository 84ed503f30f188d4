#!/usr/bin/env bash
# Debian's chromium (/usr/bin/chromium), the headless browser of the report's rendering test
# (tests/test_report_browser.py). Does nothing when it is installed; needs root and apt.
set -euo pipefail
command -v chromium >/dev/null && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
    echo "install-chromium: chromium missing; install Debian's chromium package (needs root and apt)" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1 || {
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1
}
echo "install-chromium: installed $(dpkg-query -W -f='${Version}' chromium)"
