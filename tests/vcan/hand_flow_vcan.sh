#!/usr/bin/env bash
# The README's learning loop by hand, run 0, on real SocketCAN (vcan0..vcan2, the default
# robot's three buses), with the commands as the README writes them:
#   ilcan tables init --out T0.csv
#   ilcan sim --bus vcan0,vcan1,vcan2 --start-from T0.csv      (the virtual robot, beside)
#   ilcan-rt --tables T0.csv --trace 0.log --bus vcan0,vcan1,vcan2
# Checked:
#   - ilcan-rt exits 0 and reports the run completed (it refuses to enable when a motor stands
#     farther than its start tolerance from the table's first reference);
#   - the drives' first reported motor positions (TPDO1, before the enable: brakes on) equal the
#     table's first reference q̄_md(0) to one encoder count: the sim started at rest there;
#   - the sim's tracker: the TCP starts at the trajectory's first point (the square's lower
#     -y corner), not at home, and runs the 10 cm square.
# The trajectory is the default square (1.294 s, 1294 samples), as the README's flow has it.
# In the VM the controller runs in slow motion (--simulation --time-scale K,
# ILCAN_VCAN_TIME_SCALE, default 60 as for vcan_rt_sim): `ilcan sim` steps its plant once per
# SYNC, so the robot and the run are those of real time; the supervision is the default one.
#
#   scripts/vcan-vm.sh --buses 3 --fd-buses 0 -- bash tests/vcan/hand_flow_vcan.sh \
#       build/apps/ilcan build/apps/ilcan-rt .                      (ctest: vcan_hand_flow)
set -euo pipefail

ilcan=$(readlink -f "${1:?usage: hand_flow_vcan.sh ILCAN ILCAN_RT SOURCE_DIR}")
ilcan_rt=$(readlink -f "${2:?}")
src=$(readlink -f "${3:?}")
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
work=$(mktemp -d "${TMPDIR:-/tmp}/hand-flow-vcan.XXXXXX")
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
t_start=$(date +%s.%N)
elapsed() { awk -v a="$t_start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f s", b - a }'; }

# Under emulation: slow motion for the controller; the sim SCHED_FIFO above it on the same
# vCPU, so that a stall of that vCPU stops both and the sim answers each SYNC before the
# controller's next cycle (rt_sim_vcan.sh says why); its device step 1 ms, not 250 us (at 250 us
# the emulated sim never slept and starved the controller: 37-53 overruns per run, the
# overrun-rate rule tripped; at 1 ms: 0-8).
rt_args=()
sim_args=()
# ilcan-rt on vCPU 0 from its start, not only its loop (--cpu pins that after the boot): an SDO
# boot on vCPU 1 timed out (100 ms) while vCPU 0, the sim's, stalled (K = 40, 1 of 3 runs).
rt_pin=()
time_scale=1
if [[ ${ILCAN_VCAN_RUNNER:-} == vm ]]; then
  time_scale=${ILCAN_VCAN_TIME_SCALE:-60}
  rt_args+=(--simulation --time-scale "$time_scale" --priority 0 --cpu 0)
  command -v taskset >/dev/null && rt_pin=(taskset -c 0)
  sim_args+=(--step-us "${ILCAN_VCAN_SIM_STEP_US:-1000}" --priority 10 --cpu 0)
  echo 4194304 >/proc/sys/net/core/rmem_max 2>/dev/null || true
fi
echo "config: $cfg ($(grep '^control_period_us' "$cfg")), time scale $time_scale"

# 1. The iteration-0 tables.
cd "$work"
"$ilcan" tables init --config "$cfg" --out T0.csv >tables.out 2>&1 ||
  fail "ilcan tables init: $(cat tables.out)"
cat tables.out
ok "tables written ($(elapsed))"

# 2. The virtual robot, at rest at the tables' first posture.
"$ilcan" sim --config "$cfg" --bus "$buses" --start-from T0.csv --tracker tracker.csv \
  "${sim_args[@]}" >sim.out 2>&1 &
sim_pid=$!
pids+=($sim_pid)
for ((i = 0; i < 600; i++)); do
  grep -q "sim: running" sim.out 2>/dev/null && break
  kill -0 "$sim_pid" 2>/dev/null || fail "ilcan sim died: $(cat sim.out)"
  sleep 0.1
done
grep -q "sim: running" sim.out || fail "ilcan sim did not start: $(cat sim.out)"
grep "^sim: start at rest" sim.out || fail "ilcan sim did not report its start: $(cat sim.out)"
ok "ilcan sim running ($(elapsed))"

# 3. The controller plays the tables.
set +e
"${rt_pin[@]}" "$ilcan_rt" --config "$cfg" --tables T0.csv --trace 0.log --bus "$buses" --report-every 10 \
  "${rt_args[@]}" >rt.out 2>&1
rc=$?
set -e
t_rt=$(elapsed)
kill -INT "$sim_pid"
wait "$sim_pid" || fail "ilcan sim exited with $?"
pids=()
echo "--- ilcan-rt output"
cat rt.out
echo "--- ilcan sim output (last lines)"
tail -n 4 sim.out
echo "---"
[[ $rc == 0 ]] || fail "ilcan-rt exited with $rc (expected 0: completed)"
grep -q "report: completed" rt.out || fail "ilcan-rt exited 0 without reporting completion"
ok "ilcan-rt completed and exited 0 ($t_rt)"
grep "report: overruns" rt.out | sed "s/^report: /ilcan-rt (${ILCAN_VCAN_RUNNER:-?}; within the supervisor's rules): /" || true

# 4. What the robot did: the first motor positions against q̄_md(0), the TCP path.
"$ilcan" trace decode -c "$cfg" --bus "$buses" 0.log >decoded.csv || fail "ilcan trace decode 0.log"
/usr/bin/python3 - T0.csv decoded.csv tracker.csv "$cfg" <<'EOF'
import csv, math, re, sys

tables, decoded, tracker, cfg = sys.argv[1:5]
with open(tables) as f:
    rows = [l for l in f if not l.startswith("#")]
cols = rows[0].strip().split(",")
first = dict(zip(cols, (float(v) for v in rows[1].split(","))))
ref = [first[f"qref_rad_{j}"] for j in range(1, 7)]
counts = [int(c) for c in re.findall(r"encoder_counts_per_rev:\s*(\d+)", open(cfg).read())]
if len(counts) != 6:
    sys.exit(f"FAIL: {cfg}: expected 6 encoder_counts_per_rev, found {len(counts)}")

# The first PositionActual of every drive: sent at the first SYNC after the NMT start, while the
# drives are not yet enabled and their brakes hold the motors where the sim started them.
pos = {}
with open(decoded) as f:
    for r in csv.DictReader(f):
        m = re.fullmatch(r"TPDO1_J([1-6])", r["message"])
        if m and r["signal"] == "PositionActual" and int(m[1]) not in pos:
            pos[int(m[1])] = int(float(r["value"]))
if sorted(pos) != list(range(1, 7)):
    sys.exit(f"FAIL: first positions seen for joints {sorted(pos)}, expected 1..6")
for j in range(1, 7):
    cpr = counts[j - 1]
    want = ref[j - 1] / (2 * math.pi) * cpr
    off = pos[j] - want
    print(f"joint {j}: first position {pos[j]} counts = {pos[j] * 2 * math.pi / cpr:.7f} rad, "
          f"q_md(0) {ref[j - 1]:.7f} rad ({off:+.2f} counts)")
    if abs(off) > 1.0:
        sys.exit(f"FAIL: joint {j}: the motor started {off:+.1f} counts "
                 f"({off * 2 * math.pi / cpr:+.2e} rad) from the table's first reference; "
                 "expected within one count")
print("ok - every motor started at the table's first reference (within one encoder count)")

# The tracker (ground truth): starts at the square's first corner, not at home, and runs the
# square (10 cm sides in the Y-Z plane around the home TCP (0.89, 0, 1.295) m).
with open(tracker) as f:
    next(f)
    p = [[float(v) for v in l.split(",")[1:4]] for l in f]
if len(p) < 1294:
    sys.exit(f"FAIL: the tracker has {len(p)} samples, expected at least the table's 1294")
start, home = (0.89, -0.05, 1.245), (0.89, 0.0, 1.295)
d0 = math.dist(p[0], start)
print(f"TCP at the start ({p[0][0]:.4f}, {p[0][1]:.4f}, {p[0][2]:.4f}) m: {1000 * d0:.2f} mm "
      f"from the square's first corner, {1000 * math.dist(p[0], home):.1f} mm from home")
if d0 > 0.005:
    sys.exit("FAIL: the TCP did not start at the square's first corner (expected within 5 mm)")
# Run 0 on the initial tables tracks the square to within 14.08 mm on `--realism paper` (README,
# the lockstep study of the same seed-1 robot; 13.6 mm from the outline measured here, stop 24)
# and 2.83 mm on `real`, `ilcan sim`'s default since stop 25 (lockstep; not yet measured here):
# every tracker sample within 20 mm of the square's outline, each corner passed within 10 mm,
# the end back at the start. The bounds are paper's, kept: they hold for both presets.
def off_outline(q, yc=0.0, zc=1.295, h=0.05):
    dy, dz = abs(q[1] - yc), abs(q[2] - zc)
    d = h - max(dy, dz) if dy <= h and dz <= h else math.hypot(max(dy - h, 0), max(dz - h, 0))
    return math.hypot(d, q[0] - 0.89)
worst = max(off_outline(q) for q in p)
print(f"TCP at most {1000 * worst:.1f} mm from the square's outline")
if worst > 0.020:
    sys.exit("FAIL: the TCP left the square's outline by more than 20 mm")
for cy, cz in ((-0.05, 1.245), (0.05, 1.245), (0.05, 1.345), (-0.05, 1.345)):
    near = min(math.dist(q, (0.89, cy, cz)) for q in p)
    print(f"corner (y {cy:+.2f}, z {cz:.3f}) m passed within {1000 * near:.1f} mm")
    if near > 0.010:
        sys.exit("FAIL: the TCP did not pass that corner within 10 mm")
if math.dist(p[-1], start) > 0.005:
    sys.exit(f"FAIL: the TCP ended {1000 * math.dist(p[-1], start):.1f} mm from the start corner")
print("ok - the TCP started at the square's first corner and ran the square")
EOF
cd /
rm -rf "$work"
echo "PASS: the README's hand flow on ${ILCAN_VCAN_RUNNER:-?} vcan ($(elapsed), ilcan-rt $t_rt, time scale $time_scale, kernel $(uname -r))"
