# Three people on nearly one line of sight, seen by a camera on the middle of a short wall looking
# down the room: a tall near one walking away, a short one walking towards the camera past them at the
# same range, a third who stops for 4 s behind both. Made after the tracker's rules, to check them on
# a view they were not built on (a camera position and room other than every other people scene's).
name: wall_cam_25hz
kind: people
seed: 301
frame_rate_hz: 25.0
duration_s: 8.0
sensor:
  preset: SR3000
  subsamples: 3
time_since_power_on_s: 3600.0
ambient_w_m2: 0.5
camera:
  position_m: [0.1, 2.25, 2.2]
  look_at_m: [4.0, 2.25, 0.6]
room:
  size_m: [7.0, 4.5, 2.8]
  floor_reflectance: 0.25
  wall_reflectance: 0.7
objects:
  - {kind: box, id: 101, center_m: [3.5, 3.6, 0.37], size_m: [1.6, 0.8, 0.74], reflectance: 0.4}
  - {kind: box, id: 102, center_m: [6.6, 1.0, 1.0], size_m: [0.6, 1.6, 2.0], reflectance: 0.5}
people:
  - id: 1
    waypoints_m: [[6.0, 1.5], [2.0, 2.6]]
    speed_m_s: 1.1
    height_m: 1.62
  - id: 2
    waypoints_m: [[2.2, 1.0], [5.6, 3.0]]
    speed_m_s: 0.9
    height_m: 1.92
    reflectance: 0.3
  - id: 3
    waypoints_m: [[4.8, 0.6], [5.2, 2.2], [5.2, 2.4]]
    pauses_s: [0.0, 4.0]
    speed_m_s: 0.8
    height_m: 1.70
    reflectance: 0.6
