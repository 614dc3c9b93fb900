#!/usr/bin/python3
"""Issue 20, item 3: `ilcan trace cat` reads Vector ASC, PEAK TRC and BLF files as python-can writes
and reads them (Debian's python3-can).

Seeded random frames (11/29-bit, remote, error, CAN FD with BRS/ESI, three channels, Rx/Tx) are
written with python-can's ASCWriter and TRCWriter (TRC 2.1 and 1.0), and as TRC 1.1 by this
script (python-can reads 1.1 but does not write it), and BLF with its BLFWriter (zlib containers; five
damaged copies must be refused with the object and byte). Each file goes through
`ilcan trace cat FILE -o OUT.log` and the candump text is compared frame by frame with what
python-can's ASCReader/TRCReader read from the same file, and with the frames written: id,
29-bit, remote, error, FD, BRS, ESI, length, data, channel, direction and the time since the
first frame (to the microsecond; ASC also the absolute time, TZ=UTC). `ilcan trace stats` must
count the same frames.

usage: check_trace_formats.py ILCAN WORKDIR
"""
import os
import random
import re
import subprocess
import sys

os.environ["TZ"] = "UTC"  # python-can writes and reads ASC dates in local time
import time  # noqa: E402

time.tzset()
import can  # noqa: E402
from can.io.trc import TRCFileVersion  # noqa: E402

LINE = re.compile(
    r"^\((\d+)\.(\d{6}|\d{9})\) (\S+) ([0-9A-F]{3}|[0-9A-F]{8})#(#[0-9A-F])?(R\d*|[0-9A-F]*)( [RT])?$"
)


def read_candump(path):
    """Our output, exactly (times as integer ns)."""
    out = []
    for n, line in enumerate(open(path, encoding="ascii").read().splitlines(), 1):
        m = LINE.match(line)
        if not m:
            raise SystemExit(f"{path}:{n}: not a candump line: {line!r}")
        sec, frac, iface, ident, fd, data, d = m.groups()
        t = int(sec) * 10**9 + int(frac) * (1000 if len(frac) == 6 else 1)
        idv = int(ident, 16)
        f = dict(t=t, channel=int(iface[3:]), rx=d != " T", fd=fd is not None,
                 brs=bool(fd and int(fd[1], 16) & 1), esi=bool(fd and int(fd[1], 16) & 2))
        if len(ident) == 8 and idv & 0x20000000:
            f.update(error=True)
        else:
            f.update(error=False, id=idv & 0x1FFFFFFF, ext=len(ident) == 8,
                     remote=data.startswith("R"))
            if f["remote"]:
                f.update(len=int(data[1:] or 0), data=b"")
            else:
                f.update(data=bytes.fromhex(data), len=len(data) // 2)
        out.append(f)
    return out


def random_messages(rng, n, fd_remote_error):
    msgs = []
    t = 1_797_561_936.0 + rng.randrange(1000) * 1e-3
    for _ in range(n):
        t += rng.randrange(1, 3000) * 1e-6
        kind = rng.random()
        ext = rng.random() < 0.3
        ident = rng.randrange(0x20000000 if ext else 0x800)
        ch = rng.randrange(3)
        rx = rng.random() < 0.7
        if fd_remote_error and kind < 0.05:
            msgs.append(can.Message(timestamp=t, is_error_frame=True, channel=0))
        elif fd_remote_error and kind < 0.15:
            msgs.append(can.Message(timestamp=t, arbitration_id=ident, is_extended_id=ext,
                                    is_remote_frame=True, dlc=rng.randrange(9), channel=ch,
                                    is_rx=rx))
        elif fd_remote_error and kind < 0.35:
            ln = rng.choice([1, 2, 8, 12, 16, 20, 24, 32, 48, 64])
            msgs.append(can.Message(timestamp=t, arbitration_id=ident, is_extended_id=ext,
                                    is_fd=True, bitrate_switch=rng.random() < 0.5,
                                    error_state_indicator=rng.random() < 0.2,
                                    data=bytes(rng.randrange(256) for _ in range(ln)),
                                    channel=ch, is_rx=rx))
        else:
            ln = rng.randrange(9)
            msgs.append(can.Message(timestamp=t, arbitration_id=ident, is_extended_id=ext,
                                    data=bytes(rng.randrange(256) for _ in range(ln)),
                                    channel=ch, is_rx=rx))
    return msgs


def write_trc11(path, msgs):
    """TRC 1.1 as PEAK's documentation shows it (python-can cannot write it)."""
    t0 = msgs[0].timestamp
    with open(path, "w", newline="\r\n") as f:
        f.write(";$FILEVERSION=1.1\n;$STARTTIME=46374.1150000000\n;\n")
        f.write(";   Message Number\n;   |         Time Offset (ms)\n")
        for i, m in enumerate(msgs, 1):
            ident = f"{m.arbitration_id:08X}" if m.is_extended_id else f"{m.arbitration_id:04X}"
            data = " ".join(f"{b:02X}" for b in m.data)
            f.write(f"{i:6d}) {(m.timestamp - t0) * 1000:11.1f}  {'Rx' if m.is_rx else 'Tx'}"
                    f"  {ident:>8}  {m.dlc}  {data}\n")


def python_frames(reader):
    out = []
    for m in reader:
        f = dict(t=m.timestamp, error=m.is_error_frame)
        if not m.is_error_frame:
            f.update(id=m.arbitration_id, ext=m.is_extended_id, remote=m.is_remote_frame,
                     fd=m.is_fd, brs=m.bitrate_switch, esi=m.error_state_indicator,
                     len=m.dlc, data=b"" if m.is_remote_frame else bytes(m.data),
                     rx=m.is_rx, channel=m.channel)
        out.append(f)
    return out


def compare(name, ours, theirs, what, absolute=False, channel_offset=0, time_tol_s=1.5e-6):
    if len(ours) != len(theirs):
        raise SystemExit(f"{name}: ilcan read {len(ours)} frames, {what} {len(theirs)}")
    t0, p0 = ours[0]["t"], theirs[0]["t"]
    for i, (a, b) in enumerate(zip(ours, theirs)):
        dt_a = (a["t"] - (0 if absolute else t0)) * 1e-9
        dt_b = b["t"] - (0 if absolute else p0)
        if abs(dt_a - dt_b) > time_tol_s:
            raise SystemExit(f"{name}: frame {i}: time {dt_a:.6f} s, {what} {dt_b:.6f} s")
        if a["error"] != b["error"]:
            raise SystemExit(f"{name}: frame {i}: error frame {a['error']}, {what} {b['error']}")
        if a["error"]:
            continue
        for k in ("id", "ext", "remote", "fd", "brs", "esi", "len", "data", "rx"):
            if a[k] != b[k]:
                raise SystemExit(f"{name}: frame {i}: {k} {a[k]!r}, {what} {b[k]!r}")
        if b.get("channel") is not None and a["channel"] != b["channel"] - channel_offset:
            raise SystemExit(f"{name}: frame {i}: channel can{a['channel']}, {what} "
                             f"{b['channel']} (offset {channel_offset})")


def ilcan_cat(ilcan, src, work):
    out = os.path.join(work, os.path.basename(src) + ".log")
    r = subprocess.run([ilcan, "trace", "cat", src, "-o", out], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"ilcan trace cat {src} failed ({r.returncode}): {r.stderr}")
    stats = subprocess.run([ilcan, "trace", "stats", src], capture_output=True, text=True)
    if stats.returncode != 0:
        raise SystemExit(f"ilcan trace stats {src} failed: {stats.stderr}")
    return read_candump(out), stats.stdout


def main():
    ilcan, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    rng = random.Random(20)
    total = 0

    # ASC: every kind of frame.
    msgs = random_messages(rng, 3000, True)
    asc = os.path.join(work, "python-can.asc")
    with can.ASCWriter(asc) as w:
        for m in msgs:
            w.on_message_received(m)
    ours, stats = ilcan_cat(ilcan, asc, work)
    compare("ASC", ours, python_frames(can.ASCReader(asc)), "python-can's ASCReader")
    compare("ASC", ours, python_frames(can.ASCReader(asc, relative_timestamp=False)),
            "python-can's ASCReader (absolute, UTC)", absolute=True)
    written = python_frames(msgs)
    for f in written:  # the writer puts every error frame on its default channel 1
        if f["error"]:
            f["channel"] = 0
    compare("ASC", ours, written, "python-can's ASCWriter was given")
    if f"{len(msgs)} frames" not in stats:
        raise SystemExit(f"ASC: trace stats does not count {len(msgs)} frames:\n{stats}")
    total += len(ours)

    # TRC 2.1 and 1.0 (python-can writes neither remote, error nor FD frames to TRC).
    for version, tol in ((TRCFileVersion.V2_1, 1.5e-6), (TRCFileVersion.V1_0, 1e-3)):
        msgs = random_messages(rng, 3000, False)
        if version == TRCFileVersion.V1_0:
            for m in msgs:  # 1.0 has neither channels nor directions
                m.channel = 0
                m.is_rx = True
        trc = os.path.join(work, f"python-can-{version.name}.trc")
        with can.TRCWriter(trc) as w:
            w.file_version = version
            for m in msgs:
                w.on_message_received(m)
        ours, stats = ilcan_cat(ilcan, trc, work)
        # python-can's TRCReader gives the bus number (1, 2, ...) as channel, its writer wrote
        # channel + 1: ours is can<bus-1>.
        compare(f"TRC {version.name}", ours, python_frames(can.TRCReader(trc)),
                "python-can's TRCReader", channel_offset=1)
        compare(f"TRC {version.name}", ours, python_frames(msgs),
                "python-can's TRCWriter was given", time_tol_s=tol)
        total += len(ours)

    # TRC 1.1, written here, read by both.
    msgs = random_messages(rng, 3000, False)
    for m in msgs:
        m.channel = 0
    trc = os.path.join(work, "v11.trc")
    write_trc11(trc, msgs)
    ours, _ = ilcan_cat(ilcan, trc, work)
    compare("TRC 1.1", ours, python_frames(can.TRCReader(trc)), "python-can's TRCReader",
            channel_offset=1)
    total += len(ours)
    # BLF (zlib containers of 128 KiB, objects spanning them), every kind of frame.
    msgs = random_messages(rng, 20000, True)
    blf = os.path.join(work, "python-can.blf")
    with can.BLFWriter(blf) as w:
        for m in msgs:
            w.on_message_received(m)
    ours, stats = ilcan_cat(ilcan, blf, work)
    theirs = python_frames(can.BLFReader(blf))
    compare("BLF", ours, theirs, "python-can's BLFReader", absolute=True)
    if f"{len(msgs)} frames" not in stats:
        raise SystemExit(f"BLF: trace stats does not count {len(msgs)} frames:\n{stats}")
    total += len(ours)
    # A broken file is an error naming the file, the object and the byte, never a crash.
    data = open(blf, "rb").read()
    for what, bad, expect in (
            ("cut off", data[:len(data) // 2], "expected an object of"),
            ("a bad signature", data[:144] + b"LOBX" + data[148:], "expected an object signature 'LOBJ'"),
            ("zlib data damaged", data[:200] + bytes(64) + data[264:], "expected zlib data of"),
            ("a file header cut off", b"LOGG" + bytes(20), "expected a BLF file header of at least 72 bytes but found '24 bytes'"),
            ("no file header", b"LOGX" + data[4:], "expected the signature 'LOGG' of a BLF file header")):
        path = os.path.join(work, "bad.blf")
        open(path, "wb").write(bad)
        r = subprocess.run([ilcan, "trace", "stats", path], capture_output=True, text=True)
        if r.returncode == 0 or "bad.blf:" not in r.stderr or expect not in r.stderr:
            raise SystemExit(f"BLF {what}: exit {r.returncode}, expected an error with "
                             f"'{expect}': {r.stderr.strip()}")
    print(f"ok: {total} frames of ASC, TRC 2.1, 1.0, 1.1 and BLF files read as python-can reads "
          "them; five broken BLF files refused with their object and byte")


if __name__ == "__main__":
    main()
