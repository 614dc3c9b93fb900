#!/usr/bin/env bash
# Proves that the vcan runner gives a real SocketCAN: can-utils send classic, remote, extended,
# error and FD frames, and two candump captures check what the kernel delivered, including
# its own filtering (error frames only to a socket that asked for them, FD frames only on an
# FD-capable bus).
#
#   scripts/vcan-vm.sh -- bash tests/vcan/smoke_can_utils.sh      (ctest: vcan_smoke_can_utils)
set -euo pipefail

fail() {
  echo "FAIL: $*"
  exit 1
}
ok() { echo "ok - $*"; }

for dev in vcan0 vcanfd0; do
  [[ -e /sys/class/net/$dev ]] || fail "no $dev here; run this through scripts/vcan-vm.sh"
done
[[ $(</sys/class/net/vcan0/mtu) == 16 ]] || fail "vcan0 should be classic CAN (mtu 16)"
[[ $(</sys/class/net/vcanfd0/mtu) == 72 ]] || fail "vcanfd0 should be CAN FD (mtu 72)"
ok "vcan0 (mtu 16) and vcanfd0 (mtu 72) are up (runner: ${ILCAN_VCAN_RUNNER:-none})"

work=$(mktemp -d)
pids=()
trap 'kill "${pids[@]}" 2>/dev/null; rm -rf "$work"' EXIT

# bus: vcan0 only, no error mask. all: every interface, every frame, every error class.
candump -L vcan0 >"$work/bus.log" &
pids+=($!)
candump -L any,0:0,#FFFFFFFF >"$work/all.log" &
pids+=($!)

# Sends a marker frame until both captures have it: candump has no "ready" signal, and under
# emulation it may take a while to bind. Marker frames are left out of the comparison.
sync_captures() {
  local tries
  for ((tries = 0; tries < 300; tries++)); do
    cansend vcan0 "7FF#$1"
    if grep -q "vcan0 7FF#$1\$" "$work/bus.log" && grep -q "vcan0 7FF#$1\$" "$work/all.log"; then
      return 0
    fi
    sleep 0.1
  done
  fail "candump did not see marker 7FF#$1 within 30 s"
}
sync_captures 5E

cansend vcan0 123#DEADBEEF
cansend vcan0 1F334455#1122334455667788 # extended id
cansend vcan0 321#R                     # remote request
cangen vcan0 -n 20 -I 42A -L 4 -D i -g 1 # payload counts up: 00000000, 01000000, ...
cansend vcan0 20000040#0000000000007F80 # error frame: bus-off, rx error counter 0x80
cansend vcanfd0 123##1DEADBEEF          # FD, bit rate switch
cansend vcanfd0 "1F334455##0$(printf '%02X' {0..63})" # FD, 64 bytes
if cansend vcan0 123##1DEADBEEF >/dev/null 2>&1; then
  fail "cansend put an FD frame on the classic vcan0"
fi
ok "cansend refuses an FD frame on the classic vcan0"
sync_captures E0

# "(timestamp) iface frame" -> "iface frame", markers dropped. candump pads the interface name
# to the longest seen so far, so fields are rejoined. The FDF flag (0x04) that newer kernels
# set on every FD frame is cleared, so ##5 and ##1 compare equal.
frames() {
  awk '$3 !~ /^7FF#/ { print $2, $3 }' "$1" |
    sed -E 's/##4/##0/; s/##5/##1/; s/##6/##2/; s/##7/##3/'
}
# Kernel timestamps never go backwards within one socket.
check_monotonic() {
  awk -F'[()]' '{ if ($2 + 0 < last) { print "timestamp went back at line " NR ": " $0; exit 1 }
                  last = $2 + 0 }' "$1" || fail "$2: timestamps not monotonic"
}

expected_bus() {
  echo "vcan0 123#DEADBEEF"
  echo "vcan0 1F334455#1122334455667788"
  echo "vcan0 321#R"
  for ((i = 0; i < 20; i++)); do printf 'vcan0 42A#%02X000000\n' "$i"; done
}
expected_all() {
  expected_bus
  echo "vcan0 20000040#0000000000007F80"
  echo "vcanfd0 123##1DEADBEEF"
  echo "vcanfd0 1F334455##0$(printf '%02X' {0..63})"
}

compare() { # name expected-file capture-file
  if ! diff -u "$2" <(frames "$3") >"$work/diff"; then
    echo "--- $1: expected vs. captured"
    cat "$work/diff"
    fail "$1 capture differs"
  fi
}
expected_bus >"$work/bus.expected"
expected_all >"$work/all.expected"
compare "vcan0" "$work/bus.expected" "$work/bus.log"
ok "vcan0 capture: $(wc -l <"$work/bus.expected") frames exactly as sent, no error or FD frame"
compare "any + error mask" "$work/all.expected" "$work/all.log"
ok "any-interface capture with error mask: also the error frame and both FD frames"
check_monotonic "$work/bus.log" "vcan0"
check_monotonic "$work/all.log" "any"
ok "kernel timestamps are monotonic"
echo "PASS: real SocketCAN (kernel $(uname -r))"
