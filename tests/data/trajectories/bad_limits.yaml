# Millimetres for metres and a negative rest: each reported on its own line.
name: mm
rest_after_s: -0.3
limits:
  velocity_m_s: 1000
  acceleration_m_s2: 12.5
path:
  type: line
  from_m: [0.89, 0.0, 1.2]
  to_m: [890, 0.0, 1.3]
