#!/usr/bin/python3
"""Puts the cyclic traffic of the default robot configuration on vcan0..vcan2 for a while.

Per 1 ms cycle, as config/default.yaml lays it out: SYNC (0x080) on every bus; per drive an
RPDO1 (0x200+n: controlword 0x000F, target torque) and a TPDO1 (0x180+n: statusword 0x0627,
position actual, torque actual) for nodes 1-3 on vcan0 and 4-6 on vcan1; the IMU (node 20)
sends accelerometer and gyroscope TPDOs (0x194, 0x294) with a sample counter on vcan2.
Used by scripts/capture-example.sh inside the vcan VM; it is traffic for a real candump
capture, not a robot simulation (the Virtual robot issue brings that).
Usage: example_traffic.py SECONDS
"""
import math
import socket
import struct
import sys
import time

CAN_FRAME = struct.Struct("=IB3x8s")


def frame(can_id, data):
    return CAN_FRAME.pack(can_id, len(data), data.ljust(8, b"\0"))


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
    socks = []
    for name in ("vcan0", "vcan1", "vcan2"):
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.bind((name,))
        socks.append(s)
    cycles = int(seconds * 1000)
    start = time.monotonic()
    for k in range(cycles):
        t = k * 1e-3
        for s in socks:
            s.send(frame(0x080, b""))
        for node in range(1, 7):
            s = socks[0 if node <= 3 else 1]
            torque = int(200 * math.sin(2 * math.pi * 2 * t + node))  # 0.1 % of rated
            pos = int(10000 * math.sin(2 * math.pi * 0.5 * t + node))  # encoder counts
            s.send(frame(0x200 + node, struct.pack("<Hh", 0x000F, torque)))
            s.send(frame(0x180 + node, struct.pack("<Hih", 0x0627, pos, torque)))
        acc = [int(v / 0.00333) for v in (0.1 * math.sin(20 * t), 0.0, 1.0)]  # 3.33 mg/LSB
        gyr = [int(v / 0.05) for v in (5 * math.sin(20 * t), 0.0, 0.0)]  # 0.05 deg/s/LSB
        socks[2].send(frame(0x194, struct.pack("<hhhH", *acc, k & 0xFFFF)))
        socks[2].send(frame(0x294, struct.pack("<hhhH", *gyr, k & 0xFFFF)))
        # Pace at 1 kHz with absolute deadlines (the VM is slower; it then runs flat out).
        delay = start + (k + 1) * 1e-3 - time.monotonic()
        if delay > 0:
            time.sleep(delay)


if __name__ == "__main__":
    main()
