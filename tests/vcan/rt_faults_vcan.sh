#!/usr/bin/env bash
# ilcan-rt against `ilcan sim` on real SocketCAN (vcan0..vcan2), with a fault while the table
# plays; after each, every drive's statusword 0x6041 (and error code 0x603F) is read back by SDO
# with an independent client (tests/vcan/sdo_read.py, a raw socket) — no drive may be left in
# operation enabled:
#   kill -9     ilcan-rt is killed outright: nothing more is sent; every drive stops itself on
#               the master heartbeat it no longer gets (0x1016 → EMCY 0x8130, 0x6007 = fault).
#               The time from the last master heartbeat to the last drive's EMCY is measured in
#               candump's capture and printed.
#   nmt stop    a foreign `cansend vcan0 000#0200`: ilcan-rt stops at once ("another master on
#               the bus"); the drives on vcan0 left operational and faulted (0x6007), the others
#               got the quick stop.
#   link down   `ip link set vcan1 down`: ilcan-rt sees the refused send in that cycle ("bus
#               refuses frames"); the drives on vcan1 stop on the master heartbeat.
#   bus-off     `cansend vcan1 20000040#...` (CAN_ERR_BUSOFF, as a controller reports it): an
#               immediate stop naming the drives on vcan1 unreachable; nothing more is sent
#               there, so they stop on the master heartbeat; the others get the quick stop.
#   emcy        an EMCY warning injected as drive 1's (`cansend vcan0 081#...`): a controlled
#               halt, then disable operation; every drive ends in switch on disabled.
#   sighup      SIGHUP (an ssh session dropped): a controlled halt; a second signal 0.3 s later
#               cuts it short with an immediate stop.
# In the VM the controller runs in slow motion (--simulation --time-scale K, K from
# ILCAN_VCAN_TIME_SCALE, default 60, as the other vcan tests of ilcan-rt; at 20 a loaded guest
# tripped the overrun-rate rule before the fault once): one cycle every K ms; the drives'
# consumer time is K times the configured one (master.consumer_ms × K), so is the kill -9
# reaction time.
#
#   scripts/vcan-vm.sh --buses 3 --fd-buses 0 -- bash tests/vcan/rt_faults_vcan.sh \
#       build/apps/ilcan build/apps/ilcan-rt .                       (ctest: vcan_rt_faults)
set -euo pipefail

ilcan=${1:?usage: rt_faults_vcan.sh ILCAN ILCAN_RT SOURCE_DIR}
ilcan_rt=${2:?}
src=${3:?}
cfg=$src/config/default.yaml
buses=vcan0,vcan1,vcan2
sdo="/usr/bin/python3 $src/tests/vcan/sdo_read.py"

fail() {
  echo "FAIL: $*"
  exit 1
}
ok() { echo "ok - $*"; }
for dev in vcan0 vcan1 vcan2; do
  [[ -e /sys/class/net/$dev ]] || fail "no $dev here; run this through scripts/vcan-vm.sh"
done
command -v cansend >/dev/null || fail "cansend (can-utils) missing"

work=$(mktemp -d "${TMPDIR:-/tmp}/rt-faults-vcan.XXXXXX")
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
t_start=$(date +%s.%N)
elapsed() { awk -v a="$t_start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f s", b - a }'; }

time_scale=1
rt_args=()
sim_args=()
pin=()
if [[ ${ILCAN_VCAN_RUNNER:-} == vm ]]; then
  time_scale=${ILCAN_VCAN_TIME_SCALE:-60}
  rt_args+=(--simulation --time-scale "$time_scale" --priority 0 --cpu 0)
  sim_args+=(--step-us 1000 --priority 10 --cpu 0)
  echo 4194304 >/proc/sys/net/core/rmem_max 2>/dev/null || true
  command -v taskset >/dev/null && pin=(taskset -c 1)
fi
consumer_ms=$(awk '/^ *consumer_ms:/ { print $2 }' "$cfg")
consumer_ms=${consumer_ms:-20}  # the default of the master section (robot_config.hpp)
echo "config: $cfg, time scale $time_scale, drives' consumer time $((consumer_ms * time_scale)) ms"

# A 3 s table: +3 deg on every joint over 2 s from home (where the sim starts), then hold.
"$ilcan" sim --config "$cfg" --write-table "$work/tables.csv" --table-s 3 --move-deg 3 \
  --move-s 2 >/dev/null || fail "ilcan sim --write-table"

# Starts candump, the sim and ilcan-rt for case $1; returns when the table plays.
start_case() {
  local name=$1
  mkdir -p "$work/$name/candump"
  (cd "$work/$name/candump" && exec "${pin[@]}" candump -l vcan0 vcan1 vcan2) &
  cd_pid=$!
  pids+=($cd_pid)
  "$ilcan" sim --config "$cfg" --bus "$buses" --seed 3 "${sim_args[@]}" >"$work/$name/sim.out" 2>&1 &
  sim_pid=$!
  pids+=($sim_pid)
  for ((i = 0; i < 300; i++)); do
    grep -q "sim: running" "$work/$name/sim.out" 2>/dev/null && break
    kill -0 "$sim_pid" 2>/dev/null || fail "$name: ilcan sim died: $(cat "$work/$name/sim.out")"
    sleep 0.1
  done
  sleep 1  # candump has no ready signal
  "$ilcan_rt" --config "$cfg" --tables "$work/tables.csv" --trace "$work/$name/rt.log" \
    --bus "$buses" --report-every 0.5 "${rt_args[@]}" >"$work/$name/rt.out" 2>&1 &
  rt_pid=$!
  for ((i = 0; i < 1200; i++)); do
    grep -q "phase playing" "$work/$name/rt.out" 2>/dev/null && return 0
    kill -0 "$rt_pid" 2>/dev/null || fail "$name: ilcan-rt ended before playing: $(cat "$work/$name/rt.out")"
    sleep 0.1
  done
  fail "$name: the table did not start playing within 120 s: $(tail -5 "$work/$name/rt.out")"
}

# Waits for ilcan-rt (at most $2 s) and checks its exit code ($1) and report line ($3).
end_rt() {
  local want=$1 limit=$2 pattern=$3 name=$4 rc
  for ((i = 0; i < limit * 10; i++)); do
    kill -0 "$rt_pid" 2>/dev/null || break
    sleep 0.1
  done
  kill -0 "$rt_pid" 2>/dev/null && fail "$name: ilcan-rt still running $limit s after the fault"
  set +e
  wait "$rt_pid"
  rc=$?
  set -e
  [[ $rc == "$want" ]] || fail "$name: ilcan-rt exited with $rc, expected $want: $(tail -20 "$work/$name/rt.out")"
  if [[ -n $pattern ]]; then
    grep -q "$pattern" "$work/$name/rt.out" ||
      fail "$name: no '$pattern' in the report: $(grep '^report' "$work/$name/rt.out")"
    ok "$name: $(grep '^report: STOPPED' "$work/$name/rt.out" | head -1)"
  fi
}

# Every drive answers SDO and is not in operation enabled; $2: the state it must be in
# (fault | disabled | any-but-enabled). NMT enter pre-operational first, so that a drive an NMT
# stop reached answers SDO (pre-operational keeps the drive state).
check_drives() {
  local name=$1 want=$2
  for b in vcan0 vcan1 vcan2; do cansend "$b" 000#8000; done
  sleep 0.3
  local node iface sw state ec
  for node in 1 2 3 4 5 6; do
    iface=vcan0
    ((node > 3)) && iface=vcan1
    sw=$($sdo "$iface" "$node" 0x6041 0) || fail "$name: drive $node: $sw"
    ec=$($sdo "$iface" "$node" 0x603F 0) || ec="?"
    state=$(/usr/bin/python3 -c '
import sys
sw = int(sys.argv[1], 16)
print("enabled" if sw & 0x6F == 0x27 else "fault" if sw & 0x4F in (0x08, 0x0F)
      else "disabled" if sw & 0x4F == 0x40 else "other")' "$sw")
    echo "  $name: drive $node on $iface: statusword $sw ($state), error code $ec"
    [[ $state != enabled ]] || fail "$name: drive $node is still in operation enabled"
    [[ $want == any-but-enabled || $state == "$want" ]] ||
      fail "$name: drive $node is $state, expected $want"
  done
  ok "$name: no drive in operation enabled (read by SDO)"
}

stop_case() {
  local name=$1
  kill -INT "$sim_pid" 2>/dev/null || true
  wait "$sim_pid" 2>/dev/null || true
  kill -INT "$cd_pid" 2>/dev/null || true
  wait "$cd_pid" 2>/dev/null || true
  pids=()
}

# --- kill -9 ---------------------------------------------------------------------------------
start_case kill9
kill -9 "$rt_pid"
end_rt 137 5 "" kill9
sleep $(awk -v ms="$((consumer_ms * time_scale))" 'BEGIN { print 2 * ms / 1000 + 1 }')
check_drives kill9 fault
stop_case kill9
capture=$(ls "$work"/kill9/candump/candump-*.log | head -n 1)
/usr/bin/python3 - "$capture" "$consumer_ms" "$time_scale" <<'PY'
import sys
last_hb = None
emcy = {}
for line in open(sys.argv[1]):
    p = line.split()
    if len(p) < 3 or not p[0].startswith("("):
        continue
    t = float(p[0].strip("()"))
    cid, _, data = p[2].partition("#")
    cid = int(cid, 16)
    if cid == 0x77F:
        last_hb = t
    elif 0x081 <= cid <= 0x086 and data.upper().startswith("3081") and last_hb is not None:
        emcy.setdefault(cid - 0x080, t)
if last_hb is None:
    sys.exit("FAIL: kill9: no master heartbeat (0x77F) in candump's capture")
if sorted(emcy) != [1, 2, 3, 4, 5, 6]:
    sys.exit(f"FAIL: kill9: EMCY 0x8130 (heartbeat) after the last master heartbeat from drives {sorted(emcy)}, expected 1..6")
worst = max(t - last_hb for t in emcy.values()) * 1000
k = int(sys.argv[3])
print(f"ok - kill9: every drive sent EMCY 0x8130 within {worst:.0f} ms of the last master heartbeat "
      f"({worst / k:.1f} ms at time scale 1; consumer time {sys.argv[2]} ms x {k})")
bound = (int(sys.argv[2]) + 5) * k + 1000  # consumer + one heartbeat period, + VM scheduling slack
if worst > bound:
    sys.exit(f"FAIL: kill9: {worst:.0f} ms > {bound} ms")
PY

# --- a foreign NMT stop ----------------------------------------------------------------------
start_case nmt
cansend vcan0 000#0200
end_rt 1 120 "another master on the bus" nmt
check_drives nmt any-but-enabled
stop_case nmt

# --- an interface down -----------------------------------------------------------------------
start_case linkdown
ip link set vcan1 down
end_rt 1 120 "bus refuses frames on bus can1 (vcan1): interface down" linkdown
ip link set vcan1 up
sleep $(awk -v ms="$((consumer_ms * time_scale))" 'BEGIN { print 2 * ms / 1000 + 1 }')
check_drives linkdown any-but-enabled
stop_case linkdown

# --- bus-off: an error frame as the CAN controller sends it (vcan passes CAN_ERR_FLAG frames) --
start_case busoff
cansend vcan1 20000040#0000000000007F80
end_rt 1 120 "bus-off on bus can1 (vcan1): error classes 0x040" busoff
grep -q "unreachable on can1 (vcan1): j4 (node 4), j5 (node 5), j6 (node 6)" "$work/busoff/rt.out" ||
  fail "busoff: the unreachable drives are not named: $(grep STOPPED "$work/busoff/rt.out")"
grep -q "report: bus can1 (vcan1) lost: link now n/a (virtual link)" "$work/busoff/rt.out" ||
  fail "busoff: no link report for the lost bus"
sleep $(awk -v ms="$((consumer_ms * time_scale))" 'BEGIN { print 2 * ms / 1000 + 1 }')
check_drives busoff any-but-enabled
stop_case busoff

# --- an injected EMCY (a warning: the drive still enabled) -----------------------------------
start_case emcy
cansend vcan0 081#1042080000000000
end_rt 1 120 "EMCY (drive still enabled) on joint 1" emcy
grep -q "controlled halt" "$work/emcy/rt.out" || fail "emcy: not a controlled halt"
check_drives emcy disabled
stop_case emcy

# --- SIGHUP (a dropped ssh session), then a second signal ---------------------------------------
start_case sighup
kill -HUP "$rt_pid"
sleep 0.3
kill -HUP "$rt_pid" 2>/dev/null || true  # the second: an immediate stop
end_rt 1 120 "operator stop: signal 1" sighup
grep -q "later stop cause" "$work/sighup/rt.out" || fail "sighup: the second signal was not seen"
grep -q "report: the halt escalated: cycle [0-9]*: operator stop, second signal: signal 1" \
  "$work/sighup/rt.out" || fail "sighup: the escalation is not reported: $(grep '^report:' "$work/sighup/rt.out" | tail -4)"
check_drives sighup any-but-enabled
stop_case sighup

rm -rf "$work"
echo "PASS: ilcan-rt faults on ${ILCAN_VCAN_RUNNER:-?} vcan ($(elapsed), kernel $(uname -r))"
