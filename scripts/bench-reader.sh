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

# End to end (issue 20, item 5): the ilcan commands a user runs, on the same file, against
# python-can's reader of the same file; decode and report on a CANopen trace of the same size
# (examples/robot-1khz.log tiled in time, config/default.yaml); ASC and TRC 2.1 read by
# `trace stats` against python-can's ASCReader/TRCReader (files python-can wrote). Peak memory
# (max RSS) of each command is shown: candump logs stream (the entries are never all in
# memory); ASC and TRC files stream in batches of 8192 entries.
# Environment: ILCAN (default build/apps/ilcan; skipped when missing), E2E_REPEAT (3),
# TEXT_FRAMES (ASC/TRC size, 200000).
ilcan=${ILCAN:-$root/build/apps/ilcan}
if [[ ! -x $ilcan ]]; then
  echo "end to end: skipped ($ilcan not built; set ILCAN)"
  exit 0
fi
"${pin[@]}" "$python" - "$ilcan" "$file" "$root" "${E2E_REPEAT:-3}" "${TEXT_FRAMES:-200000}" \
  "$py_frames_per_s" "${TMPDIR:-/tmp}" <<'EOF'
import os, resource, subprocess, sys, time
import can
ilcan, path, root, repeat, text_frames, py_fps, tmp = sys.argv[1:8]
repeat, text_frames, py_fps = int(repeat), int(text_frames), float(py_fps)

TIME = "/usr/bin/time"  # GNU time: the command's own max RSS (a forked Python's would count)

def run(args):
    best = best_cpu = None
    rss = 0
    for _ in range(repeat):
        cmd = [TIME, "-f", "maxrss_kib=%M"] + args if os.path.exists(TIME) else args
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        err = p.stderr.read()
        _, status, usage = os.wait4(p.pid, 0)
        dt = time.perf_counter() - t0
        if os.waitstatus_to_exitcode(status) != 0:
            sys.exit(f"{' '.join(args)} failed: {err.decode()}")
        cpu = usage.ru_utime + usage.ru_stime
        best = dt if best is None else min(best, dt)
        best_cpu = cpu if best_cpu is None else min(best_cpu, cpu)
        for l in err.decode().splitlines():
            if l.startswith("maxrss_kib="):
                rss = max(rss, int(l.split("=")[1]))
    return best, best_cpu, rss

def count(path):
    with open(path, "rb") as f:
        return sum(1 for line in f if line.startswith(b"("))

def line(name, n, times, ref_fps):
    dt, cpu, rss = times
    fps, cfps = n / dt, n / cpu
    met = lambda ok: "met" if ok else "MISSED"
    print(f"ilcan {name:<28}: {n:8d} frames, wall {dt:6.3f} s -> {fps / 1e6:6.2f} M frames/s "
          f"({fps / ref_fps:5.1f}x), CPU {cpu:6.3f} s -> {cfps / 1e6:6.2f} M frames/s "
          f"({cfps / ref_fps:5.1f}x python-can), max RSS {rss / 1024:.1f} MiB; >= 15 M/s: wall "
          f"{met(fps >= 15e6)}, CPU {met(cfps >= 15e6)}; >= 40x: wall {met(fps >= 40 * ref_fps)}, "
          f"CPU {met(cfps >= 40 * ref_fps)}")
    return fps

n = count(path)
print(f"\nend to end, best of {repeat} (wall, and CPU = user + sys of the command; the ratio is against python-can's wall rate):")
for name, args in (("trace stats", [ilcan, "trace", "stats", path]),
                   ("trace cat > /dev/null", [ilcan, "trace", "cat", path])):
    line(name, n, run(args), py_fps)

# A CANopen trace of about the same size: the example tiled in time.
canopen = os.path.join(tmp, f"ilcan_bench_canopen_{n}.log")
if not os.path.exists(canopen):
    src = open(os.path.join(root, "examples/robot-1khz.log")).read().splitlines()
    t = [int(l[1:l.index(")")].replace(".", "")) for l in src]
    span = t[-1] - t[0] + 1000
    with open(canopen + ".tmp", "w") as f:
        k = 0
        while k * len(src) < n:
            for us, l in zip(t, src):
                v = us + k * span
                f.write(f"({v // 10**6}.{v % 10**6:06d}){l[l.index(')') + 1:]}\n")
            k += 1
    os.replace(canopen + ".tmp", canopen)
nc = count(canopen)
t0 = time.perf_counter()
m = sum(1 for _ in can.io.CanutilsLogReader(canopen))
py_canopen = m / (time.perf_counter() - t0)
print(f"python-can CanutilsLogReader on the CANopen trace: {py_canopen / 1e6:.2f} M frames/s")
cfg = os.path.join(root, "config/default.yaml")
for name, args in (("trace decode -o /dev/null", [ilcan, "trace", "decode", "-c", cfg, canopen, "-o", "/dev/null"]),
                   ("trace report", [ilcan, "trace", "report", "-c", cfg, canopen])):
    line(name, nc, run(args), py_canopen)

# ASC and TRC 2.1, as python-can writes them.
msgs = []
for i, msg in enumerate(can.io.CanutilsLogReader(path)):
    if i == text_frames:
        break
    msg.channel = 0
    msgs.append(msg)
import logging
logging.getLogger("can").setLevel(logging.ERROR)
for ext, writer, reader in ((".asc", can.ASCWriter, can.ASCReader), (".trc", can.TRCWriter, can.TRCReader)):
    kept = [m for m in msgs if ext == ".asc" or not m.is_fd]  # python-can writes no FD to TRC
    f = os.path.join(tmp, f"ilcan_bench_{len(kept)}{ext}")
    if not os.path.exists(f):
        with writer(f + ".tmp" + ext) as w:
            for msg in kept:
                w.on_message_received(msg)
        os.replace(f + ".tmp" + ext, f)
    t0 = time.perf_counter()
    k = sum(1 for _ in reader(f))
    py = k / (time.perf_counter() - t0)
    print(f"python-can {reader.__name__}: {k} frames, {py / 1e6:.3f} M frames/s")
    line(f"trace stats ({ext})", len(kept), run([ilcan, "trace", "stats", f]), py)
EOF
