# The SR-3000 track line of the calibration benchmark datasets (scenes/suite_calibration.yaml):
# trackline_sr3000.yaml with 2 frames a step instead of 5 (140 frames), so that a dataset of
# many camera units renders in reasonable time; the plate, its two reflectances and the
# 0.5 -> 7.4 m steps are the same.
name: dataset_trackline_sr3000
kind: trackline
seed: 11
sensor:
  preset: SR3000
frame_rate_hz: 10.0
time_since_power_on_s: 3600.0
camera:
  position_m: [0.0, 0.0, 1.2]
  look_at_m: [0.0, 10.0, 1.2]
trackline:
  start_m: 0.5
  stop_m: 7.4
  step_m: 0.1
  frames_per_step: 2
  step_time_s: 2.0
  plate_size_m: [8.0, 6.6]
  reflectance_left: 0.25
  reflectance_right: 0.8
