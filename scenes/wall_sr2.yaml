# A white wall at 2.453 m, perpendicular to the optical axis, warmed-up sensor:
# fixed-pattern noise and the single-frame precision map (seed sec. 2, Fig. 2).
name: wall_sr2
kind: wall
seed: 21
sensor:
  preset: SR2
frame_rate_hz: 10.0
frames: 100
time_since_power_on_s: 3600.0
camera:
  position_m: [0.0, 0.0, 1.2]
  look_at_m: [0.0, 10.0, 1.2]
wall:
  distance_m: 2.453
  size_m: [8.0, 6.6]
  reflectance: 0.6
