# The default robot on a single CAN FD bus: 1 Mbit/s arbitration, 5 Mbit/s data phase with bit
# rate switch. All six drives and the IMU share it (15 frames per 1 ms cycle, 777 us; 842 us,
# 84.2 %, in the cycles that also carry the master's heartbeat, every 5 ms: load limit 85 %).
base: default.yaml
buses:
  - {name: canfd0, bitrate: 1000000, fd_data_bitrate: 5000000, load_limit: 0.85}
bus_map: {can0: canfd0, can1: canfd0, can2: canfd0}
