#!/usr/bin/env bash
# Set up usdsmile on a fresh machine and run the main job on the bundled samples.
#
#   ./scripts/bootstrap.sh          # make .venv, install, transfer the sample smile into out/
#
# What it does, in order:
#   1. Debian/Ubuntu only, as root (or with sudo): installs the off-screen GL libraries
#      VTK needs for `usdsmile inspect` (libegl1, libgl1-mesa-dri), and chromium +
#      chromium-driver (the headless browser the inspect --html page is tested in) and
#      nodejs/npm if there is no node, when they are missing.
#   2. Makes a virtual environment in .venv (USDSMILE_VENV overrides) with Python >= 3.11
#      (PYTHON overrides the interpreter) and installs usdsmile with its inspect, export and
#      test extras.
#   3. Vendors three.js and the Khronos glTF validator into web/node_modules (`npm ci` with
#      web/package-lock.json; skipped when node_modules already matches the lock).
#   4. Runs the main job on samples/: validate both faces, transfer the hero's knowing
#      smile onto the villain (out/villain_knowing.usda, the samples stay untouched) and
#      draw it (out/villain_knowing.png), export it as glTF (out/villain_knowing.glb, checked
#      by the validator) and as a web page (out/villain_knowing.html).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${USDSMILE_VENV:-.venv}
PYTHON=${PYTHON:-python3}

apt_packages=(libegl1 libgl1-mesa-dri chromium chromium-driver)
command -v node >/dev/null 2>&1 || apt_packages+=(nodejs npm)
if command -v dpkg >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  missing=()
  for p in "${apt_packages[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
  if [ ${#missing[@]} -gt 0 ]; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    echo "bootstrap: installing ${missing[*]} (off-screen OpenGL for VTK, the browser and node for the web page)"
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
"$VENV/bin/python" -m pip install --quiet -e '.[inspect,export,test]' -c constraints.txt
# byte-compile the package as a wheel install would: an editable install leaves that to the first
# import, and where PYTHONDONTWRITEBYTECODE is set every usdsmile process compiled ~80 modules again
# (~0.09 s a command; Python still checks each cached file against its source)
"$VENV/bin/python" -m compileall -q usdsmile > /dev/null

# three.js (inlined into inspect --html pages) and gltf-validator, pinned by web/package-lock.json;
# skipped when web/node_modules already holds exactly the locked packages (npm's own record of
# what it installed, node_modules/.package-lock.json, matches the lock)
web_current() {
  "$PYTHON" - <<'PY'
import json, sys
try:
    want = json.load(open("web/package-lock.json"))["packages"]
    have = json.load(open("web/node_modules/.package-lock.json"))["packages"]
except (OSError, ValueError, KeyError):
    sys.exit(1)
pick = lambda d: {k: (v.get("version"), v.get("integrity")) for k, v in d.items() if k}
sys.exit(0 if pick(want) == pick(have) else 1)
PY
}
if command -v npm >/dev/null 2>&1; then
  if ! web_current; then
    echo "bootstrap: npm ci in web/ (three.js, gltf-validator)"
    (cd web && npm ci --no-audit --no-fund --loglevel=error)
  fi
else
  echo "bootstrap: no npm: usdsmile inspect --html and export --validate will say so"
fi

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
if [ -d web/node_modules/three ]; then
  "$usdsmile" export out/villain_knowing.usda -o out/villain_knowing.glb --validate
  "$usdsmile" inspect out/villain_knowing.usda --html out/villain_knowing.html
fi
echo "bootstrap: done. Tests: $VENV/bin/python -m pytest"
