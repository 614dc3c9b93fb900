#!/usr/bin/env bash
# Builds and runs every ilcan test: unit and property tests, vcan tests against a real
# Linux kernel (natively, or inside a QEMU VM where this kernel has no SocketCAN), the unit and
# CLI tests again under AddressSanitizer + UndefinedBehaviorSanitizer (the apps instrumented too),
# libFuzzer runs of every parser (clang, the module libraries instrumented), and an outside
# CMake project built against the installed tree (find_package(ilcan)).
#
# Usage: scripts/test.sh [--quick]   (--quick: main build and its tests only)
# Environment: ILCAN_TEST_SEED, ILCAN_TEST_COUNT (property tests), ILCAN_JOBS (build jobs),
# ILCAN_FAIL_ON_SKIP=1 (any skipped test fails the run).
#
# Skipped tests are never counted as passed: ctest's "Not Run"/"Skipped" (a SKIP_RETURN_CODE
# such as vcan_experiment's 77 when the emulated guest was too slow to learn from, a GTEST_SKIP
# such as the malloc-counting tests under the sanitizers) and gtest cases skipped inside a
# binary that ctest runs as one test. Each ctest step reads them from its JUnit report; the end
# lists them by name and the last line reads "all tests passed except N skipped" instead of
# "all tests passed". By default a skip does not fail the run: some are expected (the sanitizer
# build cannot count mallocs), and a CI that turned red on them would be ignored; the named
# list keeps them visible. ILCAN_FAIL_ON_SKIP=1 makes any skip fail the run (exit 1).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
jobs=${ILCAN_JOBS:-$(nproc)}
quick=0
[[ ${1:-} == --quick ]] && quick=1

step() { printf '\n=== %s ===\n' "$*"; }
t0=$(date +%s)

# The skipped tests of a ctest JUnit report, one "test: reason" per line.
# shellcheck disable=SC2016
skipped_py='
import re, sys
import xml.etree.ElementTree as ET

for case in ET.parse(sys.argv[1]).getroot().iter("testcase"):
    name = case.get("name")
    out = case.findtext("system-out") or ""
    skip = case.find("skipped")
    if skip is not None or case.get("status") in ("notrun", "disabled"):
        why = skip.get("message", "") if skip is not None else ""
        why = why or case.get("status", "")
        # ctest gives only its rule ("SKIP_RETURN_CODE=77", "SKIP_REGULAR_EXPRESSION_MATCHED");
        # the reason the test gave: the line after gtest "file:line: Skipped", else its last
        # line that starts with "SKIP", when it printed one.
        lines = [l.strip() for l in out.splitlines()]
        said = [lines[i + 1] for i, l in enumerate(lines[:-1]) if l.endswith(": Skipped")]
        said = [l for l in said if l] or [l for l in lines if l.startswith("SKIP")]
        print(f"{name}: {said[-1] if said else why}")
    elif case.find("failure") is None:
        # A passed binary whose cases skipped in part (gtest lists them at the end).
        for c in sorted(set(re.findall(r"^\[  SKIPPED \] ([\w/.]+)\s*$", out, re.M))):
            print(f"{name}: gtest case {c} skipped (the rest passed)")
'

# ctest_run BUILD_DIR ARGS...: ctest --test-dir BUILD_DIR ARGS... with a JUnit report; the
# tests it skipped are printed and added to `skipped` ("BUILD_DIR: test: reason").
# Returns ctest's status (1 as well when no report was written).
skipped=()
ctest_run() {
  local dir=$1
  shift
  local junit=$root/$dir/ctest-junit.xml
  rm -f "$junit"
  local rc=0 line n=0
  # ctest keeps 1 KiB of a passed test's output by default, cut at the end: where gtest lists
  # its skipped cases. Keep 1 MiB, cut from the head.
  ctest --test-dir "$dir" "$@" --output-junit "$junit" --test-output-size-passed 1048576 \
    --test-output-truncation head || rc=$?
  if [[ ! -s $junit ]]; then
    echo "test.sh: ctest wrote no JUnit report ($junit), so skipped tests cannot be told" >&2
    return $((rc == 0 ? 1 : rc))
  fi
  while IFS= read -r line; do
    [[ -n $line ]] || continue
    skipped+=("$dir: $line")
    ((n == 0)) && echo "skipped here (not passed):"
    echo "  $line"
    n=$((n + 1))
  done < <(/usr/bin/python3 -c "$skipped_py" "$junit")
  return "$rc"
}

# report_done MESSAGE: MESSAGE when nothing was skipped; else the skipped tests by name and
# MESSAGE with "all tests passed" made "all tests passed except N skipped".
report_done() {
  local n=${#skipped[@]}
  echo
  if ((n == 0)); then
    echo "$1"
    return 0
  fi
  echo "skipped tests ($n, not passed):"
  printf '  %s\n' "${skipped[@]}"
  echo "${1/all tests passed/all tests passed except $n skipped}"
  if [[ ${ILCAN_FAIL_ON_SKIP:-0} == 1 ]]; then
    echo "ILCAN_FAIL_ON_SKIP=1: failing because of the $n skipped test(s)"
    return 1
  fi
}

step "main build (Release, tests, benchmarks)"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DILCAN_BUILD_TESTS=ON \
  -DILCAN_BUILD_BENCHMARKS=ON >/dev/null
cmake --build build -j "$jobs"

step "unit and property tests"
ctest_run build -L unit -j "$jobs" --output-on-failure

step "vcan tests on a real kernel (label vcan)"
ctest_run build -L vcan --output-on-failure

if ((quick)); then
  report_done "quick run: all tests passed in $(($(date +%s) - t0)) s"
  exit $?
fi

step "install tree + outside project (find_package(ilcan))"
rm -rf build/_install build/_outside
cmake --install build --prefix "$root/build/_install" >/dev/null
cmake -S tests/install/outside -B build/_outside -G Ninja \
  -DCMAKE_PREFIX_PATH="$root/build/_install" >/dev/null
cmake --build build/_outside
./build/_outside/outside_ilcan "$root/build/_install/share/ilcan/config/default.yaml"

step "ThreadSanitizer build: the lock-free rings (label tsan)"
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DILCAN_TSAN=ON \
  -DILCAN_BUILD_BENCHMARKS=OFF -DILCAN_BUILD_APPS=OFF >/dev/null
cmake --build build-tsan -j "$jobs" --target ilcan_rt_tests
TSAN_OPTIONS=halt_on_error=1 ctest_run build-tsan -L tsan --output-on-failure

# The unit tests and the CLI tests (the real ilcan and ilcan-rt executables: cli.*, study.short,
# cli.outputs) under ASan + UBSan (g++), leak detection on. (One clang build for these and the
# fuzzers was tried: Em.RecoversKnownQAndRFromLongData then ran 1122 s and failed, EM converging
# elsewhere under clang's floating point; see the stop 23 note.)
step "sanitizer build (ASan + UBSan): unit and CLI tests (label unit)"
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DILCAN_SANITIZE=ON \
  -DILCAN_BUILD_BENCHMARKS=OFF -DILCAN_BUILD_APPS=ON >/dev/null
cmake --build build-asan -j "$jobs"
# The Release run's measured test times order this run (ctest starts the costliest first):
# the same tests, and the longest there (the EM tests) are the longest here, where started late
# in declaration order they were the stage's tail.
if [[ -f build/Testing/Temporary/CTestCostData.txt ]]; then
  mkdir -p build-asan/Testing/Temporary
  cp build/Testing/Temporary/CTestCostData.txt build-asan/Testing/Temporary/
fi
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
  ctest_run build-asan -L unit -j "$jobs" --output-on-failure

step "fuzz build (clang, libFuzzer, module libraries instrumented): 30 s per target (label fuzz)"
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DILCAN_FUZZ=ON -DILCAN_BUILD_TESTS=OFF -DILCAN_BUILD_BENCHMARKS=OFF -DILCAN_BUILD_APPS=OFF \
  >/dev/null
cmake --build build-fuzz -j "$jobs" --target ilcan_fuzzers
ctest_run build-fuzz -L fuzz -j "$jobs" --output-on-failure

report_done "all tests passed in $(($(date +%s) - t0)) s"
