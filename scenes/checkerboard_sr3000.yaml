# A printed chessboard (7 x 5 inner corners, 60 mm squares, matte black on white) seen by the
# SR-3000 from 20 stations: how most ToF users calibrate a camera geometrically. The board is
# a reflectance pattern, so its corners reach the amplitude image through the whole sensor
# model (shot and read noise, vignetting, fixed pattern, mixed pixels at the square edges of
# the 5 x 5 sub-sampled rays). The recording names the board (root attribute `board`), so
# `rimproc calibrate geometry REC.h5` finds the corners in each station's mean amplitude image
# and calibrates on known targets; truth holds the corners' true projections.
# The stations are jittered with the seed (2 cm, 2 deg) so that the corners fall on other
# sub-pixel phases at every seed.
name: checkerboard_sr3000
kind: ledfield
seed: 91
sensor:
  preset: SR3000
  subsamples: 5
frame_rate_hz: 10.0
time_since_power_on_s: 3600.0
camera:  # replaced by the stations
  position_m: [0.0, 1.0, 1.6]
  look_at_m: [0.0, 3.0, 1.6]
room:
  origin_m: [-3.0, -1.5, 0.0]
  size_m: [6.0, 5.0, 3.2]
ledfield:
  center_m: [0.0, 3.0, 1.6]
  normal: [0.0, -1.0, 0.0]
  checkerboard:
    cols: 7
    rows: 5
    square_m: 0.06
    dark_reflectance: 0.02
    light_reflectance: 0.25
    margin_m: 0.04
  stations:
    count: 20
    distance_min_m: 0.75
    distance_max_m: 1.3
    max_view_angle_rad: 0.8
    rolls_rad: [0.0, 1.5707963267948966, -1.5707963267948966, 3.141592653589793]
    frames_per_station: 2
    station_interval_s: 10.0
    image_margin_px: 6.0
    jitter_m: 0.02
    jitter_rad: 0.035
