#!/usr/bin/env bash
# The main job, with no hardware. Until the simulated study lands (issue "The study"), it
# builds ilcan and shows what exists: the per-bus budget of the shipped robot configurations
# and the statistics of a shipped candump trace.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${ILCAN_JOBS:-$(nproc)}
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$jobs" --target ilcan
ilcan=./build/apps/ilcan

echo; echo "\$ ilcan busload config/default.yaml"
$ilcan busload config/default.yaml
echo; echo "\$ ilcan busload config/fd.yaml"
$ilcan busload config/fd.yaml
echo; echo "\$ ilcan trace stats examples/robot-1khz.log"
$ilcan trace stats examples/robot-1khz.log
