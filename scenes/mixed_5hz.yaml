# A child (1.25 m) and a tall adult (1.95 m) in dark clothes walking side by side, standing for 2 s,
# then walking on, at 5 Hz. Made after the tracker's rules, to check them on people they were not
# built on (heights and reflectances of no other people scene).
name: mixed_5hz
kind: people
seed: 303
frame_rate_hz: 5.0
duration_s: 8.0
sensor:
  preset: SR3000
  subsamples: 3
time_since_power_on_s: 3600.0
ambient_w_m2: 0.5
camera:
  position_m: [0.15, 0.15, 2.4]
  look_at_m: [3.6, 2.9, 0.5]
room:
  size_m: [6.0, 5.0, 2.6]
  floor_reflectance: 0.3
  wall_reflectance: 0.6
objects:
  - {kind: box, id: 101, center_m: [5.6, 1.0, 0.45], size_m: [0.6, 1.2, 0.9], reflectance: 0.5}
  - {kind: box, id: 102, center_m: [1.0, 4.5, 0.37], size_m: [1.4, 0.7, 0.74], reflectance: 0.4}
people:
  - id: 1
    waypoints_m: [[2.0, 1.6], [3.6, 3.0], [4.6, 4.2]]
    pauses_s: [0.0, 2.0]
    speed_m_s: 0.9
    height_m: 1.25
    reflectance: 0.2
  - id: 2
    waypoints_m: [[2.4, 1.2], [4.0, 2.6], [5.2, 3.2]]
    pauses_s: [0.0, 2.0]
    speed_m_s: 0.9
    height_m: 1.95
    reflectance: 0.25
