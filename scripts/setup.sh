#!/usr/bin/env bash
# Installs what ups needs to build and test: Debian's packages, and the npm packages of the
# cell view's page (view/page/package-lock.json, into view/page/node_modules).
# Idempotent: when everything is already there it does nothing and prints nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
pkgs=(cmake ninja-build g++ pkg-config libeigen3-dev libnlopt-cxx-dev libtomlplusplus-dev libcli11-dev
      libgtest-dev libgmock-dev libbenchmark-dev libfmt-dev libedit-dev lua5.4 liblua5.4-dev liborocos-kdl-dev nlohmann-json3-dev
      clang libclang-rt-14-dev
      libwebsockets-dev gnuplot-nox chromium)
# node and npm: Debian's, unless the machine already has them (another packaging of node
# would conflict with Debian's npm).
command -v node >/dev/null || pkgs+=(nodejs)
command -v npm >/dev/null || pkgs+=(npm)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq >/dev/null
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# The page's packages (three.js, uPlot) and the browser tests' (puppeteer-core), exactly as
# the lock file says; again only when they are missing or the lock file changed.
page=view/page
if [ ! -f "$page/node_modules/.package-lock.json" ] || [ "$page/package-lock.json" -nt "$page/node_modules/.package-lock.json" ]; then
  echo "setup: installing the cell view's npm packages (npm ci in $page)" >&2
  (cd "$page" && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
fi
