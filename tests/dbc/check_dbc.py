#!/usr/bin/python3
"""config/ilcan.dbc against the configuration and against our decoder.

1. The shipped DBC is what scripts/gen_dbc.py makes of config/default.yaml (in sync).
2. Every frame of one control cycle of that configuration (`ilcan busload -v`) has a DBC
   message with its id and length.
3. A candump trace decoded by python-can (reader) + canmatrix (DBC) gives the same signals as
   `ilcan trace decode` on the same file.
Usage: check_dbc.py ILCAN_BINARY SOURCE_DIR TRACE
"""
import csv
import io
import os
import re
import subprocess
import sys
import tempfile

import can
import canmatrix
import canmatrix.formats


def main():
    ilcan, src, trace = sys.argv[1:4]
    cfg = os.path.join(src, "config", "default.yaml")
    dbc = os.path.join(src, "config", "ilcan.dbc")
    with tempfile.TemporaryDirectory() as tmp:
        fresh = os.path.join(tmp, "fresh.dbc")
        subprocess.run([sys.executable, os.path.join(src, "scripts", "gen_dbc.py"), cfg, fresh],
                       check=True)
        with open(fresh) as a, open(dbc) as b:
            if a.read() != b.read():
                sys.exit("config/ilcan.dbc is out of date: run scripts/gen_dbc.py "
                         "config/default.yaml config/ilcan.dbc")
    db = canmatrix.formats.loadp_flat(dbc)

    plan = subprocess.run([ilcan, "busload", "-v", cfg], check=True, capture_output=True,
                          text=True).stdout
    checked = 0
    for m in re.finditer(r"^\s+0x([0-9A-F]{3})\s+(\d+) bytes", plan, re.M):
        can_id, length = int(m.group(1), 16), int(m.group(2))
        frame = db.frame_by_id(canmatrix.ArbitrationId(can_id))
        if frame is None:
            sys.exit(f"cycle frame 0x{can_id:03X} has no message in the DBC")
        if frame.size != length:
            sys.exit(f"0x{can_id:03X}: DBC says {frame.size} bytes, the cycle sends {length}")
        checked += 1
    if checked < 17:
        sys.exit(f"expected at least 17 cycle frames in `ilcan busload -v`, found {checked}")

    ours = {}
    out = subprocess.run([ilcan, "trace", "decode", "-c", cfg, trace], check=True,
                         capture_output=True, text=True).stdout
    for row in csv.DictReader(io.StringIO(out)):
        key = (row["time_s"], row["iface"], int(row["id"], 16), row["signal"])
        ours.setdefault(key, []).append(float(row["value"]))
    theirs = {}
    for msg in can.CanutilsLogReader(trace):
        frame = db.frame_by_id(canmatrix.ArbitrationId(msg.arbitration_id))
        if frame is None or msg.is_error_frame or frame.size == 0 or frame.name.startswith("SDO"):
            continue
        decoded = frame.decode(bytes(msg.data))
        t = f"{msg.timestamp:.6f}"
        for name, sig in decoded.items():
            value = float(sig.raw_value) * float(sig.signal.factor) + float(sig.signal.offset)
            if name == "Toggle" or name == "VendorError":
                continue
            theirs.setdefault((t, msg.channel, msg.arbitration_id, name), []).append(value)
    # Our times carry 9 digits; python-can's are floats: compare on 6 digits.
    ours6 = {}
    for (t, iface, cid, sig), v in ours.items():
        ours6.setdefault((f"{float(t):.6f}", iface, cid, sig), []).extend(v)
    if not theirs:
        sys.exit("canmatrix decoded nothing from " + trace)
    bad = 0
    for key, values in theirs.items():
        mine = ours6.get(key)
        if mine is None or len(mine) != len(values) or any(
                abs(a - b) > 1e-6 * max(1.0, abs(b)) for a, b in zip(mine, values)):
            bad += 1
            if bad <= 5:
                print(f"mismatch at {key}: canmatrix {values}, ilcan {mine}")
    if bad or len(ours6) != len(theirs):
        sys.exit(f"{bad} signal(s) differ; ilcan decoded {len(ours6)} keys, canmatrix {len(theirs)}")
    print(f"ok: {checked} cycle frames in the DBC; {len(theirs)} signals agree between canmatrix "
          f"and ilcan trace decode")


if __name__ == "__main__":
    main()
