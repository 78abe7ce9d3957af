#!/usr/bin/env bash
# Installs what ups needs to build and test, from Debian's packages only.
# Idempotent: when everything is already there it does nothing and prints nothing.
set -euo pipefail
pkgs=(cmake ninja-build g++ libeigen3-dev libnlopt-cxx-dev libtomlplusplus-dev libcli11-dev
      libgtest-dev libgmock-dev libbenchmark-dev libfmt-dev libedit-dev lua5.4 liblua5.4-dev liborocos-kdl-dev nlohmann-json3-dev
      clang libclang-rt-14-dev)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "setup: installing ${missing[*]}" >&2
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq >/dev/null
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
