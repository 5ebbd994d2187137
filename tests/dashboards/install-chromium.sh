#!/bin/sh
# Debian's Chromium for the dashboard's browser tests (Playwright drives /usr/bin/chromium;
# it cannot download a browser of its own here). Part of the README's test command.
set -e
if [ -x /usr/bin/chromium ]; then exit 0; fi
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium >/dev/null
/usr/bin/chromium --version
