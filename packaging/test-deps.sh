#!/bin/sh
# Tools the tests use beyond Python: Xvfb (the bundle's window under a virtual X server),
# xwininfo (finds that window), desktop-file-validate (checks the menu entry).
# Installs the missing ones with apt as root; says what to install otherwise. The screen-fit
# test also runs the app on the xcb platform: Qt's X libraries come from system-deps.sh.
set -u
sh "$(dirname "$0")/system-deps.sh"
missing=""
command -v Xvfb >/dev/null 2>&1 || missing="$missing xvfb xauth"
command -v xwininfo >/dev/null 2>&1 || missing="$missing x11-utils"
command -v desktop-file-validate >/dev/null 2>&1 || missing="$missing desktop-file-utils"
[ -z "$missing" ] && exit 0
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "Installing test tools:$missing"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
else
  echo "Missing test tools (Debian/Ubuntu packages):$missing; tests that need them are skipped."
fi
exit 0
