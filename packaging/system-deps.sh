#!/bin/sh
# Qt's desktop plugin (xcb) needs X libraries that minimal Debian/Ubuntu systems lack.
# Installs them when missing (as root, or through sudo); prints what to do otherwise.
# Tests run offscreen and need none of this.
set -u
PY=${PY:-.venv/bin/python}
plugin=$("$PY" -c 'import PySide6, pathlib; print(pathlib.Path(PySide6.__file__).parent / "Qt/plugins/platforms/libqxcb.so")' 2>/dev/null) || exit 0
[ -f "$plugin" ] || exit 0
missing=$(ldd "$plugin" 2>/dev/null | awk '/not found/ {print $1}')
[ -z "$missing" ] && exit 0
pkgs="libxcb-cursor0 libxcb-icccm4 libxcb-keysyms1 libxcb-image0 libxcb-render-util0 \
libxcb-xinerama0 libxcb-shape0 libxcb-randr0 libxcb-xkb1 libxkbcommon-x11-0 libegl1 libgl1 \
libfontconfig1 libdbus-1-3"
echo "Qt's window plugin is missing: $(echo $missing | tr '\n' ' ')"
if command -v apt-get >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && apt-get install -y -qq $pkgs
  elif command -v sudo >/dev/null 2>&1; then
    echo "Installing them with sudo (Debian/Ubuntu packages: $pkgs)"
    sudo apt-get install -y $pkgs
  else
    echo "Install them as root: apt-get install $pkgs"
  fi
else
  echo "Install your distribution's packages for: $missing"
fi
exit 0
