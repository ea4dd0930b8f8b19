#!/usr/bin/env bash
# Set up usdsmile on a fresh machine and run the main job on the bundled samples.
#
#   ./scripts/bootstrap.sh          # make .venv, install, transfer the sample smile into out/
#
# What it does, in order:
#   1. Debian/Ubuntu only, as root (or with sudo): installs the off-screen GL libraries
#      VTK needs for `usdsmile inspect` (libegl1, libgl1-mesa-dri) if they are missing.
#   2. Makes a virtual environment in .venv (USDSMILE_VENV overrides) with Python >= 3.11
#      (PYTHON overrides the interpreter) and installs usdsmile with its inspect and test extras.
#   3. Runs the main job on samples/: validate both faces, transfer the hero's knowing
#      smile onto the villain (out/villain_knowing.usda, the samples stay untouched) and
#      draw it (out/villain_knowing.png).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${USDSMILE_VENV:-.venv}
PYTHON=${PYTHON:-python3}

apt_packages=(libegl1 libgl1-mesa-dri)
if command -v dpkg >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  missing=()
  for p in "${apt_packages[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
  if [ ${#missing[@]} -gt 0 ]; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    echo "bootstrap: installing ${missing[*]} (off-screen OpenGL for VTK)"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
fi

"$PYTHON" - <<'PY'
import sys
if sys.version_info < (3, 11):
    sys.exit(f"bootstrap: usdsmile needs Python >= 3.11, {sys.executable} is {sys.version.split()[0]}")
PY
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
# constraints.txt: usd-core at the minimum pyproject.toml declares (the version CI tests)
"$VENV/bin/python" -m pip install --quiet -e '.[inspect,test]' -c constraints.txt

usdsmile="$VENV/bin/usdsmile"
mkdir -p out
"$usdsmile" --version
"$usdsmile" validate samples/
"$usdsmile" transfer samples/hero.usda samples/villain.usda --smile knowing -o out/villain_knowing.usda
"$usdsmile" validate out/villain_knowing.usda
if "$usdsmile" inspect --help >/dev/null 2>&1; then
  "$usdsmile" inspect out/villain_knowing.usda --smile knowing -o out/villain_knowing.png --size 1200x600 \
    || echo "bootstrap: inspect could not draw (no off-screen OpenGL?); the transfer itself is done"
fi
echo "bootstrap: done. Tests: $VENV/bin/python -m pytest"
