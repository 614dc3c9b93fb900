#!/usr/bin/python3
"""Bridges SocketCAN interfaces to a child process over its stdin/stdout, so node-canopen (pure
JavaScript: no CAN socket of its own) sits on real vcan buses.

  can_bridge.py IFACE[,IFACE...] -- COMMAND [ARGS...]

Every classic data frame received on an interface reaches the child's stdin as one line
"IFACE ID#HEX" (candump's compact form, e.g. "vcan0 183#50020000"); every line the child prints
as "TX IFACE ID#HEX" is sent on that interface. Any other line of the child's is copied to our
stdout (the test's output). Exit status: the child's; 125 when the bridge itself failed.
Raw sockets from Python's standard library (AF_CAN): nothing else to install.
"""
import errno
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

CAN_FRAME = "=IB3x8s"  # struct can_frame
EFF_FLAG, RTR_FLAG, ERR_FLAG = 0x80000000, 0x40000000, 0x20000000


def fail(msg):
    print(f"can_bridge: {msg}", file=sys.stderr, flush=True)
    sys.exit(125)


def main():
    if len(sys.argv) < 4 or sys.argv[2] != "--":
        fail("usage: can_bridge.py IFACE[,IFACE...] -- COMMAND [ARGS...]")
    ifaces = sys.argv[1].split(",")
    socks = {}
    for name in ifaces:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        try:
            s.bind((name,))
        except OSError as e:
            fail(f"cannot bind {name}: {e}")
        socks[name] = s
    child = subprocess.Popen(sys.argv[3:], stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)
    lock = threading.Lock()
    # A stop for us is a stop for the child (it prints its summary and exits).
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda s, _f: child.send_signal(s))

    def reader(name, s):
        while True:
            try:
                raw = s.recv(16)
            except OSError:
                return
            cid, dlc, data = struct.unpack(CAN_FRAME, raw)
            if cid & (EFF_FLAG | RTR_FLAG | ERR_FLAG):
                continue  # node-canopen speaks classic 11-bit data frames only
            line = f"{name} {cid & 0x7FF:03X}#{data[:dlc].hex().upper()}\n".encode()
            try:
                with lock:
                    child.stdin.write(line)
            except (BrokenPipeError, ValueError):
                return

    for name, s in socks.items():
        threading.Thread(target=reader, args=(name, s), daemon=True).start()

    for raw in child.stdout:
        line = raw.decode(errors="replace").rstrip("\n")
        if not line.startswith("TX "):
            print(line, flush=True)
            continue
        try:
            _, name, frame = line.split(" ", 2)
            ident, _, hexdata = frame.partition("#")
            data = bytes.fromhex(hexdata)
            raw = struct.pack(CAN_FRAME, int(ident, 16), len(data), data.ljust(8, b"\0"))
        except (KeyError, ValueError) as e:
            print(f"can_bridge: bad TX line '{line}': {e}", flush=True)
            continue
        # A full socket queue (ENOBUFS): the frame waits, as in a CAN controller's queue.
        for attempt in range(200):
            try:
                socks[name].send(raw)
                break
            except OSError as e:
                if e.errno != errno.ENOBUFS or attempt == 199:
                    print(f"can_bridge: send failed on {line}: {e}", flush=True)
                    break
                time.sleep(0.001)
    rc = child.wait()
    os._exit(rc if rc >= 0 else 128 - rc)


if __name__ == "__main__":
    main()
