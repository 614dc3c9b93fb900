#!/usr/bin/env bash
# Captures the robot's buses with can-utils' candump beside ilcan-rt's own trace: an
# independent record of the run (same candump -l format; `ilcan trace stats` reads both).
# NOT TESTED ON REAL HARDWARE — see docs/deployment.md.
#
#   capture.sh OUTDIR can0 [can1 ...] -- ilcan-rt ARGS...
set -euo pipefail
out=${1:?usage: capture.sh OUTDIR can0 [can1 ...] -- ilcan-rt ARGS...}
shift
ifaces=()
while (($#)) && [[ $1 != -- ]]; do ifaces+=("$1"); shift; done
[[ ${1:-} == -- ]] || { echo "capture.sh: missing -- before the ilcan-rt command" >&2; exit 2; }
shift
mkdir -p "$out"
# Error frames too (bus-off, error passive), like the controller's own trace.
args=()
for dev in "${ifaces[@]}"; do args+=("$dev,0:0,#FFFFFFFF"); done
(cd "$out" && exec chrt -f 60 candump -l "${args[@]}" 2>/dev/null || exec candump -l "${args[@]}") &
dump=$!
sleep 0.5
set +e
"$@"
rc=$?
set -e
sleep 0.2
kill -INT "$dump"
wait "$dump" || true
echo "capture.sh: candump log in $out, ilcan-rt exited with $rc"
exit $rc
