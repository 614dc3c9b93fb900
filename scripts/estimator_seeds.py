#!/usr/bin/env python3
"""The estimator over the study's robots: run 0 of the hybrid per seed (`ilcan experiment
--iterations 0`), then `ilcan estimate` on its trace with the given options, scored against the
tracker (TCP) and the simulator's true load angles in joints.csv (per joint). The truth is used
for scoring only; the estimator sees the trace and the tables. The robot is `ilcan
experiment`'s default preset (`--realism real` since issue 17) unless --realism names another;
`ilcan estimate` reads the IMU the delay the study compensated (results.json's
imu_known_delay_ms: 4.77 ms on real, 0 on ideal and paper) unless the extra options give
--imu-delay-ms, so that its KKF-EM equals the study's run 0.

usage: /usr/bin/python3 scripts/estimator_seeds.py [--seeds 1-8] [--realism ideal|paper|real]
                                                   [--root DIR] [--reuse]
                                                   [--] [extra ilcan estimate options]
"""
import argparse, csv, json, math, os, re, subprocess, sys

def seeds_of(text):
    out = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-"); out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out

def read_csv(path):
    with open(path) as f:
        r = csv.reader(f); head = next(r)
        cols = {h: i for i, h in enumerate(head)}
        rows = [[float(x) for x in row] for row in r]
    return cols, rows

def rms(v):
    return math.sqrt(sum(x * x for x in v) / max(len(v), 1))

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="1-8")
    ap.add_argument("--mismatch", default="1")
    ap.add_argument("--realism", choices=["ideal", "paper", "real"],
                    help="the virtual robot's preset (default: ilcan experiment's, real)")
    ap.add_argument("--root", default="/tmp/ilcan-estimator-seeds")
    ap.add_argument("--reuse", action="store_true", help="reuse the runs already in --root")
    ap.add_argument("--ilcan", default="build/apps/ilcan")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("rest", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    extra = [x for x in a.rest if x != "--"]
    setting = "RefILC(L)+TrqILC(L)"
    ratios, kkfs = [], []
    for s in seeds_of(a.seeds):
        d = os.path.join(a.root, "s%d" % s)
        run = os.path.join(d, "RefILC_L_+TrqILC_L_", "iter_0")
        if not (a.reuse and os.path.exists(os.path.join(run, "trace.log"))):
            subprocess.run([a.ilcan, "experiment", "--seed", str(s), "--mismatch", a.mismatch,
                            "--iterations", "0", "--settings", setting, "--out", d, "--jobs", "1",
                            "--force"] + (["--realism", a.realism] if a.realism else []),
                           check=True, stdout=subprocess.DEVNULL)
        with open(os.path.join(d, "results.json")) as f:
            res = json.load(f)
        if a.realism and res.get("realism") != a.realism:
            sys.exit("estimator_seeds: %s holds --realism %s runs, not %s (drop --reuse)"
                     % (d, res.get("realism"), a.realism))
        delay = [] if any(x.startswith("--imu-delay-ms") for x in extra) else \
            ["--imu-delay-ms", repr(res.get("imu_known_delay_ms", 0.0))]
        out = os.path.join(run, "estimate-eval.csv")
        p = subprocess.run([a.ilcan, "estimate", "--trace", os.path.join(run, "trace.log"),
                            "--tables", os.path.join(run, "tables.csv"),
                            "--tracker", os.path.join(run, "tracker.csv"), "--out", out] + delay + extra,
                           check=True, capture_output=True, text=True)
        m = re.search(r"KKF-EM ([0-9.]+) mm rms, motor encoders only ([0-9.]+) mm", p.stdout)
        kkf, mot = float(m.group(1)), float(m.group(2))
        jc, jr = read_csv(os.path.join(run, "joints.csv"))
        ec, er = read_csv(out)
        n = min(len(jr), len(er))
        fused, rough = [], []
        for i in range(1, 7):
            t = [jr[k][jc["q_l_true_%d" % i]] for k in range(n)]
            fused.append(1e3 * rms([er[k][ec["q_l_%d" % i]] - t[k] for k in range(n)]))
            rough.append(1e3 * rms([er[k][ec["q_l_rough_%d" % i]] - t[k] for k in range(n)]))
        ratios.append(kkf / mot); kkfs.append(kkf)
        print("seed %d (%s): KKF-EM %.3f mm, motor-only %.3f mm, ratio %.3f | joint rms [mrad] rough %s"
              " fused %s" % (s, res.get("realism", "?"), kkf, mot, kkf / mot, " ".join("%.2f" % x for x in rough),
                             " ".join("%.2f" % x for x in fused)))
        if not a.quiet:
            for line in p.stdout.splitlines():
                if line.startswith("  joint") or "latency" in line or "bias" in line:
                    print("   ", line.strip())
    print("ratio: max %.3f mean %.3f; KKF-EM max %.3f mm mean %.3f mm" %
          (max(ratios), sum(ratios) / len(ratios), max(kkfs), sum(kkfs) / len(kkfs)))

if __name__ == "__main__":
    main()
