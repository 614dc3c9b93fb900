#!/usr/bin/python3
"""Writes the DBC of every frame a robot configuration puts on its buses.

Usage: gen_dbc.py CONFIG.yaml OUT.dbc      (config/ilcan.dbc comes from config/default.yaml)

Frames (CANopen predefined connection set, the default CiA 402 mapping of ilcan):
  NMT 0x000, SYNC 0x080, the master's heartbeat 0x700+master node (default 127); per drive n: EMCY 0x080+n, TPDO1 0x180+n (statusword, position
  actual, torque actual), TPDO2 0x280+n (velocity actual, optional), RPDO1 0x200+n
  (controlword, target torque), SDO 0x580+n / 0x600+n, heartbeat 0x700+n; the IMU node m:
  TPDO1 0x180+m (accelerometer + counter), TPDO2 0x280+m (gyroscope + counter), EMCY, SDO,
  heartbeat. Scales come from the configuration: torque in % of rated torque (0.1 per LSB),
  positions in encoder counts, IMU in m/s^2 and rad/s per LSB.
Variants (`base:`) are not resolved here: give the base configuration.
"""
import os
import sys

import yaml

NMT_STATES = {0: "BootUp", 4: "Stopped", 5: "Operational", 127: "PreOperational"}


def signal(name, start, size, signed, factor=1, unit="", receivers="Vector__XXX",
           minimum=0, maximum=0):
    sign = "-" if signed else "+"
    return (f' SG_ {name} : {start}|{size}@1{sign} ({factor:.9g},0) [{minimum:.12g}|{maximum:.12g}]'
            f' "{unit}" {receivers}')


def message(can_id, name, dlc, sender, signals):
    lines = [f"BO_ {can_id} {name}: {dlc} {sender}"]
    lines += signals
    return "\n".join(lines)


def node_common(node, nodename):
    out = []
    out.append(message(0x080 + node, f"EMCY_{nodename}", 8, nodename, [
        signal("ErrorCode", 0, 16, False, maximum=65535),
        signal("ErrorRegister", 16, 8, False, maximum=255),
        signal("VendorError", 24, 40, False, maximum=1099511627775)]))
    out.append(message(0x580 + node, f"SDO_Tx_{nodename}", 8, nodename, [
        signal("Command", 0, 8, False, maximum=255),
        signal("Index", 8, 16, False, maximum=65535),
        signal("SubIndex", 24, 8, False, maximum=255),
        signal("Data", 32, 32, False, maximum=4294967295)]))
    out.append(message(0x600 + node, f"SDO_Rx_{nodename}", 8, "Master", [
        signal("Command", 0, 8, False, maximum=255),
        signal("Index", 8, 16, False, maximum=65535),
        signal("SubIndex", 24, 8, False, maximum=255),
        signal("Data", 32, 32, False, maximum=4294967295)]))
    out.append(message(0x700 + node, f"Heartbeat_{nodename}", 1, nodename, [
        signal("NmtState", 0, 7, False, maximum=127), signal("Toggle", 7, 1, False, maximum=1)]))
    return out


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    with open(sys.argv[1]) as f:
        cfg = yaml.safe_load(f)
    joints = cfg["joints"]
    imu = cfg.get("imu")
    nodes = ["Master"] + [j["name"].upper() for j in joints] + (["IMU"] if imu else [])
    msgs = [message(0x000, "NMT", 2, "Master", [signal("Command", 0, 8, False, maximum=255),
                                                 signal("Node", 8, 8, False, maximum=127)]),
            message(0x080, "SYNC", 0, "Master", [])]
    master = (cfg.get("master") or {}).get("node", 127)  # robot_config.hpp: MasterConfig::node
    msgs.append(message(0x700 + master, "Heartbeat_Master", 1, "Master", [
        signal("NmtState", 0, 7, False, maximum=127), signal("Toggle", 7, 1, False, maximum=1)]))
    for j in joints:
        n, name = j["node"], j["name"].upper()
        counts = j["encoder_counts_per_rev"]
        msgs.append(message(0x200 + n, f"RPDO1_{name}", 4, "Master", [
            signal("Controlword", 0, 16, False, maximum=65535, receivers=name),
            signal("TargetTorque", 16, 16, True, 0.1, "%", name, -3276.8, 3276.7)]))
        msgs.append(message(0x180 + n, f"TPDO1_{name}", 8, name, [
            signal("Statusword", 0, 16, False, maximum=65535, receivers="Master"),
            signal("PositionActual", 16, 32, True, 1, f"counts/{counts}rev", "Master",
                   -2147483648, 2147483647),
            signal("TorqueActual", 48, 16, True, 0.1, "%", "Master", -3276.8, 3276.7)]))
        msgs.append(message(0x280 + n, f"TPDO2_{name}", 4, name, [
            signal("VelocityActual", 0, 32, True, 1, "counts/s", "Master",
                   -2147483648, 2147483647)]))
        msgs += node_common(n, name)
    if imu:
        n = imu["node"]
        a, g = imu["accel_lsb_mps2"], imu["gyro_lsb_rad_s"]
        msgs.append(message(0x180 + n, "IMU_Accel", 8, "IMU", [
            signal("AccX", 0, 16, True, a, "m/s2", "Master", -32768 * a, 32767 * a),
            signal("AccY", 16, 16, True, a, "m/s2", "Master", -32768 * a, 32767 * a),
            signal("AccZ", 32, 16, True, a, "m/s2", "Master", -32768 * a, 32767 * a),
            signal("Counter", 48, 16, False, maximum=65535, receivers="Master")]))
        msgs.append(message(0x280 + n, "IMU_Gyro", 8, "IMU", [
            signal("GyrX", 0, 16, True, g, "rad/s", "Master", -32768 * g, 32767 * g),
            signal("GyrY", 16, 16, True, g, "rad/s", "Master", -32768 * g, 32767 * g),
            signal("GyrZ", 32, 16, True, g, "rad/s", "Master", -32768 * g, 32767 * g),
            signal("Counter", 48, 16, False, maximum=65535, receivers="Master")]))
        msgs += node_common(n, "IMU")
    vals = []
    table = " ".join(f'{k} "{v}"' for k, v in sorted(NMT_STATES.items()))
    vals.append(f"VAL_ {0x700 + master} NmtState {table} ;")
    for j in joints + ([dict(name="imu", node=imu["node"])] if imu else []):
        name = j["name"].upper()
        table = " ".join(f'{k} "{v}"' for k, v in sorted(NMT_STATES.items()))
        vals.append(f"VAL_ {0x700 + j['node']} NmtState {table} ;")
    vals.append('VAL_ 0 Command 1 "Start" 2 "Stop" 128 "PreOperational" 129 "ResetNode" '
                '130 "ResetCommunication" ;')
    text = "\n".join([
        'VERSION "ilcan 1"',
        "",
        "NS_ :",
        "",
        "BS_:",
        "",
        "BU_: " + " ".join(nodes),
        "",
        "\n\n".join(msgs),
        "",
        f'CM_ "ilcan frames of robot {cfg["robot"]}, generated from {os.path.basename(sys.argv[1])} by '
        'scripts/gen_dbc.py. Byte order little endian (CANopen).";',
        "\n".join(vals),
        ""])
    with open(sys.argv[2], "w") as f:
        f.write(text + "\n")


if __name__ == "__main__":
    main()
