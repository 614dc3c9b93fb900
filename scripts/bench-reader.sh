#!/usr/bin/env bash
# Reader throughput, side by side on the same file in the same run: ilcan's read_candump_file
# (through `ilcan_candump_bench --read`) and python-can's can.io.CanutilsLogReader (Debian's
# /usr/bin/python3 with python3-can). Both count the frames they read; the counts must agree.
#
# The file is scripts/gen_candump.py --profile python-can (classic + FD data frames: what
# python-can reads fully), 1 M frames by default, kept in $TMPDIR between runs.
#
#   scripts/bench-reader.sh                      # build (Release) if needed, generate, compare
#   FRAMES=200000 REPEAT=9 CPU=1 scripts/bench-reader.sh
#
# Both wall and CPU time are reported: on a shared machine the wall time also counts the
# others' work (the CPU time of one process is the "one core" figure).
#
# Environment: BUILD_DIR (default build-bench), FRAMES (1000000), SEED (1), REPEAT (runs of
# ours, best taken; 7), PY_REPEAT (runs of python-can; 2), CPU (pin both to this core with
# taskset), FILE (use this log instead of generating one; must be python-can readable).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${BUILD_DIR:-$root/build-bench}
frames=${FRAMES:-1000000}
seed=${SEED:-1}
repeat=${REPEAT:-7}
py_repeat=${PY_REPEAT:-2}
python=/usr/bin/python3  # Debian's, with python3-can; the first python3 on PATH is another one
file=${FILE:-${TMPDIR:-/tmp}/ilcan_bench_reader_${frames}_${seed}.log}
bench=$build/tests/bench/ilcan_candump_bench

pin=()
if [[ -n ${CPU:-} ]]; then
  command -v taskset >/dev/null || { echo "bench-reader: CPU is set but taskset is missing" >&2; exit 2; }
  pin=(taskset -c "$CPU")
fi

"$python" -c 'import can' 2>/dev/null || {
  echo "bench-reader: $python cannot import can (apt-get install python3-can)" >&2; exit 2; }

if [[ ! -f $build/build.ninja ]]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DILCAN_BUILD_APPS=OFF \
    -DILCAN_BUILD_TESTS=OFF -DILCAN_BUILD_BENCHMARKS=ON >/dev/null
fi
ninja -C "$build" -j2 ilcan_candump_bench >/dev/null 2>&1 || ninja -C "$build" -j2 ilcan_candump_bench

if [[ ! -f $file ]]; then
  echo "generating $file ($frames frames, seed $seed, python-can profile)"
  "$python" "$root/scripts/gen_candump.py" --profile python-can --frames "$frames" \
    --seed "$seed" -o "$file"
fi
size_mb=$(( $(stat -c %s "$file") / 1000000 ))
echo "file: $file (${size_mb} MB)"
cat "$file" >/dev/null  # both read it from the page cache

# key=value fields of a result line
field() { sed -n "s/.*\<$2=\([^ ]*\).*/\1/p" <<<"$1"; }

ours=$("${pin[@]}" "$bench" --read "$file" --repeat "$repeat")
ours_frames=$(field "$ours" frames)
ours_best_s=$(field "$ours" best_s)
ours_median_s=$(field "$ours" median_s)
ours_first_s=$(field "$ours" first_s)
ours_frames_per_s=$(field "$ours" frames_per_s)
ours_best_cpu_s=$(field "$ours" best_cpu_s)
ours_frames_per_cpu_s=$(field "$ours" frames_per_cpu_s)

py=$("${pin[@]}" "$python" - "$file" "$py_repeat" <<'EOF'
import sys, time
import can
path, repeat = sys.argv[1], int(sys.argv[2])
best = best_cpu = None
for _ in range(repeat):
    t0, c0 = time.perf_counter(), time.process_time()
    n = 0
    for _msg in can.io.CanutilsLogReader(path):
        n += 1
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    best = dt if best is None else min(best, dt)
    best_cpu = dc if best_cpu is None else min(best_cpu, dc)
print(f"frames={n} best_s={best:.6f} best_cpu_s={best_cpu:.6f} frames_per_s={n / best:.0f} "
      f"frames_per_cpu_s={n / best_cpu:.0f} version={can.__version__}")
EOF
)
py_frames=$(field "$py" frames)
py_best_s=$(field "$py" best_s)
py_frames_per_s=$(field "$py" frames_per_s)
py_best_cpu_s=$(field "$py" best_cpu_s)
py_frames_per_cpu_s=$(field "$py" frames_per_cpu_s)
py_version=$(field "$py" version)

mps() { awk "BEGIN{printf \"%6.2f\", $1 / 1e6}"; }
printf 'ilcan read_candump_file         : %8d frames; best of %d: %.4f s wall -> %s M frames/s,' \
  "$ours_frames" "$repeat" "$ours_best_s" "$(mps "$ours_frames_per_s")"
printf ' %.4f s CPU -> %s M frames/s (wall median %.4f s, first %.4f s)\n' \
  "$ours_best_cpu_s" "$(mps "$ours_frames_per_cpu_s")" "$ours_median_s" "$ours_first_s"
printf 'python-can %-6s CanutilsLogReader: %8d frames; best of %d: %.4f s wall -> %s M frames/s,' \
  "$py_version" "$py_frames" "$py_repeat" "$py_best_s" "$(mps "$py_frames_per_s")"
printf ' %.4f s CPU -> %s M frames/s\n' "$py_best_cpu_s" "$(mps "$py_frames_per_cpu_s")"
ratio=$(awk "BEGIN{printf \"%.1f\", $ours_frames_per_s / $py_frames_per_s}")
ratio_cpu=$(awk "BEGIN{printf \"%.1f\", $ours_frames_per_cpu_s / $py_frames_per_cpu_s}")
echo "ratio: ${ratio}x (wall), ${ratio_cpu}x (CPU)"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) CPUs"

if [[ $ours_frames != "$py_frames" ]]; then
  echo "bench-reader: frame counts differ (ilcan $ours_frames, python-can $py_frames)" >&2
  exit 1
fi
target() { awk "BEGIN{exit !($1)}" && echo met || echo MISSED; }
echo "targets: >= 20 M frames/s: wall $(target "$ours_frames_per_s >= 20e6"), CPU $(target "$ours_frames_per_cpu_s >= 20e6");" \
  ">= 40x python-can: wall $(target "$ratio >= 40"), CPU $(target "$ratio_cpu >= 40")"
