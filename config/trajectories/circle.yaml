# A slower companion of the square: one full turn of a 4 cm radius circle in the Y-Z plane
# around the home TCP (0.89, 0, 1.295) m, tool pointing down. On an arc the tangential profile
# runs at a_max/sqrt(2) and v <= sqrt(a_max r / sqrt(2)) = 0.59 m/s here, so the total
# acceleration including the centripetal part stays within 12.5 m/s^2.
name: circle
seed_posture_rad: [0, 0, 0, 0, -1.5707963267948966, 0]
rest_before_s: 0.2
rest_after_s: 0.3
limits: {velocity_m_s: 1.0, acceleration_m_s2: 12.5, jerk_m_s3: 1500}
path:
  type: circle
  centre_m: [0.89, 0.0, 1.295]
  radius_m: 0.04
  plane: yz
  start_angle_rad: -1.5707963267948966   # start at the bottom, z = 1.255 m
  sweep_rad: 6.283185307179586           # one turn, from +y towards +z
