# The default robot with all six drives and the IMU on one 1 Mbit/s classic bus: 1705 us of
# wire time per 1000 us cycle. `ilcan busload` must refuse it (tests/CMakeLists.txt).
base: ../../config/default.yaml
buses:
  - {name: can0, bitrate: 1000000, load_limit: 0.8}
bus_map: {can1: can0, can2: can0}
