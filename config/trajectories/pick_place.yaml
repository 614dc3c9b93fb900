# A point list: up, across and down in the X-Y-Z workspace in front of the home posture, at
# rest 0.1 s at each waypoint, tool pointing down throughout.
name: pick_place
rest_before_s: 0.2
rest_after_s: 0.3
limits: {velocity_m_s: 0.5, acceleration_m_s2: 5.0, jerk_m_s3: 500}
path:
  type: points
  points_m:
    - [0.89, -0.10, 1.20]
    - [0.89, -0.10, 1.30]
    - [0.95, 0.10, 1.30]
    - [0.95, 0.10, 1.20]
  rest_s: 0.1
