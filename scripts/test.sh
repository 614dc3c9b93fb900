#!/usr/bin/env bash
# Builds and runs every ilcan test: unit and property tests, vcan tests against a real
# Linux kernel (natively, or inside a QEMU VM where this kernel has no SocketCAN), the unit
# tests again under AddressSanitizer + UndefinedBehaviorSanitizer, a short libFuzzer run,
# and an outside CMake project built against the installed tree (find_package(ilcan)).
#
# Usage: scripts/test.sh [--quick]   (--quick: main build and its tests only)
# Environment: ILCAN_TEST_SEED, ILCAN_TEST_COUNT (property tests), ILCAN_JOBS (build jobs).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
jobs=${ILCAN_JOBS:-$(nproc)}
quick=0
[[ ${1:-} == --quick ]] && quick=1

step() { printf '\n=== %s ===\n' "$*"; }
t0=$(date +%s)

step "main build (Release, tests, benchmarks)"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DILCAN_BUILD_TESTS=ON \
  -DILCAN_BUILD_BENCHMARKS=ON >/dev/null
cmake --build build -j "$jobs"

step "unit and property tests"
ctest --test-dir build -L unit -j "$jobs" --output-on-failure

step "vcan tests on a real kernel (label vcan)"
ctest --test-dir build -L vcan --output-on-failure

if ((quick)); then
  echo "quick run: done in $(($(date +%s) - t0)) s"
  exit 0
fi

step "install tree + outside project (find_package(ilcan))"
rm -rf build/_install build/_outside
cmake --install build --prefix "$root/build/_install" >/dev/null
cmake -S tests/install/outside -B build/_outside -G Ninja \
  -DCMAKE_PREFIX_PATH="$root/build/_install" >/dev/null
cmake --build build/_outside
./build/_outside/outside_ilcan "$root/build/_install/share/ilcan/config/default.yaml"

step "sanitizer build (ASan + UBSan): unit tests"
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DILCAN_SANITIZE=ON \
  -DILCAN_BUILD_BENCHMARKS=OFF -DILCAN_BUILD_APPS=OFF >/dev/null
cmake --build build-asan -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
  ctest --test-dir build-asan -L unit -j "$jobs" --output-on-failure

step "ThreadSanitizer build: the lock-free rings (label tsan)"
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DILCAN_TSAN=ON \
  -DILCAN_BUILD_BENCHMARKS=OFF -DILCAN_BUILD_APPS=OFF >/dev/null
cmake --build build-tsan -j "$jobs" --target ilcan_rt_tests
TSAN_OPTIONS=halt_on_error=1 ctest --test-dir build-tsan -L tsan --output-on-failure

step "fuzz build (clang, libFuzzer): short runs (label fuzz)"
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DILCAN_FUZZ=ON -DILCAN_BUILD_TESTS=OFF -DILCAN_BUILD_BENCHMARKS=OFF -DILCAN_BUILD_APPS=OFF \
  >/dev/null
cmake --build build-fuzz -j "$jobs"
ctest --test-dir build-fuzz -L fuzz --output-on-failure

echo
echo "all tests passed in $(($(date +%s) - t0)) s"
