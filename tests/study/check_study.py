#!/usr/bin/python3
"""The study as a user runs it, shortened: two settings, three iterations.

  check_study.py ILCAN OUTDIR

Runs `ilcan experiment` twice with the same seed and checks: results.json has the documented
schema (names, iterations 0..N, the estimation block), the same seed gives the identical file,
the default robot is `--realism real` (issue 17), the hybrid load-side setting lowers the TCP
error from run 0 to its last run, and the per-run files exist. Then run 0 alone with
`--realism paper`: the paper-like robot of the README's labelled tables (seed 5: run 0 TCP
10.63 mm, KKF-EM 0.98 mm, motor-only 1.44 mm). Exit 1 with a message naming what is wrong.
"""
import json
import os
import subprocess
import sys

SETTINGS = ["RefILC(L)+TrqILC(L)", "RefILC(M)+TrqILC(M)"]
ITER = 3


def run(ilcan, out, extra=(), iterations=ITER):
    cmd = [ilcan, "experiment", "--settings", ",".join(SETTINGS), "--iterations", str(iterations),
           "--seed", "5", "--out", out, "--force", "--jobs", "2", *extra]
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
    if r.get("realism") != "real" or r.get("realism_off") != []:
        sys.exit(f"check_study: the default robot is realism {r.get('realism')!r} without "
                 f"{r.get('realism_off')}, expected 'real' without []")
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
    # The paper-like robot of earlier stops stays selectable, unchanged (README's tables).
    p, _ = run(ilcan, out + "/paper", ("--realism", "paper"), iterations=0)
    rp = json.loads(p)
    p0 = rp["settings"][0]["runs"][0]
    want = {"run 0 TCP rms": (p0["tcp_rms_mm"], 10.63), "KKF-EM": (rp["estimation"]["kkf_em_tcp_rms_mm"], 0.98),
            "motor-only": (rp["estimation"]["motor_tcp_rms_mm"], 1.44)}
    if rp.get("realism") != "paper" or any(abs(v - w) > 0.005 for v, w in want.values()):
        sys.exit(f"check_study: --realism paper (seed 5) gave realism {rp.get('realism')!r}, "
                 + ", ".join(f"{k} {v:.4f} mm (README: {w:.2f})" for k, (v, w) in want.items()))
    print(stdout)
    print(f"check_study: ok ({SETTINGS[0]}: {hybrid[0]['tcp_rms_mm']:.3f} -> {hybrid[-1]['tcp_rms_mm']:.3f} mm)")


if __name__ == "__main__":
    main()
