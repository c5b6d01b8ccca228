# A grey board with three retro-reflective stripes (safety tape) facing an SR-3000 at 2.5 m,
# turned 0.3 rad about the vertical: near the normal the tape's lobe saturates the taps.
name: retroboard_sr3000
kind: people
seed: 91
frame_rate_hz: 10.0
frames: 10
sensor:
  preset: SR3000
  subsamples: 1
time_since_power_on_s: 3600.0
camera:
  position_m: [0.0, 0.0, 1.2]
  look_at_m: [0.0, 10.0, 1.2]
room:
  size_m: [8.0, 6.0, 3.0]
  origin_m: [-4.0, -1.0, 0.0]
objects:
  - {kind: plane, id: 300, center_m: [0.0, 2.5, 1.2], normal: [0.0, -1.0, 0.0], size_m: [1.2, 0.9], reflectance: 0.5}
  # stripes 1 cm in front of the board, 8 cm wide: facing the camera, and turned 0.3 and 0.6 rad
  - {kind: plane, id: 301, center_m: [-0.4, 2.49, 1.2], normal: [0.0, -1.0, 0.0], size_m: [0.08, 0.8], material: retroreflector}
  - {kind: plane, id: 302, center_m: [0.0, 2.49, 1.2], normal: [0.2955, -0.9553, 0.0], size_m: [0.08, 0.8], material: retroreflector}
  - {kind: plane, id: 303, center_m: [0.4, 2.49, 1.2], normal: [0.5646, -0.8253, 0.0], size_m: [0.08, 0.8], material: retroreflector}
people:   # kind people needs one: a person standing well aside, out of the way of the board
  - id: 1
    waypoints_m: [[2.6, 4.2]]
    height_m: 1.75
