#!/usr/bin/python3
"""Timestamps out of order or extreme, through every trace command (stats, cat, decode,
report, report --out): no crash, no exception text, bounded memory (the process runs under a
1 GiB address-space limit, or ASan's allocation limits in a sanitizer build), cat still gives
the input's log lines back byte for byte, and a step back is named with the file, its line and how far.

Cases (from tests/data/traces/good.log unless said): a step back of 1 ms, 150 ms (one bus-load
window before the bus's first frame: an index of -1), 500 ms and years, in the middle and at
the end; equal timestamps; a single frame; a jump forward of 100 years (a dense per-window array
sized from the span would take gigabytes for two frames); seconds past the year 2262 (1e12 s:
saturated) after a frame at 0 s; a step back on another bus than the previous frame's; an ASC
file whose absolute times go back.

usage: check_trace_time_order.py ILCAN WORKDIR
"""
import os
import re
import resource
import subprocess
import sys

CONFIG = "config/default.yaml"
GOOD = "tests/data/traces/good.log"
LIMIT = 1 << 30  # address space of one ilcan run [bytes]
MAX_LOAD_ROWS = 5_000_000  # bus_load.csv rows any case may give


def asan(binary):
    with open(binary, "rb") as f:
        return b"__asan_init" in f.read()


def run(ilcan, args, sanitized):
    env = dict(os.environ)
    pre = None
    if sanitized:
        env["ASAN_OPTIONS"] = (env.get("ASAN_OPTIONS", "") +
                               ":max_allocation_size_mb=1024:hard_rss_limit_mb=1536").lstrip(":")
    else:
        def pre():
            resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))
    try:
        return subprocess.run([ilcan, "trace"] + args, capture_output=True, env=env,
                              preexec_fn=pre, timeout=120)
    except subprocess.TimeoutExpired:
        raise SystemExit(f"ilcan trace {' '.join(args)}: no answer in 120 s")


def cases(work):
    good = open(GOOD).read().splitlines(keepends=True)
    head = good[0]  # a comment line: line 1
    frame = "(1699999999.999600) can0 201#0F000000\n"
    out = {}

    def put(name, lines, back_line=None, backs=0):
        path = os.path.join(work, name)
        with open(path, "w") as f:
            f.writelines(lines)
        out[name] = (path, back_line, backs)

    def insert_at(i, line):  # the line becomes line i + 1 of the file
        return good[:i] + [line] + good[i:]

    # good.log: line 20 is 1700000000.000610 (the middle), line 4 is 1699999999.999620.
    put("back-1ms-start.log", insert_at(3, "(1699999999.998600) can0 201#0F000000\n"), 4, 1)
    put("back-150ms-middle.log", insert_at(20, "(1699999999.850000) can0 201#0F000000\n"), 21, 1)
    put("back-500ms-middle.log", insert_at(20, "(1699999999.500000) can0 201#0F000000\n"), 21, 1)
    put("back-years-middle.log", insert_at(20, "(1600000000.000000) can0 201#0F000000\n"), 21, 1)
    put("back-1s-end.log", good + ["(1699999999.000000) can0 201#0F000000\n"], len(good) + 1, 1)
    put("back-other-bus.log", [head, frame, "(1699999999.999700) can1 204#0F000000\n",
                               "(1699999999.999650) can2 080#\n",
                               "(1699999999.000000) can1 204#0F000000\n",
                               "(1699999999.999800) can0 201#0F000000\n"], 4, 2)
    put("equal.log", [head, frame, frame, frame])
    put("single.log", [head, frame])
    put("jump-100-years.log", [head, frame, "(4853673599.999600) can0 201#0F000000\n"])
    put("past-2262.log", [head, "(0000000000.000000) can0 080#\n",
                          "(1000000000000.000000) can0 080#\n",
                          "(18446744073709551615.999999) can0 080#\n"])
    put("back-from-2262.log", [head, "(1000000000000.000000) can0 080#\n",
                               "(0000000000.000000) can0 080#\n"], 3, 1)
    put("back-asc.asc", ["date Thu Dec 24 10:00:00.000 am 2026\n",
                         "base hex  timestamps absolute\n",
                         "Begin Triggerblock Thu Dec 24 10:00:00.000 am 2026\n",
                         "   0.000100 1  80             Rx   d 0\n",
                         "   0.500000 1  80             Rx   d 0\n",
                         "   0.100000 1  80             Rx   d 0\n",
                         "End TriggerBlock\n"], 6, 1)
    return out


def main():
    ilcan, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    sanitized = asan(ilcan)
    failures = []
    for name, (path, back_line, backs) in cases(work).items():
        out_dir = os.path.join(work, "out-" + name)
        commands = {
            "stats": ["stats", path],
            "cat": ["cat", path],
            "decode": ["decode", "-c", CONFIG, path],
            "report": ["report", "-c", CONFIG, path],
            "report --out": ["report", "-c", CONFIG, path, "--out", out_dir],
        }
        for what, args in commands.items():
            r = run(ilcan, args, sanitized)
            stdout = r.stdout.decode(errors="replace")
            stderr = r.stderr.decode(errors="replace")
            where = f"{name}: ilcan trace {what}"
            if r.returncode != 0:
                failures.append(f"{where}: exit {r.returncode}: {stderr.strip()[-400:]}")
                continue
            if "runtime error" in stderr or "Sanitizer" in stderr:
                failures.append(f"{where}: sanitizer report: {stderr.strip()[-400:]}")
            if what == "cat" and not path.endswith(".asc"):
                lines = open(path, "rb").read().splitlines(keepends=True)
                # (cat drops the lines candump never writes, as canplayer skips them)
                kept = b"".join(x for x in lines if x.startswith((b"(", b"DROPCOUNT")))
                if r.stdout != kept:
                    failures.append(f"{where}: the log did not come back byte for byte")
            said = stdout if what in ("stats", "report", "report --out") else stderr
            if what == "cat":
                said = None
            if said is None:
                continue
            named = re.search(rf"warning: {re.escape(path)}:(\d+): timestamp \S+ goes back "
                              rf"[\d.]+ s from the previous frame line's \S+; (\d+) line\(s\) "
                              rf"go back in time", said)
            if back_line is None and "goes back" in said:
                failures.append(f"{where}: a warning on timestamps in order:\n{said}")
            if back_line is not None:
                if not named:
                    failures.append(f"{where}: the step back is not named (file:line):\n{said}")
                elif (int(named.group(1)), int(named.group(2))) != (back_line, backs):
                    failures.append(f"{where}: named line {named.group(1)} ({named.group(2)} "
                                    f"in all), expected line {back_line} ({backs})")
            if what == "report --out":
                rows = open(os.path.join(out_dir, "bus_load.csv")).read().splitlines()[1:]
                if len(rows) > MAX_LOAD_ROWS:
                    failures.append(f"{where}: {len(rows)} bus-load windows")
                for row in rows:
                    t = float(row.split(",")[-2])
                    if not 0 <= t < 1e12:
                        failures.append(f"{where}: a bus-load window at {t} s: {row}")
                        break
    if failures:
        raise SystemExit("\n".join(failures))
    print(f"trace commands on {len(cases(work))} traces with out-of-order or extreme timestamps: "
          "no crash, bounded memory, every step back named")


if __name__ == "__main__":
    main()
