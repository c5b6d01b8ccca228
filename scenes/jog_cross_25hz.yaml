# Two people jogging (2.4 and 2.2 m/s) whose paths cross mid-room, and one walking behind them,
# SR-3000 at 25 Hz with tap timing. Made after the striding rules (a head joined to a wide body, the
# width split asking for a head each, a leg cut off at the hip joined to its person), to score them
# on runners they were not built on: two strides at once, people at the same range as a trailing leg.
name: jog_cross_25hz
kind: people
seed: 311
frame_rate_hz: 25.0
duration_s: 3.0
sensor:
  preset: SR3000
  subsamples: 3
  tap_timing: true
  time_subsamples: 4
time_since_power_on_s: 3600.0
ambient_w_m2: 0.0
camera:  # high in a room corner, looking down into the room (as the other people scenes)
  position_m: [0.15, 0.15, 2.4]
  look_at_m: [3.6, 2.9, 0.5]
room:
  size_m: [6.0, 5.0, 2.6]
  floor_reflectance: 0.3
  wall_reflectance: 0.6
objects:
  - {kind: box, id: 101, center_m: [5.6, 1.0, 0.45], size_m: [0.6, 1.2, 0.9], reflectance: 0.5}   # cabinet
  - {kind: box, id: 102, center_m: [1.0, 4.5, 0.37], size_m: [1.4, 0.7, 0.74], reflectance: 0.4}  # desk
people:
  - id: 1
    waypoints_m: [[5.3, 1.8], [1.7, 4.1]]    # across the line of sight, right to left
    speed_m_s: 2.4
    clip: run
    height_m: 1.82
    start_s: 0.3
  - id: 2
    waypoints_m: [[2.2, 2.0], [4.9, 4.2]]    # along it, away from the camera; crosses the first mid-room
    speed_m_s: 2.2
    clip: run
    height_m: 1.66
    start_s: 0.5
  - id: 3
    waypoints_m: [[5.0, 4.4], [2.4, 4.6]]    # walking along the far wall
    speed_m_s: 1.3
    height_m: 1.74
