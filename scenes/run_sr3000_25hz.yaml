# A person running at 3 m/s across the people scenes' room, SR-3000 at 25 Hz, with tap timing:
# the taps of a frame see the scene at their own instants (taps 0/2 in the first half of the
# 20 ms integration, 1/3 in the second), so the body's edges mix surfaces across the taps.
# Dark NIR room (no ambient light), so the tap-consistency flag's noise model is complete.
name: run_sr3000_25hz
kind: people
seed: 73
frame_rate_hz: 25.0
duration_s: 2.0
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
  - {kind: box, id: 104, center_m: [5.3, 4.3, 1.3], size_m: [1.4, 1.4, 2.6], reflectance: 0.45}  # wardrobe
people:
  - id: 1
    waypoints_m: [[5.4, 1.9], [1.6, 4.2]]   # across the line of sight, 4.4 m in 1.5 s
    speed_m_s: 3.0
    clip: run
    height_m: 1.78
    start_s: 0.2
