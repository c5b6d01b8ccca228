# LED test field (seed sec. 3.2): a planar board with 25 NIR LEDs (5 x 5, 0.10 m
# pitch) and an orientation-cue LED, seen from 35 stations spread in depth
# (0.8 - 2.2 m), viewing angle (up to 1.0 rad off the board normal), roll (0,
# +-90, 180 deg) and image position. The LEDs are bright unmodulated emitters.
# LED discs of 10 mm radius (a diffused LED): the simulated lens has no blur, so
# 5 mm discs image onto 1-3 pixels and even the disc-coverage fit (rimproc's
# default for sharp discs) cannot place them (their centroids lock to the pixel
# grid: 0.055 px RMS against 0.025 px for 10 mm; the fit brings 10 mm to 0.015 px). Closer, more oblique stations than a shallow
# 0.9 - 2.6 m / 0.55 rad network halve the focal length's standard deviation
# (0.23 -> 0.12 px at that centroid noise), which the 0.1 % goal needs.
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
room:  # default reflectances (with plain centroids a dim room, 0.2-0.3, gave fx +0.20 %, this one +0.11 %)
  origin_m: [-3.0, -1.5, 0.0]
  size_m: [6.0, 5.0, 3.2]
ledfield:
  center_m: [0.0, 3.0, 1.6]
  normal: [0.0, -1.0, 0.0]
  layout: default  # rimproc.calib.targets.LedBoard.default(): 5 x 5 grid, 0.10 m pitch, cue LED
  plate_size_m: [0.8, 0.6]
  plate_reflectance: 0.1
  led_radius_m: 0.010
  led_intensity_w_sr: 3.0e-6
  led_cos_power: 4.0
  stations:
    count: 35
    distance_min_m: 0.8
    distance_max_m: 2.2
    max_view_angle_rad: 1.0
    rolls_rad: [0.0, 1.5707963267948966, -1.5707963267948966, 3.141592653589793]
    frames_per_station: 2
    station_interval_s: 10.0
