# LED test field (seed sec. 3.2): a planar board with 25 NIR LEDs (5 x 5, 0.10 m
# pitch) and an orientation-cue LED, seen from 35 stations spread in depth
# (0.8 - 2.2 m), viewing angle (up to 1.0 rad off the board normal), roll (0,
# +-90, 180 deg) and image position. The LEDs are bright unmodulated emitters.
# The LEDs are seen as a real SR-2 sees them (the `optics` mapping, README "Optics"): 5 mm
# NIR LEDs with a 3 mm emitting area (radius 1.5 mm) and a cos^4 cone (half intensity at
# 33 deg), imaged through the 8 mm f/1.4 lens focused at 1.5 m (defocus 0.2-0.7 px, diffraction,
# aberrations sigma 0.3 px = 12 um, MTF ~0.6 at the pixels' Nyquist frequency), onto pixels
# sensitive over half their area; bright enough to saturate and bloom at the near stations
# (60 % of the frames hold a saturated tap). Closer, more oblique stations than a shallow
# 0.9 - 2.6 m / 0.55 rad network halve the focal length's standard deviation.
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
  led_radius_m: 0.0015
  led_intensity_w_sr: 1.0e-5
  led_cos_power: 4.0
  stations:
    count: 35
    distance_min_m: 0.8
    distance_max_m: 2.2
    max_view_angle_rad: 1.0
    rolls_rad: [0.0, 1.5707963267948966, -1.5707963267948966, 3.141592653589793]
    frames_per_station: 2
    station_interval_s: 10.0
optics:  # simbench.optics.LensOptics
  psf: true
  focus_distance_m: 1.5
  aberration_sigma_px: 0.3
  fill_factor: true
  blooming: true
