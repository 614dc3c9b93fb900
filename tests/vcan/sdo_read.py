#!/usr/bin/python3
"""Reads one object of a CANopen node by expedited SDO upload over SocketCAN (a raw socket):
an independent client for the vcan tests, so that "the drive is out of operation enabled" is
read from the drive itself, not from ilcan's own view.

  sdo_read.py IFACE NODE INDEX SUB        e.g. sdo_read.py vcan0 3 0x6041 0
Prints the value in hex; exit 0, or 1 with the reason (abort code, timeout).
"""
import socket
import struct
import sys
import time

CAN_FRAME = "=IB3x8s"


def main():
    iface, node, index, sub = sys.argv[1], int(sys.argv[2], 0), int(sys.argv[3], 0), int(sys.argv[4], 0)
    s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    s.bind((iface,))
    s.settimeout(0.2)
    req = bytes([0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0])
    deadline = time.monotonic() + 3.0
    for attempt in range(5):
        s.send(struct.pack(CAN_FRAME, 0x600 + node, 8, req))
        while time.monotonic() < deadline:
            try:
                cid, dlc, data = struct.unpack(CAN_FRAME, s.recv(16))
            except socket.timeout:
                break
            if cid != 0x580 + node or dlc < 8 or data[1] != (index & 0xFF) or data[2] != index >> 8 or data[3] != sub:
                continue
            if data[0] == 0x80:
                sys.exit(f"{iface} node {node}: SDO abort 0x{struct.unpack('<I', data[4:8])[0]:08X} for 0x{index:04X}:{sub}")
            if data[0] & 0xE3 in (0x43, 0x47, 0x4B, 0x4F):
                n = 4 - ((data[0] >> 2) & 3) if data[0] & 1 else 4
                print(f"0x{int.from_bytes(data[4:4 + n], 'little'):0{2 * n}X}")
                return
            sys.exit(f"{iface} node {node}: unexpected SDO answer {data.hex()}")
    sys.exit(f"{iface} node {node}: no SDO answer for 0x{index:04X}:{sub} within 3 s")


if __name__ == "__main__":
    main()
