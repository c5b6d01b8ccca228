# Two people crossing in front of a camera at table height (1.3 m), little floor in view, at 10 Hz.
# Made after the tracker's rules, to check them on a view and a frame rate they were not built on.
name: low_cam_10hz
kind: people
seed: 302
frame_rate_hz: 10.0
duration_s: 7.0
sensor:
  preset: SR3000
  subsamples: 3
time_since_power_on_s: 3600.0
ambient_w_m2: 0.5
camera:
  position_m: [0.2, 0.2, 1.3]
  look_at_m: [4.5, 3.4, 0.9]
room:
  size_m: [6.0, 5.0, 2.6]
  floor_reflectance: 0.3
  wall_reflectance: 0.6
objects:
  - {kind: box, id: 101, center_m: [5.6, 1.0, 0.45], size_m: [0.6, 1.2, 0.9], reflectance: 0.5}
  - {kind: box, id: 104, center_m: [5.3, 4.3, 1.3], size_m: [1.4, 1.4, 2.6], reflectance: 0.45}
people:
  - id: 1
    waypoints_m: [[1.5, 4.6], [4.6, 1.8]]
    speed_m_s: 1.0
    height_m: 1.75
  - id: 2
    waypoints_m: [[4.2, 3.8], [1.4, 1.2]]
    speed_m_s: 0.9
    height_m: 1.68
    reflectance: 0.5
