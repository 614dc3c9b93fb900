#!/usr/bin/env bash
# node-canopen (npm `canopen`, an independent CiA 301 stack) as the master against `ilcan sim`
# on real SocketCAN (vcan0..vcan2, the default robot's buses): master_vs_sim.js checks NMT,
# heartbeat, SDO (expedited, segmented, the abort codes), the PDO rules, EMCY and TPDO contents
# against drive node 1 on vcan0 and the IMU (node 20) on vcan2. Bridged by can_bridge.py.
#
#   scripts/vcan-vm.sh --buses 3 --fd-buses 0 -- bash tests/conformance/master_vs_sim_vcan.sh \
#       build/apps/ilcan .                                   (ctest: vcan_conformance_master)
set -euo pipefail

ilcan=${1:?usage: master_vs_sim_vcan.sh ILCAN SOURCE_DIR}
src=${2:?}
here=$src/tests/conformance
fail() {
  echo "FAIL: $*"
  exit 1
}
node_cache=${ILCAN_NODE_CACHE:-${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/ilcan-node}
[[ -d $node_cache/node_modules/canopen ]] ||
  fail "node-canopen is not installed in $node_cache: run scripts/setup.sh"
export NODE_PATH=$node_cache/node_modules
for dev in vcan0 vcan1 vcan2; do
  [[ -e /sys/class/net/$dev ]] || fail "no $dev here; run this through scripts/vcan-vm.sh"
done
work=$(mktemp -d "${TMPDIR:-/tmp}/conformance-master.XXXXXX")
sim_pid=
cleanup() {
  [[ -n $sim_pid ]] && kill -INT "$sim_pid" 2>/dev/null
  wait 2>/dev/null || true
}
trap cleanup EXIT
t0=$(date +%s.%N)

"$ilcan" sim --config "$src/config/default.yaml" --bus vcan0,vcan1,vcan2 --seed 1 \
  >"$work/sim.out" 2>&1 &
sim_pid=$!
for ((i = 0; i < 300; i++)); do
  grep -q "sim: running" "$work/sim.out" 2>/dev/null && break
  kill -0 "$sim_pid" 2>/dev/null || fail "ilcan sim died: $(cat "$work/sim.out")"
  sleep 0.1
done
grep -q "sim: running" "$work/sim.out" || fail "ilcan sim did not start: $(cat "$work/sim.out")"

set +e
/usr/bin/python3 "$here/can_bridge.py" vcan0,vcan2 -- node "$here/master_vs_sim.js" vcan0 1 vcan2 20
rc=$?
set -e
echo "conformance: node-canopen master against ilcan sim took $(awk -v a="$t0" -v b="$(date +%s.%N)" \
  'BEGIN { printf "%.1f s", b - a }') (${ILCAN_VCAN_RUNNER:-?})"
[[ $rc == 0 ]] || { tail -n 5 "$work/sim.out"; fail "master_vs_sim.js exited with $rc"; }
