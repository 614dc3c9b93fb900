#!/usr/bin/env bash
# Captures examples/robot-1khz.log with the real candump on vcan inside the VM (or natively):
# scripts/example_traffic.py puts 1 kHz robot-style traffic on vcan0..vcan2.
# Usage: scripts/capture-example.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-0.3}
out=$(pwd)/examples
mkdir -p "$out"
scripts/vcan-vm.sh --buses 3 --fd-buses 0 --rw "$out" -- bash -c "
  set -e; cd '$out'; rm -f candump-*.log
  candump -l vcan0 vcan1 vcan2 & pid=\$!
  sleep 1
  /usr/bin/python3 '$(pwd)/scripts/example_traffic.py' $seconds
  sleep 0.5; kill -INT \$pid; wait \$pid || true
  mv candump-*.log robot-1khz.log"
wc -l "$out/robot-1khz.log"
