# Two people walk away from the camera side by side at the same range (centres 0.45 m apart,
# shoulders about 0.1 m apart), then part to either side.
# One of the full suite's scenes of what people do in a room, at 5 Hz.
name: side_by_side_5hz
kind: people
seed: 62
frame_rate_hz: 5.0
duration_s: 7.0
sensor:
  preset: SR3000
  subsamples: 3  # 3 x 3 sub-rays a pixel: mixed (flying) pixels at body edges
time_since_power_on_s: 3600.0
ambient_w_m2: 0.5
camera:  # high in a room corner, looking down into the room
  position_m: [0.15, 0.15, 2.4]
  look_at_m: [3.6, 2.9, 0.5]
room:
  size_m: [6.0, 5.0, 2.6]
  floor_reflectance: 0.3
  wall_reflectance: 0.6
objects:
  - {kind: box, id: 101, center_m: [5.6, 1.0, 0.45], size_m: [0.6, 1.2, 0.9], reflectance: 0.5}   # cabinet
  - {kind: box, id: 102, center_m: [1.0, 4.5, 0.37], size_m: [1.4, 0.7, 0.74], reflectance: 0.4}  # desk
  - {kind: box, id: 104, center_m: [5.3, 4.3, 1.3], size_m: [1.4, 1.4, 2.6], reflectance: 0.45}  # wardrobe in the far corner
people:
  - id: 1
    waypoints_m: [[2.36, 2.20], [3.76, 3.32], [2.8, 4.5]]
    speed_m_s: 1.0
    height_m: 1.75
  - id: 2
    waypoints_m: [[2.64, 1.84], [4.04, 2.96], [5.2, 2.2]]
    speed_m_s: 1.0
    height_m: 1.80
    reflectance: 0.5
