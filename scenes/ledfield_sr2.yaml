# LED test field (seed sec. 3.2): a planar board with 25 NIR LEDs (5 x 5, 0.10 m
# pitch) and an orientation-cue LED, seen from 35 stations spread in depth
# (0.9 - 2.6 m), viewing angle (up to 0.55 rad off the board normal), roll (0,
# +-90, 180 deg) and image position. The LEDs are bright unmodulated emitters.
name: ledfield_sr2
kind: ledfield
seed: 41
sensor:
  preset: SR2
frame_rate_hz: 10.0
time_since_power_on_s: 3600.0
camera:  # replaced by the stations
  position_m: [0.0, 1.0, 1.6]
  look_at_m: [0.0, 3.0, 1.6]
room:  # a dim room, so that a global threshold finds the LEDs
  origin_m: [-3.0, -1.5, 0.0]
  size_m: [6.0, 5.0, 3.2]
  floor_reflectance: 0.2
  wall_reflectance: 0.25
  ceiling_reflectance: 0.3
ledfield:
  center_m: [0.0, 3.0, 1.6]
  normal: [0.0, -1.0, 0.0]
  layout: default  # rimproc.calib.targets.LedBoard.default(): 5 x 5 grid, 0.10 m pitch, cue LED
  plate_size_m: [0.8, 0.6]
  plate_reflectance: 0.1
  led_radius_m: 0.005
  led_intensity_w_sr: 5.0e-6
  led_cos_power: 4.0
  stations:
    count: 35
    distance_min_m: 0.9
    distance_max_m: 2.6
    max_view_angle_rad: 0.55
    rolls_rad: [0.0, 1.5707963267948966, -1.5707963267948966, 3.141592653589793]
    frames_per_station: 2
    station_interval_s: 10.0
