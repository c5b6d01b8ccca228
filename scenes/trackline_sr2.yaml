# Track line (seed sec. 2, Fig. 4): a plate perpendicular to the optical axis,
# stepped from 0.5 m to 7.4 m (just inside the 7.49 m unambiguous range), with a
# warmed-up sensor. Left half reflectance 0.25, right half 0.8 (reflectivity term).
name: trackline_sr2
kind: trackline
seed: 11
sensor:
  preset: SR2
frame_rate_hz: 10.0
time_since_power_on_s: 3600.0
camera:
  position_m: [0.0, 0.0, 1.2]
  look_at_m: [0.0, 10.0, 1.2]
trackline:
  start_m: 0.5
  stop_m: 7.4
  step_m: 0.1
  frames_per_step: 5
  step_time_s: 2.0
  plate_size_m: [8.0, 6.6]
  reflectance_left: 0.25
  reflectance_right: 0.8
