# Warm-up: the wall at 2.453 m watched from power-on for 30 min, a frame every 10 s
# (seed sec. 2, Fig. 3).
name: warmup_sr2
kind: warmup
seed: 31
sensor:
  preset: SR2
frame_rate_hz: 0.1
duration_s: 1800.0
time_since_power_on_s: 0.0
camera:
  position_m: [0.0, 0.0, 1.2]
  look_at_m: [0.0, 10.0, 1.2]
wall:
  distance_m: 2.453
  size_m: [8.0, 6.6]
  reflectance: 0.6
