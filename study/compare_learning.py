#!/usr/bin/python3
"""Measures learning variants of the study across robots (issue 18). Not a test: it prints.

  compare_learning.py ILCAN OUTDIR --seeds 1-8 --mismatch 1 [--settings all|hybrid]
                      --variant NAME="ILCAN EXPERIMENT FLAGS" [--variant ...]

For every variant, seed and mismatch it runs `ilcan experiment --iterations 10 --jobs 1` with the
flags and prints, per setting, run 0 and run 10 TCP RMS [mm], their ratio, run 10 IMU RMS and
whether the run sequence stopped; then per variant the range of run 10 / run 0 of the hybrid
RefILC(L)+TrqILC(L), how often it is the best setting on TCP and on IMU, and its stops.
"""
import argparse
import json
import os
import shlex
import subprocess
import sys

HYBRID = "RefILC(L)+TrqILC(L)"


def seeds_of(text):
    out = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


def run(ilcan, out, seed, mismatch, settings, flags, iterations):
    cmd = [ilcan, "experiment", "--iterations", str(iterations), "--seed", str(seed),
           "--mismatch", str(mismatch), "--out", out, "--jobs", "1"] + flags
    if settings != "all":
        cmd += ["--settings", settings]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"compare_learning: {' '.join(cmd)} failed:\n{p.stdout}\n{p.stderr}")
    with open(os.path.join(out, "results.json")) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("ilcan")
    ap.add_argument("out")
    ap.add_argument("--seeds", default="1-8")
    ap.add_argument("--mismatch", default="1")
    ap.add_argument("--settings", default="all")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--variant", action="append", required=True)
    a = ap.parse_args()
    settings = "all" if a.settings == "all" else (HYBRID if a.settings == "hybrid" else a.settings)
    for v in a.variant:
        name, flags = v.split("=", 1)
        ratios, best_tcp, best_imu, stops, n = [], 0, 0, 0, 0
        print(f"== {name}: ilcan experiment {flags}")
        for mm in [float(x) for x in a.mismatch.split(",")]:
            for seed in seeds_of(a.seeds):
                r = run(a.ilcan, os.path.join(a.out, name, f"m{mm}_s{seed}"), seed, mm, settings,
                        shlex.split(flags), a.iterations)
                last = {}
                for s in r["settings"]:
                    runs = s["runs"]
                    stopped = any(x.get("failure") for x in runs) or runs[-1]["iteration"] != a.iterations
                    good = [x for x in runs if x.get("ok") and x.get("tcp_rms_mm") is not None]
                    if not good:
                        print(f"  mismatch {mm} seed {seed} {s['name']:<20} run 0 STOPPED: {runs[0].get('failure')}")
                        if s["name"] == HYBRID:
                            stops += 1
                        last[s["name"]] = (float("inf"), float("inf"), True)
                        continue
                    r0, rk = good[0], good[-1]  # a stopped sequence: its last good run
                    last[s["name"]] = (rk["tcp_rms_mm"], rk["imu_rms_mps2"], stopped)
                    ratio = rk["tcp_rms_mm"] / r0["tcp_rms_mm"] if rk["tcp_rms_mm"] else float("nan")
                    print(f"  mismatch {mm} seed {seed} {s['name']:<20} run0 {r0['tcp_rms_mm']:.3f} "
                          f"run{rk['iteration']} {rk['tcp_rms_mm']:.3f} mm ({100 * ratio:.0f} %) "
                          f"IMU {rk['imu_rms_mps2']:.3f}{'  STOPPED' if stopped else ''}")
                    if s["name"] == HYBRID:
                        ratios.append(ratio)
                        stops += stopped
                n += 1
                if HYBRID in last and len(last) > 1:
                    h = last[HYBRID]
                    ok = [v for k, v in last.items() if not v[2]]
                    best_tcp += not h[2] and h[0] <= min(v[0] for v in ok)
                    best_imu += not h[2] and h[1] <= min(v[1] for v in ok)
        if ratios:
            print(f"  -> hybrid run {a.iterations}/run 0: {100 * min(ratios):.0f}-{100 * max(ratios):.0f} %"
                  f" (mean {100 * sum(ratios) / len(ratios):.0f} %), stopped {stops}/{len(ratios)}"
                  + (f", best on TCP {best_tcp}/{n}, on IMU {best_imu}/{n}" if settings == "all" else ""))


if __name__ == "__main__":
    main()
