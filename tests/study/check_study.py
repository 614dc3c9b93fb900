#!/usr/bin/python3
"""The study as a user runs it, shortened: two settings, three iterations.

  check_study.py ILCAN OUTDIR

Runs `ilcan experiment` twice with the same seed and checks: results.json has the documented
schema (names, iterations 0..N, the estimation block), the same seed gives the identical file,
the hybrid load-side setting lowers the TCP error from run 0 to its last run, and the per-run
files exist. Exit 1 with a message naming what is wrong.
"""
import json
import os
import subprocess
import sys

SETTINGS = ["RefILC(L)+TrqILC(L)", "RefILC(M)+TrqILC(M)"]
ITER = 3


def run(ilcan, out):
    cmd = [ilcan, "experiment", "--settings", ",".join(SETTINGS), "--iterations", str(ITER),
           "--seed", "5", "--out", out, "--force", "--jobs", "2"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"check_study: {' '.join(cmd)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    with open(os.path.join(out, "results.json")) as f:
        text = f.read()
    return text, p.stdout


def main():
    ilcan, out = sys.argv[1], sys.argv[2]
    a, stdout = run(ilcan, out + "/a")
    b, _ = run(ilcan, out + "/b")
    if a != b:
        sys.exit("check_study: the same seed gave different results.json files")
    r = json.loads(a)
    for key in ("seed", "mismatch", "iterations", "settings", "estimation"):
        if key not in r:
            sys.exit(f"check_study: results.json lacks '{key}'")
    if [s["name"] for s in r["settings"]] != SETTINGS:
        sys.exit(f"check_study: settings {[s['name'] for s in r['settings']]}, expected {SETTINGS}")
    for key in ("kkf_em_tcp_rms_mm", "motor_tcp_rms_mm"):
        if not isinstance(r["estimation"].get(key), (int, float)):
            sys.exit(f"check_study: estimation.{key} missing or not a number")
    for s in r["settings"]:
        its = [run_["iteration"] for run_ in s["runs"]]
        if its != list(range(ITER + 1)):
            fails = [run_.get("failure") for run_ in s["runs"] if run_.get("failure")]
            sys.exit(f"check_study: {s['name']} has runs {its}, expected 0..{ITER}; {fails}")
        for run_ in s["runs"]:
            for key in ("tcp_rms_mm", "tcp_max_mm", "imu_rms_mps2", "gamma_u", "gamma_r"):
                if not isinstance(run_.get(key), (int, float)):
                    sys.exit(f"check_study: {s['name']} iteration {run_['iteration']}: '{key}' is {run_.get(key)}")
            d = os.path.join(out, "a", s["dir"], f"iter_{run_['iteration']}")
            for f in ("trace.log", "tracker.csv", "tables.csv", "estimate.csv", "run.csv"):
                if not os.path.exists(os.path.join(d, f)):
                    sys.exit(f"check_study: {d}/{f} is missing")
    hybrid = r["settings"][0]["runs"]
    if not hybrid[-1]["tcp_rms_mm"] < hybrid[0]["tcp_rms_mm"]:
        sys.exit(f"check_study: {SETTINGS[0]} did not lower the TCP error: "
                 f"{hybrid[0]['tcp_rms_mm']} mm -> {hybrid[-1]['tcp_rms_mm']} mm")
    print(stdout)
    print(f"check_study: ok ({SETTINGS[0]}: {hybrid[0]['tcp_rms_mm']:.3f} -> {hybrid[-1]['tcp_rms_mm']:.3f} mm)")


if __name__ == "__main__":
    main()
