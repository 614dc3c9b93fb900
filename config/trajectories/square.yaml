# The paper's test path (method paper, Sec. "Experimental study"): a 10 cm x 10 cm square in
# the Y-Z plane, fixed orientation (tool pointing down as at the home posture
# q = [0, 0, 0, 0, -90 deg, 0]), centred at the home TCP (0.89, 0, 1.295) m, v <= 1 m/s,
# a <= 12.5 m/s^2, at rest at each corner. Identical to config::default_square().
# The jerk limit is ours (the paper's profile is not jerk-limited): with 1500 m/s^3 a side
# takes 0.198 s (4.91 cm accelerating, 0.18 cm at 1 m/s, 4.91 cm braking), the square
# 0.793 s, the whole trajectory 1.293 s with the rests.
name: square
seed_posture_rad: [0, 0, 0, 0, -1.5707963267948966, 0]
rest_before_s: 0.2
rest_after_s: 0.3
limits: {velocity_m_s: 1.0, acceleration_m_s2: 12.5, jerk_m_s3: 1500}
path:
  type: square
  centre_m: [0.89, 0.0, 1.295]
  side_m: 0.1
  plane: yz
  start_corner: [-1, -1]   # y = -0.05, z = 1.245 m: the lower corner on the -y side
  direction: ccw           # first along +y, then +z, -y, -z
  corner_rest_s: 0.0
