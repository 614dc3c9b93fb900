#!/usr/bin/env bash
# Wake-up latency of the 1 kHz loop next to cyclictest, in the same run: ilcan_loop_latency
# (rt::PeriodicTimer on rt::MonotonicClock, tests/bench_rt/loop_latency.cpp) and cyclictest
# (Debian package rt-tests) run at the same time with matching settings — mlockall, SCHED_FIFO
# at the same priority, 1000 us interval, the same number of loops — so both see the same load.
# Prints min/p50/p99/max [us] of each side by side (cyclictest's p50/p99 from its histogram).
#   scripts/latency.sh [-b build_dir] [-l loops] [-p priority] [-i interval_us]
# Without CAP_SYS_NICE / CAP_IPC_LOCK both run unprivileged (and say so). Not a benchmark of
# the machine's best case: on a loaded, non-RT VM the tails say more about the host than the code.
set -euo pipefail
build=${ILCAN_BUILD_DIR:-build}
loops=10000
prio=80
interval=1000
while getopts "b:l:p:i:" o; do
  case $o in
    b) build=$OPTARG ;;
    l) loops=$OPTARG ;;
    p) prio=$OPTARG ;;
    i) interval=$OPTARG ;;
    *) sed -n '2,10p' "$0"; exit 2 ;;
  esac
done
tool=$build/tests/bench_rt/ilcan_loop_latency
[[ -x $tool ]] || { echo "latency.sh: $tool missing (cmake --build $build --target ilcan_loop_latency)" >&2; exit 1; }
command -v cyclictest >/dev/null || { echo "latency.sh: cyclictest missing (apt-get install rt-tests)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
hist_us=$(( interval > 10000 ? interval : 10000 ))  # histogram buckets [us]; overflow counted

echo "kernel $(uname -r), $(nproc) CPU(s), load $(cut -d' ' -f1-3 /proc/loadavg); $loops loops at $interval us, SCHED_FIFO $prio, mlockall"
"$tool" -m -p "$prio" -i "$interval" -l "$loops" >"$tmp/ilcan.out" 2>"$tmp/ilcan.err" &
pid_ilcan=$!
cyclictest -m -p "$prio" -i "$interval" -l "$loops" -h "$hist_us" -q >"$tmp/ct.out" 2>"$tmp/ct.err" &
pid_ct=$!
wait "$pid_ilcan"; rc1=$?
wait "$pid_ct" || true
sed 's/^/  ilcan: /' "$tmp/ilcan.err"
grep -v '^#' "$tmp/ct.err" 2>/dev/null | sed 's/^/  cyclictest: /' || true

read -r i_min i_p50 i_p99 i_max < <(sed -n 's/.*min \([0-9.]*\) p50 \([0-9.]*\) p99 \([0-9.]*\) p99.9 [0-9.]* max \([0-9.]*\).*/\1 \2 \3 \4/p' "$tmp/ilcan.out")
# cyclictest -h: "<us> <count>" rows, then "# Min Latencies: 00003", "# Max Latencies: ...",
# "# Histogram Overflows: ...".
read -r c_min c_p50 c_p99 c_max < <(awk '
  /^[0-9]+[ \t]+[0-9]+/ { b[n] = $1 + 0; c[n] = $2 + 0; tot += $2; n++ }
  /# Min Latencies/ { mn = $4 + 0 }
  /# Max Latencies/ { mx = $4 + 0 }
  /# Histogram Overflows/ { ov = $4 + 0; tot += ov }
  END {
    s = 0; p50 = -1; p99 = -1
    for (i = 0; i < n; i++) { s += c[i]; if (p50 < 0 && s >= 0.5 * tot) p50 = b[i]; if (p99 < 0 && s >= 0.99 * tot) p99 = b[i] }
    if (p99 < 0) p99 = mx
    printf "%d %d %d %d\n", mn, p50, p99, mx
  }' "$tmp/ct.out")
printf '\n%-22s %8s %8s %8s %8s\n' "wake-up latency [us]" min p50 p99 max
printf '%-22s %8s %8s %8s %8s\n' "ilcan PeriodicTimer" "$i_min" "$i_p50" "$i_p99" "$i_max"
printf '%-22s %8s %8s %8s %8s\n' "cyclictest" "$c_min" "$c_p50" "$c_p99" "$c_max"
echo
cat "$tmp/ilcan.out"
grep -E '^# (Min|Avg|Max) Latencies|^# Histogram Overflows' "$tmp/ct.out" | sed 's/^/cyclictest /'
exit "$rc1"
