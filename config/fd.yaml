# ilcan default robot on a single CAN FD bus: 1 Mbit/s arbitration, 5 Mbit/s data phase
# (bit rate switch). All six drives and the IMU share it.
robot: fanuc-m16ib20
control_period_us: 1000
buses:
  - {name: canfd0, bitrate: 1000000, fd_data_bitrate: 5000000, load_limit: 0.8}
joints:
  - {name: j1, bus: canfd0, node: 1}
  - {name: j2, bus: canfd0, node: 2}
  - {name: j3, bus: canfd0, node: 3}
  - {name: j4, bus: canfd0, node: 4}
  - {name: j5, bus: canfd0, node: 5}
  - {name: j6, bus: canfd0, node: 6}
imu: {bus: canfd0, node: 20}
