# ilcan default robot: FANUC M-16iB/20 class 6-joint arm with elastic gears, one CiA 402 drive
# per joint and an end-effector IMU node, at a 1 kHz control period.
#
# Bus layout: one joint at 1 kHz costs a 4-byte RPDO (95 bit worst case) and an 8-byte TPDO
# (135 bit) per period, plus the SYNC (55 bit) on every bus. Six joints do not fit on one
# 1 Mbit/s classic bus (1435 us per 1000 us); three do (745 us, 74.5 %). The IMU sends two
# 8-byte TPDOs (accelerometer, gyroscope), so it gets the third bus (325 us, 32.5 %).
robot: fanuc-m16ib20
control_period_us: 1000
buses:
  - {name: can0, bitrate: 1000000, load_limit: 0.8}
  - {name: can1, bitrate: 1000000, load_limit: 0.8}
  - {name: can2, bitrate: 1000000, load_limit: 0.8}
joints:
  - {name: j1, bus: can0, node: 1}
  - {name: j2, bus: can0, node: 2}
  - {name: j3, bus: can0, node: 3}
  - {name: j4, bus: can1, node: 4}
  - {name: j5, bus: can1, node: 5}
  - {name: j6, bus: can1, node: 6}
imu: {bus: can2, node: 20}
