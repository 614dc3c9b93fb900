# ilcan default robot: a FANUC M-16iB/20 class 6-joint arm with elastic gears, one CiA 402
# drive per joint (cyclic synchronous torque) and an end-effector IMU node, at 1 kHz.
#
# Bus layout: one joint at 1 kHz costs a 4-byte RPDO (95 bit worst case) and an 8-byte TPDO
# (135 bit) per period, plus the SYNC (55 bit) and, every 5 ms, the master's heartbeat (65 bit)
# on every bus. Six joints do not fit on one 1 Mbit/s classic bus (1500 us per 1000 us); three
# do (810 us, 81 %, in the cycles with the heartbeat: the joint buses' load limit is 85 %). The
# IMU sends two 8-byte TPDOs (accelerometer, gyroscope), so it gets the third bus (390 us).
#
# Joint parameters are ASSUMED (no public source gives this robot's): load inertias M_n are the
# diagonal of M(q) of m16ib20.urdf at the home posture q = [0, 0, 0, 0, -90 deg, 0]; the
# stiffness K_J puts each joint's anti-resonance sqrt(K_J/M_n) at 10/9/12/15/16/18 Hz (the
# 8-20 Hz typical of such arms); D_J gives 5 % damping of that mode; the resonance then sits at
# 14/18/17/16/16/18 Hz. Gear ratios and motor inertias follow the Manutec r3 proxy (facts.md).
# PID gains place the rigid motor-side loop at 6 Hz with 0.8 damping on M_m + M_n/N^2
# (kp = J w^2, kd = 1.6 J w, ki = kp w / 8). Motor torques: rated_torque_Nm at the motor, the
# torque limit is 300 % of it (drive 0x6072 = 3000 per mille). Following-error limits are on
# the motor side: 3/3/2.5/4/4/3 rad = 1.4/1.4/1.4/2.9/2.9/3.4 deg of the arm. The wrist's were
# 2/2/1.5 rad: the soft wrist loops (kp 0.03-0.25 Nm/rad) reach 2.0 rad on joint 4 in run 0 of
# the mismatched virtual robots of seeds 4 and 6, and the study stopped before learning.
robot: fanuc-m16ib20
urdf: m16ib20.urdf
control_period_us: 1000
buses:
  - {name: can0, bitrate: 1000000, load_limit: 0.85}
  - {name: can1, bitrate: 1000000, load_limit: 0.85}
  - {name: can2, bitrate: 1000000, load_limit: 0.8}
joints:
  - name: j1
    bus: can0
    node: 1
    encoder_counts_per_rev: 1048576      # 20-bit motor encoder
    gear_ratio: 120
    rated_torque_Nm: 12.0
    limits: {torque_Nm: 36.0, velocity_rad_s: 2.8798, following_error_rad: 3.0,
             position_rad: [-2.9671, 2.9671]}
    pid: {kp: 3.37, ki: 15.9, kd: 0.143, derivative_filter_hz: 200, integral_limit_Nm: 6.0}
    elastic: {motor_inertia: 1.2e-3, load_inertia: 16.88, stiffness: 66640, joint_damping: 106,
              load_damping: 5.0, motor_damping: 1.0e-3, load_coulomb: 20.0, motor_coulomb: 0.05}
  - name: j2
    bus: can0
    node: 2
    encoder_counts_per_rev: 1048576
    gear_ratio: 120
    rated_torque_Nm: 12.0
    limits: {torque_Nm: 36.0, velocity_rad_s: 2.8798, following_error_rad: 3.0,
             position_rad: [-1.5708, 2.7925]}
    pid: {kp: 6.89, ki: 32.5, kd: 0.293, derivative_filter_hz: 200, integral_limit_Nm: 6.0}
    elastic: {motor_inertia: 1.2e-3, load_inertia: 52.57, stiffness: 168100, joint_damping: 297,
              load_damping: 8.0, motor_damping: 1.0e-3, load_coulomb: 25.0, motor_coulomb: 0.05}
  - name: j3
    bus: can0
    node: 3
    encoder_counts_per_rev: 1048576
    gear_ratio: 100
    rated_torque_Nm: 8.0
    limits: {torque_Nm: 24.0, velocity_rad_s: 3.0543, following_error_rad: 2.5,
             position_rad: [-2.9671, 5.0615]}
    pid: {kp: 2.27, ki: 10.7, kd: 0.0966, derivative_filter_hz: 200, integral_limit_Nm: 4.0}
    elastic: {motor_inertia: 8.0e-4, load_inertia: 8.007, stiffness: 45520, joint_damping: 60.4,
              load_damping: 3.0, motor_damping: 8.0e-4, load_coulomb: 10.0, motor_coulomb: 0.03}
  - name: j4
    bus: can1
    node: 4
    encoder_counts_per_rev: 1048576
    gear_ratio: 80
    rated_torque_Nm: 2.0
    limits: {torque_Nm: 6.0, velocity_rad_s: 6.1087, following_error_rad: 4.0,
             position_rad: [-3.4907, 3.4907]}
    pid: {kp: 0.245, ki: 1.16, kd: 0.0104, derivative_filter_hz: 200, integral_limit_Nm: 1.0}
    elastic: {motor_inertia: 1.6e-4, load_inertia: 0.08043, stiffness: 714.4,
              joint_damping: 0.758, load_damping: 0.05, motor_damping: 2.0e-4, load_coulomb: 0.5,
              motor_coulomb: 0.01}
  - name: j5
    bus: can1
    node: 5
    encoder_counts_per_rev: 1048576
    gear_ratio: 80
    rated_torque_Nm: 2.0
    limits: {torque_Nm: 6.0, velocity_rad_s: 5.9341, following_error_rad: 4.0,
             position_rad: [-2.4435, 2.4435]}
    pid: {kp: 0.236, ki: 1.11, kd: 0.0100, derivative_filter_hz: 200, integral_limit_Nm: 1.0}
    elastic: {motor_inertia: 1.6e-4, load_inertia: 0.03843, stiffness: 388.4,
              joint_damping: 0.386, load_damping: 0.03, motor_damping: 2.0e-4, load_coulomb: 0.3,
              motor_coulomb: 0.01}
  - name: j6
    bus: can1
    node: 6
    encoder_counts_per_rev: 1048576
    gear_ratio: 50
    rated_torque_Nm: 0.5
    limits: {torque_Nm: 1.5, velocity_rad_s: 9.0757, following_error_rad: 3.0,
             position_rad: [-7.854, 7.854]}
    pid: {kp: 0.0291, ki: 0.137, kd: 0.00124, derivative_filter_hz: 200, integral_limit_Nm: 0.25}
    elastic: {motor_inertia: 2.0e-5, load_inertia: 0.00125, stiffness: 15.99,
              joint_damping: 0.0141, load_damping: 0.001, motor_damping: 2.0e-5,
              load_coulomb: 0.02, motor_coulomb: 0.002}
imu:
  bus: can2
  node: 20
  accel_lsb_mps2: 0.0326561        # 3.33 mg per LSB (ADIS1640x class, +/-18 g)
  gyro_lsb_rad_s: 0.000872665      # 0.05 deg/s per LSB (+/-300 deg/s)
  mounting: {xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}  # sensor frame S in tool0 [m, rad]
