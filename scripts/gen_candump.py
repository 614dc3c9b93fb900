#!/usr/bin/env python3
"""Generate a realistic candump log (candump -l format) for benchmarks and tests.

The traffic is what an ilcan robot puts on its buses at a 1 kHz control period:
two classic CAN buses with CiA 402 drives (SYNC, RPDO torque, TPDO position/status,
heartbeats, SDO now and then, a 29-bit diagnostic node) and a CAN FD bus with the
end-effector IMU (29-bit id, 32-byte payload, bit rate switch). The full profile also
has remote requests, raw DLC frames, error frames and DROPCOUNT lines; the python-can
profile keeps to what python-can's CanutilsLogReader understands (classic and FD data
frames). Names are right-aligned to the longest one, as candump's `%*s` does.

Deterministic: the same arguments and --seed give the same bytes.

  scripts/gen_candump.py -o /tmp/trace.log --frames 1000000 --seed 1
  scripts/gen_candump.py --profile python-can --frames 1000000 > /tmp/pycan.log
"""

import argparse
import random
import signal
import sys

IFACES = ["can0", "can1", "canfd0"]
NODES = [1, 2, 3]  # CiA 402 drives per classic bus


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", help="output file (default: stdout)")
    ap.add_argument("--frames", type=int, default=1_000_000, help="frame lines to write")
    ap.add_argument("--seed", type=int, default=1, help="random seed")
    ap.add_argument("--profile", choices=["full", "python-can"], default="full",
                    help="full: every line kind candump writes; python-can: classic + FD only")
    ap.add_argument("--flavor", choices=["2020.11", "new"], default="2020.11",
                    help="can-utils version: 'new' sets FDF (BRS logs as ##5) and writes _<dlc>")
    ap.add_argument("--ns", action="store_true", help="9 fractional digits (candump -N)")
    ap.add_argument("--direction", action="store_true", help="' R'/' T' suffixes (candump -x)")
    ap.add_argument("--start", type=int, default=1_700_000_000, help="first second [s]")
    args = ap.parse_args()

    rng = random.Random(args.seed)
    full = args.profile == "full"
    fdf = 0x4 if args.flavor == "new" else 0x0
    width = max(len(n) for n in IFACES)
    names = {n: n.rjust(width) for n in IFACES}
    frac_digits = 9 if args.ns else 6

    out = open(args.output, "w") if args.output else sys.stdout
    lines = []
    written = 0
    last_t = 0
    cycle = 0
    total_drops = 0
    rnd = rng.random
    randbytes = rng.randbytes
    events = []  # (t [ns], iface or None for DROPCOUNT, text, tx) of one control cycle

    def hexbytes(n):
        return randbytes(n).hex().upper()

    while written < args.frames:
        if len(lines) >= 65536:
            out.writelines(lines)
            lines.clear()
        cycle_start = args.start * 1_000_000_000 + cycle * 1_000_000
        events.clear()
        for bus in ("can0", "can1"):
            t = cycle_start + rng.randrange(2_000, 20_000)  # wake-up latency [ns]

            def ev(frame, tx=False, gap=(110_000, 135_000)):
                nonlocal t
                events.append((t, bus, frame, tx))
                t += rng.randrange(*gap)  # a classic frame takes ~110..130 us at 1 Mbit/s

            ev("080#", tx=True, gap=(45_000, 60_000))  # SYNC
            for node in NODES:  # RPDO: target torque + control word
                ev(f"{0x200 + node:03X}#{hexbytes(8)}", tx=True)
            for node in NODES:  # TPDO: position, velocity, status word
                ev(f"{0x180 + node:03X}#{hexbytes(8)}")
            if cycle % 100 == 0:  # heartbeats, 10 Hz
                for node in NODES:
                    ev(f"{0x700 + node:03X}#05", gap=(45_000, 60_000))
            if rnd() < 0.01:  # SDO upload of a diagnostic object and its answer
                ev(f"{0x600 + NODES[0]:03X}#40{hexbytes(3)}00000000", tx=True)
                ev(f"{0x580 + NODES[0]:03X}#{hexbytes(8)}")
            if rnd() < 0.05:  # 29-bit diagnostic / power supply node
                ev(f"18FF{rng.randrange(0, 256):02X}{0x20 + NODES[-1]:02X}#"
                   f"{hexbytes(rng.randrange(0, 9))}")
            if full and rnd() < 0.002:  # remote request (node guarding), sometimes with raw DLC
                ln = rng.randrange(1, 9)
                raw = f"_{rng.randrange(9, 16):X}" if args.flavor == "new" and ln == 8 else ""
                ev(f"{0x700 + rng.choice(NODES):03X}#R{ln}{raw}", tx=True)
            if full and args.flavor == "new" and rnd() < 0.002:  # classic frame with raw DLC
                ev(f"{0x300 + NODES[1]:03X}#{hexbytes(8)}_{rng.randrange(9, 16):X}")
            if full and rnd() < 0.0005:  # error frame: bus error / controller warning / bus-off
                classes = rng.choice([0x080, 0x004 | 0x200, 0x008 | 0x080, 0x040])
                ev(f"{0x20000000 | classes:08X}#0004000000{0:02X}"
                   f"{rng.randrange(0, 256):02X}{rng.randrange(0, 256):02X}")
        # IMU on the FD bus: 29-bit id, 32 bytes (accelerometer, gyro, status), bit rate switch.
        t_imu = cycle_start + rng.randrange(300_000, 400_000)
        events.append((t_imu, "canfd0", f"{0x0CF00401:08X}##{0x1 | fdf:X}{hexbytes(32)}", False))
        if rnd() < 0.1:  # FD status of the IMU: 11-bit id, 12 bytes, no BRS
            events.append((t_imu + rng.randrange(20_000, 60_000), "canfd0",
                           f"{0x0A1:03X}##{fdf:X}{hexbytes(12)}", False))
        events.sort(key=lambda e: e[0])
        if full and rnd() < 0.0002:  # the capture socket overflowed before some frame
            dropped = rng.randrange(1, 40)
            total_drops += dropped
            plural = "s" if dropped > 1 else ""
            k = rng.randrange(0, len(events))
            events.insert(k, (events[k][0], None,
                              f"DROPCOUNT: dropped {dropped} CAN frame{plural} on "
                              f"'{events[k][1]}' socket (total drops {total_drops})\n", False))
        for t, iface, frame, tx in events:
            if iface is None:
                lines.append(frame)
                continue
            last_t = max(t, last_t)  # one capture socket: never backwards
            sec, ns = divmod(last_t, 1_000_000_000)
            frac = ns if frac_digits == 9 else ns // 1000
            suffix = (" T" if tx else " R") if args.direction else ""
            lines.append(f"({sec:010d}.{frac:0{frac_digits}d}) {names[iface]} {frame}{suffix}\n")
            written += 1
        cycle += 1
    # The loop writes whole cycles; cut the last one to exactly --frames frame lines.
    excess = written - args.frames
    while excess > 0:
        if lines.pop().startswith("("):
            excess -= 1
    out.writelines(lines)
    if out is not sys.stdout:
        out.close()
    return 0


if __name__ == "__main__":
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` is fine
    sys.exit(main())
