#!/usr/bin/env bash
# ilcan-rt against `ilcan sim` as separate processes on real SocketCAN (vcan0..vcan2, the
# default robot's three buses), with real `candump -l` capturing the same buses:
#   - `ilcan sim --write-table` makes a short gravity-compensated joint move from the home
#     posture (the sim starts there), `ilcan-rt --dry-run` accepts it;
#   - ilcan-rt boots the six drives and the IMU over SDO, enables them, plays the table,
#     shuts down, and exits 0 (completed);
#   - its own trace (--trace) and candump's capture hold the same frames (ids, data, order up to
#     swaps of near-simultaneous frames) per interface, ignoring timestamps, from the
#     controller's first frame (the boot) to its last (the NMT stop echoes);
#   - every drive reported operation enabled (statusword & 0x6F == 0x27) in a TPDO, and the
#     sim's tracker saw the TCP move.
# The supervision is the default one (no --feedback-timeout / --max-overruns overrides, the
# configuration's limits): the run must complete, in the VM too. The VM cannot hold the 1 ms
# period, so there the controller runs in slow motion (--simulation --time-scale K,
# ILCAN_VCAN_TIME_SCALE, default 60): one cycle every K ms of wall time, computing with 1 ms;
# `ilcan sim` steps its plant once per SYNC, so robot and run are those of real time. Overruns
# (against K periods) are counted and printed, never asserted beyond the supervisor's own rule.
#
#   scripts/vcan-vm.sh --buses 3 --fd-buses 0 -- bash tests/vcan/rt_sim_vcan.sh \
#       build/apps/ilcan build/apps/ilcan-rt .                       (ctest: vcan_rt_sim)
set -euo pipefail

ilcan=${1:?usage: rt_sim_vcan.sh ILCAN ILCAN_RT SOURCE_DIR}
ilcan_rt=${2:?}
src=${3:?}
cfg=$src/config/default.yaml
buses=vcan0,vcan1,vcan2

fail() {
  echo "FAIL: $*"
  exit 1
}
ok() { echo "ok - $*"; }

for dev in vcan0 vcan1 vcan2; do
  [[ -e /sys/class/net/$dev ]] || fail "no $dev here; run this through scripts/vcan-vm.sh"
done

# Scratch in /tmp: in the guest that is private RAM, not the host's 9p share (slow).
work=$(mktemp -d "${TMPDIR:-/tmp}/rt-sim-vcan.XXXXXX")
rm -rf "$work"
mkdir -p "$work"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
t_start=$(date +%s.%N)
elapsed() { awk -v a="$t_start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f s", b - a }'; }

# Slow motion in the VM. Measured (this 2-core host, loaded by other builds, 3 runs each):
# see ILCAN_VCAN_TIME_SCALE's default below and README "vcan tests on a real kernel".
time_scale=1
if [[ ${ILCAN_VCAN_RUNNER:-} == vm ]]; then
  time_scale=${ILCAN_VCAN_TIME_SCALE:-60}
fi
echo "config: $cfg ($(grep '^control_period_us' "$cfg")), time scale $time_scale"

# 1. The table: every joint +3 deg over 0.6 s, then hold; 1.2 s in all.
"$ilcan" sim --config "$cfg" --write-table "$work/tables.csv" --table-s 1.2 --move-deg 3 \
  --move-s 0.6 || fail "ilcan sim --write-table"
"$ilcan_rt" --config "$cfg" --tables "$work/tables.csv" --trace "$work/unused.log" \
  --bus "$buses" --dry-run >"$work/dry-run.out" || fail "ilcan-rt --dry-run: $(cat "$work/dry-run.out")"
[[ ! -e $work/unused.log ]] || fail "--dry-run opened the trace"
grep -q "dry run: nothing opened" "$work/dry-run.out" || fail "dry run output"
ok "table written, ilcan-rt --dry-run accepts it ($(elapsed))"

# Under emulation two vCPUs carry the sim (seven sockets stepped every 250 us), candump and the
# controller. Real drives never wait for the controller's CPU; a starved sim does: the guest
# stalls for 30-780 ms at times, and when the sim is not scheduled while the controller is, the
# controller runs those cycles blind (its feedback late by as many cycles) and the supervisor
# stops it. So there the sim runs SCHED_FIFO and the controller SCHED_OTHER, both on vCPU 0:
# a stall of that vCPU stops both, and the sim answers each SYNC before the controller's next
# cycle (the controller's timer drops the cycles a stall swallowed, it never bursts).
rt_args=()
sim_args=()
# ilcan-rt on vCPU 0 from its start, not only its loop (--cpu pins that after the boot): an SDO
# boot on vCPU 1 timed out (100 ms) while vCPU 0, the sim's, stalled (K = 40, 1 of 3 runs).
rt_pin=()
if [[ ${ILCAN_VCAN_RUNNER:-} == vm ]]; then
  rt_args+=(--simulation --time-scale "$time_scale" --priority 0 --cpu 0)
  command -v taskset >/dev/null && rt_pin=(taskset -c 0)
  # The sim steps every 1 ms, not 250 us: at 250 us one emulated step took longer than the
  # step, the sim never slept and, SCHED_FIFO, starved the controller on its vCPU (hand flow,
  # K = 40: 37-53 overruns per 1808 cycles, the overrun-rate rule tripped; at 1 ms: 2).
  # A cycle is K ms of wall time here, so a SYNC is still answered within a small part of it.
  sim_args+=(--step-us "${ILCAN_VCAN_SIM_STEP_US:-1000}" --priority 10 --cpu 0)
  # Larger socket buffers (we are root in the guest): a late step must not overflow a device.
  echo 4194304 >/proc/sys/net/core/rmem_max 2>/dev/null || true
fi

# 2. candump -l on the three buses (it writes candump-<date>.log into its working directory).
# In the VM on vCPU 1, off the controller's and the sim's vCPU (at K = 20, unpinned: 55
# overruns in one run; pinned: 4, 39, 17 in three; the hand flow without candump: 0-8).
pin=()
[[ ${ILCAN_VCAN_RUNNER:-} == vm ]] && command -v taskset >/dev/null && pin=(taskset -c 1)
mkdir -p "$work/candump"
(cd "$work/candump" && exec "${pin[@]}" candump -l vcan0 vcan1 vcan2) &
pids+=($!)
# 3. The virtual robot.
"$ilcan" sim --config "$cfg" --bus "$buses" --seed 3 --tracker "$work/tracker.csv" \
  "${sim_args[@]}" >"$work/sim.out" 2>&1 &
sim_pid=$!
pids+=($sim_pid)
for ((i = 0; i < 300; i++)); do
  grep -q "sim: running" "$work/sim.out" 2>/dev/null && break
  kill -0 "$sim_pid" 2>/dev/null || fail "ilcan sim died: $(cat "$work/sim.out")"
  sleep 0.1
done
grep -q "sim: running" "$work/sim.out" || fail "ilcan sim did not start: $(cat "$work/sim.out")"
sleep 1  # candump has no ready signal; the controller's first frame must be captured
ok "candump and ilcan sim running ($(elapsed))"

# 4. The controller.
set +e
"${rt_pin[@]}" "$ilcan_rt" --config "$cfg" --tables "$work/tables.csv" --trace "$work/rt.log" --bus "$buses" \
  --report-every 10 "${rt_args[@]}" \
  >"$work/rt.out" 2>&1
rc=$?
set -e
sleep 0.5
kill -INT "$sim_pid"
wait "$sim_pid" || fail "ilcan sim exited with $?"
kill -INT "${pids[0]}"
wait "${pids[0]}" || true
pids=()
echo "--- ilcan-rt output"
cat "$work/rt.out"
echo "--- ilcan sim output (last lines)"
tail -n 5 "$work/sim.out"
echo "---"
[[ $rc == 0 ]] || fail "ilcan-rt exited with $rc (expected 0: completed)"
grep -q "report: completed" "$work/rt.out" || fail "ilcan-rt exited 0 without reporting completion"
ok "ilcan-rt completed and exited 0 ($(elapsed))"
grep "report: overruns" "$work/rt.out" | sed "s/^report: /ilcan-rt (${ILCAN_VCAN_RUNNER:-?}; within the supervisor's rules): /"
grep "sim: stopped" "$work/sim.out" | sed 's/^sim: /ilcan sim: /'

# 5. Both traces decode to the same frames, and what they say.
capture=$(ls "$work"/candump/candump-*.log | head -n 1)
[[ -s $capture ]] || fail "candump wrote nothing"
/usr/bin/python3 - "$work/rt.log" "$capture" "$work/tracker.csv" <<'EOF'
import sys, math

def frames(path):
    """iface -> ["id#data", ...] in file order; timestamps and R/T flags ignored."""
    per = {}
    n = 0
    with open(path) as f:
        for line in f:
            p = line.split()
            if len(p) < 3 or not p[0].startswith("("):
                continue  # DROPCOUNT and other notes
            per.setdefault(p[1], []).append(p[2].upper())
            n += 1
    return per, n

rt, n_rt = frames(sys.argv[1])
cd, n_cd = frames(sys.argv[2])
print(f"traces: ilcan-rt {n_rt} frames, candump {n_cd} frames")
if n_rt < 3000:
    sys.exit(f"FAIL: the controller's trace has only {n_rt} frames")
# The controller's trace holds the frames candump saw, in candump's order up to swaps of
# near-simultaneous frames: a socket may see its own frame's echo a little before or after a
# frame another node sent at the same moment (seen: rt "581#…, 000#8202" vs candump "000#8202,
# 581#…"). So each controller frame is matched to an unused identical candump frame at most
# WINDOW frames past the first unmatched one; anything else is a difference.
WINDOW = 16
for iface in sorted(set(rt) | set(cd)):
    a, b = rt.get(iface, []), cd.get(iface, [])
    if not a:
        sys.exit(f"FAIL: {iface}: nothing in the controller's trace")
    try:
        first = b.index(a[0])
    except ValueError:
        sys.exit(f"FAIL: {iface}: the controller's first frame {a[0]} is not in the candump capture")
    used = [False] * len(b)
    low = first
    swaps = 0
    for k, fr in enumerate(a):
        while low < len(b) and used[low]:
            low += 1
        hit = next((i for i in range(low, min(len(b), low + WINDOW)) if not used[i] and b[i] == fr), None)
        if hit is None:
            sys.exit(f"FAIL: {iface}: controller frame {k} ({fr}) not found in candump's capture near "
                     f"its frame {low} ({b[low] if low < len(b) else 'end'}): the traces differ")
        swaps += hit != low
        used[hit] = True
    print(f"ok - {iface}: {len(a)} frames identical to candump's from its frame {first} "
          f"({swaps} near-simultaneous frames in another order)")

# The shutdown reached every bus: the controller's last transmitted frame on each is the NMT
# stop (000#0200). Its own frames are told by COB-ID function (CiA 301): NMT 0x000, SYNC 0x080,
# RPDOs 0x200/0x300/0x400/0x500 + node, SDO requests 0x600 + node. Nodes' frames may follow it
# (a stalled sim answers the SYNCs still queued in its socket), the controller's may not.
def sent_by_controller(fr):
    cid = int(fr.partition("#")[0], 16)
    return (cid in (0x000, 0x080) or (0x200 <= cid < 0x580 and not cid & 0x80)
            or 0x600 <= cid < 0x680)

for iface, fl in rt.items():
    own = [fr for fr in fl if sent_by_controller(fr)]
    if not own or own[-1] != "000#0200":
        sys.exit(f"FAIL: {iface}: the controller's last frame is {own[-1] if own else 'none'}, "
                 "expected the NMT stop 000#0200")
    after = len(fl) - 1 - max(i for i, fr in enumerate(fl) if fr == "000#0200")
    print(f"ok - {iface}: the controller's last frame is the NMT stop ({after} node frames after it)")

# Every drive reported operation enabled (TPDO1 0x180+n: statusword first, little endian).
enabled = set()
for iface, fl in rt.items():
    for fr in fl:
        cid, _, data = fr.partition("#")
        if len(cid) == 3 and 0x181 <= int(cid, 16) <= 0x186 and len(data) == 16:
            sw = int(data[2:4] + data[0:2], 16)
            if sw & 0x6F == 0x27:
                enabled.add(int(cid, 16) - 0x180)
if enabled != set(range(1, 7)):
    sys.exit(f"FAIL: drives seen in operation enabled: {sorted(enabled)} (expected 1..6)")
print("ok - every drive (nodes 1..6) reported operation enabled")

# The TCP moved: tracker start vs its farthest point.
rows = []
with open(sys.argv[3]) as f:
    next(f)
    for line in f:
        rows.append([float(v) for v in line.split(",")])
if len(rows) < 1200:
    sys.exit(f"FAIL: tracker has {len(rows)} samples, expected at least the table's 1200")
p0 = rows[0][1:4]
d = max(math.dist(p0, r[1:4]) for r in rows)
print(f"ok - the TCP moved up to {1000 * d:.1f} mm ({len(rows)} tracker samples)")
if d < 0.02:
    sys.exit("FAIL: the run completed but the TCP moved less than 20 mm")
EOF
rm -rf "$work"
echo "PASS: ilcan-rt against ilcan sim on ${ILCAN_VCAN_RUNNER:-?} vcan ($(elapsed), time scale $time_scale, kernel $(uname -r))"
