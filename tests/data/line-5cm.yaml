# A 5 cm line through the home TCP along y at 0.25 m/s: 1.0 s with the rests (the vcan study
# test's path; tests/integration/estimator_lockstep_test.cpp).
name: vcan-line
rest_before_s: 0.2
rest_after_s: 0.3
limits: {velocity_m_s: 0.25, acceleration_m_s2: 2.5, jerk_m_s3: 100}
path:
  type: line
  from_m: [0.89, -0.025, 1.295]
  to_m: [0.89, 0.025, 1.295]
