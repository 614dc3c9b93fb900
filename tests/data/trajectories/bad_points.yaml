# Waypoints: the third is not a point, the fifth repeats the fourth.
name: bad_points
rest_before_s: 0.1
path:
  type: points
  points_m:
    - [0.89, -0.10, 1.20]
    - [0.89, -0.10, 1.30]
    - [0.95, 0.10]
    - [0.95, 0.10, 1.30]
    - [0.95, 0.10, 1.30]
