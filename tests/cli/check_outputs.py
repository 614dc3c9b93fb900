#!/usr/bin/python3
"""Outputs of the offline tool on the command line (issue 15, items 4 and 5).

Usage: check_outputs.py ILCAN WORKDIR

- `ilcan experiment --out D` writes D whole: a second study into the same D is refused without
  --force and leaves it as it was; with --force the new results replace it whole; a study on a
  full disk (a 2 MiB tmpfs, where this machine lets root mount one) exits non-zero with the
  errno text and leaves no partial directory.
- `ilcan learn` writes T_k+1 as one file that carries its learn state (no T_k+1.ilc.yaml, no
  temporary), and learning on from it uses that state (iteration k+2 written).
- `ilcan learn` killed with SIGKILL at random moments: T_k+1 is absent or a whole tables file
  whose learn state is its own iteration; no temporary is left beside it.
"""
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

FAILS = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        FAILS.append(what)


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def study(ilcan, out, *extra):
    return run([ilcan, "experiment", "--settings", "RefILC(L)", "--iterations", "1",
                "--out", out, *extra])


def listing(d):
    return sorted(os.listdir(d))


def tree(d):
    """Relative path -> contents of every file under d."""
    out = {}
    for root, _, files in os.walk(d):
        for f in files:
            p = os.path.join(root, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, d)] = fh.read()
    return out


def learn_state_line(path):
    with open(path) as f:
        for line in f:
            if not line.startswith("#"):
                return None
            if line.startswith("# learn_state: "):
                return line
    return None


def main():
    ilcan, work = sys.argv[1], sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    out = os.path.join(work, "study")

    # --- experiment --out -----------------------------------------------------------------
    p = study(ilcan, out)
    check(p.returncode == 0, f"a study into a new --out succeeds ({p.returncode}: {p.stderr[-300:]})")
    check(listing(work) == ["study"], f"nothing but --out beside it: {listing(work)}")
    before = tree(out)
    check("results.json" in before and "RefILC_L_/iter_1/tables.csv" in before,
          "results.json and the runs are in --out")
    os.remove(os.path.join(out, "RefILC_L_", "iter_1", "trace.log"))  # mark the old tree
    marked = tree(out)
    p = study(ilcan, out)
    check(p.returncode != 0 and "exists and is not empty" in p.stderr and "--force" in p.stderr,
          f"a second study into it is refused without --force: {p.stderr.strip()[:200]}")
    check(tree(out) == marked, "the refused study left --out as it was")
    p = study(ilcan, out, "--force")
    check(p.returncode == 0, f"--force replaces it ({p.stderr[-200:]})")
    check(tree(out).keys() == before.keys(), "the replaced --out holds the new runs, whole")
    check(listing(work) == ["study"], f"no partial or old directory left: {listing(work)}")

    # A full disk: a tmpfs of 2 MiB (a run's trace alone is 1.3 MB).
    disk = os.path.join(work, "small")
    os.makedirs(disk)
    mounted = run(["mount", "-t", "tmpfs", "-o", "size=2M", "tmpfs", disk]).returncode == 0
    if mounted:
        try:
            p = study(ilcan, os.path.join(disk, "study"))
            check(p.returncode != 0, f"a study on a full disk fails (exit {p.returncode})")
            check("No space left on device" in p.stderr,
                  f"and says why: {p.stderr.strip()[-200:]}")
            check(listing(disk) == [], f"and leaves no partial directory: {listing(disk)}")
        finally:
            run(["umount", disk])
    else:
        print("SKIP full disk: cannot mount a tmpfs here (not root?)")

    # --- learn: tables and state are one file -------------------------------------------------
    it0 = os.path.join(out, "RefILC_L_", "iter_0")
    it1 = os.path.join(out, "RefILC_L_", "iter_1")
    t1 = os.path.join(work, "T1.csv")
    p = run([ilcan, "learn", "--trace", os.path.join(it0, "trace.log"), "--tables",
             os.path.join(it0, "tables.csv"), "--setting", "RefILC(L)", "--out", t1])
    check(p.returncode == 0, f"learn on run 0 succeeds ({p.stderr[-300:]})")
    line = learn_state_line(t1) or ""
    check("iteration: 1," in line and "RefILC(L)" in line, f"T1 carries its learn state: {line[:90]}")
    left = [n for n in listing(work) if n.startswith("T1") or n.startswith(".T1")]
    check(left == ["T1.csv"], f"one file, no .ilc.yaml, no temporary: {left}")
    # The study's iteration-1 tables carry the state of its learn step; learning on from them
    # (with run 1's trace) uses it: T2 is iteration 2.
    t2 = os.path.join(work, "T2.csv")
    p = run([ilcan, "learn", "--trace", os.path.join(it1, "trace.log"), "--tables",
             os.path.join(it1, "tables.csv"), "--setting", "RefILC(L)", "--out", t2])
    check(p.returncode == 0 and "wrote" in p.stdout and "(iteration 2)" in p.stdout,
          f"learn on from tables that carry a state: {p.stdout.strip()[-120:]} {p.stderr[-200:]}")
    # A wrong setting for that state is refused (it was read from the tables, not made fresh).
    p = run([ilcan, "learn", "--trace", os.path.join(it1, "trace.log"), "--tables",
             os.path.join(it1, "tables.csv"), "--setting", "TrqILC(L)", "--out", t2])
    check(p.returncode != 0 and "RefILC(L)" in p.stderr,
          f"a setting other than the state's is refused: {p.stderr.strip()[:160]}")

    # --- learn killed at random moments ----------------------------------------------------
    kdir = os.path.join(work, "kills")
    os.makedirs(kdir)
    tk = os.path.join(kdir, "T1.csv")
    cmd = [ilcan, "learn", "--trace", os.path.join(it0, "trace.log"), "--tables",
           os.path.join(it0, "tables.csv"), "--setting", "RefILC(L)", "--out", tk]
    t0 = time.monotonic()
    run(cmd)
    whole = time.monotonic() - t0
    rng = random.Random(int(os.environ.get("ILCAN_TEST_SEED", "1")))
    outcomes = {"absent": 0, "whole": 0}
    bad = []
    for _ in range(20):
        if os.path.exists(tk):
            os.remove(tk)
        child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.8, 1.02) * whole)
        child.send_signal(signal.SIGKILL)
        child.wait()
        if not os.path.exists(tk):
            outcomes["absent"] += 1
        else:
            ok = learn_state_line(tk) is not None and "iteration: 1," in learn_state_line(tk)
            with open(tk) as f:
                text = f.read()
            m = re.search(r"^# samples: (\d+)$", text, re.M)
            rows = len([l for l in text.splitlines() if l and not l.startswith("#")]) - 1
            ok = ok and m is not None and rows == int(m.group(1))
            outcomes["whole"] += ok
            if not ok:
                bad.append("a partial T1.csv")
        extra = [n for n in listing(kdir) if n != "T1.csv"]
        if extra:
            bad.append(f"left {extra}")
            for n in extra:
                os.remove(os.path.join(kdir, n))
    print(f"20 kills of `ilcan learn` (one learn step {whole:.2f} s): {outcomes}")
    check(not bad, f"every kill left no file or a whole T1 with its state, and no temporary: {bad}")

    if FAILS:
        sys.exit(f"check_outputs: {len(FAILS)} failure(s)")
    print("check_outputs: all passed")


if __name__ == "__main__":
    main()
