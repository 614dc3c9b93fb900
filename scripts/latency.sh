#!/usr/bin/env bash
# Wake-up latency of the 1 kHz loop next to cyclictest, in the same run: ilcan_loop_latency
# (rt::PeriodicTimer on rt::MonotonicClock, tests/bench_rt/loop_latency.cpp) and cyclictest
# (Debian package rt-tests, scripts/setup.sh installs it) with matching settings: mlockall,
# SCHED_FIFO at the same priority, pinned to the same CPU, /dev/cpu_dma_latency held at 0 (what
# cyclictest does by default), 1000 us interval, the same number of loops. By default both run
# at the same time on that CPU, so they see the same host preemption of that (v)CPU, on grids
# half an interval apart (cyclictest --secaligned, ilcan -A) so that neither waits for the
# other's wake-up, the two phases swapped every round (so neither side keeps a phase the host
# may favour); -s runs them one after the other instead (order alternating per round). Prints
# min/p50/p99/max [us] of each side by side per round and the p99 ratio, then all rounds pooled;
# both sides' figures come from 1 us histograms built the same way (cyclictest -h,
# ilcan_loop_latency -H: whole microseconds rounded down).
# Pinning matters: unpinned (cyclictest pins itself to CPU 0 even without -a), the ilcan loop
# came out ≈ 20 % worse at p99 on this 2-vCPU VM.
#   scripts/latency.sh [-b build_dir] [-l loops] [-p priority] [-i interval_us] [-c cpu]
#                      [-r rounds] [-s]
# Without CAP_SYS_NICE / CAP_IPC_LOCK both run unprivileged (and say so). Not a benchmark of
# the machine's best case: on a loaded, non-RT VM the tails say more about the host than the code.
set -euo pipefail
build=${ILCAN_BUILD_DIR:-build}
loops=10000
prio=80
interval=1000
cpu=$(( $(nproc) - 1 ))
rounds=1
sequential=0
while getopts "b:l:p:i:c:r:s" o; do
  case $o in
    b) build=$OPTARG ;;
    l) loops=$OPTARG ;;
    p) prio=$OPTARG ;;
    i) interval=$OPTARG ;;
    c) cpu=$OPTARG ;;
    r) rounds=$OPTARG ;;
    s) sequential=1 ;;
    *) sed -n '2,19p' "$0"; exit 2 ;;
  esac
done
tool=$build/tests/bench_rt/ilcan_loop_latency
[[ -x $tool ]] || { echo "latency.sh: $tool missing (cmake --build $build --target ilcan_loop_latency)" >&2; exit 1; }
command -v cyclictest >/dev/null || { echo "latency.sh: cyclictest missing (apt-get install rt-tests, or scripts/setup.sh)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
hist_us=$(( interval > 10000 ? interval : 10000 ))  # histogram buckets [us]; overflow counted

align_ilcan=()
align_ct=()
run_ilcan() { "$tool" -m -d -p "$prio" -i "$interval" -l "$loops" -c "$cpu" "${align_ilcan[@]}" -H "$tmp/ilcan.hist.$k" -h "$hist_us" >"$tmp/ilcan.out" 2>"$tmp/ilcan.err"; }
run_ct() { cyclictest -m -p "$prio" -i "$interval" -l "$loops" -a "$cpu" -h "$hist_us" -q "${align_ct[@]}" >"$tmp/ct.hist.$k" 2>"$tmp/ct.err"; }

# min p50 p99 max [us] of one or more histograms pooled: "<us> <count>" rows (cyclictest -h and
# ilcan_loop_latency -H write them), "# Histogram Overflows: N" (counted above every bucket);
# min and max from the rows, a max in the overflow shows as ">hist_us".
hist_stats() {
  awk -v hist="$hist_us" '
  /^[0-9]+[ \t]+[0-9]+/ { b = $1 + 0; c[b] += $2; tot += $2; if (b > nb) nb = b }
  /# Histogram Overflows/ { ov += $4; tot += $4 }
  END {
    s = 0; p50 = -1; p99 = -1; mn = -1; mx = -1
    for (i = 0; i <= nb; i++) {
      if (c[i] > 0) { if (mn < 0) mn = i; mx = i }
      s += c[i]; if (p50 < 0 && s >= 0.5 * tot) p50 = i; if (p99 < 0 && s >= 0.99 * tot) p99 = i
    }
    if (p99 < 0) p99 = ">" hist; if (ov > 0) mx = ">" hist
    printf "%s %s %s %s\n", mn, p50, p99, mx
  }' "$@"
}
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (b > 0) printf "%.2f", a / b; else print "-" }'; }

mode=$([[ $sequential -eq 1 ]] && echo "one after the other" || echo "at the same time")
echo "kernel $(uname -r), $(nproc) CPU(s), load $(cut -d' ' -f1-3 /proc/loadavg); $loops loops at $interval us, SCHED_FIFO $prio, CPU $cpu, mlockall, cpu_dma_latency 0, $mode"
printf '%-6s %-20s %8s %8s %8s %8s\n' round "wake-up [us]" min p50 p99 max
rc=0
for ((k = 1; k <= rounds; k++)); do
  if [[ $sequential -eq 0 ]]; then
    # Odd rounds: cyclictest on the grid, ilcan half an interval later; even rounds swapped.
    if (( k % 2 )); then a_i=$(( interval / 2 )); a_c=0; else a_i=0; a_c=$(( interval / 2 )); fi
    align_ilcan=(-A "$a_i")
    align_ct=("--secaligned=$a_c")
  fi
  if [[ $sequential -eq 1 ]]; then
    if (( k % 2 )); then run_ilcan || rc=$?; run_ct || true; else run_ct || true; run_ilcan || rc=$?; fi
  else
    run_ilcan & pid_ilcan=$!
    run_ct & pid_ct=$!
    wait "$pid_ilcan" || rc=$?
    wait "$pid_ct" || true
  fi
  if (( k == 1 )); then
    sed 's/^/  ilcan: /' "$tmp/ilcan.err"
    grep -v '^#' "$tmp/ct.err" 2>/dev/null | sed 's/^/  cyclictest: /' || true
  fi
  read -r i_min i_p50 i_p99 i_max < <(hist_stats "$tmp/ilcan.hist.$k")
  read -r c_min c_p50 c_p99 c_max < <(hist_stats "$tmp/ct.hist.$k")
  printf '%-6s %-20s %8s %8s %8s %8s%s\n' "$k" "ilcan PeriodicTimer" "$i_min" "$i_p50" "$i_p99" "$i_max" \
    "$([[ $sequential -eq 0 ]] && echo "   grid +$a_i us")"
  printf '%-6s %-20s %8s %8s %8s %8s%s   p99 ratio %s, load %s\n' "$k" "cyclictest" "$c_min" "$c_p50" "$c_p99" "$c_max" \
    "$([[ $sequential -eq 0 ]] && echo "   grid +$a_c us")" \
    "$(ratio "$i_p99" "$c_p99")" \
    "$(cut -d' ' -f1 /proc/loadavg)"
  sed 's/^/       /' "$tmp/ilcan.out"
done
if (( rounds > 1 )); then
  read -r i_min i_p50 i_p99 i_max < <(hist_stats "$tmp"/ilcan.hist.*)
  read -r c_min c_p50 c_p99 c_max < <(hist_stats "$tmp"/ct.hist.*)
  printf '%-6s %-20s %8s %8s %8s %8s\n' all "ilcan PeriodicTimer" "$i_min" "$i_p50" "$i_p99" "$i_max"
  printf '%-6s %-20s %8s %8s %8s %8s   p99 ratio %s (%d rounds pooled)\n' all "cyclictest" "$c_min" "$c_p50" "$c_p99" "$c_max" \
    "$(ratio "$i_p99" "$c_p99")" "$rounds"
fi
exit "$rc"
