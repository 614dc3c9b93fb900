#!/usr/bin/env bash
# `ilcan experiment --bus vcan0,vcan1,vcan2` on real SocketCAN, shortened: one setting
# (RefILC(L)), one learning iteration, a short slow line instead of the square. Every run is real
# processes — `ilcan sim` on the three buses, `candump -l` on them, `ilcan-rt` playing the
# tables — and the learn step reads candump's capture. Proves the pipeline:
#   - run 0 completed and both of its traces exist (candump's trace.log, ilcan-rt's rt.log);
#   - the learn step wrote learn_state.yaml and iter_1/tables.csv, and those tables differ from
#     run 0's (something was learned);
#   - run 1 played the learned tables and left both traces;
#   - results.json has the sim study's schema (study::results_json) with run 0's TCP errors
#     from the sim's tracker CSV;
#   - run 0's numbers (TCP rms/max, IMU, KKF-EM and motor-only estimates) equal those of the
#     same study in the in-process lockstep (`--bus sim`): the simulator steps per SYNC, so an
#     analysable capture over real sockets must give the very same robot, to 1e-9. Both studies
#     run the default preset (`--realism real` since stop 25; the study hands its preset to
#     `ilcan sim` as --realism), and both results.json must name the same one.
# What is accepted under VM stalls (the guest stalls for 20-780 ms at times, measured; seconds
# when the host is overloaded): run 1 may end in a supervisor stop reported with its reason
# ("run stopped: cycle N: ..."), or its analysis may refuse a few samples the stalled sim
# answered a cycle late ("defective sample(s)"). Run 0 must be learned from, else nothing is
# proven: in the VM a run 0 that met either is retried, at most 3 attempts; if none is learned
# from, the test exits 77 (ctest: skipped, not passed) after checking what did run. Natively (a
# Linux box with vcan) there is no retry, no skip and nothing accepted.
#
#   scripts/vcan-vm.sh --buses 3 --fd-buses 0 -- bash tests/vcan/experiment_vcan.sh \
#       build/apps/ilcan build/apps/ilcan-rt .      (ctest: vcan_experiment)
set -euo pipefail

ilcan=${1:?usage: experiment_vcan.sh ILCAN ILCAN_RT SOURCE_DIR}
ilcan_rt=${2:?}
src=${3:?}
cfg=$src/config/default.yaml

fail() {
  echo "FAIL: $*"
  exit 1
}
ok() { echo "ok - $*"; }

for dev in vcan0 vcan1 vcan2; do
  [[ -e /sys/class/net/$dev ]] || fail "no $dev here; run this through scripts/vcan-vm.sh"
done
work=$(mktemp -d "${TMPDIR:-/tmp}/experiment-vcan.XXXXXX")
t_start=$(date +%s.%N)
elapsed() { awk -v a="$t_start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f s", b - a }'; }

# Under software emulation the guest cannot hold the 1 ms period (measured at 2 ms: 852 of 947
# cycles overran, periods 0.2-39 ms, and the sim answered SYNC k after SYNC k+1, so candump's
# capture had no analysable sample). There the study runs in slow motion, --time-scale
# (ILCAN_VCAN_TIME_SCALE, default 40): ilcan-rt cycles every 40 ms of wall time computing with
# the configured 1 ms, `ilcan sim` steps its plant per SYNC (the same robot), the learn step
# judges the trace's timing against 40 ms. With a loaded host the sim still answered late
# (after the next SYNC) 10 % of the cycles at 10, 12-33 samples of a run at 20, 3 at 40: VM
# stalls are long-tailed. The sim SCHED_FIFO on its own vCPU, the controller
# and candump on the other; the supervisor's overrun and feedback limits raised (VM stalls).
rt_args="--feedback-timeout 100 --max-overruns 1000000"
sim_args=""
time_scale=1
if [[ ${ILCAN_VCAN_RUNNER:-} == vm ]]; then
  time_scale=${ILCAN_VCAN_TIME_SCALE:-40}
  rt_args+=" --priority 0 --cpu 0"
  sim_args="--step-us 250 --priority 10 --cpu 1 --rx-settle-us 500"
  echo 4194304 >/proc/sys/net/core/rmem_max 2>/dev/null || true
fi
echo "config: $cfg ($(grep '^control_period_us' "$cfg")), time scale $time_scale"

# A 5 cm line through the home TCP along y at 0.25 m/s: 1.0 s with the rests.
line=$src/tests/data/line-5cm.yaml

run_study() {
  local out=$1
  set +e
  "$ilcan" experiment --config "$cfg" --bus vcan0,vcan1,vcan2 --settings "RefILC(L)" \
    --iterations 1 --seed 2 --trajectory "$line" --out "$out" --rt "$ilcan_rt" \
    --time-scale "$time_scale" \
    --rt-args "$rt_args" --sim-args "$sim_args" --run-timeout 240 >"$out.out" 2>&1
  local rc=$?
  set -e
  echo "--- ilcan experiment (exit $rc)"
  cat "$out.out"
  echo "---"
  return $rc
}

# What a run 0 that taught nothing may have met, and only in the VM: a supervisor stop, or an
# analysis that refused the trace because the starved sim answered SYNCs after the next one
# (its TPDOs then belong to the wrong sample: "defective sample(s)"). Checked even then: the
# processes ran, both traces exist, results.json has the schema and names the reason.
check_unproven() {
  /usr/bin/python3 - "$1" <<'EOF'
import json, os, sys
out = sys.argv[1]
r = json.load(open(os.path.join(out, "results.json")))
need = lambda c, w: c or sys.exit("FAIL: " + w)
need(set(r) >= {"seed", "mismatch", "iterations", "settings", "estimation"}, f"keys {sorted(r)}")
runs = r["settings"][0]["runs"]
need(len(runs) == 1 and not runs[0]["ok"], f"runs {runs}")
f = runs[0]["failure"] or ""
need(f.startswith("run stopped: cycle ") or
     (f.startswith("learn step refused: trace: ") and "defective sample(s)" in f),
     f"run 0 failed for a reason that is not VM timing: {f}")
it = os.path.join(out, "RefILC_L_", "iter_0")
for name in ("trace.log", "rt.log", "tracker.csv", "tables.csv"):
    need(os.path.getsize(os.path.join(it, name)) > 0, f"iter_0/{name} missing or empty")
print(f"ok - pipeline ran (traces, tracker, results.json) but run 0 taught nothing: {f[:160]}")
EOF
}

study=""
for attempt in 1 2 3; do
  out=$work/study$attempt
  run_study "$out" || fail "ilcan experiment --bus vcan exited non-zero"
  # ILCAN_EXP_KEEP=DIR (a writable shared folder) keeps each attempt for a look afterwards.
  [[ -n ${ILCAN_EXP_KEEP:-} ]] && { rm -rf "$ILCAN_EXP_KEEP/$attempt"; mkdir -p "$ILCAN_EXP_KEEP"; cp -r "$out" "$ILCAN_EXP_KEEP/$attempt"; }
  if [[ -s $out/RefILC_L_/iter_1/tables.csv ]]; then
    study=$out
    ok "attempt $attempt: run 0 completed and was learned from ($(elapsed))"
    break
  fi
  [[ ${ILCAN_VCAN_RUNNER:-} == vm ]] || fail "attempt $attempt: run 0 taught nothing (not in a VM: no excuse)"
  check_unproven "$out" || fail "attempt $attempt: see above"
done
if [[ -z $study ]]; then
  # Not a pass: the learn step was not reached. ctest reports it as skipped (SKIP_RETURN_CODE).
  echo "SKIP: the emulated guest was too slow for an analysable run in 3 attempts ($(elapsed)); the learn step on vcan is not proven here"
  rm -rf "$work"
  exit 77
fi

"$ilcan" experiment --config "$cfg" --bus sim --settings "RefILC(L)" --iterations 1 --seed 2 \
  --trajectory "$line" --out "$study/lockstep" >"$study/lockstep.out" 2>&1 ||
  { cat "$study/lockstep.out"; fail "the lockstep study failed"; }

/usr/bin/python3 - "$study" <<'EOF'
import json, math, os, sys

out = sys.argv[1]
r = json.load(open(os.path.join(out, "results.json")))
def need(cond, what):
    if not cond:
        sys.exit("FAIL: " + what)

# The schema of study::results_json.
need(set(r) >= {"seed", "mismatch", "iterations", "settings", "estimation"}, f"top-level keys {sorted(r)}")
need(r["seed"] == 2 and r["iterations"] == 1 and len(r["settings"]) == 1, "seed/iterations/settings")
s = r["settings"][0]
need(s["name"] == "RefILC(L)" and s["dir"] == "RefILC_L_", f"setting {s['name']} {s['dir']}")
run_keys = {"iteration", "ok", "tcp_rms_mm", "tcp_max_mm", "imu_rms_mps2", "kkf_tcp_rms_mm",
            "motor_tcp_rms_mm", "gamma_u", "gamma_r", "failure"}
need(len(s["runs"]) == 2, f"{len(s['runs'])} runs, expected 2")
for run in s["runs"]:
    need(set(run) >= run_keys, f"run keys {sorted(run)}")
need(set(r["estimation"]) >= {"kkf_em_tcp_rms_mm", "motor_tcp_rms_mm"},
     f"estimation keys {sorted(r['estimation'])}: expected kkf_em_tcp_rms_mm and motor_tcp_rms_mm")
r0, r1 = s["runs"]
need(r0["ok"] and r0["failure"] is None, f"run 0: {r0}")
for k in ("tcp_rms_mm", "tcp_max_mm", "imu_rms_mps2", "kkf_tcp_rms_mm", "motor_tcp_rms_mm"):
    need(isinstance(r0[k], (int, float)) and math.isfinite(r0[k]) and r0[k] > 0, f"run 0 {k} = {r0[k]}")
need(r0["tcp_max_mm"] >= r0["tcp_rms_mm"], "run 0 TCP max < rms")
need(r0["tcp_rms_mm"] < 50, f"run 0 TCP rms {r0['tcp_rms_mm']} mm: the robot did not follow the line")
need(r0["gamma_r"] > 0, f"run 0 learned with gamma_r = {r0['gamma_r']}")
print(f"ok - results.json: run 0 TCP rms {r0['tcp_rms_mm']:.3f} mm, max {r0['tcp_max_mm']:.3f} mm, "
      f"IMU {r0['imu_rms_mps2']:.3f} m/s^2, KKF-EM {r0['kkf_tcp_rms_mm']:.3f} mm, gamma_r {r0['gamma_r']:.3f}")

d = os.path.join(out, "RefILC_L_")
def frames(path):
    n = 0
    with open(path) as f:
        for line in f:
            if line.startswith("("):
                n += 1
    return n
for k in (0, 1):
    it = os.path.join(d, f"iter_{k}")
    for name in ("trace.log", "rt.log", "tables.csv", "tracker.csv", "sim.out", "rt.out"):
        need(os.path.isfile(os.path.join(it, name)), f"iter_{k}/{name} missing")
    n_cd, n_rt = frames(os.path.join(it, "trace.log")), frames(os.path.join(it, "rt.log"))
    need(n_cd > 1000 and n_rt > 1000, f"iter_{k}: traces of {n_cd} (candump) / {n_rt} (ilcan-rt) frames")
    print(f"ok - iter_{k}: candump captured {n_cd} frames, ilcan-rt traced {n_rt}")
need(os.path.isfile(os.path.join(d, "iter_0", "learn_state.yaml")), "iter_0/learn_state.yaml missing")
t0 = open(os.path.join(d, "iter_0", "tables.csv")).read()
t1 = open(os.path.join(d, "iter_1", "tables.csv")).read()
need(t0 != t1, "the learned tables equal run 0's")
print("ok - the learn step on candump's capture wrote new tables and its state")

# The lockstep study of the same robot, trajectory and seed.
lock = json.load(open(os.path.join(out, "lockstep", "results.json")))
need(r.get("realism") == lock.get("realism") and r.get("realism_off") == lock.get("realism_off"),
     f"realism over vcan {r.get('realism')} {r.get('realism_off')}, in the lockstep "
     f"{lock.get('realism')} {lock.get('realism_off')}")
l0 = lock["settings"][0]["runs"][0]
for k in ("tcp_rms_mm", "tcp_max_mm", "imu_rms_mps2", "kkf_tcp_rms_mm", "motor_tcp_rms_mm"):
    need(l0[k] is not None and abs(r0[k] - l0[k]) <= 1e-9 * max(1.0, abs(l0[k])),
         f"run 0 {k}: {r0[k]} over vcan, {l0[k]} in the lockstep")
print(f"ok - run 0 over vcan equals the lockstep run 0 on --realism {lock.get('realism')} "
      f"(TCP rms {l0['tcp_rms_mm']:.6f} mm, KKF-EM {l0['kkf_tcp_rms_mm']:.6f} mm)")

vm = os.environ.get("ILCAN_VCAN_RUNNER") == "vm"
if r1["ok"]:
    need(math.isfinite(r1["tcp_rms_mm"]) and r1["tcp_rms_mm"] > 0, f"run 1: {r1}")
    print(f"ok - run 1 completed on the learned tables: TCP rms {r0['tcp_rms_mm']:.3f} -> "
          f"{r1['tcp_rms_mm']:.3f} mm (not asserted: one iteration, VM timing)")
else:
    f = r1["failure"] if isinstance(r1["failure"], str) else ""
    need(vm and (f.startswith("run stopped: cycle ") or
                 (f.startswith("learn step refused: trace: ") and "defective sample(s)" in f)),
         f"run 1 neither completed nor failed for a VM-timing reason: {r1}")
    print(f"ok - run 1 played the learned tables; VM stalls spoiled its end (accepted): {f[:160]}")
EOF
rm -rf "$work"
echo "PASS: ilcan experiment --bus vcan0,vcan1,vcan2 on ${ILCAN_VCAN_RUNNER:-?} vcan ($(elapsed), kernel $(uname -r))"
