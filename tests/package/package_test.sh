#!/usr/bin/env bash
# Installs the build tree into a temporary prefix, builds consumer/ against it with
# find_package(ups) and runs it. Usage: package_test.sh BUILD_DIR CONSUMER_DIR CMAKE CXX
set -u
BUILD=$1; CONSUMER=$2; CMAKE=$3; CXX=$4
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL (package): $*"; exit 1; }
"$CMAKE" --install "$BUILD" --prefix "$T/prefix" >"$T/install.log" 2>&1 || fail "install: $(tail -20 "$T/install.log")"
for f in bin/upsrun bin/upscal bin/upsboard include/ups/kinematics.hpp include/ups/session.hpp include/ups/view.hpp \
         lib/libups_kinematics.a lib/cmake/ups/upsConfig.cmake share/ups/robots/upsarm.toml share/man/man1/upsrun.1 \
         share/bash-completion/completions/upsrun share/doc/ups/README.md share/doc/ups/cell-view.md share/ups/view/index.html; do
  [ -e "$T/prefix/$f" ] || fail "not installed: $f"
done
"$T/prefix/bin/upsrun" --version | grep -q '^upsrun (ups) ' || fail "the installed upsrun"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
"$CMAKE" -S "$CONSUMER" -B "$T/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER="$CXX" \
  -DCMAKE_PREFIX_PATH="$T/prefix" "${launcher[@]}" >"$T/configure.log" 2>&1 || fail "configure: $(tail -30 "$T/configure.log")"
"$CMAKE" --build "$T/build" >"$T/build.log" 2>&1 || fail "build: $(tail -30 "$T/build.log")"
out=$("$T/build/consumer" 2>&1) || fail "run: $out"
[ "$out" = "UPSarm: listing 1 plans 269 ticks" ] || fail "output: $out"
echo "ok package"
